#pragma once
/// \file revolute_model.h
/// The paper's 2D segmented-funnel model: offset (p1, p2), height p3 and the left/right x of each
/// of the Ns+1 segment end-point levels. Image coordinates: x right, y down, pixel (i,j) covers
/// [i,i+1) x [j,j+1), its centre is (i+0.5, j+0.5).

#include <vector>

#include "tornado/core/image.h"

namespace tornado {

/// The narrowest level (pixels) a fit's output or an extended sequence keeps: half a pixel, below
/// what a silhouette resolves, so widening a narrower level changes the XOR cost by at most half a
/// pixel per row while left < right holds strictly and every lofted ring has a radius.
inline constexpr double kMinLevelWidthPixels = 0.5;

/// Parameters of the segmented revolute funnel in pixels.
/// Level k (0 = bottom, Ns = top) sits at row y - k*height/Ns; the funnel's interval on a row
/// between two levels is the linear interpolation of the levels' [x+left, x+right].
struct FunnelParams {
    double x = 0;       ///< p1: spine x at the bottom (ground contact), pixels
    double y = 0;       ///< p2: image row of the bottom of the funnel, pixels (y down)
    double height = 0;  ///< p3: bottom-to-top extent, pixels
    std::vector<double> left;   ///< Ns+1 left-edge offsets from x (usually negative)
    std::vector<double> right;  ///< Ns+1 right-edge offsets from x (usually positive)

    int segments() const { return int(left.size()) - 1; }
    /// Number of scalar parameters: 3 + 2(Ns+1).
    int dimension() const { return 3 + 2 * int(left.size()); }
    /// Packs into [x, y, height, left0..leftNs, right0..rightNs].
    std::vector<double> pack() const;
    /// Inverse of pack for `segments` segments.
    static FunnelParams unpack(const std::vector<double>& v, int segments);
    /// Row of level k (fractional).
    double levelY(int k) const { return y - k * height / segments(); }
    /// Spine x at level k (centre of the level's interval).
    double centreX(int k) const { return x + 0.5 * (left[k] + right[k]); }
    double width(int k) const { return right[k] - left[k]; }

    /// The model's interval on the horizontal line at fractional row `rowY`; false outside the
    /// funnel's vertical extent. [a,b] may be empty (a >= b) where left crosses right.
    bool intervalAt(double rowY, double& a, double& b) const;
    /// Doubles the segment count by inserting each segment's midpoint: the refined model covers
    /// exactly the same pixels (used by the Ns = 5 -> 10 -> 20 hierarchy).
    FunnelParams refined() const;
    /// Resamples to `segments` segments by evaluating the piecewise-linear profile.
    FunnelParams resampled(int segments) const;
    /// True when every value is finite and height > 0.
    bool valid() const;
    /// The same funnel with every level at least `minWidth` pixels wide: a narrower level (edges
    /// that meet or cross) is widened symmetrically about its centre; wider levels are unchanged.
    /// The fit's output path ends with it, so the constraint left < right holds strictly.
    FunnelParams withMinimumWidth(double minWidth = kMinLevelWidthPixels) const;
    /// Smallest right - left over the levels (pixels).
    double minimumWidth() const;
};

/// Rasterises the model by pixel centres: 255 inside, 0 outside.
Mask rasterizeModel(const FunnelParams& p, int width, int height);
/// The pixels rasterizeModel sets on image row `row`: columns [i0, i1), possibly empty
/// (i0 >= i1). False when the row's centre lies outside the funnel's vertical extent.
bool rasterSpan(const FunnelParams& p, int row, int width, int& i0, int& i1);

}  // namespace tornado
