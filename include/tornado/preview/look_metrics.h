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

/// What tells a smooth vase from a turbulent funnel in one image, whatever the camera: of the
/// funnel's matte M (a mask of the image's size), with H the image's height and w the median
/// width of M's rows:
/// - outline roughness: per row of M, its leftmost and rightmost pixel; each edge's smooth
///   version at a row is the straight line fitted (least squares) to it over the 2h + 1 rows
///   round that row, h = max(2, rows / 20) (a taper or a flare is smooth); the RMS of the edges
///   about their smooth versions over w (near 0 for a surface of revolution drawn on a pixel
///   grid, a few hundredths for a ragged edge);
/// - high-pass L*: L* of the image, minus its mean over M under a Gaussian of sigma
///   max(1, 0.015 H) px (normalised by the blurred M, so the background does not leak in); the
///   RMS over M eroded by 2 sigma (the edge's step left out): the texture's contrast, in L* units.
struct DetailFigures {
    double outlineRoughness = kNotMeasured;
    double highPassL = kNotMeasured;
    int rows = 0, pixels = 0;  ///< rows of M, pixels of the eroded M
};
/// Measures `display` (sRGB in [0, 1], 3 channels) over `matte` (its size; CHECKed). A matte of
/// fewer than 8 rows or an eroded matte of fewer than 16 pixels leaves that figure not measured.
DetailFigures measureDetail(const ImageF& display, const Mask& matte);

}  // namespace tornado::preview
