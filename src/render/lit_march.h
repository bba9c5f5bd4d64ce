#pragma once
/// \file lit_march.h
/// The lit march's three concerns, apart (internal to the integrator): the traversal of the block
/// table (clip, skip empty cells, a block's exit), the gather of a block's samples into a list
/// (SIMD), and the shading of one sample against the lit blocks' records.
#ifdef __SSE2__
#include <emmintrin.h>
#endif
#include <cmath>
#include <cstdint>

#include "lit_blocks.h"
#include "simd.h"
#include "tornado/render/camera.h"
#include "tornado/render/render_math.h"

namespace tornado::render::march {

/// Clips [tA, tB] of the index-space ray qo + t qd to the block table's box; false when empty.
inline bool clipToBlocks(const VoxelBlocks& vb, const Vec3f& qo, const Vec3f& qd, float& tA, float& tB) {
    for (int a = 0; a < 3; ++a) {
        const float lo = float(vb.origin[a]), hi = float(vb.origin[a] + 8 * vb.dims[a]);
        if (std::fabs(qd[a]) < 1e-12f) {
            if (qo[a] < lo || qo[a] >= hi) return false;
            continue;
        }
        float ta = (lo - qo[a]) / qd[a], tb = (hi - qo[a]) / qd[a];
        if (ta > tb) std::swap(ta, tb);
        tA = std::fmax(tA, ta);
        tB = std::fmin(tB, tb);
    }
    return tB > tA;
}

/// The ray in index space and its lattice of samples: sample k lies in [k step, (k+1) step)
/// (cut at tEnd) at the ray's jitter within it.
struct Lattice {
    Vec3f qo, qd, invQd;
    float step, tEnd, jitter;
    float start(long k) const { return float(k) * step; }
    float end(long k) const {
        const float b = float(k + 1) * step;
        return b < tEnd ? b : tEnd;
    }
    float at(long k) const { return start(k) + jitter * (end(k) - start(k)); }
    /// Where the ray leaves the axis-aligned cube [cell, cell + size) of the index space (at most tB).
    float exitOf(const int cell[3], int size, float tB) const {
        float tExit = tB;
        for (int ax = 0; ax < 3; ++ax) {
            if (qd[ax] == 0.f) continue;
            const float edge = float(cell[ax] + (qd[ax] > 0 ? size : 0));
            const float te = (edge - qo[ax]) * invQd[ax];
            tExit = te < tExit ? te : tExit;
        }
        return tExit;
    }
};

/// From the empty block (or the empty 32^3 cell) at q: the last lattice index before the ray
/// leaves it (the march's ++k then lands on the first sample past it), at least k.
inline long skipEmpty(const VoxelBlocks& vb, const Lattice& l, const Vec3f& q, long k, float tB) {
    const float qa[3] = {q.x, q.y, q.z};
    int cell[3];
    const int size = vb.emptyCell(qa, cell);
    const long next = long(l.exitOf(cell, size, tB) / l.step - l.jitter);
    return next > k ? next : k;
}

/// A stored block's samples in cells that hold density: the cell test is data-dependent and
/// mispredicted often at a shell's edge, so it only decides whether a sample advances the list
/// (branch-free), and shading runs over the list afterwards.
struct BlockSamples {
    static constexpr int kMax = 48;  // a multiple of 4; a 1-voxel step crosses a block in <= 14 samples
    alignas(16) float fx[kMax], fy[kMax], fz[kMax], t[kMax], dt[kMax];
    uint32_t offset[kMax];  ///< voxel offset within the block's slot
    int n = 0;

