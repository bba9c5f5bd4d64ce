// Unit tests of the fields module: noise statistics, vortex formulas, density support and swirl.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "tornado/fields/cloud_deck.h"
#include "tornado/fields/density_source.h"
#include "tornado/fields/funnel_density.h"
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

/// A leaning, wobbling funnel (spine off the axis, radius not monotone in height).
FunnelShape leaningFunnel() {
    std::vector<CrossSection> s;
    for (int k = 0; k <= 6; ++k)
        s.push_back({Vec3{12.0 * k + 4 * std::sin(k), 40.0 * k, -7.0 * k}, 18 + 9.0 * k + 6 * std::cos(2.0 * k)});
    return FunnelShape::fromSections(s);
}

uint32_t bits(float v) {
    uint32_t b;
    std::memcpy(&b, &v, sizeof b);
    return b;
}

/// Restores the AVX2 kernels when a test ends (they are process-wide).
struct Avx2Restore {
    ~Avx2Restore() { setAvx2Kernels(true); }
};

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

TEST(Noise, BatchedFbmIsBitIdenticalToPointwise) {
    Avx2Restore restore;
    std::mt19937 rng(9);
    std::uniform_real_distribution<float> u(-300, 300);
    const int n = 1003;  // not a multiple of 8: the tail goes point by point
    std::vector<float> x(n), y(n), z(n), out(n);
    for (int i = 0; i < n; ++i) {
        x[size_t(i)] = u(rng);
        y[size_t(i)] = i % 3 ? u(rng) : float(i % 7);  // some points on lattice planes
        z[size_t(i)] = u(rng);
    }
    for (const bool avx2 : {true, false}) {
        setAvx2Kernels(avx2);
        for (const double octaves : {1.0, 2.5, 4.0, 4.5}) {
            FbmParams p;
            p.octaves = octaves;
            const Fbm f(p, 17);
            f.evalMany(x.data(), y.data(), z.data(), n, out.data());
            for (int i = 0; i < n; ++i)
                ASSERT_EQ(bits(out[size_t(i)]), bits(f(x[size_t(i)], y[size_t(i)], z[size_t(i)])))
                    << "avx2 " << avx2 << " octaves " << octaves << " point " << i;
        }
    }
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
    const double Rin = w.inflowRadii * R, d = w.inflowDepthFraction * H;
    const double W = w.updraftSpeed / updraftShapeMax(w.inflowDepthFraction);
    const double g = (1 - std::exp(-y / d)) * (1 - (y / H) * (y / H));
    const double dg = std::exp(-y / d) / d * (1 - (y / H) * (y / H)) - (1 - std::exp(-y / d)) * 2 * y / (H * H);
    for (double r : {0.3 * R, R, 2.5 * R}) {
        const Vec3 v = field.velocity({r, y, 0});  // on +X: tangential is -Z for CCW
        const double vt = gamma / (2 * kPi * r) * (1 - std::exp(-r * r / (rc * rc)));
        const double vr = -W * dg * Rin * Rin / (2 * r) * (1 - std::exp(-(r / Rin) * (r / Rin)));
        const double vy = W * g * std::exp(-(r / Rin) * (r / Rin));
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

// The corner flow: no vertical flow at the ground, the peak updraft on the axis equals
// updraft_speed, the inflow is strongest at the ground and fades above the inflow layer, and the
// inflow/updraft pair is divergence-free (central differences; a cylinder, where R is constant).
TEST(Wind, InflowAndUpdraftAreACornerFlowWithoutDivergence) {
    const FunnelShape shape = straightFunnel(200, 25, 25);
    WindModel w;
    w.type = VortexType::Rankine;
    w.peakSpeed = 1e-9;  // the swirl alone is divergence-free anyway; look at the rest
    const WindField field(w, shape);
    const double H = shape.topY(), R = shape.radiusAt(0), d = w.inflowDepthFraction * H;
    double peak = 0;
    for (int i = 0; i <= 2000; ++i) peak = std::max(peak, field.velocity({0, H * i / 2000.0, 0}).y);
    EXPECT_NEAR(peak, w.updraftSpeed, 1e-3 * w.updraftSpeed);
    EXPECT_NEAR(field.velocity({R, 0, 0}).y, 0, 1e-12);
    EXPECT_GT(field.velocity({R, 0.25 * d, 0}).y, 0.15 * w.updraftSpeed) << "lifts within the inflow layer";
    const double inflowGround = -field.velocity({3 * R, 0, 0}).x, inflowAloft = -field.velocity({3 * R, 4 * d, 0}).x;
    EXPECT_GT(inflowGround, 0.25 * w.updraftSpeed * 3 * R / d * 0.5);
    EXPECT_LT(inflowAloft, 0.05 * inflowGround);
    const double h = 1e-3;
    for (const Vec3 p : {Vec3{R, 0.5 * d, 0}, Vec3{2 * R, d, R}, Vec3{-0.3 * R, 3 * d, 2 * R}, Vec3{5 * R, 0.4 * H, 0}}) {
        double div = 0;
        for (int a = 0; a < 3; ++a) {
            const Vec3 e{a == 0 ? h : 0, a == 1 ? h : 0, a == 2 ? h : 0};
            div += (field.velocity(p + e)[a] - field.velocity(p - e)[a]) / (2 * h);
        }
        const double scale = w.updraftSpeed / d;  // the size of the individual derivatives
        EXPECT_NEAR(div, 0, 1e-5 * scale) << "at " << p.x << "," << p.y << "," << p.z;
    }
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
    const FunnelDensity field(p, w, shape, 1.0, 1.0);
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
    p.layers[0].displacementRadii = 0.12;  // the noise decides the wall on the ring sampled
    p.layers[1].offsetRadii = 0.15, p.layers[1].displacementRadii = 0.2, p.layers[1].density = 0.35;
    const FunnelDensity a(p, w, shape, 0.5, 1.0), b(p, w, shape, 0.5, 1.0), later(p, w, shape, 0.6, 1.0);
    p.seed = 2;
    const FunnelDensity other(p, w, shape, 0.5, 1.0);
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

// The culled evaluation (per-angle noise bounds, AVX2 or portable) against the baseline, voxel
// by voxel and bit for bit, with boxBand's supports checked against the baseline's non-zeros.
TEST(Density, CulledRunsAndBoxBandsMatchBaseline) {
    Avx2Restore restore;
    struct Case {
        const char* name;
        FunnelShape shape;
        WindModel wind;
        DensityParams params;
        double time, voxel;
    };
    std::vector<Case> cases;
    cases.push_back({"default", straightFunnel(), WindModel(), DensityParams(), 0.5, 1.0});
    Case late{"late, cw, rankine, leaning, 0.7 m", leaningFunnel(), WindModel(), DensityParams(), 37.0, 0.7};
    late.wind.direction = SwirlDirection::Clockwise;
    late.wind.type = VortexType::Rankine;
    cases.push_back(late);
    Case layers{"three layers, no skirt, 1.3 m", straightFunnel(), WindModel(), DensityParams(), 3.0, 1.3};
    layers.params.skirt.enabled = false;
    layers.params.layers.push_back(layers.params.layers[1]);
    layers.params.layers[2].offsetRadii = -0.2;
    layers.params.layers[2].displacementRadii = 0.5;
    layers.params.layers[2].bias = 0.7;
    layers.params.layers[2].gain = 0.3;
    layers.params.fbm.octaves = 3.5;
    layers.params.swirlScale = 2.5;
    cases.push_back(layers);
    for (const Case& c : cases) {
        const FunnelDensity base(c.params, c.wind, c.shape, c.time, c.voxel, true, DensityEval::Baseline);
        for (const bool avx2 : {true, false}) {
            setAvx2Kernels(avx2);
            const FunnelDensity culled(c.params, c.wind, c.shape, c.time, c.voxel);
            const double vs = c.voxel;
            size_t nonzero = 0, compared = 0;
            for (int j = -2; j * vs < c.shape.topY() + 4; j += 5) {
                // Voxel rows, and a height between table rows (both rows of the bilinear lookup).
                for (const double y : {j * vs, j * vs + 0.37 * vs}) {
                    const Vec3 sc = c.shape.centreAt(y);
                    const double rf = c.shape.radiusAt(y);
                    const DensityRow rb = base.row(y, sc, rf), rc = culled.row(y, sc, rf);
                    if (rb.n == 0) continue;
                    const int reach = int(std::ceil((rb.band.rMax + 2) / vs / 8)) + 1;
                    const int lx0 = int(std::floor(sc.x / vs / 8)) - reach, lz0 = int(std::floor(sc.z / vs / 8)) - reach;
                    for (int lx = lx0; lx <= lx0 + 2 * reach; ++lx)
                        for (int lz = lz0; lz <= lz0 + 2 * reach; ++lz) {
                            const int ox = lx * 8, oz = lz * 8;
                            RadialBand shells[DensityRow::kMaxShells];
                            const RadialBand b = culled.boxBand(rc, ox * vs - sc.x, (ox + 7) * vs - sc.x, oz * vs - sc.z,
                                                                (oz + 7) * vs - sc.z, shells);
                            for (int x = ox; x < ox + 8; ++x) {
                                float want[8], got[8], gotShells[8];
                                base.densityRun(rb, x * vs, oz, 8, vs, want);
                                culled.densityRun(rc, x * vs, oz, 8, vs, got);
                                const int n = 1 + (x + oz) % 8;  // shorter runs too
                                culled.densityRun(rc, x * vs, oz + 8 - n, n, vs, gotShells + 8 - n, shells);
                                for (int i = 0; i < 8; ++i) {
                                    ASSERT_EQ(bits(got[i]), bits(want[i])) << c.name << " avx2 " << avx2 << " y " << y;
                                    if (i >= 8 - n) {
                                        ASSERT_EQ(bits(gotShells[i]), bits(want[i])) << c.name << " y " << y;
                                    }
                                    ++compared;
                                    if (want[i] == 0) continue;
                                    ++nonzero;
                                    const double dz = (oz + i) * vs - sc.z, dx = x * vs - sc.x, r = std::sqrt(dx * dx + dz * dz);
                                    ASSERT_FALSE(b.empty()) << c.name << " y " << y;
                                    ASSERT_GE(r, b.rMin) << c.name << " y " << y;
                                    ASSERT_LE(r, b.rMax) << c.name << " y " << y;
                                }
                            }
                        }
                }
            }
            EXPECT_GT(nonzero, compared / 50) << c.name;
        }
    }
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

// The wall cloud's anchor: a flare widest a little below a top level that is a narrow sliver at
// one side (the real clip's fit) anchors on the flare, not on the sliver; a plain cone on its top.
TEST(FunnelTop, TheWallCloudHangsOverTheFlareNotItsTopSliver) {
    std::vector<CrossSection> s;
    for (int k = 0; k <= 8; ++k) s.push_back({Vec3{0, 50.0 * k, 0}, 10.0 + 5 * k});
    s.push_back({Vec3{40, 450, 0}, 120});  // the flare, centred 40 m right of the spine
    s.push_back({Vec3{-60, 500, 0}, 8});   // the top level: a sliver at the left
    const FunnelTop t = funnelTopOf(FunnelShape::fromSections(s));
    EXPECT_DOUBLE_EQ(t.centre.y, 500);
    EXPECT_GE(t.radius, 110) << "the flare's radius, not the sliver's 8 m";
    EXPECT_GT(t.centre.x, 0) << "over the flare (x 40), not the sliver (x -60): " << t.centre.x;
    const FunnelTop cone = funnelTopOf(straightFunnel(200, 20, 60));
    EXPECT_NEAR(cone.radius, 60, 1e-9);
    EXPECT_NEAR(cone.centre.x, 0, 1e-9);
    EXPECT_NEAR(cone.centre.y, 200, 1e-9);
}

// The 3-D detail is advected, not re-seeded: the density a frame later at p is the density now at
// the point p came from, p turned back about the spine by the wind's own angular speed there
// (windVelocity's tangential part over r, what the cache's `vel` holds) and lowered by the
// texture's rise. The same points unmoved correlate far less, and the detail is really there.
TEST(Density, DetailIsAdvectedByTheVortexNotReseeded) {
    const FunnelShape shape = straightFunnel(200, 30, 60);
    const WindModel w;
    DensityParams p;
    p.skirt.enabled = false;
    const double t = 2.0, dt = 1.0 / 24;
    const FunnelDensity now(p, w, shape, t, 1.0), next(p, w, shape, t + dt, 1.0);
    DensityParams flat = p;
    flat.detail.enabled = false;
    const FunnelDensity plain(flat, w, shape, t + dt, 1.0);
    std::vector<double> a, b, c, d;
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> uy(40, 160), ut(0, 2 * kPi), uf(0.8, 1.1);
    for (int i = 0; i < 4000; ++i) {
        const double y = uy(rng), th = ut(rng), r = uf(rng) * shape.radiusAt(y);
        const Vec3 q{r * std::cos(th), y, -r * std::sin(th)};
        const float dn = next.density(q);
        if (dn == 0) continue;
        // Where q was a frame earlier: turned back by the wind's angular speed at q, lowered by the rise.
        const Vec3 v = windVelocity(w, shape, q);
        const double omega = (q.x * v.z - q.z * v.x) / (r * r);  // about +Y, x toward z
        const double back = -omega * dt, cb = std::cos(back), sb = std::sin(back);
        const Vec3 from{cb * q.x - sb * q.z, y - p.riseMetersPerSecond * dt, sb * q.x + cb * q.z};
        a.push_back(dn);
        b.push_back(now.density(from));
        c.push_back(now.density(q));
        d.push_back(plain.density(q));
    }
    const auto corr = [](const std::vector<double>& x, const std::vector<double>& y) {
        double mx = 0, my = 0;
        for (size_t i = 0; i < x.size(); ++i) mx += x[i] / x.size(), my += y[i] / y.size();
        double sxy = 0, sxx = 0, syy = 0;
        for (size_t i = 0; i < x.size(); ++i) {
            sxy += (x[i] - mx) * (y[i] - my);
            sxx += (x[i] - mx) * (x[i] - mx);
            syy += (y[i] - my) * (y[i] - my);
        }
        return sxy / std::sqrt(sxx * syy);
    };
    ASSERT_GT(a.size(), 1000u);
    const double moved = corr(a, b), still = corr(a, c), without = corr(a, d);
    EXPECT_GT(moved, 0.97) << "frame f+1 is frame f moved by the vortex";
    EXPECT_LT(still, moved - 0.1) << "the texture moves between frames: " << still;
    EXPECT_LT(without, 0.9) << "the detail changes the density: " << without;
}

namespace {

/// The deck's optical depth (its density, unit extinction) along the segment from `a` to `b`.
double deckDepth(const CloudDeck& deck, const Vec3& a, const Vec3& b) {
    constexpr int kSteps = 4000;
    const Vec3 d = b - a;
    const double len = std::sqrt(dot(d, d));
    double tau = 0;
    for (int i = 0; i < kSteps; ++i) tau += deck.density(a + d * ((i + 0.5) / kSteps)) * len / kSteps;
    return tau;
}

}  // namespace

TEST(CloudDeck, TheLoweringInFrontOfTheTopHidesWhatIsAboveTheFitsTopRowAndNothingBelow) {
    // A 200 m top circle 400 m up, seen from 2 m up 2 km away on +Z: its near rim reaches 40 m above
    // the plane the fit's top row is seen along (the dome a funnel kept up to that row shows from
    // below). The lowering hangs in front of it down to that plane: the rays to the rim and to the
    // top's front above the plane meet it, those under the plane meet no deck at all.
    const Vec3 top{0, 400, 0}, eye{0, 2, 2000};
    const double radius = 200;
    const DeckParams params;
    // (The deck anchored where the funnel's density ends, its top fade above the fitted top.)
    const Vec3 anchor = top * 1.04;
    const CloudDeck deck(params, anchor, radius, 0.04, 1, 0, 0, TopView{top, radius, eye});
    const CloudDeck without(params, anchor, radius, 0.04, 1, 0, 0);
    const double slope = (top.y - eye.y) / (eye.z - top.z);
    for (const double x : {-150.0, -60.0, 0.0, 60.0, 150.0}) {
        const double zRim = std::sqrt(radius * radius - x * x);
        const Vec3 rim{x, top.y, zRim};
        // The rim itself and the front 15 m under it: above the plane by more than the deck's voxel.
        for (const Vec3& p : {rim, rim - Vec3{0, 15, 0}}) {
            if (p.y - (top.y - slope * p.z) < 2 * params.voxelSizeMeters) continue;
            EXPECT_GT(deckDepth(deck, eye, p), 5.0) << "x " << x << ", y " << p.y << ": seen above the top row";
        }
        // Points on the top's depth plane a pixel (5 m) and more below the row: the funnel there shows.
        for (const double below : {5.0, 20.0, 60.0})
            EXPECT_LT(deckDepth(deck, eye, Vec3{x, top.y - below, 0}), 1e-6) << "x " << x << ", " << below << " m under the row";
    }
    // Away from the view (behind the top, beside it) the deck is the one without the lowering.
    for (const Vec3& p : {Vec3{0, 380, -400}, Vec3{900, 380, 300}, Vec3{-900, 430, 0}})
        EXPECT_EQ(deck.density(p), without.density(p));
}
