#include "tornado/fields/noise.h"

#include <atomic>
#include <cmath>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define TORNADO_AVX2_KERNELS 1
#endif

namespace tornado {

uint64_t hashMix(uint64_t x) {
    x += 0x9e3779b97f4a7c15ull;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
    return x ^ (x >> 31);
}

PerlinNoise::PerlinNoise(uint64_t seed) : seed_(seed) {
    // Fisher-Yates shuffle of 0..255 driven by a counter-based hash, then doubled (Perlin 2002).
    std::array<uint8_t, 256> p{};
    for (int i = 0; i < 256; ++i) p[i] = uint8_t(i);
    for (int i = 255; i > 0; --i) {
        const int j = int(hashMix(seed * 0x100000001b3ull + uint64_t(i)) % uint64_t(i + 1));
        std::swap(p[i], p[j]);
    }
    for (int i = 0; i < 512; ++i) perm_[i] = p[i & 255];
    for (int i = 0; i < 512; ++i) perm32_[i] = perm_[i];
}

namespace {

bool cpuHasAvx2() {
#if defined(TORNADO_AVX2_KERNELS)
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2");
#else
    return false;
#endif
}

std::atomic<bool>& avx2Flag() {
    static std::atomic<bool> flag{cpuHasAvx2()};
    return flag;
}

}  // namespace

bool avx2Kernels() { return avx2Flag().load(std::memory_order_relaxed); }
void setAvx2Kernels(bool enabled) { avx2Flag().store(enabled && cpuHasAvx2(), std::memory_order_relaxed); }

namespace {

// floor without a libm call (baseline x86-64 has no SSE4.1 roundps); |x| < 2^31 here.
inline int fastFloor(float x) {
    const int i = int(x);
    return x < float(i) ? i - 1 : i;
}

inline float fade(float t) { return t * t * t * (t * (t * 6.f - 15.f) + 10.f); }
inline float lerpf(float t, float a, float b) { return a + t * (b - a); }

// The 12 cube-edge gradients padded to 16 as in Perlin's reference `grad`.
constexpr float kGx[16] = {1, -1, 1, -1, 1, -1, 1, -1, 0, 0, 0, 0, 1, 0, -1, 0};
constexpr float kGy[16] = {1, 1, -1, -1, 0, 0, 0, 0, 1, -1, 1, -1, 1, -1, 1, -1};
constexpr float kGz[16] = {0, 0, 0, 0, 1, 1, -1, -1, 1, 1, -1, -1, 0, 1, 0, -1};

inline float grad(int h, float x, float y, float z) {
    h &= 15;
    return kGx[h] * x + kGy[h] * y + kGz[h] * z;
}

// Fixed rotations between octaves (rotation about a tilted axis by ~37 degrees), the
// NVIDIA/iq fireball trick to hide lattice alignment.
struct Mat3f {
    float m[9];
};
Mat3f octaveRotation() {
    const double ax = 0.48, ay = 0.80, az = 0.36;  // not normalised yet
    const double n = std::sqrt(ax * ax + ay * ay + az * az);
    const double x = ax / n, y = ay / n, z = az / n, a = 0.65, c = std::cos(a), s = std::sin(a),
                 t = 1 - c;
    return {{float(t * x * x + c), float(t * x * y - s * z), float(t * x * z + s * y),
             float(t * x * y + s * z), float(t * y * y + c), float(t * y * z - s * x),
             float(t * x * z - s * y), float(t * y * z + s * x), float(t * z * z + c)}};
}

const Mat3f& rotation() {
    static const Mat3f R = octaveRotation();
    return R;
}

#if defined(TORNADO_AVX2_KERNELS)
// 8 lanes of PerlinNoise::operator() / Fbm::operator(): the same float operations in the same
// order (IEEE results do not depend on the vector width; no FMA is enabled), the permutation
// and gradient lookups as gathers and in-register permutes.
#define TORNADO_AVX2 __attribute__((target("avx2")))

TORNADO_AVX2 inline __m256 fade8(__m256 t) {
    const __m256 t3 = _mm256_mul_ps(_mm256_mul_ps(t, t), t);
    const __m256 p = _mm256_sub_ps(_mm256_mul_ps(t, _mm256_set1_ps(6.f)), _mm256_set1_ps(15.f));
    return _mm256_mul_ps(t3, _mm256_add_ps(_mm256_mul_ps(t, p), _mm256_set1_ps(10.f)));
}
TORNADO_AVX2 inline __m256 lerp8(__m256 t, __m256 a, __m256 b) { return _mm256_add_ps(a, _mm256_mul_ps(t, _mm256_sub_ps(b, a))); }

struct Grad8 {
    __m256 xlo, xhi, ylo, yhi, zlo, zhi;
};
TORNADO_AVX2 inline Grad8 grad8Tables() {
    return {_mm256_loadu_ps(kGx), _mm256_loadu_ps(kGx + 8), _mm256_loadu_ps(kGy),
            _mm256_loadu_ps(kGy + 8), _mm256_loadu_ps(kGz), _mm256_loadu_ps(kGz + 8)};
}
/// kG?[h & 15]: permute within each half-table by the low 3 bits, pick the half by bit 3.
TORNADO_AVX2 inline __m256 lookup16(__m256 lo, __m256 hi, __m256i h, __m256 upper) {
    return _mm256_blendv_ps(_mm256_permutevar8x32_ps(lo, h), _mm256_permutevar8x32_ps(hi, h), upper);
}
TORNADO_AVX2 inline __m256 grad8(const Grad8& g, __m256i h, __m256 x, __m256 y, __m256 z) {
    const __m256 upper = _mm256_castsi256_ps(_mm256_slli_epi32(h, 28));  // bit 3 -> sign bit
    const __m256 gx = lookup16(g.xlo, g.xhi, h, upper), gy = lookup16(g.ylo, g.yhi, h, upper);
    const __m256 gz = lookup16(g.zlo, g.zhi, h, upper);
    return _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(gx, x), _mm256_mul_ps(gy, y)), _mm256_mul_ps(gz, z));
}
TORNADO_AVX2 inline __m256i floor8(__m256 x) {  // fastFloor
    const __m256i i = _mm256_cvttps_epi32(x);
    return _mm256_add_epi32(i, _mm256_castps_si256(_mm256_cmp_ps(x, _mm256_cvtepi32_ps(i), _CMP_LT_OQ)));
}
TORNADO_AVX2 inline __m256i gather8(const int32_t* p, __m256i i) {
    alignas(32) int32_t idx[8];
    _mm256_store_si256(reinterpret_cast<__m256i*>(idx), i);
    return _mm256_setr_epi32(p[idx[0]], p[idx[1]], p[idx[2]], p[idx[3]], p[idx[4]], p[idx[5]], p[idx[6]], p[idx[7]]);
}
TORNADO_AVX2 inline __m256i hash8(const int32_t* p, __m256i i) { return _mm256_and_si256(gather8(p, i), _mm256_set1_epi32(15)); }
/// Row k of the octave rotation applied to (x, y, z).
TORNADO_AVX2 inline __m256 rotate8(const Mat3f& R, int k, __m256 x, __m256 y, __m256 z) {
    return _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(_mm256_set1_ps(R.m[k]), x), _mm256_mul_ps(_mm256_set1_ps(R.m[k + 1]), y)),
                         _mm256_mul_ps(_mm256_set1_ps(R.m[k + 2]), z));
}