    void add(const uint64_t* blockCells, int ix, int iy, int iz, float x, float y, float z, float t2, float dt2) {
        constexpr int P = VoxelBlocks::kPitch;
        offset[n] = uint32_t((iz * P + iy) * P + ix);
        fx[n] = x;
        fy[n] = y;
        fz[n] = z;
        t[n] = t2;
        dt[n] = dt2;
        n += int((blockCells[iz] >> (iy * 8 + ix)) & 1u);  // a clear cell's density is exactly 0
    }
};

/// Gathers sample k and the block's next samples (before blockExit and tB) into `out`, starting
/// from the block's minimum corner `blockMin` (index space). Returns the index after the last one
/// gathered. Sample k is always taken, so the march advances even where rounding puts blockExit
/// before it. The SSE path computes four steps at a time with the scalar loop's operations, so the
/// samples are the same.
inline long gatherBlock(const Lattice& l, long k, const float blockMin[3], float blockExit, float tB,
                        const uint64_t* blockCells, BlockSamples& out) {
    long kk = k;
#ifdef __SSE2__
    if (kk < (long(1) << 30)) {
        const __m128 vStep = _mm_set1_ps(l.step), vJit = _mm_set1_ps(l.jitter), vEnd = _mm_set1_ps(l.tEnd);
        const __m128 vExit = _mm_set1_ps(blockExit), vTB = _mm_set1_ps(tB);
        const __m128 zero = _mm_setzero_ps(), seven = _mm_set1_ps(7.f);
        const __m128i lane = _mm_setr_epi32(0, 1, 2, 3), one = _mm_set1_epi32(1);
        for (;;) {
            const __m128i ik = _mm_add_epi32(_mm_set1_epi32(int(kk)), lane);
            const __m128 a2 = _mm_mul_ps(_mm_cvtepi32_ps(ik), vStep);
            const __m128 b2 = _mm_min_ps(_mm_mul_ps(_mm_cvtepi32_ps(_mm_add_epi32(ik, one)), vStep), vEnd);
            const __m128 dt2 = _mm_sub_ps(b2, a2);
            const __m128 t2 = _mm_add_ps(a2, _mm_mul_ps(vJit, dt2));
            // Valid lanes are a prefix (t grows with k); the block's first sample always is.
            int m = _mm_movemask_ps(_mm_and_ps(_mm_cmplt_ps(t2, vExit), _mm_cmplt_ps(t2, vTB)));
            if (kk == k) m |= 1;
            const int count = m == 15 ? 4 : __builtin_ctz(unsigned(~m));
            alignas(16) float f[3][4], tv[4], dv[4];
            alignas(16) int32_t iv[3][4];
            for (int ax = 0; ax < 3; ++ax) {
                const __m128 q2 = _mm_add_ps(_mm_set1_ps(l.qo[ax]), _mm_mul_ps(_mm_set1_ps(l.qd[ax]), t2));
                const __m128 lx = _mm_sub_ps(q2, _mm_set1_ps(blockMin[ax]));
                // int(lx) clamped to [0, 7] == int(clamp(lx, 0, 7)) for every finite lx
                const __m128i ix = _mm_cvttps_epi32(_mm_min_ps(_mm_max_ps(lx, zero), seven));
                _mm_store_si128(reinterpret_cast<__m128i*>(iv[ax]), ix);
                _mm_store_ps(f[ax], _mm_sub_ps(lx, _mm_cvtepi32_ps(ix)));
            }
            _mm_store_ps(tv, t2);
            _mm_store_ps(dv, dt2);
            for (int i = 0; i < count; ++i)
                out.add(blockCells, iv[0][i], iv[1][i], iv[2][i], f[0][i], f[1][i], f[2][i], tv[i], dv[i]);
            kk += count;
            if (count < 4 || kk - k > BlockSamples::kMax - 4) break;
        }
        return kk;
    }
#endif
    do {
        const float a2 = l.start(kk), b2 = l.end(kk);
        const float t2 = a2 + l.jitter * (b2 - a2);
        if (kk > k && !(t2 < blockExit && t2 < tB)) break;
        const Vec3f q2 = l.qo + l.qd * t2;
        const float lx = q2.x - blockMin[0], ly = q2.y - blockMin[1], lz = q2.z - blockMin[2];
        int ix = int(lx), iy = int(ly), iz = int(lz);  // >= 0 up to rounding: truncation = floor
        ix = ix < 0 ? 0 : (ix > 7 ? 7 : ix);
        iy = iy < 0 ? 0 : (iy > 7 ? 7 : iy);
        iz = iz < 0 ? 0 : (iz > 7 ? 7 : iz);
        out.add(blockCells, ix, iy, iz, lx - float(ix), ly - float(iy), lz - float(iz), t2, b2 - a2);
        ++kk;
    } while (kk - k < BlockSamples::kMax);
    return kk;
}

/// One ray's shading through one volume's lit blocks: its transmittance and radiance so far, and
/// the constants of the ray (the phase of every scattering octave: the sun is distant, so the
/// angle is fixed along the ray).
class LitShader {
public:
    LitShader(const LitBlocks& lb, const Vec3f& T0, const Vec3f& sigS, const Vec3f& sigTv, const Vec3f& sunE,
              const float* octWeight, const float* octG, int nOct, float cosTheta, float cutoff)
        : lit_(lb.values.data()), sky_(lb.sky), tinted_(lb.colour), radiance_(lb.radiance), nOct_(nOct),
          cutoff_(cutoff), sigT_{sigTv.x, sigTv.y, sigTv.z, 0.f},
          albedo_{sigTv.x > 0 ? sigS.x / sigTv.x : 0.f, sigTv.y > 0 ? sigS.y / sigTv.y : 0.f,
                  sigTv.z > 0 ? sigS.z / sigTv.z : 0.f, 0.f},
          sunE_{sunE.x, sunE.y, sunE.z, 0.f}, T_{T0.x, T0.y, T0.z, 0.f}, L_(splat(0.f)) {
        for (int i = 0; i < nOct; ++i) phase_[i] = octWeight[i] * henyeyGreenstein(cosTheta, octG[i]);
        if (radiance_) albedo_ = Lit{1.f, 1.f, 1.f, 0.f};  // the colour is what it shows, not what it scatters
        avgT_ = (T_[0] + T_[1] + T_[2]) * (1.f / 3.f);
    }

