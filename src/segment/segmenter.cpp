#include "tornado/segment/segmenter.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "tornado/core/error.h"
#include "tornado/segment/boundary.h"
#include "tornado/segment/morphology.h"

namespace tornado {
namespace {

constexpr double kThresholdEma = 0.2;  // t_k = 0.8 t_{k-1} + 0.2 otsu_k (notes section 4)
constexpr int kHistBins = 256;

// One row of the 3x3 box blur: rows r0, r1, r2 (above, at, below; clamped at the image's top
// and bottom), columns clamped at the sides. The nine values are summed in the same order for
// every pixel (row by row, left to right), so the interior loop vectorises without changing a bit.
void blurRow(const float* __restrict r0, const float* __restrict r1, const float* __restrict r2,
             float* __restrict out, int w) {
    auto pixel = [&](int xl, int x, int xr) {
        float sum = 0;
        sum += r0[xl], sum += r0[x], sum += r0[xr];
        sum += r1[xl], sum += r1[x], sum += r1[xr];
        sum += r2[xl], sum += r2[x], sum += r2[xr];
        return sum / 9.f;
    };
    out[0] = pixel(0, 0, std::min(1, w - 1));
    for (int x = 1; x < w - 1; ++x) {
        float sum = 0;
        sum += r0[x - 1], sum += r0[x], sum += r0[x + 1];
        sum += r1[x - 1], sum += r1[x], sum += r1[x + 1];
        sum += r2[x - 1], sum += r2[x], sum += r2[x + 1];
        out[x] = sum / 9.f;
    }
    if (w > 1) out[w - 1] = pixel(w - 2, w - 1, w - 1);
}

ImageF blur3(const ImageF& src) {
    TORNADO_CHECK_EQ(src.channels(), 1);
    const int w = src.width(), h = src.height();
    ImageF out(w, h, 1);
    tbb::parallel_for(tbb::blocked_range<int>(0, h, 32), [&](const tbb::blocked_range<int>& rows) {
        for (int y = rows.begin(); y < rows.end(); ++y)
            blurRow(src.row(std::max(0, y - 1)), src.row(y), src.row(std::min(h - 1, y + 1)), out.row(y), w);
    });
    return out;
}

std::vector<double> histogramOf(const ImageF& lum) {
    // Integer counts, then the 256 doubles (the same exact values as counting in doubles).
    std::vector<uint32_t> count(kHistBins, 0);
    for (float v : lum.data()) ++count[size_t(std::clamp(int(v * kHistBins), 0, kHistBins - 1))];
    return std::vector<double>(count.begin(), count.end());
}

// Working values in which the funnel is always the dark side: luminance for a dark funnel,
// 1 - luminance for a bright one.
ImageF workingValues(const ImageF& lum, Polarity polarity) {
    if (polarity == Polarity::Dark) return lum;
    ImageF v = lum;
    for (float& p : v.data()) p = 1.f - p;
    return v;
}

double toWorking(double t, Polarity polarity) { return polarity == Polarity::Dark ? t : 1.0 - t; }

Mask below(const ImageF& v, double t) {
    Mask m(v.width(), v.height(), 1, 0);
    const float* __restrict src = v.data().data();
    uint8_t* __restrict dst = m.data().data();
    const size_t n = m.data().size();
    for (size_t i = 0; i < n; ++i) dst[i] = double(src[i]) < t ? 255 : 0;
    return m;
}

// Pixels strictly between the cloud base and the ground, optionally inside the user's ROI.
Mask betweenMask(int w, int h, const Boundary& cloud, const Boundary& ground,
                 const std::optional<std::array<int, 4>>& roi) {
    Mask m(w, h, 1, 0);
    int x0 = 0, y0 = 0, x1 = w - 1, y1 = h - 1;
    if (roi) {
        x0 = std::max(0, (*roi)[0]), y0 = std::max(0, (*roi)[1]);
        x1 = std::min(w - 1, (*roi)[2]), y1 = std::min(h - 1, (*roi)[3]);
    }
    // Pixel y lies below the cloud when y + 0.5 > cloud row, above the ground when
    // y + 0.5 < ground row. Columns outside [x0, x1] get an empty span.
    std::vector<int> top(size_t(w), h), bottom(size_t(w), 0);
    for (int x = x0; x <= x1; ++x) {
        top[size_t(x)] = std::max(y0, int(std::floor(cloud.row[size_t(x)] - 0.5)) + 1);
        bottom[size_t(x)] = std::min(y1 + 1, int(std::ceil(ground.row[size_t(x)] - 0.5)));
    }
    for (int y = 0; y < h; ++y) {
        uint8_t* __restrict row = m.row(y);
        const int* __restrict t = top.data();
        const int* __restrict b = bottom.data();
        for (int x = 0; x < w; ++x) row[x] = y >= t[x] && y < b[x] ? 255 : 0;
    }
    return m;
}

Mask maskAnd(const Mask& a, const Mask& b) {
    Mask m(a.width(), a.height(), 1, 0);
    const uint8_t* __restrict pa = a.data().data();
    const uint8_t* __restrict pb = b.data().data();
    uint8_t* __restrict d = m.data().data();
    const size_t n = m.data().size();
    for (size_t i = 0; i < n; ++i) d[i] = pa[i] && pb[i] ? 255 : 0;
    return m;
}

double medianOf(std::vector<double> v) {
    if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
    const size_t mid = v.size() / 2;
    std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(mid), v.end());
    return v[mid];
}

// Solves A c = b (n x n, row major) by Gaussian elimination with partial pivoting.
bool solveLinear(std::vector<double> a, std::vector<double> b, std::vector<double>& c) {
    const size_t n = b.size();
    for (size_t col = 0; col < n; ++col) {
        size_t piv = col;
        for (size_t r = col + 1; r < n; ++r)
            if (std::abs(a[r * n + col]) > std::abs(a[piv * n + col])) piv = r;
        if (std::abs(a[piv * n + col]) < 1e-12) return false;
        for (size_t k = 0; k < n; ++k) std::swap(a[col * n + k], a[piv * n + k]);
        std::swap(b[col], b[piv]);
        for (size_t r = 0; r < n; ++r) {
            if (r == col) continue;
            const double f = a[r * n + col] / a[col * n + col];
            for (size_t k = col; k < n; ++k) a[r * n + k] -= f * a[col * n + k];
            b[r] -= f * b[col];
        }
    }
    c.resize(n);
    for (size_t i = 0; i < n; ++i) c[i] = b[i] / a[i * n + i];
    return true;
}

/// Smooth background (sky) model around the funnel: a quadratic in (x, y) fitted by least
/// squares with one round of outlier rejection (notes section 4: non-uniform sky brightness).
struct Background {
    int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
    std::vector<double> coef;
    double sigma = 0;
    static std::array<double, 6> terms(double u, double v) { return {1, u, v, u * u, u * v, v * v}; }
    double u(double x) const { return x1 > x0 ? 2 * (x - x0) / (x1 - x0) - 1 : 0; }
    double v(double y) const { return y1 > y0 ? 2 * (y - y0) / (y1 - y0) - 1 : 0; }
    /// The model at terms t: sum of coef[k] t[k] in order k = 0..5.
    double eval(const std::array<double, 6>& t) const {
        double s = 0;
        for (size_t k = 0; k < 6; ++k) s += coef[k] * t[k];
        return s;
    }
    double at(int x, int y) const { return eval(terms(u(x), v(y))); }
    /// at(x, y) for the columns x0..x1 of row y, given u of each column: the same products and
    /// sums in the same order (the terms in v are the same for the whole row).
    void row(int y, const double* __restrict uCol, double* __restrict out) const {
        const double vv = v(y), c2v = coef[2] * vv, c5vv = coef[5] * (vv * vv);
        const double c0 = coef[0] * 1.0, c1 = coef[1], c3 = coef[3], c4 = coef[4];
        for (int i = 0; i <= x1 - x0; ++i) {
            const double uu = uCol[i];
            double s = 0;
            s += c0;
            s += c1 * uu;
            s += c2v;
            s += c3 * (uu * uu);
            s += c4 * (uu * vv);
            s += c5vv;
            out[i] = s;
        }
    }
    /// u of the columns x0..x1.
    std::vector<double> columnU() const {
        std::vector<double> us(size_t(x1 - x0 + 1));
        for (int x = x0; x <= x1; ++x) us[size_t(x - x0)] = u(x);
        return us;
    }
};

/// A sample of the sky: its pixel and value.
struct SkySample {
    int x, y;
    float value;
};

// Least squares over the samples (in raster order), then again over those within 2.5 sigma of
// the first fit. Sums run over the samples in order; the normal matrix is symmetric, so only
// its upper triangle is accumulated (t_r t_c and t_c t_r are the same product).
bool fitBackground(const std::vector<SkySample>& pts, Background& bg) {
    if (pts.size() < 40) return false;
    const std::vector<double> us = bg.columnU();
    std::vector<uint8_t> use(pts.size(), 1);
    std::vector<double> absRes(pts.size());
    for (int pass = 0; pass < 2; ++pass) {
        double upper[21] = {}, b[6] = {};
        for (size_t i = 0; i < pts.size(); ++i) {
            if (!use[i]) continue;
            const auto t = Background::terms(us[size_t(pts[i].x - bg.x0)], bg.v(pts[i].y));
            const double z = pts[i].value;
            for (size_t r = 0, k = 0; r < 6; ++r) {
                for (size_t c = r; c < 6; ++c, ++k) upper[k] += t[r] * t[c];
                b[r] += t[r] * z;
            }
        }
        std::vector<double> a(36);
        for (size_t r = 0, k = 0; r < 6; ++r)
            for (size_t c = r; c < 6; ++c, ++k) a[r * 6 + c] = a[c * 6 + r] = upper[k];
        if (!solveLinear(a, std::vector<double>(b, b + 6), bg.coef)) return false;
        for (size_t i = 0; i < pts.size(); ++i)
            absRes[i] = std::abs(double(pts[i].value) -
                                 bg.eval(Background::terms(us[size_t(pts[i].x - bg.x0)], bg.v(pts[i].y))));
        bg.sigma = std::max(0.005, 1.4826 * medianOf(absRes));
        for (size_t i = 0; i < pts.size(); ++i) use[i] = absRes[i] <= 2.5 * bg.sigma;
    }
    return true;
}

}  // namespace

