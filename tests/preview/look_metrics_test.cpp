#include <gtest/gtest.h>

#include <cmath>

#include "tornado/core/color.h"
#include "tornado/preview/look_metrics.h"

using namespace tornado;
using namespace tornado::preview;

namespace {

constexpr int kW = 200, kH = 100;

/// A footage frame (display sRGB): a vertical luminance ramp with a little per-pixel texture, and
/// a silhouette: columns [90, 110) over rows [30, 80).
ImageF footageFrame() {
    ImageF f(kW, kH, 3);
    for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x) {
            const float t = 0.02f * float((x * 13 + y * 7) % 5) / 4.f;
            f.at(x, y, 0) = 0.2f + 0.006f * y + t;
            f.at(x, y, 1) = 0.25f + 0.005f * y + t;
            f.at(x, y, 2) = 0.3f + 0.004f * y + t;
        }
    return f;
}
Mask silhouette() {
    Mask m(kW, kH, 1, 0);
    for (int y = 30; y < 80; ++y)
        for (int x = 90; x < 110; ++x) m.at(x, y) = 255;
    return m;
}
ImageF linearOf(const ImageF& display) {
    ImageF l = display;
    for (float& v : l.data()) v = srgbDecode(v);
    return l;
}

}  // namespace

// The bands follow the definition: hb = max(4, 0.06 H) = 6 rows, m = max(4, 0.03 W) = 6 px.
TEST(LookMetrics, RegionsAreTheBandsAboveTheTopAndBelowTheFoot) {
    const LookRegions r = lookRegions(silhouette());
    for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x) {
            const bool cols = x >= 84 && x <= 115;
            EXPECT_EQ(r.base.at(x, y) != 0, cols && y >= 24 && y < 30) << x << "," << y;
            EXPECT_EQ(r.ground.at(x, y) != 0, cols && y >= 80 && y < 86) << x << "," << y;
        }
}

// The footage itself, as a linear render at twice the size with alpha 1: distance 0, r = 1.
TEST(LookMetrics, TheFootageItselfAtAnotherSizeMeasuresZero) {
    const ImageF f = footageFrame();
    const ImageF big = resampleBox(linearOf(f), 2 * kW, 2 * kH);  // upsampling a box repeats pixels
    const ImageF alpha(2 * kW, 2 * kH, 1, 1.f);
    const LookFigures l = measureLook(big, alpha, f, silhouette());
    EXPECT_LT(l.labInside, 1e-3);
    EXPECT_LT(l.labBase, 1e-3);
    EXPECT_LT(l.labGround, 1e-3);
    EXPECT_NEAR(l.alphaBase, 1.0, 1e-6);
    ASSERT_TRUE(l.rowLuminanceMeasured);
    EXPECT_NEAR(l.rowLuminanceR, 1.0, 1e-6);
    EXPECT_EQ(l.insidePixels, 20 * 50);
    EXPECT_EQ(l.basePixels, 32 * 6);
}

