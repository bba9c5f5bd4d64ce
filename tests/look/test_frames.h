#pragma once
/// \file test_frames.h
/// Small frames drawn with known colours for the look tests: a storm base (deck) above row
/// kCloud, a sky brightening toward the horizon down to kGround, the ground below, and a funnel
/// whose left and right halves have their own colours.

#include <gtest/gtest.h>

#include <vector>

#include "tornado/core/color.h"
#include "tornado/look/plate_analysis.h"

namespace tornado::test {

constexpr int kW = 160, kH = 120, kCloud = 30, kGround = 90;

struct Display {
    double r, g, b;
};
const Display kDeck{0.25, 0.27, 0.31}, kGroundColour{0.22, 0.26, 0.15}, kLeft{0.70, 0.68, 0.66}, kRight{0.40, 0.40, 0.42};
/// The sky's display colour at row y: brighter toward the horizon.
inline Display skyAt(double y) { return {0.50 + 0.003 * y, 0.55 + 0.0025 * y, 0.65 + 0.0015 * y}; }

/// A small deterministic noise in [-0.01, 0.01], symmetric.
inline float noise(int x, int y, int f) { return 0.01f * float(((x * 7919 + y * 104729 + f * 31) % 21) - 10) / 10.f; }

/// A frame with a deck above row kCloud, sky down to kGround, ground below, and a funnel (columns
/// [x0, x1), from row 20 to the ground, hidden by the deck above kCloud) lit from the left:
/// its left half kLeft, its right half kRight; the silhouette is its visible part.
struct TestFrame {
    ImageF image;
    Mask mask;
};
inline TestFrame makeFrame(int frame, int x0 = 70, int x1 = 90, Display left = kLeft, Display right = kRight) {
    TestFrame t{ImageF(kW, kH, 3), Mask(kW, kH, 1, 0)};
    for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x) {
            Display d = skyAt(y + 0.5);
            const bool inFunnel = x >= x0 && x < x1 && y >= 20;
            if (inFunnel) d = x < (x0 + x1) / 2 ? left : right;
            if (y < kCloud) d = kDeck;
            if (y >= kGround) d = kGroundColour;
            if (inFunnel && y >= kCloud && y < kGround) t.mask.at(x, y) = 255;
            const float n = noise(x, y, frame);
            t.image.at(x, y, 0) = float(d.r) + n;
            t.image.at(x, y, 1) = float(d.g) + n;
            t.image.at(x, y, 2) = float(d.b) + n;
        }
    return t;
}

inline Vec3 linear(const Display& d) { return {srgbDecode(float(d.r)), srgbDecode(float(d.g)), srgbDecode(float(d.b))}; }

inline void expectColour(const Vec3& got, const Display& want, double tol, const char* what) {
    const Vec3 w = linear(want);
    EXPECT_NEAR(got.x, w.x, tol) << what;
    EXPECT_NEAR(got.y, w.y, tol) << what;
    EXPECT_NEAR(got.z, w.z, tol) << what;
}

inline std::vector<PlateFrame> plate(const std::vector<TestFrame>& fs, double cloud, double ground) {
    std::vector<PlateFrame> p;
    for (size_t i = 0; i < fs.size(); ++i) p.push_back({int(i) + 1, &fs[i].image, &fs[i].mask, cloud, ground});
    return p;
}

}  // namespace tornado::test