TORNADO_AVX2 __m256 noise8(const int32_t* p, const Grad8& g, __m256 x, __m256 y, __m256 z) {
    const __m256i ix = floor8(x), iy = floor8(y), iz = floor8(z), m = _mm256_set1_epi32(255), one = _mm256_set1_epi32(1);
    const __m256i X = _mm256_and_si256(ix, m), Y = _mm256_and_si256(iy, m), Z = _mm256_and_si256(iz, m);
    x = _mm256_sub_ps(x, _mm256_cvtepi32_ps(ix));
    y = _mm256_sub_ps(y, _mm256_cvtepi32_ps(iy));
    z = _mm256_sub_ps(z, _mm256_cvtepi32_ps(iz));
    const __m256 u = fade8(x), v = fade8(y), w = fade8(z), f1 = _mm256_set1_ps(1.f);
    const __m256i A = _mm256_add_epi32(gather8(p, X), Y), B = _mm256_add_epi32(gather8(p, _mm256_add_epi32(X, one)), Y);
    const __m256i AA = _mm256_add_epi32(gather8(p, A), Z), AB = _mm256_add_epi32(gather8(p, _mm256_add_epi32(A, one)), Z);
    const __m256i BA = _mm256_add_epi32(gather8(p, B), Z), BB = _mm256_add_epi32(gather8(p, _mm256_add_epi32(B, one)), Z);
    const __m256 x1 = _mm256_sub_ps(x, f1), y1 = _mm256_sub_ps(y, f1), z1 = _mm256_sub_ps(z, f1);
    const __m256i AA1 = _mm256_add_epi32(AA, one), BA1 = _mm256_add_epi32(BA, one);
    const __m256i AB1 = _mm256_add_epi32(AB, one), BB1 = _mm256_add_epi32(BB, one);
    const __m256 l0 = lerp8(v, lerp8(u, grad8(g, hash8(p, AA), x, y, z), grad8(g, hash8(p, BA), x1, y, z)),
                            lerp8(u, grad8(g, hash8(p, AB), x, y1, z), grad8(g, hash8(p, BB), x1, y1, z)));
    const __m256 l1 = lerp8(v, lerp8(u, grad8(g, hash8(p, AA1), x, y, z1), grad8(g, hash8(p, BA1), x1, y, z1)),
                            lerp8(u, grad8(g, hash8(p, AB1), x, y1, z1), grad8(g, hash8(p, BB1), x1, y1, z1)));
    return lerp8(w, l0, l1);
}

