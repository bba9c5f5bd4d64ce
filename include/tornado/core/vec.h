#pragma once
/// \file vec.h
/// A small 3-vector for geometry code that must not depend on OpenVDB (shape, motion, fields).
/// World space is metres, Y up, ground at Y = 0 (the VDB writer converts to Z-up on request).

#include <cmath>
#include <utility>

namespace tornado {

/// 3-vector of doubles.
struct Vec3 {
    double x = 0, y = 0, z = 0;
    constexpr Vec3() = default;
    constexpr Vec3(double x_, double y_, double z_) : x(x_), y(y_), z(z_) {}
    constexpr Vec3 operator+(const Vec3& o) const { return {x + o.x, y + o.y, z + o.z}; }
    constexpr Vec3 operator-(const Vec3& o) const { return {x - o.x, y - o.y, z - o.z}; }
    constexpr Vec3 operator*(double s) const { return {x * s, y * s, z * s}; }
    constexpr Vec3 operator/(double s) const { return {x / s, y / s, z / s}; }
    constexpr Vec3 operator-() const { return {-x, -y, -z}; }
    Vec3& operator+=(const Vec3& o) { x += o.x; y += o.y; z += o.z; return *this; }
    Vec3& operator-=(const Vec3& o) { x -= o.x; y -= o.y; z -= o.z; return *this; }
    Vec3& operator*=(double s) { x *= s; y *= s; z *= s; return *this; }
    constexpr bool operator==(const Vec3& o) const { return x == o.x && y == o.y && z == o.z; }
    double operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
};

inline constexpr Vec3 operator*(double s, const Vec3& v) { return v * s; }
inline constexpr double dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline constexpr Vec3 cross(const Vec3& a, const Vec3& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double length(const Vec3& v) { return std::sqrt(dot(v, v)); }
inline Vec3 normalize(const Vec3& v) {
    const double l = length(v);
    return l > 0 ? v / l : Vec3{};
}
inline Vec3 lerp(const Vec3& a, const Vec3& b, double t) { return a + (b - a) * t; }

/// Axis-aligned box; empty when min > max.
struct BBox3 {
    Vec3 min{1e300, 1e300, 1e300}, max{-1e300, -1e300, -1e300};
    bool empty() const { return min.x > max.x || min.y > max.y || min.z > max.z; }
    void expand(const Vec3& p) {
        min = {std::fmin(min.x, p.x), std::fmin(min.y, p.y), std::fmin(min.z, p.z)};
        max = {std::fmax(max.x, p.x), std::fmax(max.y, p.y), std::fmax(max.z, p.z)};
    }
    void expand(const BBox3& b) { if (!b.empty()) { expand(b.min); expand(b.max); } }
    void pad(double r) { min -= Vec3{r, r, r}; max += Vec3{r, r, r}; }
    bool contains(const Vec3& p) const {
        return p.x >= min.x && p.y >= min.y && p.z >= min.z && p.x <= max.x && p.y <= max.y && p.z <= max.z;
    }
};

/// The slab test: narrows [t0, t1] to where the ray o + t d lies inside the box [lo, hi] on every
/// axis. False when the ray runs parallel to an axis outside the box; otherwise the caller tests
/// the interval it is left with (t1 > t0, or t1 >= t0 to keep a ray grazing a face). Works on any
/// vectors with operator[] (Vec3, Vec3f, arrays) and the scalar type of t0 and t1.
template <class T, class V, class Lo, class Hi>
bool clipToSlabs(const V& o, const V& d, const Lo& lo, const Hi& hi, T& t0, T& t1) {
    for (int a = 0; a < 3; ++a) {
        const T oa = T(o[a]), da = T(d[a]), l = T(lo[a]), h = T(hi[a]);
        if (std::fabs(da) < T(1e-12)) {
            if (oa < l || oa > h) return false;
            continue;
        }
        T ta = (l - oa) / da, tb = (h - oa) / da;
        if (ta > tb) std::swap(ta, tb);
        t0 = std::fmax(t0, ta);
        t1 = std::fmin(t1, tb);
    }
    return true;
}

}  // namespace tornado
