#pragma once
/// \file render_math.h
/// Float vectors, rays, an orthonormal basis and the counter-based random numbers the renderer
/// uses. World space is metres, Y up, ground at Y = 0 (as in core/vec.h, which is double).

#include <cmath>
#include <cstdint>

#include "tornado/core/color.h"
#include "tornado/core/vec.h"

namespace tornado::render {

/// 3-vector of floats (positions in metres, directions, RGB radiance).
struct Vec3f {
    float x = 0, y = 0, z = 0;
    constexpr Vec3f() = default;
    constexpr Vec3f(float a, float b, float c) : x(a), y(b), z(c) {}
    constexpr explicit Vec3f(float s) : x(s), y(s), z(s) {}
    explicit Vec3f(const Vec3& v) : x(float(v.x)), y(float(v.y)), z(float(v.z)) {}
    constexpr Vec3f operator+(const Vec3f& o) const { return {x + o.x, y + o.y, z + o.z}; }
    constexpr Vec3f operator-(const Vec3f& o) const { return {x - o.x, y - o.y, z - o.z}; }
    constexpr Vec3f operator*(const Vec3f& o) const { return {x * o.x, y * o.y, z * o.z}; }
    constexpr Vec3f operator/(const Vec3f& o) const { return {x / o.x, y / o.y, z / o.z}; }
    constexpr Vec3f operator*(float s) const { return {x * s, y * s, z * s}; }
    constexpr Vec3f operator/(float s) const { return {x / s, y / s, z / s}; }
    constexpr Vec3f operator-() const { return {-x, -y, -z}; }
    Vec3f& operator+=(const Vec3f& o) { x += o.x; y += o.y; z += o.z; return *this; }
    Vec3f& operator*=(const Vec3f& o) { x *= o.x; y *= o.y; z *= o.z; return *this; }
    Vec3f& operator*=(float s) { x *= s; y *= s; z *= s; return *this; }
    float operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
    float& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
    Vec3 toDouble() const { return {x, y, z}; }
};

inline constexpr Vec3f operator*(float s, const Vec3f& v) { return v * s; }
inline constexpr float dot(const Vec3f& a, const Vec3f& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline constexpr Vec3f cross(const Vec3f& a, const Vec3f& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline float length(const Vec3f& v) { return std::sqrt(dot(v, v)); }
inline Vec3f normalize(const Vec3f& v) {
    const float l = length(v);
    return l > 0 ? v / l : Vec3f{};
}
/// Largest component (plain compares: std::fmax is a libm call on baseline x86-64).
inline float maxComponent(const Vec3f& v) {
    const float m = v.x > v.y ? v.x : v.y;
    return m > v.z ? m : v.z;
}
inline float average(const Vec3f& v) { return (v.x + v.y + v.z) / 3.f; }
inline Vec3f expNeg(const Vec3f& v) { return {std::exp(-v.x), std::exp(-v.y), std::exp(-v.z)}; }

/// A ray: origin (m) and unit direction; points are origin + t * dir with t in metres.
struct Ray {
    Vec3f origin, dir;
    Vec3f at(float t) const { return origin + dir * t; }
};

/// Right-handed orthonormal basis (u, v, w) around a unit vector w (Duff et al. 2017).
struct Basis {
    Vec3f u, v, w;
    explicit Basis(const Vec3f& n) : w(n) {
        const float s = std::copysign(1.f, n.z);
        const float a = -1.f / (s + n.z), b = n.x * n.y * a;
        u = {1.f + s * n.x * n.x * a, s * b, -s * n.x};
        v = {b, s + n.y * n.y * a, -n.y};
    }
};

/// A 64-bit mix (splitmix64 finaliser).
inline constexpr uint64_t mix64(uint64_t x) {
    x ^= x >> 30; x *= 0xbf58476d1ce4e5b9ULL;
    x ^= x >> 27; x *= 0x94d049bb133111ebULL;
    return x ^ (x >> 31);
}

/// Counter-based random numbers: every value is a pure function of (seed, frame, pixel,
/// sample, dimension), so images do not depend on thread count or tile order.
class PixelRng {
public:
    PixelRng(uint64_t seed, int frame, uint64_t pixel, uint32_t sample)
        : key_(mix64(mix64(mix64(seed ^ 0x7f4a7c15ULL) + uint64_t(uint32_t(frame))) + pixel) ^
               (uint64_t(sample) << 32)) {}
    /// The next dimension's uniform float in [0, 1).
    float next() {
        const uint64_t h = mix64(key_ + 0x9e3779b97f4a7c15ULL * ++dim_);
        return float(h >> 40) * (1.f / 16777216.f);
    }
    uint32_t dimension() const { return dim_; }

private:
    uint64_t key_;
    uint32_t dim_ = 0;
};

inline constexpr float kPi = 3.14159265358979323846f;

/// Henyey-Greenstein phase function (1/sr) for cosine `cosTheta` between the light's propagation
/// direction and the scattered direction; g in (-1, 1), g > 0 scatters forward.
/// Rec. 709 luminance of linear RGB.
inline float luminance(const Vec3f& c) { return rec709Luminance(c.x, c.y, c.z); }

inline float henyeyGreenstein(float cosTheta, float g) {
    const float d = 1.f + g * g - 2.f * g * cosTheta;
    return (1.f - g * g) / (4.f * kPi * d * std::sqrt(d));
}

}  // namespace tornado::render
