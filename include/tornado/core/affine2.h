#pragma once
/// \file affine2.h
/// A 2D affine map of continuous image coordinates (x right, y down, pixel (i, j) covers
/// [i, i+1) x [j, j+1)): the camera's motion between two frames (track/camera_track.h), stored in
/// fit.json as the 2x3 matrix frames[].camera.to_reference.

#include <array>
#include <cmath>

namespace tornado {

/// A point in continuous image coordinates (pixels).
struct Point2 {
    double x = 0, y = 0;
};

/// x' = m[0] x + m[1] y + m[2], y' = m[3] x + m[4] y + m[5]: the rows of a 2x3 matrix.
struct Affine2 {
    std::array<double, 6> m{1, 0, 0, 0, 1, 0};

    static Affine2 identity() { return {}; }
    /// Zoom by `scale` and turn by `angleRadians` (x towards y: clockwise on screen) about the
    /// point (cx, cy), then shift by (tx, ty).
    static Affine2 similarity(double scale, double angleRadians, double tx, double ty, double cx, double cy) {
        const double c = scale * std::cos(angleRadians), s = scale * std::sin(angleRadians);
        Affine2 a;
        a.m = {c, -s, cx + tx - c * cx + s * cy, s, c, cy + ty - s * cx - c * cy};
        return a;
    }
    Point2 operator()(const Point2& p) const { return {m[0] * p.x + m[1] * p.y + m[2], m[3] * p.x + m[4] * p.y + m[5]}; }
    /// This after `b`: (a * b)(p) = a(b(p)).
    Affine2 operator*(const Affine2& b) const {
        Affine2 r;
        r.m = {m[0] * b.m[0] + m[1] * b.m[3], m[0] * b.m[1] + m[1] * b.m[4], m[0] * b.m[2] + m[1] * b.m[5] + m[2],
               m[3] * b.m[0] + m[4] * b.m[3], m[3] * b.m[1] + m[4] * b.m[4], m[3] * b.m[2] + m[4] * b.m[5] + m[5]};
        return r;
    }
    /// The same map of the image drawn `k` times as large (pixels of a k-times-wider image).
    Affine2 rescaled(double k) const {
        Affine2 r = *this;
        r.m[2] *= k;
        r.m[5] *= k;
        return r;
    }
    double determinant() const { return m[0] * m[4] - m[1] * m[3]; }
    /// The inverse map; the determinant must not be 0.
    Affine2 inverse() const {
        const double d = determinant();
        Affine2 r;
        r.m[0] = m[4] / d;
        r.m[1] = -m[1] / d;
        r.m[3] = -m[3] / d;
        r.m[4] = m[0] / d;
        r.m[2] = -(r.m[0] * m[2] + r.m[1] * m[5]);
        r.m[5] = -(r.m[3] * m[2] + r.m[4] * m[5]);
        return r;
    }
    /// The zoom: sqrt of the area ratio.
    double scale() const { return std::sqrt(std::abs(determinant())); }
    /// The turn in radians (of the x axis).
    double angle() const { return std::atan2(m[3], m[0]); }
    bool isIdentity() const { return m == Affine2{}.m; }
    bool finite() const {
        for (double v : m)
            if (!std::isfinite(v)) return false;
        return true;
    }
};

}  // namespace tornado
