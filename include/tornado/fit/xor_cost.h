#pragma once
/// \file xor_cost.h
/// The fit's objective: the area (pixels) of the symmetric difference between the funnel model
/// and a silhouette, made continuous by fractional pixel coverage, plus weighted penalties for
/// the paper's constraints (a)-(d).
///
/// Coverage convention shared by the fast cost and the per-pixel reference: the model covers the
/// vertical extent [y - height, y]; image row j is covered by the fraction of [j, j+1) inside
/// that extent, and on it the model is the interval [a, b] evaluated at the row centre j + 0.5
/// (clamped into the extent), clipped to [0, W]. Pixel (i, j) is covered by
/// rowFraction * |[a, b] n [i, i+1]|. With integer interval ends and integer top/bottom rows
/// this is exactly rasterizeModel's pixel-centre rasterisation.

#include <vector>

#include "tornado/core/image.h"
#include "tornado/fit/revolute_model.h"

namespace tornado {

/// Fast O(rows) XOR cost of a model against one silhouette, from per-row prefix sums.
/// XOR_y(a, b) = (b - a) + S_y(W) - 2 (S_y(b) - S_y(a)), S_y linear inside each pixel.
class XorCost {
public:
    /// Prefix sums of `mask` (non-zero = inside). With `blurSigma` > 0 (pixels) the mask is
    /// Gaussian-blurred first (a softer cost with a wider basin, used at coarse levels); the
    /// cost then is sum over pixels of m + cov - 2 m cov, which equals |m - cov| for binary m.
    explicit XorCost(const Mask& mask, double blurSigma = 0);

    int width() const { return width_; }
    int height() const { return height_; }
    /// Silhouette area in pixels (of the possibly blurred mask).
    double maskArea() const { return total_; }

    /// XOR area in pixels (>= 0) of `p` against the silhouette.
    double operator()(const FunnelParams& p) const;
    /// Same for a packed parameter vector of `segments` segments (no allocation; hot path).
    double evaluate(const double* packed, int segments) const;
    /// modelIoU(p, mask) for the unblurred mask (exactly: the same pixel counts, read off the
    /// prefix sums in O(rows)). Requires blurSigma == 0.
    double modelIoU(const FunnelParams& p) const;

private:
    friend class IncrementalObjective;
    double prefixAt(int row, double x) const;
    int width_ = 0, height_ = 0;
    std::vector<float> prefix_;  ///< height rows of width+1 prefix sums
    double total_ = 0;
    bool binary_ = true;  ///< not blurred: prefix sums are exact pixel counts
};

/// Per-pixel reference of the same cost, O(W*H): sum over pixels of |m - coverage| with m in
/// {0, 1}. Used by tests and the benchmark only.
double xorCostReference(const Mask& mask, const FunnelParams& p);

/// Plain binary XOR: the number of pixels where exactly one of the masks is non-zero.
size_t binaryXor(const Mask& a, const Mask& b);

/// The paper's constraints as hinge penalties (continuous, zero when satisfied).
struct FunnelConstraints {
    int imageWidth = 0, imageHeight = 0;
    double maxWidthFraction = 0.6;  ///< (c) every level's width <= fraction * image width
    /// Cost (pixels of XOR area) per pixel of violation and per row of a segment, so the
    /// penalty outweighs what a knot can gain whatever the resolution.
    double weight = 2.0;
    /// Same units, for (d) alone. Below 1 a knot may narrow upward where the silhouette clearly
    /// demands it (a cloud base cutting the funnel obliquely, a debris cloud at the ground).
    double monotoneWeight = 0.5;
};

/// Sum of weighted violations of: (a) every level inside the image horizontally, (b) the
/// vertical extent inside the image, (c) widths <= maxWidthFraction * W, (d) widths
/// non-decreasing from bottom to top, and left <= right at every level.
double constraintPenalty(const double* packed, int segments, const FunnelConstraints& c);

/// The objective XorCost + constraintPenalty of a current parameter vector, kept per segment and
/// per level so that moving the edges of one level k (its left and/or right offset) is
/// re-evaluated over the rows of segments k-1 and k only (about 2/Ns of the model's rows) and
/// the penalty terms of level k and its neighbours. Which rows fall in which segment depends on
/// y and height alone, so changing those takes a reset(). Values equal evaluate() +
/// constraintPenalty() up to rounding (same per-row arithmetic, summed in another order).
class IncrementalObjective {
public:
    /// `cost` must outlive this object.
    IncrementalObjective(const XorCost& cost, const FunnelConstraints& constraints, int segments);

    int segments() const { return ns_; }
    /// Makes `packed` (3 + 2(Ns+1) values) the current point, evaluating it from scratch.
    void reset(const double* packed);
    /// Objective at the current point.
    double value() const;
    /// The current point, packed.
    const std::vector<double>& point() const { return v_; }
    double left(int k) const { return v_[size_t(3 + k)]; }
    double right(int k) const { return v_[size_t(3 + ns_ + 1 + k)]; }
    /// Objective of the current point with level k's offsets replaced by (left, right); the
    /// current point is unchanged.
    double tryLevel(int k, double left, double right);
    /// Sets level k's offsets in the current point.
    void setLevel(int k, double left, double right);

    /// Image rows the current model covers: the work of one full evaluation.
    int coveredRows() const { return int(rowJ_.size()); }
    /// Row terms computed so far (resets and level evaluations): the work done, in rows.
    long long rowsEvaluated() const { return rowsEvaluated_; }

private:
    double segmentTerm(int s, const double* v) const;
    double horizontalTerm(int k, const double* v) const;
    double shrinkTerm(int k, const double* v) const;
    void evaluateLevel(int k, double left, double right);
    void resum();

    const XorCost& cost_;
    FunnelConstraints cons_;
    int ns_;
    std::vector<double> v_;
    // Covered rows top to bottom: image row, interpolation fraction within its segment, vertical
    // coverage; segment s owns rows [segBegin_[s], segEnd_[s]).
    std::vector<int> rowJ_, segBegin_, segEnd_;
    std::vector<double> rowF_, rowC_;
    std::vector<double> segXor_, horizontal_, shrink_;  // per segment, per level, per segment
    double xorSum_ = 0, horizontalSum_ = 0, shrinkSum_ = 0, vertical_ = 0, rowsPerSegment_ = 1;
    long long rowsEvaluated_ = 0;
    // The terms of the last evaluated level change (segments k-1 and k), reused by setLevel.
    int tried_ = -1;
    double triedLeft_ = 0, triedRight_ = 0, triedXor_[2] = {0, 0}, triedShrink_[2] = {0, 0},
           triedHorizontal_ = 0;
};

/// Gaussian blur of a mask (0/255) into [0,1] floats per pixel, clamp-to-edge, sigma in pixels.
std::vector<double> blurMask(const Mask& mask, double sigma);

}  // namespace tornado
