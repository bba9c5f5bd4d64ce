// The camera's motion and the clip's shots: coarse-to-fine inverse-compositional registration
// of a similarity (with gain and offset) on gradient-rich background points, Huber-weighted.
#include "tornado/track/camera_track.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>

#include "tornado/core/error.h"

namespace tornado {
namespace {

constexpr int kHistogramBins = 64;

/// One pyramid level: luminance, its central-difference gradients (per level pixel) and the
/// pixels not to trust (the grown funnel).
struct Level {
    int w = 0, h = 0;
    double s = 1;  // a level pixel's size in working pixels
    std::vector<float> img, gx, gy;
    std::vector<uint8_t> bad;
};

/// A template point: its working-pixel position, value and gradient (per working pixel).
struct Point {
    float x, y, t, gx, gy;
};

/// A frame ready to be registered, as template or as image.
struct Pyramid {
    int w = 0, h = 0;
    std::vector<Level> levels;
    std::vector<std::vector<Point>> points;  // per level
    std::array<double, kHistogramBins> histogram{};
};

/// Square (Chebyshev) dilation by `r`, separable: a pixel is set when any pixel within r
/// columns and r rows is.
std::vector<uint8_t> grow(const Mask& m, int r, int w, int h) {
    std::vector<uint8_t> out(size_t(w) * size_t(h), 0);
    if (m.empty()) return out;
    std::vector<uint8_t> rows(out.size(), 0);
    for (int y = 0; y < h; ++y) {
        const uint8_t* src = m.row(y);
        int last = -1000000;  // the last set column seen, for the forward sweep
        for (int x = 0; x < w; ++x) {
            if (src[x]) last = x;
            if (x - last <= r) rows[size_t(y) * size_t(w) + size_t(x)] = 1;
        }
        last = 1000000;
        for (int x = w - 1; x >= 0; --x) {
            if (src[x]) last = x;
            if (last - x <= r) rows[size_t(y) * size_t(w) + size_t(x)] = 1;
        }
    }
    for (int x = 0; x < w; ++x) {
        int last = -1000000;
        for (int y = 0; y < h; ++y) {
            if (rows[size_t(y) * size_t(w) + size_t(x)]) last = y;
            if (y - last <= r) out[size_t(y) * size_t(w) + size_t(x)] = 1;
        }
        last = 1000000;
        for (int y = h - 1; y >= 0; --y) {
            if (rows[size_t(y) * size_t(w) + size_t(x)]) last = y;
            if (last - y <= r) out[size_t(y) * size_t(w) + size_t(x)] = 1;
        }
    }
    return out;
}

void gradients(Level& L) {
    L.gx.assign(L.img.size(), 0.f);
    L.gy.assign(L.img.size(), 0.f);
    for (int y = 1; y + 1 < L.h; ++y)
        for (int x = 1; x + 1 < L.w; ++x) {
            const size_t i = size_t(y) * size_t(L.w) + size_t(x);
            L.gx[i] = 0.5f * (L.img[i + 1] - L.img[i - 1]);
            L.gy[i] = 0.5f * (L.img[i + size_t(L.w)] - L.img[i - size_t(L.w)]);
        }
}

Pyramid buildPyramid(const ImageF& lum, const Mask& funnel, const TrackOptions& o) {
    Pyramid p;
    p.w = lum.width();
    p.h = lum.height();
    Level L0;
    L0.w = p.w;
    L0.h = p.h;
    L0.img.assign(lum.data().begin(), lum.data().end());
    const int margin = std::max(1, int(std::lround(o.funnelMarginPixels * p.w / 480.0)));
    L0.bad = grow(funnel, margin, p.w, p.h);
    p.levels.push_back(std::move(L0));
    // Halve until the next level would be under 40 pixels wide (480 -> 240 -> 120 -> 60).
    while (p.levels.back().w / 2 >= 40 && p.levels.back().h / 2 >= 16 && p.levels.size() < 6) {
        const Level& a = p.levels.back();
        Level b;
        b.w = a.w / 2;
        b.h = a.h / 2;
        b.s = a.s * 2;
        b.img.resize(size_t(b.w) * size_t(b.h));
        b.bad.resize(b.img.size());
        for (int y = 0; y < b.h; ++y)
            for (int x = 0; x < b.w; ++x) {
                const size_t i0 = size_t(2 * y) * size_t(a.w) + size_t(2 * x), i1 = i0 + size_t(a.w);
                const size_t j = size_t(y) * size_t(b.w) + size_t(x);
                b.img[j] = 0.25f * (a.img[i0] + a.img[i0 + 1] + a.img[i1] + a.img[i1 + 1]);
                b.bad[j] = a.bad[i0] | a.bad[i0 + 1] | a.bad[i1] | a.bad[i1 + 1];
            }
        p.levels.push_back(std::move(b));
    }
    // Points: in every cell the background pixel of the steepest gradient (cells of 6, 4, 3, 2
    // level pixels from fine to coarse), a few thousand at 480 px, spread over the frame.
    p.points.resize(p.levels.size());
    for (size_t l = 0; l < p.levels.size(); ++l) {
        Level& L = p.levels[l];
        gradients(L);
        const int cell = l == 0 ? 6 : l == 1 ? 4 : l == 2 ? 3 : 2;
        for (int cy = 2; cy + 2 < L.h; cy += cell)
            for (int cx = 2; cx + 2 < L.w; cx += cell) {
                float best = 0;
                size_t bi = 0;
                for (int y = cy; y < std::min(cy + cell, L.h - 2); ++y)
                    for (int x = cx; x < std::min(cx + cell, L.w - 2); ++x) {
                        const size_t i = size_t(y) * size_t(L.w) + size_t(x);
                        const float g = L.gx[i] * L.gx[i] + L.gy[i] * L.gy[i];
                        if (!L.bad[i] && g > best) best = g, bi = i;
                    }
                if (best < 1e-8f) continue;
                const int x = int(bi % size_t(L.w)), y = int(bi / size_t(L.w));
                p.points[l].push_back({float((x + 0.5) * L.s), float((y + 0.5) * L.s), L.img[bi], float(L.gx[bi] / L.s),
                                       float(L.gy[bi] / L.s)});
            }
    }
    double n = 0;
    for (float v : p.levels[0].img) {
        p.histogram[size_t(std::clamp(int(v * kHistogramBins), 0, kHistogramBins - 1))] += 1;
        n += 1;
    }
    for (double& h : p.histogram) h /= std::max(1.0, n);
    return p;
}

/// Bilinear sample of level `L` at working-pixel position (X, Y); false outside the level or on
/// a bad pixel.
bool sample(const Level& L, double X, double Y, float& v, float* gx = nullptr, float* gy = nullptr) {
    const double u = X / L.s - 0.5, w = Y / L.s - 0.5;
    if (!(u >= 0 && w >= 0 && u < L.w - 1 && w < L.h - 1)) return false;
    const int x = int(u), y = int(w);
    const float fx = float(u - x), fy = float(w - y);
    const size_t i = size_t(y) * size_t(L.w) + size_t(x);
    if (L.bad[i + (fx >= 0.5f) + (fy >= 0.5f ? size_t(L.w) : 0)]) return false;
    const auto lerp2 = [&](const std::vector<float>& a) {
        const float top = a[i] + fx * (a[i + 1] - a[i]);
        const float bot = a[i + size_t(L.w)] + fx * (a[i + size_t(L.w) + 1] - a[i + size_t(L.w)]);
        return top + fy * (bot - top);
    };
    v = lerp2(L.img);
    if (gx) *gx = lerp2(L.gx) / float(L.s);
    if (gy) *gy = lerp2(L.gy) / float(L.s);
    return true;
}

/// Solves the 6x6 system A x = b (Gaussian elimination, partial pivoting); false when singular.
bool solve6(double A[6][6], double b[6], double x[6]) {
    for (int c = 0; c < 6; ++c) {
        int piv = c;
        for (int r = c + 1; r < 6; ++r)
            if (std::abs(A[r][c]) > std::abs(A[piv][c])) piv = r;
        if (!(std::abs(A[piv][c]) > 1e-12)) return false;
        if (piv != c) {
            for (int k = 0; k < 6; ++k) std::swap(A[c][k], A[piv][k]);
            std::swap(b[c], b[piv]);
        }
        for (int r = c + 1; r < 6; ++r) {
            const double f = A[r][c] / A[c][c];
            for (int k = c; k < 6; ++k) A[r][k] -= f * A[c][k];
            b[r] -= f * b[c];
        }
    }
    for (int c = 5; c >= 0; --c) {
        double s = b[c];
        for (int k = c + 1; k < 6; ++k) s -= A[c][k] * x[k];
        x[c] = s / A[c][c];
    }
    return true;
}

double medianOf(std::vector<double>& v) {
    if (v.empty()) return 0;
    const size_t mid = v.size() / 2;
    std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(mid), v.end());
    return v[mid];
}

/// The integer-shift search at the coarsest level: the shift (in working pixels, a multiple of
/// the level's pixel) of `W` that minimises the truncated squared difference of mean-removed values.
Affine2 searchShift(const Pyramid& T, const Pyramid& I, const Affine2& W, double searchPixels) {
    const size_t l = T.levels.size() - 1;
    const Level& L = I.levels[l];
    const std::vector<Point>& pts = T.points[l];
    const int S = int(std::ceil(searchPixels / L.s));
    constexpr double tau2 = 0.06 * 0.06;
    double bestCost = HUGE_VAL;
    int bx = 0, by = 0;
    std::vector<float> vals(pts.size());
    std::vector<uint8_t> in(pts.size());
    for (int dy = -S; dy <= S; ++dy)
        for (int dx = -S; dx <= S; ++dx) {
            double si = 0, st = 0;
            size_t n = 0;
            for (size_t k = 0; k < pts.size(); ++k) {
                const Point2 q = W({pts[k].x, pts[k].y});
                in[k] = sample(L, q.x + dx * L.s, q.y + dy * L.s, vals[k]);
                if (in[k]) si += vals[k], st += pts[k].t, ++n;
            }
            if (n < pts.size() / 4 || n == 0) continue;
            const double off = (si - st) / double(n);
            double cost = double(pts.size() - n) * tau2;
            for (size_t k = 0; k < pts.size(); ++k)
                if (in[k]) {
                    const double r = vals[k] - pts[k].t - off;
                    cost += std::min(r * r, tau2);
                }
            // Ties go to the smaller shift (scan order would favour the top left).
            const double c = cost / double(pts.size()) + 1e-9 * (dx * dx + dy * dy);
            if (c < bestCost) bestCost = c, bx = dx, by = dy;
        }
    Affine2 shift;
    shift.m[2] = bx * L.s;
    shift.m[5] = by * L.s;
    return shift * W;
}

/// How well W matches the template's points at level `l` to the frame: the normalised
/// correlation of their gradients with the frame's where W puts them, per axis, the smaller of
/// the two (an axis holding under 5 % of the energy is left out). Each point's gradients are
/// divided by its template gradient's length (at least the points' median length), so a few
/// strong edges - the horizon and the cloud base, which line up across a cut or a whip pan -
/// cannot vouch for the rest of the frame. `overlap` gets the fraction of points that land on
/// usable frame pixels.
void agreement(const Pyramid& T, const Pyramid& I, const Affine2& W, size_t l, double& correlation, double& overlap) {
    const std::vector<Point>& pts = T.points[l];
    const Level& L = I.levels[l];
    std::vector<double> lengths;
    for (const Point& p : pts) lengths.push_back(std::hypot(p.gx, p.gy));
    const double tau = std::max(medianOf(lengths), 1e-9);
    double sTI[2] = {0, 0}, sTT[2] = {0, 0}, sII[2] = {0, 0};
    size_t n = 0;
    for (const Point& p : pts) {
        const Point2 q = W({p.x, p.y});
        float v, gx, gy;
        if (!sample(L, q.x, q.y, v, &gx, &gy)) continue;
        const double w = 1 / std::max(double(p.gx) * p.gx + double(p.gy) * p.gy, tau * tau);
        // The frame's gradient turned back into the template's axes (the warp's linear part).
        const double g[2] = {W.m[0] * gx + W.m[3] * gy, W.m[1] * gx + W.m[4] * gy}, t[2] = {p.gx, p.gy};
        for (int a = 0; a < 2; ++a) {
            sTI[a] += w * t[a] * g[a];
            sTT[a] += w * t[a] * t[a];
            sII[a] += w * g[a] * g[a];
        }
        ++n;
    }
    overlap = pts.empty() ? 0 : double(n) / double(pts.size());
    correlation = 1;
    const double energy = sTT[0] + sTT[1];
    for (int a = 0; a < 2; ++a) {
        if (!(sTT[a] > 0.05 * energy)) continue;
        correlation = std::min(correlation, sII[a] > 0 ? sTI[a] / std::sqrt(sTT[a] * sII[a]) : 0.0);
    }
    if (!(energy > 0)) correlation = 0;
}

constexpr int kBlocksX = 8, kBlocksY = 6;  // the consistency check's blocks over the frame

/// One level's inverse-compositional Gauss-Newton iterations: W (template pixels -> frame
/// pixels), gain and offset, Huber-weighted by the residuals' robust scale, on the points outside
/// the `excluded` blocks. With `blockShift`, after the last iteration, the translation each block
/// of points alone would still ask for (working pixels; NaN for a block with too few points).
/// False when it diverged.
bool refineLevel(const Pyramid& T, const Pyramid& I, size_t li, Affine2& W, double& gain, double& offset,
                 const std::vector<uint8_t>& excluded, int& iterations, std::vector<Point2>* blockShift = nullptr) {
    const Level& L = I.levels[li];
    const std::vector<Point>& pts = T.points[li];
    const double cx = 0.5 * T.w, cy = 0.5 * T.h, R = 0.5 * T.w;
    std::vector<double> r, absr, weights;
    std::vector<std::array<double, 6>> J;
    std::vector<int> blocks;
    const auto blockOf = [&](const Point& p) {
        return std::min(kBlocksY - 1, int(p.y * kBlocksY / T.h)) * kBlocksX + std::min(kBlocksX - 1, int(p.x * kBlocksX / T.w));
    };
    for (int it = 0; it < 25; ++it) {
        ++iterations;
        r.clear();
        J.clear();
        blocks.clear();
        for (const Point& p : pts) {
            const int blk = blockOf(p);
            if (excluded[size_t(blk)]) continue;
            const Point2 q = W({p.x, p.y});
            float v;
            if (!sample(L, q.x, q.y, v)) continue;
            const double ux = (p.x - cx) / R, uy = (p.y - cy) / R;
            r.push_back(v - (gain * p.t + offset));
            J.push_back({gain * p.gx, gain * p.gy, gain * (p.gx * ux + p.gy * uy), gain * (-p.gx * uy + p.gy * ux),
                         double(p.t), 1.0});
            blocks.push_back(blk);
        }
        if (r.size() < 12) return true;
        absr.resize(r.size());
        for (size_t k = 0; k < r.size(); ++k) absr[k] = std::abs(r[k]);
        const double sigma = std::max(1.4826 * medianOf(absr), 2e-3);
        const double k = 1.345 * sigma;
        double A[6][6] = {}, b[6] = {}, x[6] = {};
        weights.resize(r.size());
        for (size_t n = 0; n < r.size(); ++n) {
            const double w = weights[n] = std::abs(r[n]) <= k ? 1.0 : k / std::abs(r[n]);
            for (int i = 0; i < 6; ++i) {
                b[i] += w * J[n][size_t(i)] * r[n];
                for (int j = i; j < 6; ++j) A[i][j] += w * J[n][size_t(i)] * J[n][size_t(j)];
            }
        }
        for (int i = 0; i < 6; ++i)
            for (int j = 0; j < i; ++j) A[i][j] = A[j][i];
        if (!solve6(A, b, x)) return true;
        // The increment as a map of template pixels, inverted and composed on the right.
        Affine2 d;
        const double da = x[2] / R, db = x[3] / R;
        d.m = {1 + da, -db, 0, db, 1 + da, 0};
        d.m[2] = x[0] - da * cx + db * cy;
        d.m[5] = x[1] - db * cx - da * cy;
        if (!(std::abs(d.determinant()) > 1e-6)) return true;
        W = W * d.inverse();
        gain += x[4];
        offset += x[5];
        if (!W.finite() || !(gain > 0.2 && gain < 5)) return false;
        const double step = std::max({std::abs(x[0]), std::abs(x[1]), std::abs(x[2]), std::abs(x[3])}) / L.s;
        if (step < 0.003) break;
    }
    if (blockShift) {
        // Each block's own translation from the last residuals: (sum w g g^T)^-1 sum w g r.
        std::vector<std::array<double, 5>> sums(size_t(kBlocksX * kBlocksY), {0, 0, 0, 0, 0});
        std::vector<int> counts(sums.size(), 0);
        for (size_t n = 0; n < r.size(); ++n) {
            std::array<double, 5>& a = sums[size_t(blocks[n])];
            const double w = weights[n], gx = J[n][0], gy = J[n][1];
            a[0] += w * gx * gx, a[1] += w * gx * gy, a[2] += w * gy * gy, a[3] += w * gx * r[n], a[4] += w * gy * r[n];
            ++counts[size_t(blocks[n])];
        }
        blockShift->assign(sums.size(), {NAN, NAN});
        for (size_t i = 0; i < sums.size(); ++i) {
            const std::array<double, 5>& a = sums[i];
            const double det = a[0] * a[2] - a[1] * a[1];
            if (counts[i] < 20 || !(det > 1e-3 * (a[0] + a[2]) * (a[0] + a[2]))) continue;
            (*blockShift)[i] = {(a[2] * a[3] - a[1] * a[4]) / det, (a[0] * a[4] - a[1] * a[3]) / det};
        }
    }
    return true;
}

/// Coarse to fine from `W` (after a shift search when searchPixels > 0). At the finest level,
/// blocks of the frame whose points alone would move the warp by more than 0.3 px from the
/// blocks' median (drifting cloud, anything moving on its own) are left out and the level is
/// refined again, up to three rounds.
RegistrationResult registerPyramids(const Pyramid& T, const Pyramid& I, Affine2 W, double searchPixels,
                                    const TrackOptions& o) {
    RegistrationResult res;
    if (searchPixels > 0) W = searchShift(T, I, W, searchPixels);
    double gain = 1, offset = 0;
    std::vector<uint8_t> excluded(size_t(kBlocksX * kBlocksY), 0);
    for (size_t li = T.levels.size(); li-- > 1;)
        if (!refineLevel(T, I, li, W, gain, offset, excluded, res.iterations)) {
            res.fromTemplate = W;
            return res;  // diverged: not ok
        }
    for (int round = 0; round < 4; ++round) {
        std::vector<Point2> shifts;
        if (!refineLevel(T, I, 0, W, gain, offset, excluded, res.iterations, &shifts)) {
            res.fromTemplate = W;
            return res;
        }
        if (round == 3) break;
        std::vector<double> xs, ys;
        for (const Point2& d : shifts)
            if (std::isfinite(d.x)) xs.push_back(d.x), ys.push_back(d.y);
        if (xs.size() < 6) break;
        const double mx = medianOf(xs), my = medianOf(ys);
        bool more = false;
        for (size_t i = 0; i < shifts.size(); ++i)
            if (std::isfinite(shifts[i].x) && std::hypot(shifts[i].x - mx, shifts[i].y - my) > 0.3) excluded[i] = 1, more = true;
        if (!more) break;
    }
    res.fromTemplate = W;
    agreement(T, I, W, std::min<size_t>(1, T.levels.size() - 1), res.correlation, res.overlap);
    res.ok = W.finite() && res.overlap >= o.minOverlap && res.correlation >= o.minCorrelation;
    return res;
}

double histogramDistance(const Pyramid& a, const Pyramid& b) {
    double d = 0;
    for (int i = 0; i < kHistogramBins; ++i) d += std::abs(a.histogram[size_t(i)] - b.histogram[size_t(i)]);
    return 0.5 * d;
}

}  // namespace

