#include "tornado/fields/noise.h"

#include <cmath>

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
}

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

float Fbm::operator()(float x, float y, float z) const {
    static const Mat3f R = octaveRotation();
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
