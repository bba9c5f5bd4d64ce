#include "tornado/preview/look_metrics.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "tornado/core/color.h"
#include "tornado/core/error.h"

namespace tornado::preview {

namespace {

/// For each output index, the source indices it covers and their weights (overlap lengths).
struct Taps {
    std::vector<int> start, index;
    std::vector<double> weight;
};
Taps boxTaps(int src, int dst) {
    Taps t;
    const double scale = double(src) / dst;
    for (int o = 0; o < dst; ++o) {
        t.start.push_back(int(t.index.size()));
        const double a = o * scale, b = (o + 1) * scale;
        double sum = 0;
        const size_t first = t.weight.size();
        for (int s = int(std::floor(a)); s < int(std::ceil(b)) && s < src; ++s) {
            const double w = std::min(b, s + 1.0) - std::max(a, double(s));
            if (w <= 0) continue;
            t.index.push_back(s);
            t.weight.push_back(w);
            sum += w;
        }
        for (size_t k = first; k < t.weight.size(); ++k) t.weight[k] /= sum;
    }
    t.start.push_back(int(t.index.size()));
    return t;
}

/// The pixels of a band: rows [y0, y1) (clipped), columns [x0, x1] (clipped).
void fillBand(Mask& m, int y0, int y1, int x0, int x1) {
    for (int y = std::max(0, y0); y < std::min(m.height(), y1); ++y)
        for (int x = std::max(0, x0); x <= std::min(m.width() - 1, x1); ++x) m.at(x, y) = 255;
}

/// Column extent of the silhouette over rows [y0, y1).
void columnExtent(const Mask& s, int y0, int y1, int& xl, int& xr) {
    xl = s.width(), xr = -1;
    for (int y = std::max(0, y0); y < std::min(s.height(), y1); ++y)
        for (int x = 0; x < s.width(); ++x)
            if (s.at(x, y)) xl = std::min(xl, x), xr = std::max(xr, x);
}

Lab labOfLinear(const float* p) {
    return linearSrgbToLab(std::clamp(p[0], 0.f, 1.f), std::clamp(p[1], 0.f, 1.f), std::clamp(p[2], 0.f, 1.f));
}

/// Mean per-pixel distance and distance of the mean colours over a region.
struct RegionDistance {
    double perPixel = kNotMeasured, meanColour = kNotMeasured;
    int pixels = 0;
};
RegionDistance regionDistance(const ImageF& render, const ImageF& footage, const Mask& region) {
    RegionDistance r;
    double sum = 0;
    Lab mr, mf;
    for (int y = 0; y < region.height(); ++y)
        for (int x = 0; x < region.width(); ++x) {
            if (!region.at(x, y)) continue;
            const Lab a = labOfLinear(render.row(y) + size_t(x) * 3), b = labOfLinear(footage.row(y) + size_t(x) * 3);
            sum += deltaE(a, b);
            mr.L += a.L, mr.a += a.a, mr.b += a.b;
            mf.L += b.L, mf.a += b.a, mf.b += b.b;
            ++r.pixels;
        }
    if (r.pixels == 0) return r;
    const double n = r.pixels;
    r.perPixel = sum / n;
    r.meanColour = deltaE({mr.L / n, mr.a / n, mr.b / n}, {mf.L / n, mf.a / n, mf.b / n});
    return r;
}

double luminance(const float* p) { return rec709Luminance<double>(p[0], p[1], p[2]); }

}  // namespace

ImageF resampleBox(const ImageF& img, int w, int h) {
    TORNADO_CHECK(w > 0 && h > 0 && img.width() > 0 && img.height() > 0);
    if (img.width() == w && img.height() == h) return img;
    const int nc = img.channels();
    const Taps tx = boxTaps(img.width(), w), ty = boxTaps(img.height(), h);
    ImageF rows(w, img.height(), nc, 0.f), out(w, h, nc, 0.f);
    for (int y = 0; y < img.height(); ++y)
        for (int x = 0; x < w; ++x)
            for (int k = tx.start[size_t(x)]; k < tx.start[size_t(x) + 1]; ++k)
                for (int c = 0; c < nc; ++c)
                    rows.at(x, y, c) += float(tx.weight[size_t(k)] * img.at(tx.index[size_t(k)], y, c));
    for (int y = 0; y < h; ++y)
        for (int k = ty.start[size_t(y)]; k < ty.start[size_t(y) + 1]; ++k)
            for (int x = 0; x < w; ++x)
                for (int c = 0; c < nc; ++c)
                    out.at(x, y, c) += float(ty.weight[size_t(k)] * rows.at(x, ty.index[size_t(k)], c));
    return out;
}

LookRegions lookRegions(const Mask& s) {
    const int W = s.width(), H = s.height();
    LookRegions r{Mask(W, H, 1, 0), Mask(W, H, 1, 0)};
    int top = H, foot = -1;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x)
            if (s.at(x, y)) top = std::min(top, y), foot = std::max(foot, y);
    if (foot < 0) return r;
    const int hb = std::max(4, int(std::lround(0.06 * H))), m = std::max(4, int(std::lround(0.03 * W)));
    int xl, xr;
    columnExtent(s, top, top + hb, xl, xr);
    fillBand(r.base, top - hb, top, xl - m, xr + m);
    columnExtent(s, foot - hb + 1, foot + 1, xl, xr);
    fillBand(r.ground, foot + 1, foot + 1 + hb, xl - m, xr + m);
    // Bands never take silhouette pixels (a silhouette with several parts can reach into them).
    for (size_t i = 0; i < s.data().size(); ++i)
        if (s.data()[i]) r.base.data()[i] = r.ground.data()[i] = 0;
    return r;
}