double otsuThreshold(const std::vector<double>& hist) {
    const size_t n = hist.size();
    if (n == 0) throw InternalError("otsuThreshold: empty histogram");
    double total = 0, sumAll = 0;
    for (size_t i = 0; i < n; ++i) total += hist[i], sumAll += double(i) * hist[i];
    if (total <= 0) return 0.5;
    // Maximise the between-class variance w0 w1 (mu0 - mu1)^2 over the split after bin t,
    // with cumulative sums (O(bins)). Ties (a flat plateau of maxima) take the plateau's middle.
    double w0 = 0, sum0 = 0, best = -1;
    size_t bestLo = 0, bestHi = 0;
    for (size_t t = 0; t + 1 < n; ++t) {
        w0 += hist[t];
        sum0 += double(t) * hist[t];
        const double w1 = total - w0;
        if (w0 <= 0 || w1 <= 0) continue;
        const double mu0 = sum0 / w0, mu1 = (sumAll - sum0) / w1;
        const double between = w0 * w1 * (mu0 - mu1) * (mu0 - mu1);
        if (between > best * (1 + 1e-12)) best = between, bestLo = bestHi = t;
        else if (between >= best * (1 - 1e-12)) bestHi = t;
    }
    if (best < 0) {  // a single occupied bin: threshold at its upper edge
        for (size_t t = 0; t < n; ++t)
            if (hist[t] > 0) return double(t + 1) / double(n);
    }
    // Split between bin t and t+1: the boundary between their centres is (t + 1) / n.
    return (0.5 * double(bestLo + bestHi) + 1.0) / double(n);
}

