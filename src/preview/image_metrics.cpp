#include "tornado/preview/image_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace tornado::preview {
namespace {

/// Separable Gaussian blur with clamped borders (window radius 5, sigma 1.5).
ImageF gaussian(const ImageF& in) {
    constexpr int kR = 5;
    float w[2 * kR + 1];
    float sum = 0;
    for (int i = -kR; i <= kR; ++i) sum += w[i + kR] = std::exp(-float(i * i) / (2.f * 1.5f * 1.5f));
    for (float& v : w) v /= sum;
    const int W = in.width(), H = in.height();
    ImageF tmp(W, H, 1), out(W, H, 1);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            float s = 0;
            for (int i = -kR; i <= kR; ++i) s += w[i + kR] * in.at(std::clamp(x + i, 0, W - 1), y);
            tmp.at(x, y) = s;
        }
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
            float s = 0;
            for (int i = -kR; i <= kR; ++i) s += w[i + kR] * tmp.at(x, std::clamp(y + i, 0, H - 1));
            out.at(x, y) = s;
        }
    return out;
}

ImageF product(const ImageF& a, const ImageF& b) {
    ImageF p(a.width(), a.height(), 1);
    for (size_t i = 0; i < p.data().size(); ++i) p.data()[i] = a.data()[i] * b.data()[i];
    return p;
}

}  // namespace

double rmse(const ImageF& a, const ImageF& b) {
    TORNADO_CHECK_EQ(a.width(), b.width());
    TORNADO_CHECK_EQ(a.height(), b.height());
    TORNADO_CHECK_EQ(a.channels(), b.channels());
    if (a.data().empty()) return 0;
    double s = 0;
    for (size_t i = 0; i < a.data().size(); ++i) {
        const double d = double(a.data()[i]) - double(b.data()[i]);
        s += d * d;
    }
    return std::sqrt(s / double(a.data().size()));
}

double psnr(double e, double peak) {
    return e > 0 ? 20.0 * std::log10(peak / e) : std::numeric_limits<double>::infinity();
}

double ssim(const ImageF& a, const ImageF& b, double range) {
    TORNADO_CHECK_EQ(a.width(), b.width());
    TORNADO_CHECK_EQ(a.height(), b.height());
    TORNADO_CHECK_EQ(a.channels(), 1);
    TORNADO_CHECK_EQ(b.channels(), 1);
    if (a.data().empty()) return 1;
    const double c1 = (0.01 * range) * (0.01 * range), c2 = (0.03 * range) * (0.03 * range);
    const ImageF ma = gaussian(a), mb = gaussian(b);
    const ImageF saa = gaussian(product(a, a)), sbb = gaussian(product(b, b)), sab = gaussian(product(a, b));
    double sum = 0;
    for (size_t i = 0; i < a.data().size(); ++i) {
        const double mx = ma.data()[i], my = mb.data()[i];
        const double vx = saa.data()[i] - mx * mx, vy = sbb.data()[i] - my * my, cxy = sab.data()[i] - mx * my;
        sum += ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx * mx + my * my + c1) * (vx + vy + c2));
    }
    return sum / double(a.data().size());
}

Mask alphaMask(const ImageF& alpha, float threshold) {
    Mask m(alpha.width(), alpha.height(), 1, 0);
    for (int y = 0; y < alpha.height(); ++y)
        for (int x = 0; x < alpha.width(); ++x) m.at(x, y) = alpha.at(x, y, 0) > threshold ? 255 : 0;
    return m;
}

ImageF displayLuma(const ImageF& rgb) {
    ImageF l = luminance(rgb);
    for (float& v : l.data()) {
        v = std::clamp(v, 0.f, 1.f);
        v = v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.f / 2.4f) - 0.055f;
    }
    return l;
}

}  // namespace tornado::preview
