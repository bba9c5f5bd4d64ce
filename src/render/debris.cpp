#include "tornado/render/debris.h"

#include <cmath>

#include "tornado/render/volume_grid.h"

namespace tornado::render {

DebrisSystem::DebrisSystem(const DebrisOptions& o, uint64_t seed, const Vec3f& contact, float radius,
                           int meshCount, int startFrame, float groundY)
    : options_(o), frame_(startFrame), groundY_(groundY), seed_(seed) {
    for (int i = 0; i < o.count; ++i) {
        // Each particle's draws come from its own counter stream (seed, particle, dimension).
        PixelRng rng(seed ^ 0xd3b71eULL, 0, uint64_t(i), 0);
        DebrisParticle p;
        p.mesh = meshCount > 0 ? int(rng.next() * float(meshCount)) % meshCount : 0;
        const float r = radius * std::sqrt(rng.next()), a = 2.f * kPi * rng.next();
        p.scale = float(o.sizeMeters) * (0.5f + 0.7f * rng.next());
        p.position = {contact.x + r * std::cos(a), groundY + 0.3f * p.scale, contact.z + r * std::sin(a)};
        p.spinAxis = normalize(Vec3f{rng.next() - 0.5f, rng.next() - 0.5f, rng.next() - 0.5f} + Vec3f{1e-3f, 0, 0});
        p.angle = 2.f * kPi * rng.next();
        p.spinRate = 1.f + 3.f * rng.next();
        p.birthSeconds = float(o.emitSeconds) * rng.next();
        // Response time: larger pieces settle faster (terminal speed ~ sqrt(size) at a given
        // material density), times a log-normal spread of materials (Box-Muller normal).
        const float u1 = std::fmax(rng.next(), 1e-7f), u2 = rng.next();
        const float normal = std::sqrt(-2.f * std::log(u1)) * std::cos(2.f * kPi * u2);
        p.dragSeconds = float(o.dragSeconds) * std::sqrt(p.scale / float(o.sizeMeters)) *
                        std::exp(float(o.dragSpread) * normal);
        particles_.push_back(p);
    }
}

void DebrisSystem::step(DebrisParticle& p, size_t index, const WindFunction& wind, float dt) const {
    const Vec3f air = wind(p.position);
    // Gust: Ornstein-Uhlenbeck, exact update over dt, stationary standard deviation sigma per
    // component; its normal draws are a pure function of (seed, substep, particle).
    if (options_.turbulence > 0) {
        const float T = float(options_.gustSeconds), sigma = float(options_.turbulence) * length(air);
        const float a = std::exp(-dt / T), b = sigma * std::sqrt(1.f - a * a);
        PixelRng rng(seed_ ^ 0x67757374ULL, int(steps_ & 0x7fffffff), uint64_t(index), uint32_t(steps_ >> 31));
        float n[4];
        for (int k = 0; k < 4; k += 2) {  // Box-Muller
            const float u1 = std::fmax(rng.next(), 1e-7f), u2 = rng.next();
            const float m = std::sqrt(-2.f * std::log(u1));
            n[k] = m * std::cos(2.f * kPi * u2);
            n[k + 1] = m * std::sin(2.f * kPi * u2);
        }
        p.gust = p.gust * a + Vec3f{n[0], n[1], n[2]} * b;
    }
    const Vec3f rel = air + p.gust - p.velocity;
    // Drag toward the air velocity (response time tau) plus gravity; semi-implicit Euler.
    const float tau = p.dragSeconds;
    p.velocity += rel * (dt / tau) + Vec3f{0, -9.81f, 0} * dt;
    p.position += p.velocity * dt;
    p.angle += (p.spinRate + 0.15f * length(rel)) * dt;
    const float floor = groundY_ + 0.1f * p.scale;
    if (p.position.y < floor) {
        // Ground collision: inelastic bounce, then Coulomb friction: the sliding speed drops by
        // mu g dt (the particle stops rather than reverses).
        p.position.y = floor;
        if (p.velocity.y < 0) p.velocity.y = -0.2f * p.velocity.y;
        const float slide = std::sqrt(p.velocity.x * p.velocity.x + p.velocity.z * p.velocity.z);
        const float keep = slide > 0 ? std::fmax(0.f, 1.f - float(options_.friction) * 9.81f * dt / slide) : 0.f;
        p.velocity.x *= keep;
        p.velocity.z *= keep;
    }
}

void DebrisSystem::advanceFrame(const WindFunction& wind) {
    const float dt = float(1.0 / options_.fps) / float(options_.substeps);
    for (int s = 0; s < options_.substeps; ++s) {
        for (size_t i = 0; i < particles_.size(); ++i) {
            if (particles_[i].birthSeconds > time_) continue;
            step(particles_[i], i, wind, dt);
        }
        time_ += dt;
        ++steps_;
    }
    ++frame_;
}

Xform DebrisSystem::xform(size_t i) const {
    const DebrisParticle& p = particles_[i];
    // Rodrigues' rotation about spinAxis, times the uniform scale.
    const Vec3f k = p.spinAxis;
    const float c = std::cos(p.angle), s = std::sin(p.angle), t = 1 - c;
    Xform x;
    x.columns[0] = Vec3f{t * k.x * k.x + c, t * k.x * k.y + s * k.z, t * k.x * k.z - s * k.y} * p.scale;
    x.columns[1] = Vec3f{t * k.x * k.y - s * k.z, t * k.y * k.y + c, t * k.y * k.z + s * k.x} * p.scale;
    x.columns[2] = Vec3f{t * k.x * k.z + s * k.y, t * k.y * k.z - s * k.x, t * k.z * k.z + c} * p.scale;
    x.translation = p.position;
    return x;
}

DebrisSpawn debrisSpawn(const VolumeGrid& density, double radiusMeters, float groundY, float layerMeters) {
    DebrisSpawn s;
    s.contact = {0, groundY, 0};
    const BBox3 foot = density.footprint(layerMeters);
    if (!foot.empty()) {
        s.contact = {float(0.5 * (foot.min.x + foot.max.x)), groundY, float(0.5 * (foot.min.z + foot.max.z))};
        s.radius = float(0.75 * std::fmax(foot.max.x - foot.min.x, foot.max.z - foot.min.z));
    }
    if (radiusMeters > 0) s.radius = float(radiusMeters);
    return s;
}

Vec3f rankineWind(const Vec3f& p, float cx, float cz, float core, float peak, float updraft, float topY) {
    const float dx = p.x - cx, dz = p.z - cz;
    const float r = std::sqrt(dx * dx + dz * dz);
    if (r < 1e-4f || p.y < 0) return {};
    const float vt = r < core ? peak * r / core : peak * core / r;
    // Counter-clockwise seen from +Y: the tangent of (dx, dz) is (dz, -dx) / r.
    const Vec3f tangent{dz / r, 0, -dx / r}, radial{dx / r, 0, dz / r};
    Vec3f v = tangent * vt - radial * (0.3f * vt);
    if (r < 2 * core && p.y < topY) v.y = updraft * (1 - r / (2 * core));
    return v;
}

}  // namespace tornado::render
