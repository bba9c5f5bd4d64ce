// Continuous XOR cost from per-row prefix sums, its per-pixel reference, and the constraints.
#include "tornado/fit/xor_cost.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "tornado/core/error.h"

namespace tornado {

namespace {

// Vertical coverage fraction of row j by the extent [top, bottom].
inline double rowFraction(int j, double top, double bottom) {
    return std::clamp(std::min(j + 1.0, bottom) - std::max(double(j), top), 0.0, 1.0);
}

// The model's interval on row j, evaluated at the (clamped) row centre and clipped to [0, W].
// Same arithmetic as FunnelParams::intervalAt, inlined over the packed vector.
inline void rowInterval(const double* v, int ns, int j, double top, double width, double& a,
                        double& b) {
    const double x = v[0], y = v[1], h = v[2];
    const double cy = std::clamp(j + 0.5, top, y);
    const double t = (y - cy) * (ns / h);  // same arithmetic as FunnelParams::intervalAt
    const int k = std::clamp(int(t), 0, ns - 1);
    const double f = t - k;
    const double* left = v + 3;
    const double* right = v + 3 + ns + 1;
    a = std::clamp(x + left[k] + f * (left[k + 1] - left[k]), 0.0, width);
    b = std::clamp(x + right[k] + f * (right[k + 1] - right[k]), 0.0, width);
}

std::vector<double> gaussianKernel(double sigma) {
    const int r = std::max(1, int(std::ceil(3 * sigma)));
    std::vector<double> k(size_t(2 * r + 1));
    double sum = 0;
    for (int i = -r; i <= r; ++i) sum += k[size_t(i + r)] = std::exp(-0.5 * i * i / (sigma * sigma));
    for (double& w : k) w /= sum;
    return k;
}

}  // namespace

std::vector<double> blurMask(const Mask& mask, double sigma) {
    const int w = mask.width(), h = mask.height();
    std::vector<double> src(mask.pixelCount()), tmp(mask.pixelCount());
    for (size_t i = 0; i < src.size(); ++i) src[i] = mask.data()[i] ? 1.0 : 0.0;
    if (!(sigma > 0) || src.empty()) return src;
    const std::vector<double> k = gaussianKernel(sigma);
    const int r = int(k.size() / 2);
    // Separable: rows, then columns, clamp-to-edge.
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            double s = 0;
            for (int i = -r; i <= r; ++i)
                s += k[size_t(i + r)] * src[size_t(y) * size_t(w) + size_t(std::clamp(x + i, 0, w - 1))];
            tmp[size_t(y) * size_t(w) + size_t(x)] = s;
        }
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            double s = 0;
            for (int i = -r; i <= r; ++i)
                s += k[size_t(i + r)] * tmp[size_t(std::clamp(y + i, 0, h - 1)) * size_t(w) + size_t(x)];
            src[size_t(y) * size_t(w) + size_t(x)] = s;
        }
    return src;
}

XorCost::XorCost(const Mask& mask, double blurSigma)
    : width_(mask.width()), height_(mask.height()),
      prefix_(size_t(mask.height()) * size_t(mask.width() + 1), 0.0f), binary_(!(blurSigma > 0)) {
    if (binary_) {
        // Integer counts, exact in float (< 2^24): what the blurred path gives for sigma 0,
        // without the double copy of the mask.
        for (int y = 0; y < height_; ++y) {
            float* s = prefix_.data() + size_t(y) * size_t(width_ + 1) + 1;
            const uint8_t* row = mask.row(y);
            int acc = 0, x = 0;
            // Eight pixels at a time where they are all outside (most of the image).
            for (uint64_t word = 0; x < width_; ) {
                if (x + 8 <= width_ && (std::memcpy(&word, row + x, 8), word == 0)) {
                    const float f = float(acc);
                    for (int i = 0; i < 8; ++i) s[x + i] = f;
                    x += 8;
                    continue;
                }
                const int end = std::min(width_, x + 8);
                for (; x < end; ++x) s[x] = float(acc += row[x] != 0);
            }
            total_ += acc;
        }
        return;
    }
    const std::vector<double> m = blurMask(mask, blurSigma);
    for (int y = 0; y < height_; ++y) {
        // Accumulate in double, store as float: blurred masks lose only ~1e-7 relative, for
        // half the memory traffic of doubles.
        float* s = prefix_.data() + size_t(y) * size_t(width_ + 1);
        const double* row = m.data() + size_t(y) * size_t(width_);
        double acc = 0;
        for (int x = 0; x < width_; ++x) s[x + 1] = float(acc += row[x]);
        total_ += double(s[width_]);
    }
}

