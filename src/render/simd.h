#pragma once
/// \file simd.h
/// Four-wide float math for the integrator's inner loops (GCC/Clang vector extension on SSE2):
/// the `Lit` vector and a vectorised exp. Private to src/render/.

#ifdef __SSE2__
#include <emmintrin.h>
#endif
#include <cmath>

namespace tornado::render {

/// Four floats in one SSE register (GCC/Clang vector extension): density, optical depth to the
/// sun, optical depth upward (sky), unused.
typedef float Lit __attribute__((vector_size(16)));

inline Lit splat(float v) { return Lit{v, v, v, v}; }

/// exp of four floats at once (Cephes' expf: range reduction by ln 2, degree-6 polynomial;
/// relative error ~1e-7); arguments below -87 give ~0.
inline Lit exp4(Lit x) {
#ifdef __SSE2__
    x = _mm_min_ps(_mm_max_ps(x, _mm_set1_ps(-87.3f)), _mm_set1_ps(88.3f));
    const Lit fx = x * splat(1.44269504088896341f) + splat(0.5f);
    __m128i n = _mm_cvttps_epi32(fx);  // truncation; fix to floor for negative values
    Lit fn = _mm_cvtepi32_ps(n);
    const __m128 adjust = _mm_and_ps(_mm_cmpgt_ps(fn, fx), _mm_set1_ps(1.f));
    fn = fn - Lit(adjust);
    n = _mm_cvttps_epi32(fn);
    x = x - fn * splat(0.693359375f) - fn * splat(-2.12194440e-4f);
    Lit y = splat(1.9875691500e-4f);
    y = y * x + splat(1.3981999507e-3f);
    y = y * x + splat(8.3334519073e-3f);
    y = y * x + splat(4.1665795894e-2f);
    y = y * x + splat(1.6666665459e-1f);
    y = y * x + splat(5.0000001201e-1f);
    y = y * (x * x) + x + splat(1.f);
    const __m128i bits = _mm_slli_epi32(_mm_add_epi32(n, _mm_set1_epi32(127)), 23);
    return y * Lit(_mm_castsi128_ps(bits));
#else
    return Lit{std::exp(x[0]), std::exp(x[1]), std::exp(x[2]), std::exp(x[3])};
#endif
}

}  // namespace tornado::render
