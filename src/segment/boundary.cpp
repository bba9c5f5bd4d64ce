#include "tornado/segment/boundary.h"

#include <algorithm>
#include <array>
#include <cmath>

namespace tornado {
namespace {

double median(std::vector<double> v) {
    if (v.empty()) return 0;
    const size_t mid = v.size() / 2;
    std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(mid), v.end());
    double m = v[mid];
    if (v.size() % 2 == 0) m = 0.5 * (m + *std::max_element(v.begin(), v.begin() + std::ptrdiff_t(mid)));
    return m;
}

// Solves the (d+1)x(d+1) normal equations by Gaussian elimination with partial pivoting.
// Returns false when singular (too few distinct columns).
bool solveNormal(std::array<std::array<double, 5>, 4>& a, int n, std::array<double, 4>& coef) {
    for (int c = 0; c < n; ++c) {
        int piv = c;
        for (int r = c + 1; r < n; ++r)
            if (std::abs(a[size_t(r)][size_t(c)]) > std::abs(a[size_t(piv)][size_t(c)])) piv = r;
        if (std::abs(a[size_t(piv)][size_t(c)]) < 1e-12) return false;
        std::swap(a[size_t(c)], a[size_t(piv)]);
        for (int r = 0; r < n; ++r) {
            if (r == c) continue;
            const double f = a[size_t(r)][size_t(c)] / a[size_t(c)][size_t(c)];
            for (int k = c; k <= n; ++k) a[size_t(r)][size_t(k)] -= f * a[size_t(c)][size_t(k)];
        }
    }
    for (int c = 0; c < n; ++c) coef[size_t(c)] = a[size_t(c)][size_t(n)] / a[size_t(c)][size_t(c)];
    return true;
}

// Weighted least-squares polynomial of `degree` (<= 3) in u = normalised column in [-1,1].
bool weightedPolyFit(const std::vector<double>& u, const std::vector<double>& y,
                     const std::vector<double>& w, int degree, std::array<double, 4>& coef) {
    const int n = degree + 1;
    std::array<std::array<double, 5>, 4> a{};
    for (size_t i = 0; i < u.size(); ++i) {
        if (w[i] <= 0) continue;
        std::array<double, 4> p{1, u[i], u[i] * u[i], u[i] * u[i] * u[i]};
        for (int r = 0; r < n; ++r) {
            for (int c = 0; c < n; ++c) a[size_t(r)][size_t(c)] += w[i] * p[size_t(r)] * p[size_t(c)];
            a[size_t(r)][size_t(n)] += w[i] * p[size_t(r)] * y[i];
        }
    }
    return solveNormal(a, n, coef);
}

double evalPoly(const std::array<double, 4>& c, int degree, double u) {
    double v = 0;
    for (int k = degree; k >= 0; --k) v = v * u + c[size_t(k)];
    return v;
}

// Median of up to `count` kept values next to column `from`, walking in direction `step`.
double nearbyKept(const std::vector<double>& row, const std::vector<uint8_t>& keep, int from, int step,
                  int count) {
    std::vector<double> vals;
    for (int x = from; x >= 0 && x < int(row.size()) && int(vals.size()) < count; x += step)
        if (keep[size_t(x)]) vals.push_back(row[size_t(x)]);
    return median(vals);
}

// Replaces the columns not in `keep` by linear interpolation between the (median of the few)
// kept columns on either side; runs touching the image edge take the nearest kept value.
void interpolateGaps(std::vector<double>& row, const std::vector<uint8_t>& keep) {
    const int w = int(row.size());
    int x = 0;
    while (x < w) {
        if (keep[size_t(x)]) { ++x; continue; }
        int end = x;
        while (end < w && !keep[size_t(end)]) ++end;
        const bool hasLeft = x > 0, hasRight = end < w;
        const double left = hasLeft ? nearbyKept(row, keep, x - 1, -1, 3) : 0;
        const double right = hasRight ? nearbyKept(row, keep, end, +1, 3) : 0;
        for (int i = x; i < end; ++i) {
            double v = hasLeft ? left : right;
            if (hasLeft && hasRight) v = left + (right - left) * double(i - x + 1) / double(end - x + 1);
            row[size_t(i)] = v;
        }
        x = end;
    }
}

// Next to a funnel's columns the per-column "cloud base" slides down the funnel's flanks; those
// columns pass the outlier test when the flank is shallow, and would anchor the interpolation
// too low. Walk outward from each rejected run while the measurement is still below the fit and
// still climbing towards the outside by at least a pixel per column.
void shrinkFlanks(const std::vector<double>& rows, const std::vector<double>& fit, std::vector<uint8_t>& keep) {
    const int w = int(rows.size());
    const std::vector<uint8_t> orig = keep;
    for (int x = 0; x < w; ++x) {
        if (orig[size_t(x)]) continue;
        for (int step : {-1, +1}) {
            const int start = x + step;
            if (start < 0 || start >= w || !orig[size_t(start)]) continue;
            for (int i = start; i + step >= 0 && i + step < w; i += step) {
                const bool below = rows[size_t(i)] - fit[size_t(i)] > 2.0;
                const bool climbing = rows[size_t(i)] >= rows[size_t(i + step)] + 1.0;
                if (!below || !climbing || !orig[size_t(i + step)]) break;
                keep[size_t(i)] = 0;
            }
        }
    }
}

// Robust fit, outlier test and interpolation shared by both boundaries. `deeperOnly`: only
// measurements below the fit (larger rows) are outliers (a cloud base may bulge upward freely).
Boundary finishBoundary(std::vector<double> rows, const std::vector<uint8_t>& valid, bool deeperOnly,
                        int height) {
    Boundary b;
    const size_t w = rows.size();
    b.row = rows;
    b.measured.assign(w, 0);
    size_t nValid = 0;
    for (uint8_t v : valid) nValid += v;
    if (w == 0 || nValid < std::max<size_t>(4, w / 5)) return b;
    const std::vector<double> fit = robustPolyFit(rows, valid, 2);
    std::vector<double> absRes;
    for (size_t x = 0; x < w; ++x)
        if (valid[x]) absRes.push_back(std::abs(rows[x] - fit[x]));
    const double scale = std::max(1.0, 1.4826 * median(absRes));
    // Bumpy cloud bases inflate the residual scale; cap the tolerance so that the funnel's flanks
    // (where the "cloud base" measured per column slides down the funnel's sides) stay outliers.
    const double tol = std::clamp(3.0 * scale, 4.0, std::max(4.0, 0.025 * height));
    for (size_t x = 0; x < w; ++x) {
        const double r = rows[x] - fit[x];
        b.measured[x] = valid[x] && (deeperOnly ? r <= tol : std::abs(r) <= tol);
    }
    if (deeperOnly) shrinkFlanks(rows, fit, b.measured);
    interpolateGaps(b.row, b.measured);
    b.found = true;
    return b;
}

double columnMedian(const ImageF& val, int x, int y0, int y1) {
    std::vector<double> v;
    for (int y = std::max(0, y0); y <= std::min(val.height() - 1, y1); ++y) v.push_back(val.at(x, y));
    return median(v);
}

// Moves a measured boundary (pixel row `r` = first row on the far side) to the sub-pixel position
// where the column crosses the midpoint between the levels on either side: an edge position in
// continuous coordinates (pixel centres at y + 0.5). The dark side is above when `darkAbove`.
double subpixelEdge(const ImageF& val, int x, int r, bool darkAbove) {
    const int h = val.height();
    const double above = columnMedian(val, x, r - 6, r - 3), belowLevel = columnMedian(val, x, r + 2, r + 5);
    if (r - 3 < 0 || r + 2 >= h || std::abs(above - belowLevel) < 0.05) return r;
    const double mid = 0.5 * (above + belowLevel);
    const double sign = darkAbove ? 1.0 : -1.0;  // darkAbove: values rise through mid going down
    double best = r;
    int bestDist = 1 << 20;
    for (int y = std::max(1, r - 4); y <= std::min(h - 1, r + 3); ++y) {
        const double v0 = sign * (val.at(x, y - 1) - mid), v1 = sign * (val.at(x, y) - mid);
        if (v0 < 0 && v1 >= 0 && std::abs(y - r) < bestDist) {
            bestDist = std::abs(y - r);
            best = (y - 1) + 0.5 + (-v0) / (v1 - v0);
        }
    }
    return best;
}

}  // namespace

