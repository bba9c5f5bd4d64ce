#pragma once
/// \file boundary.h
/// The cloud base and the ground line of a frame, as one row per image column. Each is measured
/// per column from a dark/not-dark classification (first not-dark row from the top, or from the
/// bottom), then made robust: columns that disagree with a robust polynomial fit across columns
/// (the funnel's own columns, fence posts, ...) are replaced by interpolation between their
/// agreeing neighbours.

#include <cstdint>
#include <vector>

#include "tornado/core/image.h"

namespace tornado {

/// A horizontal boundary: one (fractional) row per column.
struct Boundary {
    /// Per column, the edge in continuous coordinates (pixel centres at y + 0.5): pixel row y is
    /// below the boundary when y + 0.5 > row.
    std::vector<double> row;
    std::vector<uint8_t> measured; ///< 1 where the column's own measurement was kept
    bool found = false;            ///< false: no boundary in the frame (rows are 0 or height)
    double at(double x) const;     ///< row at (fractional) column x, clamped to the image
};

/// Robust polynomial fit y(x) over the columns where `valid` is set: iteratively reweighted
/// least squares with Tukey's biweight, started from the median so that up to ~40 % outliers
/// are ignored. Returns the fitted value at every column (size = values.size()).
std::vector<double> robustPolyFit(const std::vector<double>& values, const std::vector<uint8_t>& valid,
                                  int degree);

/// Cloud base: per column, the first row from the top where `dark` holds for none of the next
/// `run` rows; columns that are dark down to `limit` (or much deeper than their neighbours, i.e.
/// the funnel's columns) are interpolated. `limit[x]` bounds the search (the ground line). With
/// `values` (the grey values `dark` was thresholded from), measured rows are moved to the
/// sub-pixel midpoint crossing between the cloud and sky levels.
Boundary detectCloudBase(const Mask& dark, const ImageF* values, const std::vector<double>& limit,
                         int run = 2);

/// Ground line: per column, the first row from the bottom where `dark` holds for none of the next
/// `run` rows upward; columns that disagree with the robust fit (the funnel touching the ground,
/// posts, trees) are interpolated. `values` as for detectCloudBase.
Boundary detectGround(const Mask& dark, const ImageF* values, int run = 2);

/// A boundary at a constant row (user hint).
Boundary constantBoundary(int width, double row);

}  // namespace tornado
