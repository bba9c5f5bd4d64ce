// The segmented revolute funnel: packing, interval evaluation, refinement and rasterisation.
#include "tornado/fit/revolute_model.h"

#include <algorithm>
#include <cmath>

namespace tornado {

std::vector<double> FunnelParams::pack() const {
    std::vector<double> v;
    v.reserve(size_t(dimension()));
    v.push_back(x);
    v.push_back(y);
    v.push_back(height);
    v.insert(v.end(), left.begin(), left.end());
    v.insert(v.end(), right.begin(), right.end());
    return v;
}

FunnelParams FunnelParams::unpack(const std::vector<double>& v, int segments) {
    TORNADO_CHECK_GE(segments, 1);
    TORNADO_CHECK_EQ(v.size(), size_t(3 + 2 * (segments + 1)));
    FunnelParams p;
    p.x = v[0];
    p.y = v[1];
    p.height = v[2];
    const auto levels = size_t(segments + 1);
    p.left.assign(v.begin() + 3, v.begin() + 3 + std::ptrdiff_t(levels));
    p.right.assign(v.begin() + 3 + std::ptrdiff_t(levels), v.end());
    return p;
}

bool FunnelParams::intervalAt(double rowY, double& a, double& b) const {
    const int ns = segments();
    if (ns < 1 || !(height > 0)) return false;
    const double top = y - height;
    if (rowY < top || rowY > y) return false;
    // t runs from 0 at the bottom level to Ns at the top level.
    const double t = (y - rowY) * (ns / height);
    int k = std::min(int(t), ns - 1);
    k = std::max(k, 0);
    const double f = t - k;
    a = x + left[size_t(k)] + f * (left[size_t(k) + 1] - left[size_t(k)]);
    b = x + right[size_t(k)] + f * (right[size_t(k) + 1] - right[size_t(k)]);
    return true;
}

FunnelParams FunnelParams::withMinimumWidth(double minWidth) const {
    FunnelParams r = *this;
    for (size_t k = 0; k < r.left.size(); ++k) {
        if (!(r.right[k] - r.left[k] < minWidth)) continue;
        const double centre = 0.5 * (r.left[k] + r.right[k]);
        r.left[k] = centre - 0.5 * minWidth;
        r.right[k] = centre + 0.5 * minWidth;
    }
    return r;
}

double FunnelParams::minimumWidth() const {
    double w = HUGE_VAL;
    for (size_t k = 0; k < left.size(); ++k) w = std::min(w, right[k] - left[k]);
    return w;
}

FunnelParams FunnelParams::refined() const {
    const int ns = segments();
    TORNADO_CHECK_GE(ns, 1);
    FunnelParams r;
    r.x = x;
    r.y = y;
    r.height = height;
    r.left.resize(size_t(2 * ns + 1));
    r.right.resize(size_t(2 * ns + 1));
    for (int k = 0; k <= ns; ++k) {
        r.left[size_t(2 * k)] = left[size_t(k)];
        r.right[size_t(2 * k)] = right[size_t(k)];
        if (k < ns) {
            // The midpoint of a linear segment: the profile is reproduced exactly.
            r.left[size_t(2 * k + 1)] = 0.5 * (left[size_t(k)] + left[size_t(k) + 1]);
            r.right[size_t(2 * k + 1)] = 0.5 * (right[size_t(k)] + right[size_t(k) + 1]);
        }
    }
    return r;
}

FunnelParams FunnelParams::resampled(int newSegments) const {
    const int ns = segments();
    TORNADO_CHECK_GE(ns, 1);
    TORNADO_CHECK_GE(newSegments, 1);
    FunnelParams r;
    r.x = x;
    r.y = y;
    r.height = height;
    r.left.resize(size_t(newSegments + 1));
    r.right.resize(size_t(newSegments + 1));
    for (int k = 0; k <= newSegments; ++k) {
        const double t = double(k) * ns / newSegments;
        const int s = std::clamp(int(t), 0, ns - 1);
        const double f = t - s;
        r.left[size_t(k)] = left[size_t(s)] + f * (left[size_t(s) + 1] - left[size_t(s)]);
        r.right[size_t(k)] = right[size_t(s)] + f * (right[size_t(s) + 1] - right[size_t(s)]);
    }
    return r;
}

bool FunnelParams::valid() const {
    if (left.size() < 2 || left.size() != right.size()) return false;
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(height) || !(height > 0))
        return false;
    for (size_t k = 0; k < left.size(); ++k)
        if (!std::isfinite(left[k]) || !std::isfinite(right[k])) return false;
    return true;
}

bool rasterSpan(const FunnelParams& p, int j, int width, int& i0, int& i1) {
    double a = 0, b = 0;
    const double cy = j + 0.5;
    // Half-open in y like the pixels: a centre on the bottom edge is outside.
    if (cy >= p.y || !p.intervalAt(cy, a, b)) return false;
    // Pixel i is inside when its centre i+0.5 lies in [a, b).
    i0 = int(std::clamp(std::ceil(a - 0.5), 0.0, double(width)));
    i1 = int(std::clamp(std::ceil(b - 0.5), 0.0, double(width)));
    return true;
}

Mask rasterizeModel(const FunnelParams& p, int width, int height) {
    Mask m(width, height, 1, 0);
    if (p.segments() < 1 || !(p.height > 0)) return m;
    for (int j = 0; j < height; ++j) {
        int i0 = 0, i1 = 0;
        if (!rasterSpan(p, j, width, i0, i1)) continue;
        uint8_t* row = m.row(j);
        for (int i = i0; i < i1; ++i) row[i] = 255;
    }
    return m;
}

}  // namespace tornado