TORNADO_AVX2 void fbm8(const int32_t* perm, int whole, float frac, float lac, float gain, const float* px,
                       const float* py, const float* pz, float* out) {
    const Mat3f& R = rotation();
    const Grad8 g = grad8Tables();
    __m256 x = _mm256_loadu_ps(px), y = _mm256_loadu_ps(py), z = _mm256_loadu_ps(pz), sum = _mm256_setzero_ps();
    float a = 1;
    for (int i = 0;; ++i) {
        const __m256 n = noise8(perm, g, x, y, z);
        if (i == whole) {
            sum = _mm256_add_ps(sum, _mm256_mul_ps(_mm256_mul_ps(_mm256_set1_ps(a), n), _mm256_set1_ps(frac)));
            break;
        }
        sum = _mm256_add_ps(sum, _mm256_mul_ps(_mm256_set1_ps(a), n));
        if (i + 1 == whole && frac == 0.f) break;
        a *= gain;
        const __m256 rx = rotate8(R, 0, x, y, z), ry = rotate8(R, 3, x, y, z), rz = rotate8(R, 6, x, y, z);
        const __m256 l = _mm256_set1_ps(lac);
        x = _mm256_add_ps(_mm256_mul_ps(rx, l), _mm256_set1_ps(17.31f));
        y = _mm256_add_ps(_mm256_mul_ps(ry, l), _mm256_set1_ps(5.17f));
        z = _mm256_add_ps(_mm256_mul_ps(rz, l), _mm256_set1_ps(11.73f));
    }
    _mm256_storeu_ps(out, sum);
}
#endif

}  // namespace

float PerlinNoise::operator()(float x, float y, float z) const {
    const int ix = fastFloor(x), iy = fastFloor(y), iz = fastFloor(z);
    const int X = ix & 255, Y = iy & 255, Z = iz & 255;
    x -= float(ix);
    y -= float(iy);
    z -= float(iz);
    const float u = fade(x), v = fade(y), w = fade(z);
    const uint8_t* p = perm_.data();
    const int A = p[X] + Y, AA = p[A] + Z, AB = p[A + 1] + Z;
    const int B = p[X + 1] + Y, BA = p[B] + Z, BB = p[B + 1] + Z;
    return lerpf(w,
                 lerpf(v, lerpf(u, grad(p[AA], x, y, z), grad(p[BA], x - 1, y, z)),
                       lerpf(u, grad(p[AB], x, y - 1, z), grad(p[BB], x - 1, y - 1, z))),
                 lerpf(v, lerpf(u, grad(p[AA + 1], x, y, z - 1), grad(p[BA + 1], x - 1, y, z - 1)),
                       lerpf(u, grad(p[AB + 1], x, y - 1, z - 1), grad(p[BB + 1], x - 1, y - 1, z - 1))));
}

Fbm::Fbm(const FbmParams& params, uint64_t seed) : params_(params), noise_(seed) {
    whole_ = int(std::floor(params.octaves));
    frac_ = float(params.octaves - whole_);
    double a = 1, sum = 0;
    for (int i = 0; i < whole_; ++i, a *= params.gain) sum += a;
    sum += a * frac_;
    bound_ = 1.05 * sum;
}

void Fbm::evalMany(const float* x, const float* y, const float* z, int n, float* out) const {
    int i = 0;
#if defined(TORNADO_AVX2_KERNELS)
    if (avx2Kernels())
        for (; i + 8 <= n; i += 8)
            fbm8(noise_.perm32(), whole_, frac_, float(params_.lacunarity), float(params_.gain), x + i, y + i, z + i, out + i);
#endif
    for (; i < n; ++i) out[i] = (*this)(x[i], y[i], z[i]);
}

float Fbm::operator()(float x, float y, float z) const {
    const Mat3f& R = rotation();
    const float lac = float(params_.lacunarity), g = float(params_.gain);
    float sum = 0, a = 1;
    for (int i = 0;; ++i) {
        const float n = noise_(x, y, z);
        if (i == whole_) {
            sum += a * n * frac_;
            break;
        }
        sum += a * n;
        if (i + 1 == whole_ && frac_ == 0.f) break;
        a *= g;
        // Next octave: rotate, then scale by the lacunarity.
        const float rx = R.m[0] * x + R.m[1] * y + R.m[2] * z;
        const float ry = R.m[3] * x + R.m[4] * y + R.m[5] * z;
        const float rz = R.m[6] * x + R.m[7] * y + R.m[8] * z;
        x = rx * lac + 17.31f;
        y = ry * lac + 5.17f;
        z = rz * lac + 11.73f;
    }
    return sum;
}

}  // namespace tornado
