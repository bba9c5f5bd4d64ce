#include "tornado/render/debris.h"

#include <cmath>

namespace tornado::render {

DebrisSystem::DebrisSystem(const DebrisOptions& o, uint64_t seed, const Vec3f& contact, float radius,
                           int meshCount, int startFrame, float groundY)
    : options_(o), frame_(startFrame), groundY_(groundY) {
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
        particles_.push_back(p);
    }
}

void DebrisSystem::step(DebrisParticle& p, const WindFunction& wind, float dt) const {
    const Vec3f air = wind(p.position);
    const Vec3f rel = air - p.velocity;
    // Drag toward the air velocity (response time tau) plus gravity; semi-implicit Euler.
    const float tau = float(options_.dragSeconds);
    p.velocity += rel * (dt / tau) + Vec3f{0, -9.81f, 0} * dt;
    p.position += p.velocity * dt;
    p.angle += (p.spinRate + 0.15f * length(rel)) * dt;
    const float floor = groundY_ + 0.1f * p.scale;
    if (p.position.y < floor) {
        // Ground collision: inelastic bounce and sliding friction.
        p.position.y = floor;
        if (p.velocity.y < 0) p.velocity.y = -0.2f * p.velocity.y;
        p.velocity.x *= 0.85f;
        p.velocity.z *= 0.85f;
    }
}

void DebrisSystem::advanceFrame(const WindFunction& wind) {
    const float dt = float(1.0 / options_.fps) / float(options_.substeps);
    for (int s = 0; s < options_.substeps; ++s) {
        for (DebrisParticle& p : particles_) {
            if (p.birthSeconds > time_) continue;
            step(p, wind, dt);
        }
        time_ += dt;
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