double XorCost::modelIoU(const FunnelParams& p) const {
    TORNADO_CHECK(binary_);
    double inter = 0, modelArea = 0;  // integers, exact in double
    if (p.segments() >= 1 && p.height > 0)
        for (int y = 0; y < height_; ++y) {
            int i0 = 0, i1 = 0;
            if (!rasterSpan(p, y, width_, i0, i1) || i1 <= i0) continue;
            const float* s = prefix_.data() + size_t(y) * size_t(width_ + 1);
            inter += double(s[i1]) - double(s[i0]);
            modelArea += i1 - i0;
        }
    const double uni = modelArea + total_ - inter;
    return uni == 0 ? 1.0 : inter / uni;
}

inline double XorCost::prefixAt(int row, double x) const {
    // S_y linear inside pixel i: S[i] + (x - i) * m_i, x already clipped to [0, W].
    const float* s = prefix_.data() + size_t(row) * size_t(width_ + 1);
    const int i = std::min(int(x), width_ - 1);
    return double(s[i]) + (x - i) * double(s[i + 1] - s[i]);
}

double XorCost::evaluate(const double* v, int ns) const {
    const double x = v[0], y = v[1], h = v[2];
    if (!(h > 0) || width_ == 0 || !std::isfinite(y) || !std::isfinite(h)) return total_;
    const double top = y - h;
    const double scale = ns / h;  // levels per row
    const int j0 = int(std::clamp(std::floor(top), 0.0, double(height_)));
    const int j1 = int(std::clamp(std::ceil(y), 0.0, double(height_)));
    const double w = width_;
    const double* left = v + 3;
    const double* right = v + 3 + ns + 1;
    // Rows the model does not touch contribute S_y(W) each; covered rows replace it by
    // S_y(W) + c * ((b - a) - 2 (S_y(b) - S_y(a))), the interval taken at the row centre
    // clamped into the extent (the arithmetic of FunnelParams::intervalAt).
    auto rowTerm = [&](int j, double cy) {
        const double t = (y - cy) * scale;
        const int k = std::min(int(t), ns - 1);
        const double f = t - k;
        const double a = std::clamp(x + left[k] + f * (left[k + 1] - left[k]), 0.0, w);
        const double b = std::clamp(x + right[k] + f * (right[k + 1] - right[k]), 0.0, w);
        return b > a ? (b - a) - 2 * (prefixAt(j, b) - prefixAt(j, a)) : 0.0;
    };
    // Rows entirely inside [top, y] have coverage 1 and their centre inside: the hot loop.
    // Going down the rows t decreases, so the segment index only steps down (no per-row
    // float-to-int conversion); k stays floor(t) clamped to [0, ns-1] as in rowTerm.
    const int f0 = std::max(j0, int(std::ceil(top))), f1 = std::min(j1, int(std::floor(y)));
    double sum = 0;
    if (f0 < f1) {
        int k = std::min(int((y - (f0 + 0.5)) * scale), ns - 1);
        double l0 = left[k], dl = left[k + 1] - left[k], r0 = right[k], dr = right[k + 1] - right[k];
        for (int j = f0; j < f1; ++j) {
            const double t = (y - (j + 0.5)) * scale;
            if (t < k && k > 0) {
                while (t < k && k > 0) --k;
                l0 = left[k];
                dl = left[k + 1] - left[k];
                r0 = right[k];
                dr = right[k + 1] - right[k];
            }
            const double f = t - k;
            const double a = std::clamp(x + l0 + f * dl, 0.0, w);
            const double b = std::clamp(x + r0 + f * dr, 0.0, w);
            if (b > a) sum += (b - a) - 2 * (prefixAt(j, b) - prefixAt(j, a));
        }
    }
    for (int j = j0; j < j1; ++j) {
        if (j >= f0 && j < f1) continue;
        const double c = rowFraction(j, top, y);
        if (c > 0) sum += c * rowTerm(j, std::clamp(j + 0.5, top, y));
    }
    return std::max(0.0, total_ + sum);
}

double XorCost::operator()(const FunnelParams& p) const {
    const std::vector<double> v = p.pack();
    return evaluate(v.data(), p.segments());
}

double xorCostReference(const Mask& mask, const FunnelParams& p) {
    const std::vector<double> v = p.pack();
    const int ns = p.segments();
    const double top = p.y - p.height;
    double cost = 0;
    for (int j = 0; j < mask.height(); ++j) {
        double c = 0, a = 0, b = 0;
        if (p.height > 0) {
            c = rowFraction(j, top, p.y);
            if (c > 0) rowInterval(v.data(), ns, j, top, mask.width(), a, b);
        }
        for (int i = 0; i < mask.width(); ++i) {
            const double overlap = std::max(0.0, std::min(b, i + 1.0) - std::max(a, double(i)));
            const double cov = c * overlap;
            const double m = mask.at(i, j) ? 1.0 : 0.0;
            cost += std::abs(m - cov);
        }
    }
    return cost;
}