LookFigures measureLook(const ImageF& renderLinear, const ImageF& renderAlpha, const ImageF& footageDisplay,
                        const Mask& silhouette) {
    const int W = silhouette.width(), H = silhouette.height();
    TORNADO_CHECK(std::fabs(double(renderLinear.width()) / renderLinear.height() / (double(W) / H) - 1) <= 0.01);
    const ImageF render = resampleBox(renderLinear, W, H);
    const ImageF alpha = resampleBox(renderAlpha, W, H);
    ImageF footage = resampleBox(footageDisplay, W, H);
    for (float& v : footage.data()) v = srgbDecode(v);
    // Footage frames are RGB; a grey frame becomes three equal channels.
    if (footage.channels() != 3) {
        ImageF rgb(W, H, 3);
        for (size_t i = 0; i < footage.pixelCount(); ++i)
            for (int c = 0; c < 3; ++c)
                rgb.data()[i * 3 + size_t(c)] = footage.data()[i * size_t(footage.channels()) + size_t(footage.channels() >= 3 ? c : 0)];
        footage = rgb;
    }
    LookFigures f;
    const RegionDistance inside = regionDistance(render, footage, silhouette);
    f.labInside = inside.perPixel, f.labInsideMeanColour = inside.meanColour, f.insidePixels = inside.pixels;
    const LookRegions regions = lookRegions(silhouette);
    const RegionDistance base = regionDistance(render, footage, regions.base);
    f.labBase = base.perPixel, f.labBaseMeanColour = base.meanColour, f.basePixels = base.pixels;
    if (base.pixels > 0) {
        double a = 0;
        for (size_t i = 0; i < regions.base.data().size(); ++i)
            if (regions.base.data()[i]) a += alpha.data()[i * size_t(alpha.channels())];
        f.alphaBase = a / base.pixels;
    }
    const RegionDistance ground = regionDistance(render, footage, regions.ground);
    f.labGround = ground.perPixel, f.labGroundMeanColour = ground.meanColour, f.groundPixels = ground.pixels;
    // Pearson r of the per-row mean luminance inside the silhouette.
    std::vector<double> a, b;
    for (int y = 0; y < H; ++y) {
        double sr = 0, sf = 0;
        int n = 0;
        for (int x = 0; x < W; ++x)
            if (silhouette.at(x, y)) sr += luminance(render.row(y) + size_t(x) * 3), sf += luminance(footage.row(y) + size_t(x) * 3), ++n;
        if (n) a.push_back(sr / n), b.push_back(sf / n);
    }
    if (a.size() >= 3) {
        double ma = 0, mb = 0;
        for (size_t i = 0; i < a.size(); ++i) ma += a[i], mb += b[i];
        ma /= double(a.size()), mb /= double(b.size());
        double sab = 0, saa = 0, sbb = 0;
        for (size_t i = 0; i < a.size(); ++i)
            sab += (a[i] - ma) * (b[i] - mb), saa += (a[i] - ma) * (a[i] - ma), sbb += (b[i] - mb) * (b[i] - mb);
        if (saa > 1e-18 && sbb > 1e-18) f.rowLuminanceR = sab / std::sqrt(saa * sbb), f.rowLuminanceMeasured = true;
    }
    return f;
}

