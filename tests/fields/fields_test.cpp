// Unit tests of the fields module: noise statistics, vortex formulas, density support and swirl.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "tornado/fields/density_field.h"
#include "tornado/fields/noise.h"
#include "tornado/fields/wind_model.h"
#include "tornado/shape/funnel_shape.h"

using namespace tornado;

namespace {

constexpr double kPi = 3.14159265358979323846;

FunnelShape straightFunnel(double height = 200, double r0 = 20, double r1 = 60) {
    std::vector<CrossSection> s;
    for (int k = 0; k <= 4; ++k) s.push_back({Vec3{0, height * k / 4, 0}, r0 + (r1 - r0) * k / 4});
    return FunnelShape::fromSections(s);
}

}  // namespace

TEST(Noise, RepeatablePerSeedAndBounded) {
    const PerlinNoise a(7), b(7), c(8);
    std::mt19937 rng(1);
    std::uniform_real_distribution<float> u(-300, 300);
    int differ = 0;
    double sum = 0, sum2 = 0;
    const int n = 20000;
    for (int i = 0; i < n; ++i) {
        const float x = u(rng), y = u(rng), z = u(rng);
        const float v = a(x, y, z);
        EXPECT_EQ(v, b(x, y, z));
        differ += v != c(x, y, z);
        EXPECT_LE(std::abs(v), 1.05f);
        sum += v;
        sum2 += double(v) * v;
    }
    EXPECT_GT(differ, n * 9 / 10);
    EXPECT_NEAR(sum / n, 0, 0.02);
    EXPECT_GT(sum2 / n, 0.02);  // not degenerate
    EXPECT_EQ(a(3, 4, 5), 0.f);  // zero at lattice points
}

TEST(Noise, FbmBoundedWithZeroMean) {
    FbmParams p;
    p.octaves = 4.5;
    const Fbm f(p, 3);
    std::mt19937 rng(2);
    std::uniform_real_distribution<float> u(-100, 100);
    double sum = 0;
    const int n = 20000;
    for (int i = 0; i < n; ++i) {
        const float v = f(u(rng), u(rng), u(rng));
        EXPECT_LE(std::abs(v), f.amplitudeBound());
        sum += v;
    }
    EXPECT_NEAR(sum / n, 0, 0.03);
    EXPECT_NEAR(f.amplitudeBound(), 1.05 * (1 + 0.5 + 0.25 + 0.125 + 0.5 * 0.0625), 1e-12);
}

TEST(Noise, BiasGainIdentities) {
    EXPECT_NEAR(biasCurve(0.3, 0.5), 0.3, 1e-12);
    EXPECT_NEAR(gainCurve(0.8, 0.5), 0.5, 1e-12);
    EXPECT_NEAR(biasCurve(0.5, 0.37), 0.37, 1e-12);
    EXPECT_NEAR(gainCurve(0.5, 0.21), 0.21, 1e-12);
    EXPECT_LT(gainCurve(0.8, 0.25), 0.25);  // sharper S-curve
}

TEST(Wind, BurgersRottFormulaAndPeak) {
    const FunnelShape shape = straightFunnel();
    WindModel w;  // Burgers-Rott, 70 m/s, CCW
    const WindField field(w, shape);
    const double y = 100, R = shape.radiusAt(y), H = shape.topY();
    const double rc = R / 1.12091, gamma = 2 * kPi * rc * 70 / 0.63817;
    const double alpha = w.updraftSpeed / (0.7698003589 * H), Rin = w.inflowRadii * R;
    for (double r : {0.3 * R, R, 2.5 * R}) {
        const Vec3 v = field.velocity({r, y, 0});  // on +X: tangential is -Z for CCW
        const double vt = gamma / (2 * kPi * r) * (1 - std::exp(-r * r / (rc * rc)));
        const double vr = -alpha * r / (1 + (r / Rin) * (r / Rin));
        const double vy = 2 * alpha * y * (1 - (y / H) * (y / H)) * std::exp(-(r / Rin) * (r / Rin));
        EXPECT_NEAR(-v.z, vt, 1e-9 * vt);
        EXPECT_NEAR(v.x, vr, 1e-9);
        EXPECT_NEAR(v.y, vy, 1e-9);
    }
    EXPECT_NEAR(-field.velocity({R, y, 0}).z, 70, 0.01);  // the peak sits at the funnel radius
    EXPECT_LT(-field.velocity({0.9 * R, y, 0}).z, 70);
    EXPECT_LT(-field.velocity({1.1 * R, y, 0}).z, 70);
    EXPECT_EQ(windVelocity(w, shape, {R, -1, 0}).y, 0);  // nothing below the ground
    w.direction = SwirlDirection::Clockwise;
    EXPECT_NEAR(windVelocity(w, shape, {R, y, 0}).z, 70, 0.01);
}

