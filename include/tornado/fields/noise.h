#pragma once
/// \file noise.h
/// Procedural noise for the density field: Perlin's improved gradient noise (SIGGRAPH 2002) with a
/// seeded permutation, fractional Brownian motion (pvr's fBm with rotated octaves and a fractional
/// last octave) and Perlin & Hoffert's bias/gain shaping. Everything is a pure function of the
/// position and the seed: no state changes after construction, safe to share between threads.

#include <array>
#include <cstdint>

namespace tornado {

/// Improved Perlin noise with a permutation shuffled from `seed`. Output roughly in [-1, 1],
/// zero at integer lattice points, period 256 along each axis.
class PerlinNoise {
public:
    explicit PerlinNoise(uint64_t seed = 0);
    /// Noise at (x, y, z) in lattice units (one unit = one feature cell).
    float operator()(float x, float y, float z) const;
    uint64_t seed() const { return seed_; }
    /// The doubled permutation as 32-bit words (for the batched kernels' gathers).
    const int32_t* perm32() const { return perm32_.data(); }

private:
    uint64_t seed_;
    std::array<uint8_t, 512> perm_;
    std::array<int32_t, 512> perm32_;
};

/// fBm settings (pvr `fBm::eval`).
struct FbmParams {
    double octaves = 4;        ///< >= 1; a fractional part weights the last octave (smooth LOD)
    double lacunarity = 2.02;  ///< frequency ratio between octaves (> 1; 2.02 breaks lattice alignment)
    double gain = 0.5;         ///< amplitude ratio between octaves, in (0, 1)
};

/// Sum over octaves i of gain^i * noise(R_i * lacunarity^i * p), with a fixed rotation R_i per
/// octave so octave lattices do not line up. Roughly in [-amplitudeBound, amplitudeBound].
class Fbm {
public:
    Fbm(const FbmParams& params, uint64_t seed);
    /// fBm at p (lattice units of the first octave).
    float operator()(float x, float y, float z) const;
    /// out[i] = (*this)(x[i], y[i], z[i]) for i < n, bit-identical; 8 points per step with the
    /// AVX2 kernel (avx2Kernels()).
    void evalMany(const float* x, const float* y, const float* z, int n, float* out) const;
    /// Upper bound of |fBm|: sum of the octave amplitudes times the noise range (1.05).
    double amplitudeBound() const { return bound_; }
    const FbmParams& params() const { return params_; }

private:
    FbmParams params_;
    PerlinNoise noise_;
    int whole_ = 0;      // number of full octaves
    float frac_ = 0;     // weight of the fractional last octave
    double bound_ = 0;
};

/// Perlin's bias, in Schlick's rational form t / ((1/b - 2)(1 - t) + 1) (same end points and
/// bias(b, 0.5) = b as Perlin's t^(ln b / ln 0.5), no pow). t, b in [0, 1].
inline double biasCurve(double b, double t) {
    if (t <= 0) return 0;
    if (t >= 1) return 1;
    return t / ((1 / b - 2) * (1 - t) + 1);
}
/// Perlin's gain: an S-curve (g > 0.5 sharpens, g < 0.5 softens); gain(g, 0.5) = 0.5.
inline double gainCurve(double g, double t) {
    if (t < 0.5) return 0.5 * biasCurve(1 - g, 2 * t);
    return 1 - 0.5 * biasCurve(1 - g, 2 - 2 * t);
}

/// A 64-bit mix (splitmix64 finaliser): decorrelated values from seeds and indices.
uint64_t hashMix(uint64_t x);

/// Whether the AVX2 kernels run (Fbm::evalMany, and the culled runs of FunnelDensity objects built
/// afterwards): when the CPU has AVX2 and they are not disabled. They compute the same
/// operations as the portable code (no FMA), so results are bit-identical either way; tests
/// compare the two.
bool avx2Kernels();
/// Disables (false) or re-enables (true, when the CPU has AVX2) the AVX2 kernels, process-wide.
void setAvx2Kernels(bool enabled);

}  // namespace tornado
