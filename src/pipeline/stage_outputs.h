#pragma once
/// \file stage_outputs.h
/// (internal to the pipeline) Why a stage's outputs are not whole: each function returns ""
/// when they are, else what is wrong, naming the file (and frame), for the warning `run` prints
/// before it redoes the stage or frame.

#include <string>
#include <vector>

#include "tornado/scene/scene.h"

namespace tornado {

/// An output file that exists but is empty, cut short or unreadable, by the cheap test of its
/// format (an EXR's chunks, a VDB's grid table, a PNG's end chunk); "" when it is missing.
std::string outputFileProblem(const std::string& path);
/// The same, and a missing file is a problem too ("<path> is missing").
std::string wholeFileProblem(const std::string& path);
/// The synthetic footage stage: clip.mp4 with the frames its settings ask for, truth.json.
std::string footageProblem(const Scene& scene);
/// The segment stage: a whole silhouette for every frame of `frames`, the report, the histogram
/// and look.json.
std::string segmentProblem(const std::string& dir, const std::vector<int>& frames);
/// The fit stage: a readable fit.json with as many frames as `frames`.
std::string fitProblem(const std::string& fitJson, const std::vector<int>& frames);

}  // namespace tornado
