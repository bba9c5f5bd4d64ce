// A breathing, swaying funnel built in code: a FitSequence with realistic parameters that does
// not depend on the fitter (shared by the shape and motion tests).
#pragma once

#include <cmath>
#include <cstdint>

#include "tornado/fit/fit_io.h"

namespace tornado::testing {

inline double hashNoise(uint64_t a, uint64_t b) {
    uint64_t z = a * 0x9e3779b97f4a7c15ULL ^ (b + 0x7f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
    return double(z >> 11) * (1.0 / 9007199254740992.0) - 0.5;
}

/// `frames` frames of a funnel whose spine sways (two incommensurate periods), whose radius
/// breathes, with +-`noisePx`/2 of deterministic fit noise; `segments` segments, 480x360 image.
inline FitSequence syntheticFit(int frames = 90, int segments = 10, double noisePx = 0.4) {
    constexpr double kTwoPi = 6.283185307179586;
    FitSequence seq;
    seq.imageWidth = 480;
    seq.imageHeight = 360;
    seq.fps = 24;
    seq.segments = segments;
    seq.sourceClip = "synthetic";
    for (int t = 1; t <= frames; ++t) {
        FitFrame f;
        f.frame = t;
        const double sway = 14 * std::sin(kTwoPi * t / 37.0) + 6 * std::sin(kTwoPi * t / 23.0 + 1);
        const double breathe = 1 + 0.1 * std::sin(kTwoPi * t / 29.0);
        FunnelParams& p = f.params;
        p.x = 230 + 4 * std::sin(kTwoPi * t / 41.0) + noisePx * hashNoise(uint64_t(t), 1);
        p.y = 300 + noisePx * hashNoise(uint64_t(t), 2);
        p.height = 220 + 3 * std::sin(kTwoPi * t / 31.0) + noisePx * hashNoise(uint64_t(t), 3);
        for (int k = 0; k <= segments; ++k) {
            const double s = double(k) / segments;
            const double centre = sway * s * s;
            const double r = (6 + 55 * std::pow(s, 1.5)) * breathe;
            p.left.push_back(centre - r + noisePx * hashNoise(uint64_t(t), uint64_t(10 + 2 * k)));
            p.right.push_back(centre + r + noisePx * hashNoise(uint64_t(t), uint64_t(11 + 2 * k)));
        }
        f.iou = 0.95;
        f.cost = 100;
        seq.frames.push_back(f);
    }
    return seq;
}

}  // namespace tornado::testing