// A render whose funnel is one flat grey, whose storm base is half transparent and whose
// brightness runs the other way up the funnel: the distances are the known ones and r is -1.
TEST(LookMetrics, KnownDifferencesAreMeasured) {
    const ImageF f = footageFrame();
    const ImageF lin = linearOf(f);
    ImageF render = lin;
    ImageF alpha(kW, kH, 1, 1.f);
    const Mask s = silhouette();
    const LookRegions r = lookRegions(s);
    const float grey = srgbDecode(0.5f);
    for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x) {
            if (r.base.at(x, y)) alpha.at(x, y) = 0.5f;
            if (r.ground.at(x, y))
                for (int c = 0; c < 3; ++c) render.at(x, y, c) = grey;
            if (s.at(x, y))  // the footage's ramp, upside down
                for (int c = 0; c < 3; ++c) render.at(x, y, c) = lin.at(x, 109 - y, c);
        }
    const LookFigures l = measureLook(render, alpha, f, s);
    EXPECT_NEAR(l.alphaBase, 0.5, 1e-6);
    EXPECT_LT(l.labBase, 1e-3);
    ASSERT_TRUE(l.rowLuminanceMeasured);
    EXPECT_LT(l.rowLuminanceR, -0.95);  // not -1: the texture differs row by row
    EXPECT_GT(l.labInside, 5);
    // The ground band: the mean over its pixels of the distance to grey.
    double sum = 0;
    int n = 0;
    const Lab g = linearSrgbToLab(grey, grey, grey);
    for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x)
            if (r.ground.at(x, y)) {
                sum += deltaE(g, linearSrgbToLab(srgbDecode(f.at(x, y, 0)), srgbDecode(f.at(x, y, 1)), srgbDecode(f.at(x, y, 2))));
                ++n;
            }
    EXPECT_NEAR(l.labGround, sum / n, 1e-6);
    EXPECT_GT(l.labGround, 5);
}

// No silhouette: nothing is measured.
TEST(LookMetrics, EmptySilhouetteMeasuresNothing) {
    const ImageF f = footageFrame();
    const LookFigures l = measureLook(linearOf(f), ImageF(kW, kH, 1, 1.f), f, Mask(kW, kH, 1, 0));
    EXPECT_LT(l.labInside, 0);
    EXPECT_LT(l.labBase, 0);
    EXPECT_LT(l.labGround, 0);
    EXPECT_LT(l.alphaBase, 0);
    EXPECT_FALSE(l.rowLuminanceMeasured);
}

// A vase (a smooth, flat-shaded cone) measures near 0 on both detail figures; a ragged funnel
// with a textured inside measures well above it.
TEST(DetailFigures, TellAVaseFromARaggedTexturedFunnel) {
    const int w = 160, h = 120;
    ImageF vaseImage(w, h, 3, 0.3f), rough(w, h, 3, 0.3f);
    Mask vase(w, h, 1, 0), ragged(w, h, 1, 0);
    uint32_t state = 7;
    const auto rnd = [&] { state = state * 1664525u + 1013904223u; return double(state >> 8) / double(1u << 24); };
    for (int y = 10; y < 110; ++y) {
        const double half = 8 + 0.25 * (110 - y);  // wider at the top
        const double jl = 4 * (rnd() - 0.5), jr = 4 * (rnd() - 0.5);
        for (int x = 0; x < w; ++x) {
            const double dx = x + 0.5 - 0.5 * w;
            if (std::abs(dx) < half) vase.at(x, y) = 255;
            if (dx > -half + jl && dx < half + jr) {
                ragged.at(x, y) = 255;
                // Streaks a few pixels wide, vertical, of a tenth of the grey's brightness.
                const float t = 0.08f * float(std::sin(0.9 * x + 0.2 * y) + std::sin(0.37 * x * 1.7 + 0.05 * y));
                for (int c = 0; c < 3; ++c) rough.at(x, y, c) = 0.4f + t;
            }
        }
    }
    const DetailFigures v = measureDetail(vaseImage, vase), r = measureDetail(rough, ragged);
    EXPECT_EQ(v.rows, 100);
    EXPECT_LT(v.outlineRoughness, 0.01);
    EXPECT_LT(v.highPassL, 0.01);
    EXPECT_GT(r.outlineRoughness, 0.02);
    EXPECT_GT(r.highPassL, 2.0);
    EXPECT_GT(r.pixels, 500);
    // Too small a matte is not measured.
    Mask tiny(w, h, 1, 0);
    for (int y = 0; y < 4; ++y) tiny.at(80, 50 + y) = 255;
    const DetailFigures t = measureDetail(vaseImage, tiny);
    EXPECT_EQ(t.outlineRoughness, kNotMeasured);
    EXPECT_EQ(t.highPassL, kNotMeasured);
}