    /// Shades the sample in cell c over dt; `crossedHalf` is set when the transmittance fell
    /// through 0.5 there. False once the transmittance is below the cutoff.
    bool operator()(const VoxelBlocks::Cell& c, float dt, bool& crossedHalf) {
        Lit v, skyLight, tint = splat(1.f);  // tint: set whenever tinted_ (radiance_ implies it)
        if (tinted_) {
            // The tint (last record) of the cell's nearest corner: the colour is coarse and
            // smooth (Cd at 2 voxels or more, already interpolated onto the voxels).
            const size_t nearest = c.base + size_t(c.fx >= 0.5f) + size_t(c.fy >= 0.5f) * VoxelBlocks::kPitch +
                                   size_t(c.fz >= 0.5f) * VoxelBlocks::kPitch * VoxelBlocks::kPitch;
            Lit rec[2];
            if (sky_) {
                trilinearR<3, 2>(lit_, c, rec);
                skyLight = rec[1];
                tint = lit_[3 * nearest + 2];
            } else {
                trilinearR<2, 1>(lit_, c, rec);
                tint = lit_[2 * nearest + 1];
            }
            v = rec[0];
        } else if (sky_) {
            trilinear2(lit_, c, v, skyLight);
        } else {
            v = VoxelBlocks::trilinear(lit_, c);
        }
        crossedHalf = false;
        const float d = v[0];
        if (!(d > 0)) return true;
        const Lit Tstep = exp4(sigT_ * splat(-d * dt));
        if (radiance_) return accumulate(Tstep, tint, crossedHalf);
        // Octave i sees half the optical depth of octave i - 1: from the deepest octave's
        // transmittance e (per voxel), the others are e^2, e^4, ...
        Lit e = Lit{v[1], v[2], v[3], 0.f};
        Lit sun = e * splat(phase_[nOct_ - 1]);
        for (int i = nOct_ - 2; i >= 0; --i) {
            e *= e;
            sun += e * splat(phase_[i]);
        }
        Lit Ls = sun * sunE_;
        if (sky_) Ls += skyLight;
        if (tinted_) Ls *= tint;
        return accumulate(Tstep, Ls, crossedHalf);
    }

    Vec3f transmittance() const { return Vec3f(T_[0], T_[1], T_[2]); }
    Vec3f radiance() const { return Vec3f(L_[0], L_[1], L_[2]); }

private:
    /// The sample's light Ls over a step of transmittance Tstep added to the ray's.
    bool accumulate(const Lit& Tstep, const Lit& Ls, bool& crossedHalf) {
        L_ += T_ * (splat(1.f) - Tstep) * albedo_ * Ls;
        const float before = avgT_;
        T_ *= Tstep;
        avgT_ = (T_[0] + T_[1] + T_[2]) * (1.f / 3.f);
        crossedHalf = before >= 0.5f && avgT_ < 0.5f;
        const float tmax = T_[0] > T_[1] ? (T_[0] > T_[2] ? T_[0] : T_[2]) : (T_[1] > T_[2] ? T_[1] : T_[2]);
        return tmax >= cutoff_;
    }

    const Lit* lit_;
    bool sky_, tinted_, radiance_;
    int nOct_;
    float cutoff_;
    float phase_[8];
    Lit sigT_, albedo_, sunE_, T_, L_;
    float avgT_;
};

}  // namespace tornado::render::march
