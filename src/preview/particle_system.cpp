#include "tornado/preview/particle_system.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "tornado/fields/noise.h"
#include "tornado/shape/funnel_shape.h"

namespace tornado::preview {
namespace {

constexpr double kTwoPi = 6.283185307179586;

// Random-number dimensions of a particle generation.
enum Dim : uint64_t { kU = 1, kV, kJitter, kSprite, kRotation, kSpin, kWobblePhase, kWobbleRate };

}  // namespace

float hashUniform(uint64_t seed, uint64_t a, uint64_t b, uint64_t c) {
    const uint64_t h = hashMix(hashMix(hashMix(hashMix(seed ^ 0x51ed270b27a1e9d3ULL) + a) + b) + c);
    return float(h >> 40) * (1.f / 16777216.f);
}

ParticleSystem::ParticleSystem(const ParticleOptions& options, const WindModel& wind, int spriteCount,
                               const FunnelShape& shape, double timeSeconds)
    : options_(options), wind_(wind), spriteCount_(std::max(1, spriteCount)), time_(timeSeconds) {
    size_t total = 0;
    for (const ParticleLayer& l : options_.layers) total += size_t(l.count);
    particles_.resize(total);
    size_t id = 0;
    for (size_t k = 0; k < options_.layers.size(); ++k)
        for (int j = 0; j < options_.layers[k].count; ++j, ++id) {
            Particle& p = particles_[id];
            const uint64_t s = options_.seed;
            p.layer = int(k);
            p.u = hashUniform(s, id, 0, kU);
            p.v = float(kTwoPi * hashUniform(s, id, 0, kV));
            p.jitter = 2.f * hashUniform(s, id, 0, kJitter) - 1.f;
            // Created already swirling: the spin-up belongs to respawned particles only.
            const Placement q = place(p, shape);
            p.omega = float(swirlOmega(q.radius, q.rf));
        }
}

double ParticleSystem::swirlOmega(double r, double rf) const {
    const double R = wind_.coreRadiusScale * std::fmax(rf, 1e-3);
    return options_.swirlScale * angularSpeed(wind_, r, R);
}

double ParticleSystem::layerHeight(const ParticleLayer& layer, const FunnelShape& shape) const {
    const double H = std::fmax(shape.topY() - shape.bottomY(), 1e-6);
    return layer.kind == LayerKind::Skirt ? H * layer.skirtHeightFraction : H;
}

ParticleSystem::Placement ParticleSystem::place(const Particle& p, const FunnelShape& shape) const {
    const ParticleLayer& layer = options_.layers[size_t(p.layer)];
    Placement q;
    q.y = shape.bottomY() + double(p.u) * layerHeight(layer, shape);
    q.centre = shape.centreAt(q.y);
    q.rf = shape.radiusAt(q.y);
    if (layer.kind == LayerKind::Skirt) {
        q.surface = layer.skirtRadiusScale * shape.radiusAt(shape.bottomY()) * (1.0 - 0.4 * double(p.u));
        q.weight = (1.0 - double(p.u)) * (1.0 - double(p.u));
    } else {
        q.surface = q.rf * (1.0 + layer.offsetRadii);
    }
    // Jitter in units of the funnel radius (of the skirt's radius for the skirt).
    const double unit = layer.kind == LayerKind::Skirt ? q.surface : q.rf;
    q.radius = std::fmax(0.0, q.surface + double(p.jitter) * options_.radialJitterRadii * unit);
    return q;
}

void ParticleSystem::respawn(Particle& p, uint32_t index) const {
    ++p.generation;
    // Keep the overshoot so the height distribution stays uniform.
    p.u = float(std::fmod(double(p.u), 1.0));
    const uint64_t s = options_.seed;
    p.v = float(kTwoPi * hashUniform(s, index, p.generation, kV));
    p.jitter = 2.f * hashUniform(s, index, p.generation, kJitter) - 1.f;
    p.omega = 0.f;
}

void ParticleSystem::advance(const FunnelShape& shape, double dt) {
    // Exact relaxation of omega toward the target over dt (first-order drag along v).
    const double relax = 1.0 - std::exp(-dt / options_.spinUpSeconds);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, particles_.size(), 1024), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i < r.end(); ++i) {
            Particle& p = particles_[i];
            const Placement q = place(p, shape);
            const double target = swirlOmega(q.radius, q.rf);
            p.omega = float(p.omega + (target - p.omega) * relax);
            p.v = float(p.v + p.omega * dt);
            p.u = float(p.u + options_.riseMetersPerSecond * dt / layerHeight(options_.layers[size_t(p.layer)], shape));
            if (p.u >= 1.f) respawn(p, uint32_t(i));
        }
    });
    time_ += dt;
}

std::vector<ParticleInstance> ParticleSystem::instances(const FunnelShape& shape) const {
    std::vector<ParticleInstance> out(particles_.size());
    const uint64_t s = options_.seed;
    tbb::parallel_for(tbb::blocked_range<size_t>(0, particles_.size(), 1024), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i < r.end(); ++i) {
            const Particle& p = particles_[i];
            const ParticleLayer& layer = options_.layers[size_t(p.layer)];
            const Placement at = place(p, shape);
            // v = 0 points along +Z; increasing v turns +Z toward +X (counter-clockwise from above).
            const Vec3 n{std::sin(double(p.v)), 0, std::cos(double(p.v))};
            ParticleInstance& q = out[i];
            q.position = Vec3{at.centre.x, at.y, at.centre.z} + n * at.radius;
            q.normal = n;
            q.id = uint32_t(i);
            const uint32_t g = p.generation;
            q.sprite = std::min(spriteCount_ - 1, int(hashUniform(s, i, g, kSprite) * float(spriteCount_)));
            // Size and orientation vary over time so the few sprites do not repeat visibly.
            const double phase = kTwoPi * hashUniform(s, i, g, kWobblePhase);
            const double rate = 0.2 + 0.4 * hashUniform(s, i, g, kWobbleRate);
            const double wobble = 1.0 + options_.scaleWobble * std::sin(phase + kTwoPi * rate * time_);
            q.diameterMeters = float(std::fmax(options_.minSpriteMeters, layer.sizeRadii * at.surface) * wobble);
            const double spin = options_.spinRadiansPerSecond * (2.0 * hashUniform(s, i, g, kSpin) - 1.0);
            q.rotation = float(kTwoPi * hashUniform(s, i, g, kRotation) + spin * time_);
            // Fade in at the base and out at the top so respawns do not pop.
            const double fadeIn = std::fmin(1.0, p.u / 0.03), fadeOut = std::fmin(1.0, (1.0 - p.u) / 0.1);
            q.opacity = float(layer.opacity * at.weight * fadeIn * fadeOut);
        }
    });
    return out;
}

}  // namespace tornado::preview