std::pair<double, double> otsu3Thresholds(const std::vector<double>& hist) {
    const size_t n = hist.size();
    if (n < 3) throw InternalError("otsu3Thresholds: fewer than 3 bins");
    // Prefix counts and sums; the between-class variance is maximised as the sum over the three
    // classes of S_k^2 / P_k (the total's own term is constant). Ties keep the first split.
    std::vector<double> p(n + 1, 0), s(n + 1, 0);
    for (size_t i = 0; i < n; ++i) p[i + 1] = p[i] + hist[i], s[i + 1] = s[i] + double(i) * hist[i];
    const auto term = [&](size_t a, size_t b) {  // bins [a, b)
        const double w = p[b] - p[a];
        return w > 0 ? (s[b] - s[a]) * (s[b] - s[a]) / w : 0.0;
    };
    double best = -1;
    size_t b1 = 0, b2 = 1;
    for (size_t t1 = 0; t1 + 2 < n; ++t1) {
        if (p[t1 + 1] <= 0) continue;
        for (size_t t2 = t1 + 1; t2 + 1 < n; ++t2) {
            if (p[t2 + 1] - p[t1 + 1] <= 0 || p[n] - p[t2 + 1] <= 0) continue;
            const double v = term(0, t1 + 1) + term(t1 + 1, t2 + 1) + term(t2 + 1, n);
            if (v > best * (1 + 1e-12)) best = v, b1 = t1, b2 = t2;
        }
    }
    if (best < 0) {
        const double t = otsuThreshold(hist);
        return {t, t};
    }
    return {double(b1 + 1) / double(n), double(b2 + 1) / double(n)};
}

double thresholdOf(const std::vector<double>& hist, ThresholdRule rule) {
    if (rule == ThresholdRule::Otsu) return otsuThreshold(hist);
    const auto [lower, upper] = otsu3Thresholds(hist);
    return rule == ThresholdRule::LowerOf3 ? lower : upper;
}

Segmenter::Segmenter(SegmentOptions options) : options_(std::move(options)) {
    if (options_.threshold && !(*options_.threshold >= 0 && *options_.threshold <= 1))
        throw UsageError("threshold must lie in [0,1], found " + std::to_string(*options_.threshold));
    report_.manualThreshold = bool(options_.threshold);
    report_.threshold = options_.threshold.value_or(0.5);
    report_.histogram.assign(kHistBins, 0.0);
}

ImageF Segmenter::luminanceOf(const ImageF& rgb) { return blur3(luminance(rgb)); }

void Segmenter::calibrate(const std::vector<ImageF>& frames, const std::vector<int>& numbers) {
    std::vector<ImageF> lums;
    for (const ImageF& f : frames) lums.push_back(luminanceOf(f));
    std::vector<const ImageF*> ptrs;
    for (const ImageF& l : lums) ptrs.push_back(&l);
    calibrateLuminance(ptrs, numbers);
}

void Segmenter::calibrateLuminance(const std::vector<const ImageF*>& lums, const std::vector<int>& numbers) {
    report_.histogram.assign(kHistBins, 0.0);
    report_.histogramFrames = numbers;
    for (const ImageF* lum : lums) {
        const auto h = histogramOf(*lum);
        for (size_t i = 0; i < h.size(); ++i) report_.histogram[i] += h[i];
    }
    report_.threshold = options_.threshold ? *options_.threshold : otsuThreshold(report_.histogram);
    currentThreshold_ = report_.threshold;
    calibrated_ = true;
    chooseSideAndRule(lums, numbers);
    report_.polarity = polarity_;
    report_.rule = rule_;
}

// A candidate replaces the one chosen before it only when its mean confidence is higher by this.
constexpr double kChoiceMargin = 0.05;
// Backlit (a dark funnel) is the common view: the bright side is tried only when no dark
// silhouette reaches this mean confidence (a bright sky gap between dark cloud and ground is
// bounded as well as a funnel would be).
constexpr double kDarkEnough = 0.5;
// Calibration frames each candidate is tried on (spread over them): enough to see which side and
// split bound the funnel, few enough to keep the choice a small part of the segmentation.
constexpr size_t kTrialFrames = 4;

void Segmenter::chooseSideAndRule(const std::vector<const ImageF*>& lums, const std::vector<int>& numbers) {
    std::vector<Polarity> sides{options_.polarity};
    if (options_.polarity == Polarity::Auto) sides = {Polarity::Dark, Polarity::Bright};
    std::vector<ThresholdRule> rules{ThresholdRule::Otsu};
    if (!options_.threshold) rules = {ThresholdRule::Otsu, ThresholdRule::LowerOf3, ThresholdRule::UpperOf3};
    polarity_ = sides.front(), rule_ = rules.front();
    if (sides.size() == 1 && rules.size() == 1) return;
    // Up to kTrialFrames of the calibration frames, spread over them.
    std::vector<size_t> pick;
    for (size_t k = 0; k < std::min(lums.size(), kTrialFrames); ++k)
        pick.push_back(std::min(lums.size(), kTrialFrames) == 1 ? 0 : k * (lums.size() - 1) / (std::min(lums.size(), kTrialFrames) - 1));
    double best = -1;
    report_.candidates.clear();
    for (const Polarity side : sides) {
        if (side == Polarity::Bright && sides.size() > 1 && best >= kDarkEnough) break;
        // The side's splits tried side by side; the choice below reads them in order.
        std::vector<SegmentReport::Candidate> tried(rules.size());
        tbb::parallel_for(size_t(0), rules.size(), [&](size_t r) {
            // Each frame cold (no prior, the split's threshold): what the first frame of a shot sees.
            SegmentOptions o = options_;
            o.polarity = side;
            o.temporal = false;
            Segmenter trial(o);
            trial.report_.threshold = trial.currentThreshold_ =
                options_.threshold ? *options_.threshold : thresholdOf(report_.histogram, rules[r]);
            trial.calibrated_ = true;
            trial.polarity_ = side;
            double mean = 0;
            for (const size_t i : pick) {
                SegmentFrameInfo info;
                trial.segmentLuminance(*lums[i], i < numbers.size() ? numbers[i] : int(i) + 1, &info);
                mean += info.confidence / double(pick.size());
            }
            tried[r] = {side, rules[r], trial.report_.threshold, mean};
        });
        for (const SegmentReport::Candidate& c : tried) {
            report_.candidates.push_back(c);
            if (best < 0 || c.confidence > best + kChoiceMargin) best = c.confidence, polarity_ = side, rule_ = c.rule;
        }
    }
    report_.threshold = currentThreshold_ = options_.threshold ? *options_.threshold : thresholdOf(report_.histogram, rule_);
}

