// Overlays burnt into a synthetic clip: a logo and a frame counter (synth_overlay.h).
#include "tornado/synth/synth_overlay.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <string>

#include "tornado/core/raster.h"

namespace tornado {
namespace {

constexpr const char* kLogoText = "TVDB";
constexpr const char* kCounterWidest = "8888";  // the box fits four digits whatever the frame

int unitOf(int h) { return std::max(1, h / 240); }

/// x0, y0, x1, y1 (exclusive ends) of each overlay, clipped to the frame.
std::array<int, 4> clipBox(int x0, int y0, int x1, int y1, int w, int h) {
    return {std::clamp(x0, 0, w), std::clamp(y0, 0, h), std::clamp(x1, 0, w), std::clamp(y1, 0, h)};
}

std::array<int, 4> counterBox(int w, int h) {
    const int u = unitOf(h), m = 4 * u;
    return clipBox(m, m, m + textWidth(kCounterWidest, 2 * u) + 6 * u, m + 16 * u + 6 * u, w, h);
}

std::array<int, 4> logoBox(const SynthOverlayOptions& o, int w, int h) {
    const int u = unitOf(h);
    const int bw = textWidth(kLogoText, 2 * u) + 10 * u, bh = 16 * u + 10 * u;
    const int cx = int(std::lround(o.logoX * w)), cy = int(std::lround(o.logoY * h));
    return clipBox(cx - bw / 2, cy - bh / 2, cx - bw / 2 + bw, cy - bh / 2 + bh, w, h);
}

void fillBox(ImageF& img, const std::array<int, 4>& b, const RGB& c) { fillRect(img, b[0], b[1], b[2], b[3], c); }

}  // namespace

Mask synthOverlayMask(const SynthOverlayOptions& o, int w, int h) {
    Mask m(w, h, 1, 0);
    auto mark = [&](const std::array<int, 4>& b) {
        for (int y = b[1]; y < b[3]; ++y)
            for (int x = b[0]; x < b[2]; ++x) m.at(x, y) = 255;
    };
    if (o.counter) mark(counterBox(w, h));
    if (o.logo) mark(logoBox(o, w, h));
    return m;
}

void drawSynthOverlay(ImageF& img, const SynthOverlayOptions& o, int frame) {
    const int w = img.width(), h = img.height(), u = unitOf(h);
    if (o.counter) {
        // A dark box, its digits white and changing every frame: the box stays, the digits do not.
        const auto b = counterBox(w, h);
        fillBox(img, b, {0.07f, 0.07f, 0.08f});
        drawText(img, b[0] + 3 * u, b[1] + 3 * u, std::to_string(frame), {0.95f, 0.95f, 0.95f}, 2 * u);
    }
    if (o.logo) {
        // A badge: a white border round a dark blue field with white lettering.
        const auto b = logoBox(o, w, h);
        fillBox(img, b, {0.92f, 0.92f, 0.9f});
        fillBox(img, {b[0] + 2 * u, b[1] + 2 * u, b[2] - 2 * u, b[3] - 2 * u}, {0.1f, 0.16f, 0.4f});
        drawText(img, b[0] + 5 * u, b[1] + 5 * u, kLogoText, {0.95f, 0.95f, 0.9f}, 2 * u);
    }
}

}  // namespace tornado