double Boundary::at(double x) const {
    if (row.empty()) return 0;
    const int i = std::clamp(int(std::floor(x)), 0, int(row.size()) - 1);
    return row[size_t(i)];
}

std::vector<double> robustPolyFit(const std::vector<double>& values, const std::vector<uint8_t>& valid,
                                  int degree) {
    const size_t n = values.size();
    std::vector<double> u(n), kept;
    for (size_t i = 0; i < n; ++i) {
        u[i] = n > 1 ? 2.0 * double(i) / double(n - 1) - 1.0 : 0.0;
        if (valid[i]) kept.push_back(values[i]);
    }
    std::vector<double> fit(n, median(kept));
    std::vector<double> w(n, 0.0), absRes;
    std::array<double, 4> coef{};
    for (int iter = 0; iter < 12; ++iter) {
        absRes.clear();
        for (size_t i = 0; i < n; ++i)
            if (valid[i]) absRes.push_back(std::abs(values[i] - fit[i]));
        // Tukey biweight with the usual 4.685 sigma cut, sigma from the MAD (floored at 1 px).
        const double c = 4.685 * std::max(1.0, 1.4826 * median(absRes));
        for (size_t i = 0; i < n; ++i) {
            const double r = (values[i] - fit[i]) / c;
            w[i] = valid[i] && std::abs(r) < 1 ? (1 - r * r) * (1 - r * r) : 0.0;
        }
        const int d = std::min(degree, iter / 2);  // raise the degree gradually from the median
        if (!weightedPolyFit(u, values, w, d, coef)) break;
        for (size_t i = 0; i < n; ++i) fit[i] = evalPoly(coef, d, u[i]);
    }
    return fit;
}

