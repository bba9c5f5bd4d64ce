#pragma once
/// \file lit_blocks.h
/// The lit-block cache of the march: each density block's voxels with their light beside them.
/// Private to src/render/ (used by integrator.cpp).

#include <atomic>
#include <cstdint>
#include <memory>
#include <vector>

#include "simd.h"
#include "tornado/core/large_buffer.h"
#include "tornado/render/shadow_cache.h"
#include "tornado/render/volume_grid.h"

namespace tornado::render {

/// The density blocks with each voxel's light beside its density, so a march sample is one
/// trilinear fetch from one contiguous block (same slots and layout as VoxelBlocks) and needs no
/// exp for the light: per voxel {density, sun R, G, B} where sun is the transmittance toward the
/// sun of the deepest scattering octave, exp(-sigma_t tau_sun 2^-(octaves-1)) (the shallower
/// octaves are its squares), and with a sky a second record {sky R, G, B, 0}, the sky's ambient
/// light after the upward transmittance. Interpolating the transmittances rather than the optical
/// depths is closer to the converged render (RMS 0.0051 vs 0.0060 in the bench) and moves the
/// exps from every sample to every lit voxel: a sample of the default scene saves two of three.
/// Blocks are lit on first use by a camera ray: the far side of a dense funnel, which no ray
/// reaches before its transmittance runs out, is never lit (nor its pages touched). A block's
/// values depend only on the block, so who lights it does not matter.
class LitBlocks {
public:
    /// What a voxel's light depends on: the field, the transmittance caches toward the sun and up
    /// (the latter may be empty), the extinction, the deepest octave's optical-depth weight and
    /// the sky's average radiance (zero: no sky record).
    struct Lighting {
        const VolumeGrid* field = nullptr;
        const TransmittanceCache* sun = nullptr;
        const TransmittanceCache* up = nullptr;
        Vec3f sigmaT;
        float deepestOctaveWeight = 1;
        Vec3f skyAvg;
        /// The other volumes' caches, each with its extinction relative to this one's: their
        /// optical depth adds to the sun's; under them only `openSky` of the sky's light is not
        /// occluded by them.
        struct Other {
            const TransmittanceCache* cache;
            float relativeSigma;
        };
        std::vector<Other> otherSun, otherUp;
        float openSky = 1;
        /// The share of the sky's light that reaches a voxel whatever lies above it in this
        /// volume (a cloud deck's underside sees the horizon); 0 = all through the column above.
        float ownOpenSky = 0;
        /// The volume's colour (Cd): each voxel's tint of the light it scatters is its colour
        /// times colourScale (clamped to [0, kMaxTint]); null = untinted.
        const ColourVolume* colour = nullptr;
        float colourScale = 1;
        /// The colour is the radiance the volume shows where it is opaque (ColourVolume::isRadiance),
        /// not a tint of its light: the shader takes it in place of the sun's and the sky's.
        bool radiance = false;
    };
    static constexpr float kMaxTint = 1.5f;
    /// Ready for `blocks` (no voxel lit yet: pages fault in as slots are lit).
    void init(const VoxelBlocks& blocks, const Lighting& lighting);
    /// Lights slot `sl` unless it is lit already (waits while another thread lights it).
    void ensureLit(size_t sl) const;

    const VoxelBlocks* blocks = nullptr;
    int records = 1;  ///< Lits per voxel: 1, + 1 with a sky, + 1 with a colour (the last record)
    bool sky = false, colour = false;
    bool radiance = false;  ///< Lighting::radiance (with a colour)
    /// (slot * kVoxels + voxel) * records; zeros until lit (lazily, by ensureLit: a cache)
    mutable LargeVector<Lit> values;
    std::vector<uint32_t> blockOfSlot;  ///< slot -> block index in the table
    std::unique_ptr<std::atomic<uint8_t>[]> state;  ///< per slot: 0 unlit, 1 being lit, 2 lit
    /// Per lit slot, 8 words: bit (y * 8 + x) of word z is set when any of the 8 voxels a sample
    /// in cell (x, y, z) interpolates is non-zero. A sample in a clear cell has density exactly 0
    /// and is skipped without the fetch (most samples inside a stored block, in a thin shell).
    mutable LargeVector<uint64_t> cells;

private:
    void lightSlot(size_t sl) const;
    Lighting light_;
};

/// Trilinear interpolation of the first K records of an R-record LitBlocks voxel (layout of
/// VoxelBlocks::trilinear with every offset times R).
template <int R, int K = R>
inline void trilinearR(const Lit* data, const VoxelBlocks::Cell& c, Lit* out) {
    const Lit* p = data + R * c.base;
    constexpr int X = R, Y = R * VoxelBlocks::kPitch, Z = R * VoxelBlocks::kPitch * VoxelBlocks::kPitch;
    const Lit fx = splat(c.fx), fy = splat(c.fy), fz = splat(c.fz);
    for (int r = 0; r < K; ++r) {
        const Lit* q = p + r;
        const Lit a = q[0] + (q[X] - q[0]) * fx, b = q[Y] + (q[Y + X] - q[Y]) * fx;
        const Lit d = q[Z] + (q[Z + X] - q[Z]) * fx, e = q[Z + Y] + (q[Z + Y + X] - q[Z + Y]) * fx;
        const Lit ab = a + (b - a) * fy, de = d + (e - d) * fy;
        out[r] = ab + (de - ab) * fz;
    }
}

/// Both records of a two-record LitBlocks voxel.
inline void trilinear2(const Lit* data, const VoxelBlocks::Cell& c, Lit& first, Lit& second) {
    Lit out[2];
    trilinearR<2>(data, c, out);
    first = out[0];
    second = out[1];
}

}  // namespace tornado::render