namespace {

struct Box {
    int x0, y0, x1, y1;
};

Box boundingBox(const Mask& m) {
    Box b{m.width(), m.height(), -1, -1};
    const int w = m.width();
    for (int y = 0; y < m.height(); ++y) {
        const uint8_t* row = m.row(y);
        const uint8_t* first = std::find_if(row, row + w, [](uint8_t v) { return v != 0; });
        if (first == row + w) continue;
        int last = w - 1;
        while (!row[last]) --last;
        b.x0 = std::min(b.x0, int(first - row)), b.x1 = std::max(b.x1, last);
        b.y0 = std::min(b.y0, y), b.y1 = y;
    }
    return b;
}

// Threshold separating the ground from the sky above it: halfway between the ground's level (the
// median of the bottom rows) and the global threshold. Sky near the horizon can be nearly as dark
// as the global threshold (grey rain shafts), the ground is much darker.
double groundThreshold(const ImageF& val, double tv) {
    const int rows = std::max(2, val.height() / 20);
    std::vector<double> v;
    for (int y = val.height() - rows; y < val.height(); ++y)
        for (int x = 0; x < val.width(); ++x) v.push_back(val.at(x, y));
    const double level = medianOf(v);
    return level < tv ? 0.5 * (level + tv) : tv;
}

// Mean column of the mask's pixels on row y.
double rowCentre(const Mask& m, int y) {
    double sum = 0;
    int n = 0;
    for (int x = 0; x < m.width(); ++x)
        if (m.at(x, y)) sum += x + 0.5, ++n;
    return n ? sum / n : 0.5 * m.width();
}

// The boundary's level near column cx: the median of the columns measured within `radius` (the
// funnel's own columns are interpolated and the ground at its foot is often hidden by debris).
double localLevel(const Boundary& b, double cx, int radius) {
    std::vector<double> rows;
    const int c = int(cx), w = int(b.row.size());
    for (int x = std::max(0, c - radius); x <= std::min(w - 1, c + radius); ++x)
        if (b.measured[size_t(x)]) rows.push_back(b.row[size_t(x)]);
    return rows.empty() ? b.at(cx) : medianOf(rows);
}

// Which component is the funnel: the one holding the seed; else the one overlapping the previous
// frame's mask most; else the largest one hanging from the cloud base (a funnel always does).
int pickFunnel(const Components& cc, const Boundary& cloud, const Mask& prior,
               const std::optional<std::array<int, 2>>& seed, size_t minArea) {
    if (cc.components.empty()) return 0;
    if (seed) {
        const int sx = (*seed)[0], sy = (*seed)[1];
        if (sx >= 0 && sy >= 0 && sx < cc.width && sy < cc.height && cc.labelAt(sx, sy)) return cc.labelAt(sx, sy);
        int best = 0;
        long bestD = 20 * 20 + 1;
        for (int y = 0; y < cc.height; ++y)
            for (int x = 0; x < cc.width; ++x) {
                const long d = long(x - sx) * (x - sx) + long(y - sy) * (y - sy);
                if (cc.labelAt(x, y) && d < bestD) bestD = d, best = cc.labelAt(x, y);
            }
        return best;
    }
    std::vector<size_t> overlap(cc.components.size() + 1, 0);
    std::vector<uint8_t> touches(cc.components.size() + 1, cloud.found ? 0 : 1);
    for (const ComponentRun& r : cc.runs) {
        if (!prior.empty()) overlap[size_t(r.label)] += countNonZero(prior.row(r.y) + r.x0, size_t(r.x1 - r.x0 + 1));
        uint8_t& t = touches[size_t(r.label)];
        for (int x = r.x0; x <= r.x1 && !t; ++x)
            if (r.y <= cloud.row[size_t(x)] + 2) t = 1;
    }
    int best = 0;
    size_t bestScore = 0;
    for (const Component& c : cc.components)
        if (overlap[size_t(c.label)] > bestScore) bestScore = overlap[size_t(c.label)], best = c.label;
    if (best) return best;
    for (const Component& c : cc.components)
        if (touches[size_t(c.label)] && c.area >= minArea && c.area > bestScore) bestScore = c.area, best = c.label;
    return best;
}

// The component of `m` overlapping `ref` most (0 when none does).
Mask keepOverlapping(const Mask& m, const Mask& ref) {
    const Components cc = labelComponents(m);
    std::vector<size_t> overlap(cc.components.size() + 1, 0);
    for (const ComponentRun& r : cc.runs)
        overlap[size_t(r.label)] += countNonZero(ref.row(r.y) + r.x0, size_t(r.x1 - r.x0 + 1));
    const auto it = std::max_element(overlap.begin() + 1, overlap.end());
    if (it == overlap.end() || *it == 0) return Mask(m.width(), m.height(), 1, 0);
    return componentMask(cc, {int(it - overlap.begin())});
}

/// The sky around a funnel: the smooth background B fitted over the box around it and the
/// funnel's own level F (the median inside it).
struct SkyAround {
    Background bg;
    double level = 0;
};

// Fits the sky around `funnel`: samples inside `between` (2 px in), 4 px or more from the funnel
// and on the sky's side of the threshold tv (notes section 4: non-uniform sky brightness).
std::optional<SkyAround> fitSkyAround(const ImageF& val, const Mask& funnel, const Mask& between, double tv) {
    const int w = val.width(), h = val.height();
    const Box fb = boundingBox(funnel);
    if (fb.x1 < 0) return std::nullopt;
    const int margin = std::max(16, (fb.x1 - fb.x0 + 1) / 2);
    SkyAround sky;
    Background& bg = sky.bg;
    bg.x0 = std::max(0, fb.x0 - margin), bg.x1 = std::min(w - 1, fb.x1 + margin);
    bg.y0 = 0, bg.y1 = h - 1;
    const Mask near = dilate(funnel, 4), inner = erode(between, 2);
    std::vector<SkySample> samples;
    std::vector<double> funnelVals;
    const Mask core = erode(funnel, 1);
    const Mask& coreOrAll = maskArea(core) >= 20 ? core : funnel;
    for (int y = bg.y0; y <= bg.y1; ++y) {
        const float* v = val.row(y);
        const uint8_t *in = inner.row(y), *nr = near.row(y), *c = coreOrAll.row(y);
        for (int x = bg.x0; x <= bg.x1; ++x) {
            if (in[x] && !nr[x] && v[x] >= tv) samples.push_back({x, y, v[x]});
            if (c[x]) funnelVals.push_back(v[x]);
        }
    }
    if (!fitBackground(samples, bg) || funnelVals.empty()) return std::nullopt;
    sky.level = medianOf(funnelVals);
    return sky;
}

// Local refinement around the funnel found by the global threshold: with the sky around it,
// re-threshold at the per-pixel midpoint F + (B - F) / 2 (notes section 4: Otsu in an ROI).
Mask refineLocal(const ImageF& val, const Mask& funnel, const Mask& between, double tv, int openRadius) {
    const int w = val.width(), h = val.height();
    const std::optional<SkyAround> fit = fitSkyAround(val, funnel, between, tv);
    if (!fit) return funnel;
    const Background& bg = fit->bg;
    const double level = fit->level;
    Mask local(w, h, 1, 0);
    const std::vector<double> us = bg.columnU();
    std::vector<double> sky(us.size());
    for (int y = bg.y0; y <= bg.y1; ++y) {
        bg.row(y, us.data(), sky.data());
        const float* v = val.row(y);
        const uint8_t* bt = between.row(y);
        uint8_t* out = local.row(y);
        for (int x = bg.x0; x <= bg.x1; ++x) {
            const double s = sky[size_t(x - bg.x0)];
            // Too little contrast here: keep the global decision.
            const double t = s - level > 0.02 ? level + 0.5 * (s - level) : tv;
            out[x] = bt[x] && v[x] < t ? 255 : 0;
        }
    }
    const Mask kept = keepOverlapping(open(local, openRadius), funnel);
    return maskArea(kept) > 0 ? kept : funnel;
}

// Bounding the funnel by the sky beside it (the top where it enters the cloud, the foot where it
// meets the ground): a row's run belongs to the funnel while sky bounds it on its sides.
constexpr double kMaxWidenFraction = 0.35;  // a run may widen by this share of its width a side per row ...
constexpr int kMinWiden = 4;                // ... and by at least this many px (at most the middle row's width)
// Going down a funnel narrows; what widens fast at its foot is the ground or a band along it.
constexpr double kMaxWidenDownFraction = 0.1;
constexpr int kMinWidenDown = 2;

/// The per-pixel dark/sky decision of refineLocal (the midpoint between the funnel's level and
/// the sky model) over the sky model's box, on every row (above the cloud base and below the
/// ground too).
Mask darkAgainstSky(const ImageF& val, const SkyAround& fit, double tv) {
    const Background& bg = fit.bg;
    Mask d(val.width(), val.height(), 1, 0);
    const std::vector<double> us = bg.columnU();
    std::vector<double> sky(us.size());
    for (int y = bg.y0; y <= bg.y1; ++y) {
        bg.row(y, us.data(), sky.data());
        const float* v = val.row(y);
        uint8_t* out = d.row(y);
        for (int x = bg.x0; x <= bg.x1; ++x) {
            const double sv = sky[size_t(x - bg.x0)];
            const double t = sv - fit.level > 0.02 ? fit.level + 0.5 * (sv - fit.level) : tv;
            out[x] = v[x] < t ? 255 : 0;
        }
    }
    return d;
}

constexpr double kFullContrast = 0.15;  // sky - funnel (luminance) at which the contrast is taken as certain

/// Re-bounds the funnel's top and foot by the sky beside it. From the mask's middle row, the run
/// of dark pixels joined to the run of the row before is followed up and down. Going up, the
/// funnel ends at the first row where the run breaks out on either side (widens by more than
/// kMaxWidenFraction of its width, or reaches the sky model's box): there it joins the cloud
/// base or lowering, which is continuous with it. Going down, a side that breaks out (a dark
/// band along the horizon, a dust skirt, the ground) is held at its last edge, and the funnel
/// ends at the ground line or where no dark pixel is left between the held edges. Rows outside [top, foot] are cleared (those above it kept with
/// the `inCloudRows` rows at the top: the funnel followed into the cloud), the runs followed are added. Returns the
/// confidence (SegmentFrameInfo::confidence): the contrast between the sky and the funnel at the
/// middle row (full at kFullContrast) times the share of the rows from top to foot whose run the
/// sky bounds on both sides. Empty (the mask untouched) when the sky around it cannot be fitted.
std::optional<double> boundBySky(const ImageF& val, Mask& mask, const Mask& between, double tv, int inCloudRows,
                                 const Boundary& cloud) {
    const Box b = boundingBox(mask);
    if (b.x1 < 0 || b.y1 - b.y0 < 4) return std::nullopt;
    const std::optional<SkyAround> fit = fitSkyAround(val, mask, between, tv);
    if (!fit) return std::nullopt;
    const Mask dark = darkAgainstSky(val, *fit, tv);
    const std::array<int, 2> cols{fit->bg.x0, fit->bg.x1};
    // The middle row of the funnel below the rows followed into the cloud.
    const int h = val.height(), mid = (b.y0 + inCloudRows + b.y1) / 2;
    // The mask's run at the middle row nearest its centre.
    const uint8_t* mr = mask.row(mid);
    int c = int(rowCentre(mask, mid));
    if (!mr[c]) {
        int best = -1;
        for (int x = b.x0; x <= b.x1; ++x)
            if (mr[x] && (best < 0 || std::abs(x - c) < std::abs(best - c))) best = x;
        c = best;
    }
    int m0 = c, m1 = c;
    while (m0 > 0 && mr[m0 - 1]) --m0;
    while (m1 + 1 < mask.width() && mr[m1 + 1]) ++m1;
    std::vector<std::array<int, 2>> runs(size_t(h), {1, 0});  // empty where x0 > x1
    runs[size_t(mid)] = {m0, m1};
    std::vector<std::array<int, 2>> limits(size_t(h), {0, mask.width() - 1});  // columns kept per row
    int top = mid, foot = mid, held = 0;
    for (int dir : {-1, +1}) {
        int p0 = m0, p1 = m1;
        bool heldL = false, heldR = false;
        for (int y = mid + dir; y >= 0 && y < h; y += dir) {
            const uint8_t* dr = dark.row(y);
            // The dark run(s) touching the previous run, as one span.
            int s0 = -1, s1 = -1;
            for (int x = std::max(cols[0], p0 - 1); x <= std::min(cols[1], p1 + 1); ++x)
                if (dr[x]) {
                    int a = x, e = x;
                    while (a > cols[0] && dr[a - 1]) --a;
                    while (e < cols[1] && dr[e + 1]) ++e;
                    s0 = s0 < 0 ? a : std::min(s0, a), s1 = std::max(s1, e);
                    x = e;
                }
            if (s0 < 0) break;
            const int widen = dir < 0 ? std::max(kMinWiden, std::min(m1 - m0 + 1, int(kMaxWidenFraction * (p1 - p0 + 1))))
                                      : std::max(kMinWidenDown, int(kMaxWidenDownFraction * (p1 - p0 + 1)));
            const bool outL = s0 < p0 - widen || s0 <= cols[0], outR = s1 > p1 + widen || s1 >= cols[1];
            if (dir < 0 && (outL || outR)) break;
            heldL = heldL || outL, heldR = heldR || outR;
            if (heldL) s0 = std::max(s0, p0);
            if (heldR) s1 = std::min(s1, p1);
            // Both sides held: the column goes on between them down to the ground line.
            if (s0 > s1 || (heldL && heldR && !between.at((s0 + s1) / 2, y))) break;
            runs[size_t(y)] = {s0, s1};
            // Beyond a held edge the dark run is the ground or a band along it, and above the middle
            // beyond the run's allowance it is the cloud: none of it is kept.
            if (heldL || dir < 0) limits[size_t(y)][0] = s0 - widen;
            if (heldR || dir < 0) limits[size_t(y)][1] = s1 + widen;
            held += heldL || heldR;
            p0 = s0, p1 = s1;
            (dir < 0 ? top : foot) = y;
        }
    }
    // Where the run broke out within the base's soft edge (a few rows under the cloud-base row),
    // the funnel goes on up to the cloud-base row between the top run's edges.
    const int baseRow = cloud.found ? int(std::floor(cloud.at(c) - 0.5)) + 1 : top;
    if (top < mid && baseRow < top && top - baseRow <= kMinWiden) {
        for (int y = baseRow; y < top; ++y) runs[size_t(y)] = runs[size_t(top)], limits[size_t(y)] = runs[size_t(top)];
        top = baseRow;
    }
    // The top row is where the base's soft edge begins: it may not reach out further than
    // kMinWiden beyond the row below it.
    if (top < mid) {
        auto& r = runs[size_t(top)];
        const auto& below = runs[size_t(top + 1)];
        r = {std::max(r[0], below[0] - kMinWiden), std::min(r[1], below[1] + kMinWiden)};
        limits[size_t(top)] = r;
    }
    // The rows followed into the cloud keep to the top row's allowance too.
    for (int y = b.y0; y < top; ++y) limits[size_t(y)] = limits[size_t(top)];
    for (int y = 0; y < h; ++y) {
        uint8_t* row = mask.row(y);
        if ((y < top && !(inCloudRows > 0 && y >= b.y0)) || y > foot) {
            std::fill(row, row + mask.width(), uint8_t(0));
            continue;
        }
        for (int x = runs[size_t(y)][0]; x <= runs[size_t(y)][1]; ++x) row[x] = 255;
        std::fill(row, row + std::max(0, limits[size_t(y)][0]), uint8_t(0));
        std::fill(row + std::min(mask.width(), limits[size_t(y)][1] + 1), row + mask.width(), uint8_t(0));
    }
    mask = keepOverlapping(fillHoles(mask), mask);
    const double contrast = fit->bg.at(c, mid) - fit->level;
    return std::clamp(contrast / kFullContrast, 0.0, 1.0) * double(foot - top + 1 - held) / double(foot - top + 1);
}

// Following the funnel into the cloud (SegmentOptions::followIntoCloud).
constexpr double kMinCloudContrast = 0.03;  // the cloud at least this much lighter than the funnel ...
constexpr double kContrastSigmas = 2.5;     // ... and this many sigmas of either side's pixels
constexpr int kGrowPerRow = 2;              // a run may widen by this many px a side per row
constexpr int kCloudGap = 2;                // px between the run and the cloud sampled beside it
constexpr double kMinDarkFraction = 0.6;    // a row's run: at least this share of its pixels dark
constexpr int kStartDepth = 4;              // rows below the funnel's top where the walk starts

/// Median and robust sigma (1.4826 MAD) of `v` (not empty).
std::pair<double, double> medianAndSigma(std::vector<double> v) {
    const double m = medianOf(v);
    for (double& x : v) x = std::abs(x - m);
    return {m, 1.4826 * medianOf(v)};
}

/// The funnel's level on the rows where it meets the cloud base: median and sigma of its
/// interior pixels (2 px in from each edge of a row) over its top max(3, h/60) rows.
std::optional<std::pair<double, double>> funnelTopLevel(const ImageF& val, const Mask& mask, const Box& b) {
    const int w = val.width(), rows = std::max(3, val.height() / 60);
    std::vector<double> v;
    for (int y = b.y0; y <= std::min(b.y1, b.y0 + rows - 1); ++y)
        for (int x = 2; x < w - 2; ++x)
            if (mask.at(x, y) && mask.at(x - 2, y) && mask.at(x + 2, y)) v.push_back(val.at(x, y));
    if (v.size() < 6) return std::nullopt;
    return medianAndSigma(std::move(v));
}

/// The cloud's level on row y beside the run [x0, x1]: the median of its in-cloud pixels in a
/// strip of max(6, half the run's width) px each side, kCloudGap px away, the darker side taken
/// (a dark lowering on one side stops the walk), with its sigma. Empty when neither side has 4
/// in-cloud pixels.
std::optional<std::pair<double, double>> cloudBeside(const ImageF& val, const Boundary& cloud, int y, int x0, int x1) {
    const int w = val.width(), strip = std::max(6, (x1 - x0 + 1) / 2);
    std::optional<std::pair<double, double>> darker;
    std::vector<double> v;
    for (int s = 0; s < 2; ++s) {
        const int a = s == 0 ? x0 - kCloudGap - strip : x1 + kCloudGap + 1;
        v.clear();
        for (int x = std::max(0, a); x < std::min(w, a + strip); ++x)
            if (y + 0.5 <= cloud.row[size_t(x)]) v.push_back(val.at(x, y));
        if (v.size() < 4) continue;
        const auto side = medianAndSigma(v);
        if (!darker || side.first < darker->first) darker = side;
    }
    return darker;
}

/// Follows a funnel that hangs from the cloud base up into the cloud, row by row from its top
/// row: on each row the cloud beside the run must be significantly lighter than the funnel's
/// level where it meets the base (at least kMinCloudContrast and kContrastSigmas sigmas), and
/// the run goes on over the in-cloud pixels darker than the midpoint between the two (the
/// funnel at more than half its opacity), connected to the run below, widening by at most
/// kGrowPerRow px a side, at least kMinDarkFraction of it dark. The walk stops at the first row
/// that fails; when it passed the funnel's top row, the in-cloud pixels of the rows it passed
/// are added to `mask` (else `mask` is left as it is). Returns the rows above the top row.
int followIntoCloud(const ImageF& val, Mask& mask, const Boundary& cloud, const std::optional<std::array<int, 4>>& roi) {
    const int w = val.width();
    const Box b = boundingBox(mask);
    if (b.x1 < 0 || !cloud.found) return 0;
    int rx0 = 0, ry0 = 0, rx1 = w - 1;
    if (roi) rx0 = std::max(0, (*roi)[0]), ry0 = std::max(0, (*roi)[1]), rx1 = std::min(w - 1, (*roi)[2]);
    // The walk starts kStartDepth rows down the funnel, where its run spans it whole (the cloud
    // base is not level across the funnel's columns, so its top rows are partial).
    const int start = std::min(b.y1, b.y0 + kStartDepth);
    const uint8_t* first = mask.row(start);
    int px0 = b.x0, px1 = b.x1;
    while (px0 < px1 && !first[px0]) ++px0;
    while (px1 > px0 && !first[px1]) --px1;
    // Only a funnel that reaches the cloud base: its top row is the first below the cloud there.
    const int centre = (px0 + px1) / 2;
    if (!first[centre] || b.y0 > int(std::floor(cloud.row[size_t(centre)] - 0.5)) + 2) return 0;
    const auto funnel = funnelTopLevel(val, mask, b);
    if (!funnel) return 0;
    const double level = funnel->first;
    int topRow = b.y0;
    std::vector<uint8_t> dark;
    std::vector<std::array<int, 3>> spans;  // y, x0, x1 of each row passed
    for (int y = start - 1; y >= ry0; --y) {
        const int x0 = std::max(rx0, px0 - kGrowPerRow), x1 = std::min(rx1, px1 + kGrowPerRow);
        if (x0 > x1) break;
        const auto beside = cloudBeside(val, cloud, y, x0, x1);
        if (!beside) break;
        const double contrast = beside->first - level;
        const double sigma = std::max({funnel->second, beside->second, 0.005});
        if (contrast < std::max(kMinCloudContrast, kContrastSigmas * sigma)) break;
        // This row's candidates: the mask's own pixels and the in-cloud pixels darker than the
        // midpoint; the run is the span of the candidate runs that touch the run below.
        const double t = level + 0.5 * contrast;
        const float* v = val.row(y);
        const uint8_t* m = mask.row(y);
        dark.assign(size_t(x1 - x0 + 1), 0);
        for (int x = x0; x <= x1; ++x)
            dark[size_t(x - x0)] = m[x] || (y + 0.5 <= cloud.row[size_t(x)] && double(v[x]) < t);
        int s0 = -1, s1 = -1;
        for (int x = x0; x <= x1;) {
            if (!dark[size_t(x - x0)]) { ++x; continue; }
            int e = x;
            while (e + 1 <= x1 && dark[size_t(e + 1 - x0)]) ++e;
            if (e >= px0 - 1 && x <= px1 + 1) s0 = s0 < 0 ? x : s0, s1 = e;
            x = e + 1;
        }
        if (s0 < 0) break;
        size_t count = 0;
        for (int x = s0; x <= s1; ++x) count += dark[size_t(x - x0)];
        if (double(count) < kMinDarkFraction * (s1 - s0 + 1) || 2 * (s1 - s0 + 1) < px1 - px0 + 1) break;
        spans.push_back({y, s0, s1});
        px0 = s0, px1 = s1;
        topRow = std::min(topRow, y);
    }
    // Nothing followed above the funnel's top row: the mask stays as it was, bit for bit.
    if (topRow == b.y0) return 0;
    for (const auto& [y, s0, s1] : spans) {
        uint8_t* out = mask.row(y);
        for (int x = s0; x <= s1; ++x)
            if (y + 0.5 <= cloud.row[size_t(x)]) out[x] = 255;
    }
    return b.y0 - topRow;
}

}  // namespace