Boundary detectCloudBase(const Mask& dark, const ImageF* values, const std::vector<double>& limit, int run) {
    const int w = dark.width(), h = dark.height();
    std::vector<double> rows(size_t(w), 0);
    std::vector<uint8_t> valid(size_t(w), 0);
    size_t darkTop = 0;
    for (int x = 0; x < w; ++x) {
        const int lim = std::clamp(int(std::lround(limit[size_t(x)])), 0, h);
        darkTop += dark.at(x, 0) != 0;
        int clear = 0;
        for (int y = 0; y < lim; ++y) {
            clear = dark.at(x, y) ? 0 : clear + 1;
            if (clear >= run) {
                rows[size_t(x)] = values ? subpixelEdge(*values, x, y - run + 1, true) : y - run + 1;
                valid[size_t(x)] = 1;
                break;
            }
        }
        if (!valid[size_t(x)]) rows[size_t(x)] = lim;
    }
    // No cloud: the top row is clear across most of the frame.
    if (darkTop * 2 < size_t(w)) {
        Boundary none = constantBoundary(w, 0);
        none.found = false;
        return none;
    }
    return finishBoundary(rows, valid, true, h);
}

Boundary detectGround(const Mask& dark, const ImageF* values, int run) {
    const int w = dark.width(), h = dark.height();
    std::vector<double> rows(size_t(w), h);
    std::vector<uint8_t> valid(size_t(w), 0);
    size_t darkBottom = 0;
    for (int x = 0; x < w; ++x) {
        darkBottom += dark.at(x, h - 1) != 0;
        int clear = 0;
        for (int y = h - 1; y >= 0; --y) {
            clear = dark.at(x, y) ? 0 : clear + 1;
            if (clear >= run) {
                rows[size_t(x)] = values ? subpixelEdge(*values, x, y + run, false) : y + run;
                valid[size_t(x)] = 1;
                break;
            }
        }
    }
    if (darkBottom * 2 < size_t(w)) {
        Boundary none = constantBoundary(w, h);
        none.found = false;
        return none;
    }
    return finishBoundary(rows, valid, false, h);
}

Boundary constantBoundary(int width, double row) {
    Boundary b;
    b.row.assign(size_t(width), row);
    b.measured.assign(size_t(width), 1);
    b.found = true;
    return b;
}

}  // namespace tornado
