#pragma once
/// \file particle_system.h
/// Particles on the funnel's surface layers (the paper's multi-layer structure). Each particle
/// lives in surface coordinates of its layer: u = normalised height in [0, 1) from the funnel
/// bottom to its top (to the skirt's top for the skirt layer), v = angle around the spine (radians; v grows counter-clockwise seen from
/// above, +Y up, i.e. from +Z toward +X). Its world position is recomputed from the frame's
/// shape, so it stays on the layer's surface however the funnel deforms.
///
/// Motion per step dt: omega relaxes toward the swirl's angular speed (the wind model's
/// angularSpeed at the particle's radius, times swirlScale, signed by the swirl direction) with
/// time constant spinUpSeconds (acceleration along v); v += omega dt; u rises at
/// riseMetersPerSecond / the layer's height. A particle passing the top respawns at the base with a new
/// angle, sprite and omega = 0. Particles are created uniformly in (u, v), already swirling.
/// Every random number is a pure function of (seed, particle, generation): the state at a frame
/// depends only on the seed and the shapes from the first frame, never on thread count.

#include <cstdint>
#include <vector>

#include "tornado/core/vec.h"
#include "tornado/preview/preview_options.h"

namespace tornado::preview {

/// One particle's state.
struct Particle {
    int layer = 0;
    float u = 0;              ///< normalised height in [0, 1)
    float v = 0;              ///< angle (radians), unwrapped
    float omega = 0;          ///< angular speed (rad/s, + = counter-clockwise from above)
    float jitter = 0;         ///< radial offset in [-1, 1] (times radialJitterRadii rf)
    uint32_t generation = 0;  ///< respawn count
};

/// Where a particle is drawn this frame.
struct ParticleInstance {
    Vec3 position;            ///< world metres
    Vec3 normal;              ///< outward horizontal unit normal of the layer surface
    float diameterMeters = 0;
    float rotation = 0;       ///< sprite rotation in the image plane (radians)
    float opacity = 1;        ///< peak opacity of its sprite
    int sprite = 0;           ///< atlas index
    uint32_t id = 0;          ///< particle index (ties in depth sort)
};

/// The particle system of a sequence.
class ParticleSystem {
public:
    /// Creates the particles on `shape` (the first frame's) at time `timeSeconds`.
    /// Options must be valid (PreviewOptions::check).
    ParticleSystem(const ParticleOptions& options, const WindModel& wind, int spriteCount,
                   const FunnelShape& shape, double timeSeconds);

    /// Advances by `dtSeconds` (>= 0) in the swirl of `shape` (the new frame's), TBB over particles.
    void advance(const FunnelShape& shape, double dtSeconds);
    /// World instances of every particle on `shape` (the current frame's).
    std::vector<ParticleInstance> instances(const FunnelShape& shape) const;

    const std::vector<Particle>& particles() const { return particles_; }
    double timeSeconds() const { return time_; }
    /// Target angular speed (rad/s, signed) at radius r (m) for a funnel radius rf (m).
    double swirlOmega(double r, double rf) const;

    /// Where a particle sits on its layer's surface in a frame's shape.
    struct Placement {
        double y = 0;        ///< height (m)
        Vec3 centre;         ///< spine centre at y (m)
        double rf = 0;       ///< funnel radius at y (m)
        double surface = 0;  ///< the layer surface's radius at y (m), without jitter
        double radius = 0;   ///< the particle's radius (surface + jitter) (m)
        double weight = 1;   ///< opacity weight of the layer at y (skirt fade)
    };
    /// Placement of `p` on `shape`.
    Placement place(const Particle& p, const FunnelShape& shape) const;
    /// Height (m) a layer's u runs over: the funnel height, or the skirt's.
    double layerHeight(const ParticleLayer& layer, const FunnelShape& shape) const;

private:
    void respawn(Particle& p, uint32_t index) const;
    ParticleOptions options_;
    WindModel wind_;
    int spriteCount_ = 1;
    double time_ = 0;
    std::vector<Particle> particles_;
};

/// A uniform float in [0, 1) from (seed, a, b, c): the preview's counter-based random numbers.
float hashUniform(uint64_t seed, uint64_t a, uint64_t b, uint64_t c);

}  // namespace tornado::preview
