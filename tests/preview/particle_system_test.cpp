// Particles on the funnel's layers: on the surface while it deforms, swirl sense, repeatability.
#include <gtest/gtest.h>

#include <cmath>

#include "../shape/synthetic_fit.h"
#include "tornado/preview/particle_system.h"
#include "tornado/shape/shape_export.h"

namespace tornado::preview {
namespace {

std::vector<FunnelShape> shapesOf(const FitSequence& seq) {
    std::vector<FunnelShape> s;
    for (const FitFrame& f : seq.frames) s.push_back(shapeForFrame(seq, ShapeOptions{}, f.frame));
    return s;
}

ParticleOptions smallOptions() {
    ParticleOptions o;
    o.layers[0].count = 600;
    o.layers[1].count = 300;
    o.layers[2].count = 200;  // the dust skirt
    o.riseMetersPerSecond = 40;  // fast enough that some particles respawn within the test
    return o;
}

TEST(ParticleSystem, StaysOnItsLayerSurfaceWhileTheFunnelDeforms) {
    const FitSequence seq = testing::syntheticFit(48);
    const std::vector<FunnelShape> shapes = shapesOf(seq);
    const ParticleOptions o = smallOptions();
    ParticleSystem ps(o, WindModel{}, 8, shapes[0], 1 / 24.0);
    double worst = 0;
    for (size_t f = 0; f < shapes.size(); ++f) {
        if (f > 0) ps.advance(shapes[f], 1 / 24.0);
        const std::vector<ParticleInstance> inst = ps.instances(shapes[f]);
        ASSERT_EQ(inst.size(), 1100u);
        const FunnelShape& s = shapes[f];
        for (size_t i = 0; i < inst.size(); ++i) {
            const Vec3& p = inst[i].position;
            const ParticleLayer& layer = o.layers[size_t(ps.particles()[i].layer)];
            ASSERT_GE(p.y, s.bottomY() - 1e-9);
            ASSERT_LE(p.y, s.topY() + 1e-9);
            const Vec3 c = s.centreAt(p.y);
            double surface = s.radiusAt(p.y) * (1 + layer.offsetRadii), unit = s.radiusAt(p.y);
            if (layer.kind == LayerKind::Skirt) {
                // The skirt's squat cone: radius 1.8 rf(0) (1 - 0.4 t) over the lowest 10 %.
                const double h = (s.topY() - s.bottomY()) * layer.skirtHeightFraction;
                const double t = (p.y - s.bottomY()) / h;
                ASSERT_LE(t, 1 + 1e-9);
                surface = unit = layer.skirtRadiusScale * s.radiusAt(s.bottomY()) * (1 - 0.4 * t);
            }
            const double dist = std::fabs(std::hypot(p.x - c.x, p.z - c.z) - surface);
            worst = std::fmax(worst, dist / unit);
        }
    }
    // Only the radial jitter (3 % of the radius) separates a particle from its layer's surface.
    EXPECT_LE(worst, o.radialJitterRadii + 1e-5);
    EXPECT_LE(worst, 0.05);
}

/// Mean of (r x dr).y over particles that did not respawn between two frames: > 0 is
/// counter-clockwise seen from above (+Y up).
double meanAngularMomentum(SwirlDirection dir) {
    const FitSequence seq = testing::syntheticFit(3);
    const std::vector<FunnelShape> shapes = shapesOf(seq);
    WindModel wind;
    wind.direction = dir;
    ParticleSystem ps(smallOptions(), wind, 8, shapes[0], 1 / 24.0);
    const std::vector<ParticleInstance> a = ps.instances(shapes[0]);
    const std::vector<Particle> before = ps.particles();
    ps.advance(shapes[1], 1 / 24.0);
    const std::vector<ParticleInstance> b = ps.instances(shapes[1]);
    double sum = 0;
    int n = 0, positive = 0;
    for (size_t i = 0; i < a.size(); ++i) {
        if (ps.particles()[i].generation != before[i].generation) continue;
        const Vec3 ca = shapes[0].centreAt(a[i].position.y), cb = shapes[1].centreAt(b[i].position.y);
        const Vec3 r = a[i].position - ca, dr = (b[i].position - cb) - r;
        const double l = cross(r, dr).y;
        sum += l;
        positive += l > 0;
        ++n;
    }
    EXPECT_GT(n, 900);
    // Every particle turns the same way (not just on average).
    EXPECT_TRUE(positive == 0 || positive == n) << positive << " of " << n;
    return sum / n;
}

TEST(ParticleSystem, SwirlIsCounterClockwiseFromAboveByDefault) {
    EXPECT_GT(meanAngularMomentum(SwirlDirection::CounterClockwise), 0);
}

TEST(ParticleSystem, SwirlFollowsTheClockwiseSetting) {
    EXPECT_LT(meanAngularMomentum(SwirlDirection::Clockwise), 0);
}

TEST(ParticleSystem, RespawnsAtTheBaseAndAcceleratesAlongV) {
    const FitSequence seq = testing::syntheticFit(2);
    const std::vector<FunnelShape> shapes = shapesOf(seq);
    ParticleOptions o = smallOptions();
    o.riseMetersPerSecond = 4000;  // every particle passes the top within a second
    ParticleSystem ps(o, WindModel{}, 8, shapes[0], 0);
    ps.advance(shapes[1], 0.05);
    int respawned = 0;
    for (const Particle& p : ps.particles())
        if (p.generation > 0) {
            ++respawned;
            EXPECT_LT(p.u, 1.f);
            EXPECT_EQ(p.omega, 0.f);  // starts at rest along v, then spins up
        }
    EXPECT_GT(respawned, 0);
    ParticleOptions slow = smallOptions();
    slow.riseMetersPerSecond = 0;
    ParticleSystem spin(slow, WindModel{}, 8, shapes[0], 0);
    spin.advance(shapes[1], 0.01);
    for (const Particle& p : spin.particles()) EXPECT_GT(p.omega, 0.f);
}

TEST(ParticleSystem, SameSeedSameState) {
    const FitSequence seq = testing::syntheticFit(10);
    const std::vector<FunnelShape> shapes = shapesOf(seq);
    ParticleOptions o = smallOptions();
    ParticleSystem a(o, WindModel{}, 8, shapes[0], 0), b(o, WindModel{}, 8, shapes[0], 0);
    o.seed = 2;
    ParticleSystem c(o, WindModel{}, 8, shapes[0], 0);
    for (size_t f = 1; f < shapes.size(); ++f) {
        a.advance(shapes[f], 1 / 24.0);
        b.advance(shapes[f], 1 / 24.0);
        c.advance(shapes[f], 1 / 24.0);
    }
    bool differs = false;
    for (size_t i = 0; i < a.particles().size(); ++i) {
        EXPECT_EQ(a.particles()[i].u, b.particles()[i].u);
        EXPECT_EQ(a.particles()[i].v, b.particles()[i].v);
        differs = differs || a.particles()[i].v != c.particles()[i].v;
    }
    EXPECT_TRUE(differs);
}

}  // namespace
}  // namespace tornado::preview
