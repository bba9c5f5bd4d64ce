#pragma once
/// \file look_metrics.h
/// "Looks like the footage", measured (docs/look.md, issue 12): a render against the footage
/// frame at the silhouette's (the fit's working) size, in CIE L*a*b* (sRGB primaries, D65), over
/// regions fixed by the silhouette S of that frame (W x H pixels, rows grow downwards):
/// - inside: the pixels of S;
/// - storm base: the band of hb = max(4, round(0.06 H)) rows right above S's top row t, i.e. rows
///   [t - hb, t), over S's columns in its top hb rows widened by m = max(4, round(0.03 W))
///   pixels each side (clipped to the frame);
/// - ground: the band of hb rows right below S's foot row b, rows (b, b + hb], over S's columns in
///   its lowest hb rows widened by m each side.
/// The Lab distance of a region is the mean over its pixels of the CIE76 distance between the
/// render's pixel (linear, clamped to [0, 1]) and the footage's (sRGB-decoded); the distance of
/// the regions' mean colours is reported beside it (texture does not count there).

#include "tornado/core/image.h"

namespace tornado::preview {

/// Not measured (a region outside the frame, fewer than 3 funnel rows, a flat profile).
constexpr double kNotMeasured = -1;

/// The look figures of one image against one footage frame.
struct LookFigures {
    double labInside = kNotMeasured, labInsideMeanColour = kNotMeasured;
    double labBase = kNotMeasured, labBaseMeanColour = kNotMeasured, alphaBase = kNotMeasured;
    double labGround = kNotMeasured, labGroundMeanColour = kNotMeasured;
    /// Pearson r of the per-row mean linear luminance inside S (render vs footage), in [-1, 1];
    /// valid when rowLuminanceMeasured (at least 3 rows and neither profile flat).
    double rowLuminanceR = 0;
    bool rowLuminanceMeasured = false;
    int basePixels = 0, groundPixels = 0, insidePixels = 0;
};

/// The two bands of the definition above, as masks of S's size (empty bands when S is empty or
/// touches the frame's edge).
struct LookRegions {
    Mask base, ground;
};
LookRegions lookRegions(const Mask& silhouette);

/// Area-weighted (box) resample of every channel to w x h.
ImageF resampleBox(const ImageF& image, int w, int h);

/// Measures `renderLinear` (RGB) with `renderAlpha` (1 channel) of any size with the silhouette's
/// aspect (resampled to it) against `footageDisplay` (display sRGB as Footage reads it, resampled
/// when its size differs) over the regions of `silhouette`. CHECKs the aspect (callers test it).
LookFigures measureLook(const ImageF& renderLinear, const ImageF& renderAlpha, const ImageF& footageDisplay,
                        const Mask& silhouette);

}  // namespace tornado::preview