size_t binaryXor(const Mask& a, const Mask& b) {
    TORNADO_CHECK(a.width() == b.width() && a.height() == b.height());
    size_t n = 0;
    for (size_t i = 0; i < a.data().size(); ++i) n += (a.data()[i] != 0) != (b.data()[i] != 0);
    return n;
}

IncrementalObjective::IncrementalObjective(const XorCost& cost, const FunnelConstraints& constraints,
                                           int segments)
    : cost_(cost), cons_(constraints), ns_(segments), v_(size_t(3 + 2 * (segments + 1)), 0.0),
      segBegin_(size_t(segments), 0), segEnd_(size_t(segments), 0), segXor_(size_t(segments), 0.0),
      horizontal_(size_t(segments + 1), 0.0), shrink_(size_t(segments), 0.0) {
    TORNADO_CHECK_GE(segments, 1);
}

void IncrementalObjective::reset(const double* packed) {
    std::copy(packed, packed + v_.size(), v_.begin());
    const double y = v_[1], h = v_[2];
    rowJ_.clear();
    rowF_.clear();
    rowC_.clear();
    std::fill(segBegin_.begin(), segBegin_.end(), 0);
    std::fill(segEnd_.begin(), segEnd_.end(), 0);
    // The rows XorCost::evaluate sums, with its arithmetic: coverage c, the interval at the row
    // centre clamped into the extent, segment k = min(floor(t), Ns-1). Going down, t decreases,
    // so each segment's rows are contiguous.
    if (h > 0 && std::isfinite(y) && std::isfinite(h) && cost_.width_ > 0) {
        const double top = y - h, scale = ns_ / h;
        const int j0 = int(std::clamp(std::floor(top), 0.0, double(cost_.height_)));
        const int j1 = int(std::clamp(std::ceil(y), 0.0, double(cost_.height_)));
        for (int j = j0; j < j1; ++j) {
            const double c = rowFraction(j, top, y);
            if (!(c > 0)) continue;
            const double t = (y - std::clamp(j + 0.5, top, y)) * scale;
            const int k = std::min(int(t), ns_ - 1);
            const int i = int(rowJ_.size());
            if (segEnd_[size_t(k)] == segBegin_[size_t(k)]) segBegin_[size_t(k)] = i;
            segEnd_[size_t(k)] = i + 1;
            rowJ_.push_back(j);
            rowF_.push_back(t - k);
            rowC_.push_back(c);
        }
    }
    for (int s = 0; s < ns_; ++s) segXor_[size_t(s)] = segmentTerm(s, v_.data());
    for (int k = 0; k <= ns_; ++k) horizontal_[size_t(k)] = horizontalTerm(k, v_.data());
    for (int k = 0; k < ns_; ++k) shrink_[size_t(k)] = shrinkTerm(k, v_.data());
    auto hinge = [](double d) { return d > 0 ? d : 0.0; };
    vertical_ = hinge(y - cost_.height_) + hinge(h - y) + hinge(1.0 - h);
    rowsPerSegment_ = std::max(1.0, std::abs(h) / ns_);
    rowsEvaluated_ += (long long)rowJ_.size();
    tried_ = -1;
    resum();
}

void IncrementalObjective::resum() {
    xorSum_ = cost_.total_;
    for (double s : segXor_) xorSum_ += s;
    horizontalSum_ = 0;
    for (double s : horizontal_) horizontalSum_ += s;
    shrinkSum_ = 0;
    for (double s : shrink_) shrinkSum_ += s;
}

double IncrementalObjective::value() const {
    return std::max(0.0, xorSum_) +
           rowsPerSegment_ * (cons_.weight * (horizontalSum_ + vertical_) + cons_.monotoneWeight * shrinkSum_);
}

// Sum of the XOR row terms of segment s (rows that replace S_y(W) by the model's interval).
double IncrementalObjective::segmentTerm(int s, const double* v) const {
    const double x = v[0];
    const double* left = v + 3;
    const double* right = v + 3 + ns_ + 1;
    const double l0 = left[s], dl = left[s + 1] - left[s], r0 = right[s], dr = right[s + 1] - right[s];
    const double w = cost_.width_;
    double sum = 0;
    for (int i = segBegin_[size_t(s)]; i < segEnd_[size_t(s)]; ++i) {
        const double f = rowF_[size_t(i)];
        const double a = std::clamp(x + l0 + f * dl, 0.0, w);
        const double b = std::clamp(x + r0 + f * dr, 0.0, w);
        if (b > a) {
            const int j = rowJ_[size_t(i)];
            sum += rowC_[size_t(i)] * ((b - a) - 2 * (cost_.prefixAt(j, b) - cost_.prefixAt(j, a)));
        }
    }
    return sum;
}

