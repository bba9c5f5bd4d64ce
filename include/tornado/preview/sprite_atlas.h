#pragma once
/// \file sprite_atlas.h
/// The paper's dust sprites: a handful of puffs pre-rendered by ray marching an fBm hypertexture
/// (a soft sphere whose surface is displaced by fBm, Perlin & Hoffert), kept side by side in one
/// atlas. Each texel holds the puff's opacity and its premultiplied self-shadowed brightness.

#include <cmath>
#include <vector>

#include "tornado/preview/preview_options.h"

namespace tornado::preview {

/// `count` square sprites of `resolution` texels, two channels each (alpha, alpha x brightness).
class SpriteAtlas {
public:
    /// Ray-marches every sprite (TBB over sprites; a pure function of `options`).
    /// Options must be valid (PreviewOptions::check).
    explicit SpriteAtlas(const SpriteOptions& options);

    int count() const { return count_; }
    int resolution() const { return res_; }
    /// Bilinear lookup of sprite `index` at sprite coordinates (sx, sy) in [-1, 1]^2 (0 = centre,
    /// +y up): opacity `alpha` and premultiplied brightness `lit` (= alpha x brightness, in
    /// [0, alpha]). Both are 0 outside the square (and, by construction, outside the unit disc).
    void sample(int index, float sx, float sy, float& alpha, float& lit) const {
        sampleTexel(index, (sx + 1.f) * 0.5f * float(res_) - 0.5f, (1.f - sy) * 0.5f * float(res_) - 0.5f, alpha, lit);
    }
    /// The same at texel coordinates (fx, fy) (texel centres at integers, y down).
    void sampleTexel(int index, float fx, float fy, float& alpha, float& lit) const {
        const float flx = std::floor(fx), fly = std::floor(fy);
        const int x0 = int(flx), y0 = int(fly);
        alpha = lit = 0.f;
        if (x0 < 0 || y0 < 0 || x0 + 1 >= res_ || y0 + 1 >= res_) return;  // the border texels are empty
        const float tx = fx - flx, ty = fy - fly;
        const float* a = texel(index, x0, y0);
        const float* b = a + 2 * size_t(res_);
        const float w00 = (1.f - tx) * (1.f - ty), w10 = tx * (1.f - ty), w01 = (1.f - tx) * ty, w11 = tx * ty;
        alpha = w00 * a[0] + w10 * a[2] + w01 * b[0] + w11 * b[2];
        lit = w00 * a[1] + w10 * a[3] + w01 * b[1] + w11 * b[3];
    }
    /// Texel (x, y) of sprite `index`: {alpha, alpha x brightness}.
    const float* texel(int index, int x, int y) const {
        return data_.data() + ((size_t(index) * size_t(res_) + size_t(y)) * size_t(res_) + size_t(x)) * 2;
    }
    /// Mean opacity over sprite `index` (for tests and sizing).
    double meanAlpha(int index) const;

private:
    int count_ = 0, res_ = 0;
    std::vector<float> data_;  // [sprite][y][x][alpha, alpha x brightness]
};

}  // namespace tornado::preview