TEST(Wind, RankineAndChain) {
    const FunnelShape shape = straightFunnel();
    WindModel w;
    w.type = VortexType::Rankine;
    w.updraftSpeed = 0;
    const double y = 100, R = shape.radiusAt(y);
    EXPECT_NEAR(-windVelocity(w, shape, {0.5 * R, y, 0}).z, 35, 1e-9);
    EXPECT_NEAR(-windVelocity(w, shape, {2 * R, y, 0}).z, 35, 1e-9);
    w.type = VortexType::SegmentChain;
    const WindField chain(w, shape);
    const Vec3 v = chain.velocity({R, y, 0});
    EXPECT_NEAR(-v.z, 70, 0.15 * 70);  // a straight chain peaks near Vmax at R
    EXPECT_NEAR(v.y, 0, 1e-6);
    // A tilted core: the mirrored chain cancels vertical flow at the ground.
    std::vector<CrossSection> s;
    for (int k = 0; k <= 4; ++k) s.push_back({Vec3{30.0 * k, 50.0 * k, 0}, 20});
    const FunnelShape tilted = FunnelShape::fromSections(s);
    EXPECT_NEAR(WindField(w, tilted).velocity({25, 0, 10}).y, 0, 1e-9);
}

TEST(Density, ZeroOutsideBandAndBounds) {
    const FunnelShape shape = straightFunnel();
    const WindModel w;
    const DensityParams p;
    const DensityField field(p, w, shape, 1.0, 1.0);
    const BBox3 box = field.bounds();
    std::mt19937 rng(5);
    std::uniform_real_distribution<double> ux(-200, 200), uy(-20, 220);
    int nonzero = 0;
    for (int i = 0; i < 40000; ++i) {
        const Vec3 q{ux(rng), uy(rng), ux(rng)};
        const float d = field.density(q);
        if (d == 0) continue;
        ++nonzero;
        ASSERT_TRUE(box.contains(q));
        const RadialBand b = field.band(q.y, shape.radiusAt(q.y));
        const double r = std::hypot(q.x, q.z);
        ASSERT_GE(r, b.rMin);
        ASSERT_LE(r, b.rMax);
    }
    EXPECT_GT(nonzero, 100);
    EXPECT_EQ(field.density({0, 100, 0}), 0.f);  // hollow core
    EXPECT_EQ(field.density({0, -1, 30}), 0.f);  // below the ground
}

TEST(Density, PureFunctionOfSeedAndTime) {
    const FunnelShape shape = straightFunnel();
    const WindModel w;
    DensityParams p;
    const DensityField a(p, w, shape, 0.5, 1.0), b(p, w, shape, 0.5, 1.0), later(p, w, shape, 0.6, 1.0);
    p.seed = 2;
    const DensityField other(p, w, shape, 0.5, 1.0);
    int differT = 0, differS = 0;
    for (int i = 0; i < 360; ++i) {
        const Vec3 q{52 * std::cos(i * kPi / 180), 120, 52 * std::sin(i * kPi / 180)};
        EXPECT_EQ(a.density(q), b.density(q));
        differT += a.density(q) != later.density(q);
        differS += a.density(q) != other.density(q);
    }
    EXPECT_GT(differT, 100);
    EXPECT_GT(differS, 100);
}

TEST(Density, DefaultsValidateAndBadValuesReported) {
    EXPECT_TRUE(DensityParams().validate().empty());
    EXPECT_TRUE(WindModel().validate().empty());
    DensityParams p;
    p.fbm.gain = 1.5;
    p.layers[0].thicknessRadii = -1;
    const auto e = p.validate();
    ASSERT_EQ(e.size(), 2u);
    EXPECT_NE(e[0].find("thickness"), std::string::npos);
    EXPECT_NE(e[1].find("gain"), std::string::npos);
}