// Level k's share of constraintPenalty's "horizontal" sum: (a), (c) and left <= right.
double IncrementalObjective::horizontalTerm(int k, const double* v) const {
    auto hinge = [](double d) { return d > 0 ? d : 0.0; };
    const double x = v[0], l = v[3 + k], r = v[3 + ns_ + 1 + k], W = cons_.imageWidth;
    return hinge(-(x + l)) + hinge(x + r - W) + hinge(r - l - cons_.maxWidthFraction * W) + hinge(l - r);
}

// (d) between levels k and k+1.
double IncrementalObjective::shrinkTerm(int k, const double* v) const {
    const double* left = v + 3;
    const double* right = v + 3 + ns_ + 1;
    const double d = (right[k] - left[k]) - (right[k + 1] - left[k + 1]);
    return d > 0 ? d : 0.0;
}

// Computes the terms level k's offsets (left, right) change into tried*_.
void IncrementalObjective::evaluateLevel(int k, double left, double right) {
    TORNADO_CHECK(k >= 0 && k <= ns_);
    double& l = v_[size_t(3 + k)];
    double& r = v_[size_t(3 + ns_ + 1 + k)];
    const double oldL = l, oldR = r;
    l = left;
    r = right;
    const int s0 = std::max(0, k - 1), s1 = std::min(ns_ - 1, k);
    for (int s = s0; s <= s1; ++s) {
        triedXor_[s - s0] = segmentTerm(s, v_.data());
        triedShrink_[s - s0] = shrinkTerm(s, v_.data());
        rowsEvaluated_ += segEnd_[size_t(s)] - segBegin_[size_t(s)];
    }
    triedHorizontal_ = horizontalTerm(k, v_.data());
    l = oldL;
    r = oldR;
    tried_ = k;
    triedLeft_ = left;
    triedRight_ = right;
}

double IncrementalObjective::tryLevel(int k, double left, double right) {
    evaluateLevel(k, left, right);
    double dXor = 0, dShrink = 0;
    const int s0 = std::max(0, k - 1), s1 = std::min(ns_ - 1, k);
    for (int s = s0; s <= s1; ++s) {
        dXor += triedXor_[s - s0] - segXor_[size_t(s)];
        dShrink += triedShrink_[s - s0] - shrink_[size_t(s)];
    }
    const double dHorizontal = triedHorizontal_ - horizontal_[size_t(k)];
    return std::max(0.0, xorSum_ + dXor) +
           rowsPerSegment_ * (cons_.weight * (horizontalSum_ + dHorizontal + vertical_) +
                              cons_.monotoneWeight * (shrinkSum_ + dShrink));
}

void IncrementalObjective::setLevel(int k, double left, double right) {
    if (!(tried_ == k && triedLeft_ == left && triedRight_ == right)) evaluateLevel(k, left, right);
    v_[size_t(3 + k)] = left;
    v_[size_t(3 + ns_ + 1 + k)] = right;
    const int s0 = std::max(0, k - 1), s1 = std::min(ns_ - 1, k);
    for (int s = s0; s <= s1; ++s) {
        segXor_[size_t(s)] = triedXor_[s - s0];
        shrink_[size_t(s)] = triedShrink_[s - s0];
    }
    horizontal_[size_t(k)] = triedHorizontal_;
    tried_ = -1;
    resum();
}

double constraintPenalty(const double* v, int ns, const FunnelConstraints& c) {
    const double x = v[0], y = v[1], h = v[2];
    const double* left = v + 3;
    const double* right = v + 3 + ns + 1;
    const double W = c.imageWidth, H = c.imageHeight;
    const double maxWidth = c.maxWidthFraction * W;
    auto hinge = [](double d) { return d > 0 ? d : 0.0; };
    // (b) vertical extent inside the image, at least one pixel tall.
    double vertical = hinge(y - H) + hinge(h - y) + hinge(1.0 - h);
    double horizontal = 0, shrinking = 0;
    for (int k = 0; k <= ns; ++k) {
        const double w = right[k] - left[k];
        horizontal += hinge(-(x + left[k])) + hinge(x + right[k] - W);  // (a)
        horizontal += hinge(w - maxWidth);                              // (c)
        horizontal += hinge(left[k] - right[k]);                        // left <= right
        if (k < ns) shrinking += hinge(w - (right[k + 1] - left[k + 1]));  // (d)
    }
    // A knot moves about height/Ns rows; scale so one pixel of violation costs more than it gains.
    const double rowsPerSegment = std::max(1.0, std::abs(h) / ns);
    return rowsPerSegment * (c.weight * (horizontal + vertical) + c.monotoneWeight * shrinking);
}

}  // namespace tornado