namespace {

/// Separable Gaussian blur of a single-channel w x h image (edges clamped).
std::vector<double> gaussianBlur(const std::vector<double>& v, int w, int h, double sigma) {
    const int r = std::max(1, int(std::ceil(3 * sigma)));
    std::vector<double> k(size_t(2 * r + 1));
    double sum = 0;
    for (int i = -r; i <= r; ++i) sum += k[size_t(i + r)] = std::exp(-0.5 * i * i / (sigma * sigma));
    for (double& x : k) x /= sum;
    std::vector<double> tmp(v.size()), out(v.size());
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            double a = 0;
            for (int i = -r; i <= r; ++i) a += k[size_t(i + r)] * v[size_t(y) * w + std::clamp(x + i, 0, w - 1)];
            tmp[size_t(y) * w + x] = a;
        }
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            double a = 0;
            for (int i = -r; i <= r; ++i) a += k[size_t(i + r)] * tmp[size_t(std::clamp(y + i, 0, h - 1)) * w + x];
            out[size_t(y) * w + x] = a;
        }
    return out;
}

}  // namespace

DetailFigures measureDetail(const ImageF& display, const Mask& matte) {
    TORNADO_CHECK(display.width() == matte.width() && display.height() == matte.height() && display.channels() >= 3);
    const int W = matte.width(), H = matte.height();
    DetailFigures f;
    // Outline: each row's extreme pixels.
    std::vector<double> left, right, width;
    for (int y = 0; y < H; ++y) {
        int xl = -1, xr = -1;
        for (int x = 0; x < W; ++x)
            if (matte.at(x, y)) {
                if (xl < 0) xl = x;
                xr = x;
            }
        if (xl < 0) continue;
        left.push_back(xl);
        right.push_back(xr);
        width.push_back(xr - xl + 1);
    }
    f.rows = int(left.size());
    if (f.rows >= 8) {
        std::vector<double> sorted = width;
        std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
        const double w = sorted[sorted.size() / 2];
        // The smooth edge: a straight line fitted over the 2h + 1 rows round each row, so the
        // funnel's taper and flare do not count, its raggedness does.
        const int h = std::max(2, f.rows / 20);
        double sq = 0;
        for (const std::vector<double>* e : {&left, &right})
            for (int i = 0; i < f.rows; ++i) {
                double s0 = 0, s1 = 0, s2 = 0, t0 = 0, t1 = 0;
                for (int j = std::max(0, i - h); j <= std::min(f.rows - 1, i + h); ++j) {
                    const double u = j - i, v = (*e)[size_t(j)];
                    s0 += 1, s1 += u, s2 += u * u, t0 += v, t1 += u * v;
                }
                const double det = s0 * s2 - s1 * s1;
                const double at = det > 0 ? (s2 * t0 - s1 * t1) / det : t0 / s0;  // the line at u = 0
                const double d = (*e)[size_t(i)] - at;
                sq += d * d;
            }
        f.outlineRoughness = std::sqrt(sq / (2.0 * f.rows)) / std::max(1.0, w);
    }
    // Texture: L* minus its masked local mean.
    const double sigma = std::max(1.0, 0.015 * H);
    std::vector<double> L(size_t(W) * H), M(size_t(W) * H);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            const size_t i = size_t(y) * W + x;
            const auto dec = [&](int c) { return srgbDecode(std::clamp(display.at(x, y, c), 0.f, 1.f)); };
            L[i] = linearSrgbToLab(dec(0), dec(1), dec(2)).L;
            M[i] = matte.at(x, y) ? 1.0 : 0.0;
        }
    std::vector<double> LM(L.size());
    for (size_t i = 0; i < L.size(); ++i) LM[i] = L[i] * M[i];
    const std::vector<double> bl = gaussianBlur(LM, W, H, sigma), bm = gaussianBlur(M, W, H, sigma);
    // Eroded by 2 sigma: where a disc of that radius around the pixel lies inside M.
    const int e = int(std::ceil(2 * sigma));
    double sq = 0;
    int n = 0;
    for (int y = e; y < H - e; ++y)
        for (int x = e; x < W - e; ++x) {
            if (!matte.at(x, y)) continue;
            bool inside = true;
            for (int dy = -e; dy <= e && inside; ++dy)
                for (int dx = -e; dx <= e && inside; ++dx)
                    if (dx * dx + dy * dy <= e * e && !matte.at(x + dx, y + dy)) inside = false;
            if (!inside) continue;
            const size_t i = size_t(y) * W + x;
            const double d = L[i] - bl[i] / std::max(bm[i], 1e-9);
            sq += d * d;
            ++n;
        }
    f.pixels = n;
    if (n >= 16) f.highPassL = std::sqrt(sq / n);
    return f;
}

}  // namespace tornado::preview
