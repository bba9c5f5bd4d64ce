#pragma once
/// \file debris.h
/// Debris particles carried by the tornado's wind: released on the ground around the funnel's
/// foot, pulled toward the air velocity plus a turbulent gust with a drag time constant, pulled
/// down by gravity, bounced off the ground, slowed there by sliding friction, and tumbled. The
/// corner flow's gusts knock them up into the updraft, which lofts them; the swirl flings them
/// out. A pure function of (options, seed, the wind of each frame), so positions are repeatable
/// per frame.

#include <functional>
#include <vector>

#include "tornado/render/geometry.h"
#include "tornado/render/render_options.h"

namespace tornado::render {

/// Air velocity (m/s) at a world point (m).
using WindFunction = std::function<Vec3f(const Vec3f&)>;

/// One particle's state.
struct DebrisParticle {
    int mesh = 0;              ///< index into the mesh list
    Vec3f position, velocity;  ///< m, m/s
    Vec3f spinAxis{0, 1, 0};
    float angle = 0;           ///< radians about spinAxis
    float spinRate = 0;        ///< rad/s at rest; tumbling speeds up with the relative wind
    float scale = 1;           ///< longest side in metres
    float birthSeconds = 0;    ///< released at this time after the start frame
    Vec3f gust;                ///< turbulent air velocity it currently feels, m/s
    float dragSeconds = 0.3f;  ///< its aerodynamic response time
};

/// Where debris starts: on the ground around the funnel's foot.
struct DebrisSpawn {
    Vec3f contact;       ///< centre of the foot, on the ground (m)
    float radius = 20;   ///< particles start within this distance of it (m)
};
/// The spawn of a density field: the centre of the occupied bricks in its lowest `layerMeters`
/// (the foot, dust skirt included) and 1.5 times their half-width; `radiusMeters` > 0 overrides
/// the radius. An empty field spawns around the origin.
DebrisSpawn debrisSpawn(const class VolumeGrid& density, double radiusMeters, float groundY = 0,
                        float layerMeters = 10);

/// The particle system of a sequence.
class DebrisSystem {
public:
    /// Seeds `options.count` particles around `groundContact` (m) within `spawnRadius` (m),
    /// choosing among `meshCount` meshes. Time 0 is frame `startFrame`.
    DebrisSystem(const DebrisOptions& options, uint64_t seed, const Vec3f& groundContact,
                 float spawnRadius, int meshCount, int startFrame, float groundY = 0);

    /// Advances one frame (1/fps seconds, in `substeps` steps) through `wind`.
    void advanceFrame(const WindFunction& wind);
    /// The frame the current state belongs to.
    int frame() const { return frame_; }
    /// Seconds since the start frame.
    float timeSeconds() const { return time_; }
    const std::vector<DebrisParticle>& particles() const { return particles_; }
    /// Whether particle i has been released.
    bool released(size_t i) const { return particles_[i].birthSeconds <= time_; }
    /// World transform of particle i (rotation, uniform scale, translation).
    Xform xform(size_t i) const;

private:
    void step(DebrisParticle& p, size_t index, const WindFunction& wind, float dt) const;
    DebrisOptions options_;
    std::vector<DebrisParticle> particles_;
    int frame_;
    float time_ = 0, groundY_;
    uint64_t seed_ = 0;
    uint64_t steps_ = 0;  // substeps taken: the gusts' random numbers are a function of it
};

/// A fallback wind for caches without a `vel` grid: a Rankine vortex (counter-clockwise seen
/// from above) about the vertical axis through (cx, cz), core radius `coreMeters`, peak speed
/// `peakSpeed` (m/s), inflow of 30% of the swirl and an updraft of `updraft` m/s inside twice
/// the core radius up to `topY` metres.
Vec3f rankineWind(const Vec3f& p, float cx, float cz, float coreMeters, float peakSpeed, float updraft,
                  float topY);

}  // namespace tornado::render
