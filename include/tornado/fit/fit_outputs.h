#pragma once
/// \file fit_outputs.h
/// The pictures and files a fit leaves for people to look at: per-frame model masks and
/// overlays (footage with silhouette and model outlines), and a plot of the parameters.

#include <string>
#include <vector>

#include "tornado/core/image.h"
#include "tornado/fit/fit_io.h"

namespace tornado {

class Footage;

/// The frame with the silhouette outline (cyan) and the fitted model's outline (red), spine and
/// level ticks, and a caption with frame, IoU and cost.
ImageF fitOverlay(ImageF base, const Mask& silhouette, const FitFrame& frame);
/// Parameters over frames (x, y, height, widths at a few levels) and IoU, stacked.
ImageF fitParamsPlot(const FitSequence& seq);
/// Writes DIR/fit.json, DIR/model.####.png, DIR/overlay.####.png (over `footage` frames when
/// given, else over the silhouettes) and DIR/params.png; all atomic, progress on stderr.
void writeFitOutputs(const std::string& dir, const FitSequence& seq, const std::vector<Mask>& silhouettes,
                     Footage* footage);

}  // namespace tornado
