#pragma once
/// \file color.h
/// Colour conversions shared by every stage: the sRGB transfer curve (IEC 61966-2-1) and CIE
/// L*a*b* (sRGB primaries, D65 white), the space "looks like" is measured in
/// (a CIE76 distance of ~2 is just noticeable, ~10 clearly different, 30+ another colour).

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace tornado {

/// sRGB encoding of a linear value clamped to [0,1] (display value in [0,1]).
inline float srgbEncode(float linear) {
    const float v = std::clamp(linear, 0.f, 1.f);
    return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.f / 2.4f) - 0.055f;
}

/// Linear value of an sRGB-encoded display value clamped to [0,1].
inline float srgbDecode(float display) {
    const float v = std::clamp(display, 0.f, 1.f);
    return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

/// 8-bit sRGB code of a linear value (rounded to nearest).
inline uint8_t srgbEncode8(float linear) { return uint8_t(std::lround(srgbEncode(linear) * 255.f)); }

/// srgbEncode8 by table, for whole frames (movies, previews): the linear value clamped to [0,1] is
/// quantised to 16 bits first (at most one code from srgbEncode8, where a value sits on a code's
/// edge), a table lookup a channel instead of a pow. NaN gives 0.
inline uint8_t srgbEncode8Fast(float linear) {
    static const struct Table {
        uint8_t code[65536];
        Table() {
            for (int i = 0; i < 65536; ++i) code[i] = srgbEncode8(float(i) / 65535.f);
        }
    } table;
    const float v = linear > 0.f ? (linear < 1.f ? linear : 1.f) : 0.f;
    return table.code[int(v * 65535.f + 0.5f)];
}

/// Rec. 709 luminance (Y of the sRGB primaries, D65) of linear RGB, 0.2126 R + 0.7152 G + 0.0722 B,
/// computed in T: float callers keep float arithmetic, double ones double (rec709Luminance<double>
/// of floats widens them first).
template <class T>
constexpr T rec709Luminance(T r, T g, T b) {
    return T(0.2126) * r + T(0.7152) * g + T(0.0722) * b;
}
static_assert(float(0.2126) == 0.2126f && float(0.7152) == 0.7152f && float(0.0722) == 0.0722f,
              "the float weights are the float literals");

/// A CIE L*a*b* colour (L* in [0, 100]).
struct Lab {
    double L = 0, a = 0, b = 0;
};

/// CIE L*a*b* of a linear sRGB colour (D65 reference white, Y = 1 is white).
inline Lab linearSrgbToLab(double r, double g, double b) {
    // sRGB primaries -> XYZ (IEC 61966-2-1), normalised by the D65 white point.
    const double X = (0.4124564 * r + 0.3575761 * g + 0.1804375 * b) / 0.95047;
    const double Y = (0.2126729 * r + 0.7151522 * g + 0.0721750 * b);
    const double Z = (0.0193339 * r + 0.1191920 * g + 0.9503041 * b) / 1.08883;
    auto f = [](double t) {
        constexpr double d = 6.0 / 29.0;
        return t > d * d * d ? std::cbrt(t) : t / (3 * d * d) + 4.0 / 29.0;
    };
    const double fx = f(X), fy = f(Y), fz = f(Z);
    return {116 * fy - 16, 500 * (fx - fy), 200 * (fy - fz)};
}

/// CIE76 colour difference (Euclidean distance in L*a*b*).
inline double deltaE(const Lab& p, const Lab& q) {
    return std::sqrt((p.L - q.L) * (p.L - q.L) + (p.a - q.a) * (p.a - q.a) + (p.b - q.b) * (p.b - q.b));
}

}  // namespace tornado
