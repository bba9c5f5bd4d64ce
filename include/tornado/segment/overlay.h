#pragma once
/// \file overlay.h
/// Static overlays burnt into a clip — logos, frame counters, timestamps, watermarks,
/// letterbox and pillarbox bars — found from a sample of its frames as what stays fixed on the
/// screen while the picture under it changes:
/// - edges that are the same in every sampled frame: the edge of the frames' mean is as strong
///   as the frames' mean edge (a scene edge the camera moves, or that flickers, washes out of
///   the mean), and the pixels there vary over time much less than the picture around them;
/// - these edges, closed over the gaps between glyphs and filled (a counter's box whose digits
///   change is taken whole), as compact groups dense with fixed edges;
/// - bars: rows or columns at the frame's edge that are dark, flat along their length and
///   still over time.
/// A clip filmed from a tripod with no noise at all has nothing that changes around an overlay;
/// there none is found (the scene and a logo are alike), and a box can be forced
/// (OverlayOptions::boxes). The mask is kept out of the silhouettes, the sky and funnel models
/// (segmentation sees the luminance filled across it), the camera track, the plate analysis and
/// the clean plate.

#include <array>
#include <string>
#include <vector>

#include "tornado/core/image.h"
#include "tornado/core/option_table.h"

namespace tornado {

/// The scene keys segment.overlay.*.
struct OverlayOptions {
    bool enabled = true;      ///< look for overlays (the forced boxes apply either way)
    /// Boxes always taken as overlay, 4 numbers each: x0,y0,x1,y1 in working pixels, inclusive.
    std::vector<int> boxes;
    int sampleFrames = 24;    ///< frames the detection compares, evenly spread over the calibration's
};

/// What was found.
struct OverlayResult {
    Mask mask;                             ///< 255 = overlay (empty when no frame was sampled)
    std::vector<std::array<int, 4>> boxes; ///< each group's inclusive box, found ones then forced ones
    std::vector<std::string> kinds;        ///< per box: "fixed edges", "bar" or "forced"
    size_t pixels = 0;                     ///< overlay pixels
    int framesCompared = 0;
};

/// The overlay of frames of one size (luminance, one channel, as Segmenter::luminanceOf gives
/// them), with the forced boxes of `options` (clipped to the frame). Deterministic.
OverlayResult detectOverlay(const std::vector<const ImageF*>& luminances, const OverlayOptions& options, int width,
                            int height);
/// `values` (any channel count) with each overlay pixel replaced by what is around it: linear
/// across its row's gap and down its column's, between the known pixels at the gap's ends,
/// weighted by the inverse of each gap's length; an empty or all-zero mask leaves it as it is.
void fillOverlay(ImageF& values, const Mask& overlay);

/// DIR/overlay_mask.png (what segment wrote) when it is there, else an empty mask.
Mask readOverlayMask(const std::string& dir);

/// The segment.overlay section's keys.
const OptionTable<OverlayOptions>& overlayTable();

}  // namespace tornado
