// The dust and debris cloud at the funnel's foot (fields/dust_cloud.h).
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "tornado/fields/dust_cloud.h"

using namespace tornado;

namespace {

constexpr double kFootRadius = 20, kFunnelHeight = 400;
const Vec3 kFoot{10, 0, -5};

DustCloud cloudAt(double t, const DustCloudParams& p = {}) { return DustCloud(p, kFoot, kFootRadius, kFunnelHeight, 1, t); }

/// The mean density over a circle of radius r round the axis at height h.
double ringMean(const DustCloud& c, double r, double h) {
    double sum = 0;
    constexpr int n = 128;
    for (int i = 0; i < n; ++i) {
        const double a = 2 * M_PI * i / n;
        sum += c.density(Vec3{kFoot.x + r * std::cos(a), h, kFoot.z + r * std::sin(a)});
    }
    return sum / n;
}

}  // namespace

// Dense on the ground round the foot, none below the ground, above its height or beyond its
// reach; thinning as it rises; widening as it rises (flung outwards).
TEST(DustCloud, StandsOnTheGroundRoundTheFootAndWidensAsItRises) {
    DustCloudParams p;
    p.radiusScale = 2.5;  // a ring well outside the foot's radius
    const DustCloud c = cloudAt(2, p);
    const double R0 = p.radiusScale * kFootRadius, H = p.heightFraction * kFunnelHeight;
    EXPECT_NEAR(c.groundRadius(), R0, 1e-9);
    EXPECT_NEAR(c.height(), H, 1e-9);
    const double low = ringMean(c, 0.6 * R0, 0.1 * H);
    EXPECT_GT(low, 0.25 * p.density) << "the ring round the foot, near the ground";
    EXPECT_GT(ringMean(c, 0.3 * kFootRadius, 0.1 * H), 0.05 * p.density) << "inside the foot: its floor";
    EXPECT_LT(ringMean(c, 0.3 * kFootRadius, 0.1 * H), low) << "thinner inside the foot than in the ring";
    EXPECT_EQ(ringMean(c, 0.6 * R0, -0.5), 0.0) << "nothing below the ground";
    EXPECT_EQ(ringMean(c, 0.6 * R0, 1.01 * H), 0.0) << "nothing above its height";
    EXPECT_EQ(ringMean(c, 3 * p.spread * R0, 0.1 * H), 0.0) << "nothing beyond its reach";
    EXPECT_LT(ringMean(c, 0.6 * R0, 0.8 * H), 0.5 * low) << "it thins as it rises";
    // At 1.15 R0 it is mostly outside the ring near the ground, inside it higher up.
    const double nearGround = ringMean(c, 1.15 * R0, 0.08 * H) / ringMean(c, 0.5 * R0, 0.08 * H);
    const double higher = ringMean(c, 1.15 * R0, 0.5 * H) / ringMean(c, 0.5 * R0, 0.5 * H);
    EXPECT_GT(higher, nearGround + 0.2) << "flung outwards: wider at half its height than at the ground";
}

// Frame f+1's lumps are frame f's carried by the flow (swirl, rise, outflow), not re-seeded.
TEST(DustCloud, TheLumpsAreAdvectedByTheFlowFromFrameToFrame) {
    const double t = 3, dt = 1.0 / 24;
    const DustCloud a = cloudAt(t), b = cloudAt(t + dt);
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(-60, 60), h(0, 40);
    int moved = 0;
    for (int i = 0; i < 400; ++i) {
        const Vec3 p{kFoot.x + u(rng), h(rng), kFoot.z + u(rng)};
        EXPECT_NEAR(b.lumpsAt(p), a.lumpsAt(b.advectedBack(p, dt)), 2e-4) << "at " << p.x << "," << p.y << "," << p.z;
        moved += std::fabs(b.lumpsAt(p) - a.lumpsAt(p)) > 1e-3;
    }
    EXPECT_GT(moved, 300) << "the pattern moves between frames";
    // Over a second it has swirled with the wind (counter-clockwise from above: the wind's tangent
    // y x r turns +x toward -z), so the point a lump came from lies toward +z of where it is.
    const Vec3 p{kFoot.x + 40, 10, kFoot.z};
    const Vec3 q = b.advectedBack(p, 1.0);
    EXPECT_GT(q.z, kFoot.z) << "it swirls with the vortex";
    EXPECT_LT(q.y, p.y) << "it rises";
}

// maxDensity is an upper bound of the density over any box, and 0 where the cloud cannot reach.
TEST(DustCloud, TheMaximumOverABoxIsConservative) {
    const DustCloud c = cloudAt(1.5);
    std::mt19937 rng(3);
    std::uniform_real_distribution<double> u(-120, 120), h(-10, 60), s(1, 30);
    int culled = 0;
    for (int i = 0; i < 300; ++i) {
        BBox3 box;
        const Vec3 lo{kFoot.x + u(rng), h(rng), kFoot.z + u(rng)};
        box.expand(lo);
        box.expand(lo + Vec3{s(rng), s(rng), s(rng)});
        const float bound = c.maxDensity(box);
        culled += bound == 0;
        float seen = 0;
        for (int k = 0; k < 200; ++k) {
            std::uniform_real_distribution<double> fx(box.min.x, box.max.x), fy(box.min.y, box.max.y),
                fz(box.min.z, box.max.z);
            seen = std::max(seen, c.density(Vec3{fx(rng), fy(rng), fz(rng)}));
        }
        EXPECT_LE(seen, bound) << "box " << i;
    }
    EXPECT_GT(culled, 20) << "boxes out of its reach are culled";
}
