// Dust sprites: each puff is a soft sphere whose radius is displaced by fBm (a pyroclastic
// hypertexture), sampled once onto a small density grid and then ray-marched orthographically
// along the view axis; a short shadow march toward a fixed light, baked per cell, gives the
// brightness factor.
#include "tornado/preview/sprite_atlas.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "tornado/fields/noise.h"

namespace tornado::preview {
namespace {

/// A puff's density on a g^3 grid over [-1, 1]^3 (cell centres), trilinear lookups.
struct PuffGrid {
    int g = 0;
    std::vector<float> d;
    float at(int i, int j, int k) const {
        i = std::clamp(i, 0, g - 1);
        j = std::clamp(j, 0, g - 1);
        k = std::clamp(k, 0, g - 1);
        return d[(size_t(k) * size_t(g) + size_t(j)) * size_t(g) + size_t(i)];
    }
    /// Density at p in [-1, 1]^3 (0 outside).
    float operator()(float x, float y, float z) const {
        if (std::fabs(x) >= 1.f || std::fabs(y) >= 1.f || std::fabs(z) >= 1.f) return 0.f;
        const float fx = (x + 1.f) * 0.5f * float(g) - 0.5f, fy = (y + 1.f) * 0.5f * float(g) - 0.5f,
                    fz = (z + 1.f) * 0.5f * float(g) - 0.5f;
        const int i = int(std::floor(fx)), j = int(std::floor(fy)), k = int(std::floor(fz));
        const float tx = fx - float(i), ty = fy - float(j), tz = fz - float(k);
        float r = 0;
        for (int c = 0; c < 8; ++c) {
            const int di = c & 1, dj = (c >> 1) & 1, dk = (c >> 2) & 1;
            const float w = (di ? tx : 1 - tx) * (dj ? ty : 1 - ty) * (dk ? tz : 1 - tz);
            r += w * at(i + di, j + dj, k + dk);
        }
        return r;
    }
};

PuffGrid makePuff(const SpriteOptions& o, int index, int g) {
    const Fbm fbm(o.fbm, hashMix(o.seed * 0x9e3779b97f4a7c15ULL + uint64_t(index)));
    const float bound = float(fbm.amplitudeBound());
    const float inv = float(1.0 / o.featureRadii);
    // Each puff reads its own region of the noise (lattice offset), so puffs differ.
    const float ox = 17.3f * float(index), oy = 5.1f * float(index), oz = -11.7f * float(index);
    PuffGrid p;
    p.g = g;
    p.d.resize(size_t(g) * size_t(g) * size_t(g));
    const float core = 0.62f;  // undisplaced radius; displacement must stay inside the unit cube
    for (int k = 0; k < g; ++k)
        for (int j = 0; j < g; ++j)
            for (int i = 0; i < g; ++i) {
                const float x = (float(i) + 0.5f) / float(g) * 2.f - 1.f, y = (float(j) + 0.5f) / float(g) * 2.f - 1.f,
                            z = (float(k) + 0.5f) / float(g) * 2.f - 1.f;
                const float r = std::sqrt(x * x + y * y + z * z);
                const float n = fbm(x * inv + ox, y * inv + oy, z * inv + oz) / bound;
                // Pyroclastic displacement of the sphere's surface, then a soft skin and a hard
                // fade before the cube's faces so the sprite's border stays transparent.
                const float u = (core * (1.f + float(o.displacement) * n) - r) / (0.12f * core);
                const float skin = std::clamp(0.5f + u, 0.f, 1.f);
                const float edge = std::clamp((1.f - r) / 0.12f, 0.f, 1.f);
                p.d[(size_t(k) * size_t(g) + size_t(j)) * size_t(g) + size_t(i)] = skin * edge;
            }
    return p;
}

/// Brightness of the puff's light at each cell: 0.35 ambient + 0.65 sun times the transmittance
/// toward the light (six 0.17-radius steps), so the view march needs one lookup per sample.
PuffGrid makeLight(const PuffGrid& puff, float sigma, float lx, float ly, float lz) {
    const int g = puff.g;
    PuffGrid light;
    light.g = g;
    light.d.resize(puff.d.size());
    for (int k = 0; k < g; ++k)
        for (int j = 0; j < g; ++j)
            for (int i = 0; i < g; ++i) {
                const size_t idx = (size_t(k) * size_t(g) + size_t(j)) * size_t(g) + size_t(i);
                // Empty cells are only reached by trilinear weights next to the skin: unshadowed.
                if (puff.d[idx] <= 0.f) {
                    light.d[idx] = 1.f;
                    continue;
                }
                const float x = (float(i) + 0.5f) / float(g) * 2.f - 1.f, y = (float(j) + 0.5f) / float(g) * 2.f - 1.f,
                            z = (float(k) + 0.5f) / float(g) * 2.f - 1.f;
                float tau = 0.f;
                for (int m = 1; m <= 6; ++m) {
                    const float t = 0.17f * float(m);
                    tau += puff(x + lx * t, y + ly * t, z + lz * t) * 0.17f;
                }
                light.d[idx] = 0.35f + 0.65f * std::exp(-sigma * tau);
            }
    return light;
}

}  // namespace

SpriteAtlas::SpriteAtlas(const SpriteOptions& o) : count_(o.count), res_(o.resolution) {
    data_.assign(size_t(count_) * size_t(res_) * size_t(res_) * 2, 0.f);
    const int g = std::max(16, res_ / 2), steps = g;
    const float sigma = float(o.density);  // extinction per puff radius at density 1
    const float dz = 2.f / float(steps);
    // Light from the upper left, slightly toward the viewer: the shading reads as a lit puff
    // whatever the sprite's rotation on screen.
    const float lx = -0.45f, ly = 0.6f, lz = -0.66f;
    tbb::parallel_for(0, count_, [&](int s) {
        const PuffGrid puff = makePuff(o, s, g), light = makeLight(puff, sigma, lx, ly, lz);
        for (int y = 0; y < res_; ++y)
            for (int x = 0; x < res_; ++x) {
                const float sx = (float(x) + 0.5f) / float(res_) * 2.f - 1.f;
                const float sy = 1.f - (float(y) + 0.5f) / float(res_) * 2.f;
                float T = 1.f, lit = 0.f;
                // Front (z = -1, toward the viewer) to back, midpoint samples.
                for (int k = 0; k < steps && T > 1e-3f; ++k) {
                    const float z = -1.f + (float(k) + 0.5f) * dz;
                    const float d = puff(sx, sy, z);
                    if (d <= 0.f) continue;
                    const float a = 1.f - std::exp(-sigma * d * dz);
                    lit += T * a * light(sx, sy, z);
                    T *= 1.f - a;
                }
                float* t = data_.data() + ((size_t(s) * size_t(res_) + size_t(y)) * size_t(res_) + size_t(x)) * 2;
                t[0] = 1.f - T;
                t[1] = lit;
            }
    });
}

double SpriteAtlas::meanAlpha(int index) const {
    double s = 0;
    for (int y = 0; y < res_; ++y)
        for (int x = 0; x < res_; ++x) s += texel(index, x, y)[0];
    return s / (double(res_) * double(res_));
}

}  // namespace tornado::preview