Mask Segmenter::segment(const ImageF& frame, int frameNumber, SegmentFrameInfo* infoOut) {
    return segmentLuminance(frame.empty() ? frame : luminanceOf(frame), frameNumber, infoOut);
}

Mask Segmenter::segmentAgainCold(const ImageF& lum, int frameNumber, SegmentFrameInfo* infoOut) {
    TORNADO_CHECK(!report_.frames.empty() && report_.frames.back().frame == frameNumber);
    report_.frames.pop_back();
    previous_ = Mask();
    currentThreshold_ = report_.threshold;
    Mask mask = segmentLuminance(lum, frameNumber, infoOut);
    lastWarm_ = false;
    return mask;
}

Mask Segmenter::segmentLuminance(const ImageF& lum, int frameNumber, SegmentFrameInfo* infoOut) {
    SegmentFrameInfo info;
    info.frame = frameNumber;
    const int w = lum.width(), h = lum.height();
    // What came before counts from the second frame on: the EMA has moved off the calibrated
    // threshold (or a prior mask is there).
    lastWarm_ = options_.temporal && !report_.frames.empty();
    if (lum.empty()) {
        info.noFunnel = true;
        if (infoOut) *infoOut = info;
        report_.frames.push_back(info);
        previous_ = Mask();
        return Mask(w, h, 1, 0);
    }
    if (!calibrated_) calibrateLuminance({&lum}, {frameNumber});
    // Per-frame threshold: the global one, EMA-filtered towards this frame's Otsu value.
    if (!options_.threshold && options_.temporal)
        currentThreshold_ = (1 - kThresholdEma) * currentThreshold_ + kThresholdEma * thresholdOf(histogramOf(lum), rule_);
    else
        currentThreshold_ = report_.threshold;
    info.threshold = currentThreshold_;
    const ImageF val = workingValues(lum, polarity_);
    const double tv = toWorking(currentThreshold_, polarity_);
    const Mask dark = below(val, tv);

    const Boundary ground = options_.groundRow ? constantBoundary(w, *options_.groundRow)
                                               : detectGround(below(val, groundThreshold(val, tv)), &val);
    const Boundary cloud = options_.cloudBaseRow ? constantBoundary(w, *options_.cloudBaseRow)
                                                 : detectCloudBase(dark, &val, ground.row);
    const Mask between = betweenMask(w, h, cloud, ground, options_.roi);
    const Mask candidate = open(maskAnd(dark, between), options_.openRadius);
    const Components cc = labelComponents(candidate);
    const size_t minArea = std::max<size_t>(12, size_t(w) * size_t(h) / 2000);
    const Mask prior = options_.temporal && !previous_.empty() && previous_.width() == w && previous_.height() == h
                           ? dilate(previous_, 6)
                           : Mask();
    const int label = pickFunnel(cc, cloud, prior, options_.seed, minArea);
    Mask mask(w, h, 1, 0);
    std::optional<double> judged;
    if (label) {
        mask = componentMask(cc, {label});
        for (int pass = 0; pass < 2; ++pass) mask = refineLocal(val, mask, between, tv, options_.openRadius);
        mask = maskAnd(fillHoles(close(mask, options_.closeRadius)), between);
        mask = keepOverlapping(mask, mask);
        if (options_.followIntoCloud) info.inCloudRows = followIntoCloud(val, mask, cloud, options_.roi);
        judged = boundBySky(val, mask, between, tv, info.inCloudRows, cloud);
    }
    // A static overlay is never part of a silhouette, even where the funnel runs behind it.
    if (!overlay_.empty() && overlay_.width() == w && overlay_.height() == h)
        for (size_t i = 0; i < mask.data().size(); ++i)
            if (overlay_.data()[i]) mask.data()[i] = 0;
    info.area = maskArea(mask);
    info.confidence = judged.value_or(0.0);
    // A silhouette the sky does not bound (or with no sky around it to judge by), or with next to
    // no contrast against it (a dark mass in the cloud), is not taken for a funnel: the frame counts as one without (fit holds it from
    // its neighbours); its confidence stays in the report.
    const bool unsure = info.area >= minArea && judged.value_or(0.0) < kMinSegmentConfidence;
    info.lowConfidence = unsure;
    info.noFunnel = info.area < minArea || unsure;
    if (info.area < minArea) info.confidence = 0;
    if (info.noFunnel) mask = Mask(w, h, 1, 0), info.inCloudRows = 0, info.area = 0;
    const Box b = boundingBox(mask);
    // The funnel's column where it meets the cloud base (below the rows followed into the cloud).
    const double topX = info.noFunnel ? w / 2 : rowCentre(mask, b.y0 + info.inCloudRows);
    const double bottomX = info.noFunnel ? w / 2 : rowCentre(mask, b.y1);
    if (cloud.found) info.cloudBaseRow = cloud.at(topX);
    if (ground.found) info.groundRow = localLevel(ground, bottomX, std::max(8, w / 12));
    previous_ = mask;
    cloudRows_ = cloud.row;
    groundRows_ = ground.row;
    if (infoOut) *infoOut = info;
    report_.frames.push_back(info);
    return mask;
}

}  // namespace tornado
