#pragma once
/// \file pipeline.h
/// `tornadovdb run`: the whole pipeline of a scene in order, each stage writing its own folder
/// under the scene's output folder. A stage whose outputs are complete and were made from the
/// same settings is skipped (its stamp file matches); `force` redoes everything.

#include <algorithm>
#include <string>
#include <vector>

#include "tornado/scene/scene.h"

namespace tornado {

/// Run-time switches that are not part of the scene.
struct RunOptions {
    bool force = false;  ///< redo stages even when their stamp matches
    /// Output frames of the per-frame stages (cache, render, preview), e.g. a farm chunk
    /// "31-40"; "" = all. The analysis stages (segment, fit, extend) always cover the clip.
    std::string frames;
    /// Per-frame stages to run ("cache", "render", "preview", "compare"); empty = all the scene
    /// enables. The analysis stages before them always run (and skip when up to date).
    std::vector<std::string> only;
    bool wants(const std::string& stage) const {
        return only.empty() || std::find(only.begin(), only.end(), stage) != only.end();
    }
};

/// What a run did and where its outputs are.
struct RunSummary {
    struct Stage {
        std::string name, dir;
        bool skipped = false;
        double seconds = 0;
    };
    std::vector<Stage> stages;
    std::string footage, silhouettes, fitJson, overlays;
    std::string motionFit;              ///< fit.json, or extend/long.json when extended
    std::string cacheDir, cachePattern; ///< VDB frames
    std::string renderPattern, previewPattern, compareDir;
};

/// Folder of a stage under the output folder ("footage", "segment", "fit", ...).
std::string stageDir(const Scene& scene, const std::string& stage);

/// Runs every stage of `scene`. Writes <output>/scene.resolved.json first.
RunSummary runScene(const Scene& scene, const RunOptions& options);

}  // namespace tornado