struct CameraTracker::State {
    TrackOptions options;
    std::vector<Shot> shots;
    Pyramid reference, previous;
    Affine2 previousFromReference;  // reference pixels -> previous frame's pixels
    Affine2 step;                   // previous-but-one -> previous frame's pixels (the velocity)
    int width = 0, height = 0;
};

CameraTracker::CameraTracker(TrackOptions options) : state_(std::make_unique<State>()) {
    state_->options = options;
}
CameraTracker::~CameraTracker() = default;
CameraTracker::CameraTracker(CameraTracker&&) noexcept = default;
CameraTracker& CameraTracker::operator=(CameraTracker&&) noexcept = default;

const std::vector<Shot>& CameraTracker::shots() const { return state_->shots; }

FrameCamera CameraTracker::add(int frame, const ImageF& luminance, const Mask& funnel) {
    State& s = *state_;
    TORNADO_CHECK_EQ(luminance.channels(), 1);
    if (s.shots.empty()) {
        s.width = luminance.width();
        s.height = luminance.height();
    } else {
        TORNADO_CHECK_LT(s.shots.back().last, frame);
    }
    if (luminance.width() != s.width || luminance.height() != s.height ||
        (!funnel.empty() && (funnel.width() != s.width || funnel.height() != s.height)))
        throw InputError("camera track: frame " + std::to_string(frame) + " is " + std::to_string(luminance.width()) +
                         "x" + std::to_string(luminance.height()) + ", expected " + std::to_string(s.width) + "x" +
                         std::to_string(s.height) + " like the first frame");
    Pyramid p = buildPyramid(luminance, funnel, s.options);
    FrameCamera cam;
    cam.frame = frame;
    auto startShot = [&](const std::string& why) {
        s.shots.push_back({frame, frame, frame});
        s.reference = p;
        s.previousFromReference = Affine2();
        s.step = Affine2();
        cam.shotStart = true;
        cam.cut = why;
        cam.toReference = Affine2();
    };
    if (s.shots.empty()) {
        startShot("");
    } else {
        cam.histogramDistance = histogramDistance(s.previous, p);
        const RegistrationResult fromPrevious =
            registerPyramids(s.previous, p, s.step, s.options.maxStepFraction * s.width, s.options);
        cam.correlationPrevious = fromPrevious.correlation;
        if (cam.histogramDistance > s.options.cutHistogramDistance) {
            startShot("cut");
        } else if (!fromPrevious.ok) {
            startShot("lost");
        } else {
            // Chained, then refined against the reference so errors do not accumulate.
            const Affine2 predicted = fromPrevious.fromTemplate * s.previousFromReference;
            const RegistrationResult fromReference = registerPyramids(s.reference, p, predicted, 0, s.options);
            cam.correlationReference = fromReference.correlation;
            const Affine2 fromRef = fromReference.ok ? fromReference.fromTemplate : predicted;
            s.step = fromRef * s.previousFromReference.inverse();
            s.previousFromReference = fromRef;
            cam.toReference = fromRef.inverse();
            s.shots.back().last = frame;
        }
    }
    cam.shot = int(s.shots.size()) - 1;
    s.previous = std::move(p);
    return cam;
}

RegistrationResult registerFrames(const ImageF& templ, const Mask& templFunnel, const ImageF& frame,
                                  const Mask& frameFunnel, const Affine2& guess, double searchPixels,
                                  const TrackOptions& options) {
    TORNADO_CHECK(templ.width() == frame.width() && templ.height() == frame.height());
    const Pyramid T = buildPyramid(templ, templFunnel, options), I = buildPyramid(frame, frameFunnel, options);
    return registerPyramids(T, I, guess, searchPixels, options);
}

std::string describeShots(const std::vector<Shot>& shots) {
    std::string s;
    for (size_t i = 0; i < shots.size(); ++i) {
        if (i) s += "; ";
        s += "shot " + std::to_string(i + 1) + ": frames " + std::to_string(shots[i].first) + "-" +
             std::to_string(shots[i].last) + " (" + std::to_string(shots[i].frames()) + " frame" +
             (shots[i].frames() == 1 ? "" : "s") + ", reference " + std::to_string(shots[i].reference) + ")";
    }
    return s;
}

size_t chooseShot(const std::vector<Shot>& shots, const std::string& choice, const std::string& what) {
    TORNADO_CHECK(!shots.empty());
    if (choice.empty() || choice == "longest") {
        size_t best = 0;
        for (size_t i = 1; i < shots.size(); ++i)
            if (shots[i].frames() > shots[best].frames()) best = i;
        return best;
    }
    char* end = nullptr;
    const long n = std::strtol(choice.c_str(), &end, 10);
    if (end == choice.c_str() || *end || n < 1 || size_t(n) > shots.size())
        throw UsageError(what + ": --shot " + choice + ": there is no such shot, expected 'longest' or a shot number 1-" +
                         std::to_string(shots.size()) + "; the shots are: " + describeShots(shots));
    return size_t(n - 1);
}

}  // namespace tornado
