#include "tornado/preview/sprite_renderer.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "tornado/shape/funnel_shape.h"

namespace tornado::preview {
namespace {

using render::Vec3f;
using Clock = std::chrono::steady_clock;

/// Half size (m) of the renderer's ground square (render_sequence.cpp's setGround).
constexpr float kGroundHalfSize = 20000.f;

double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

/// The funnel's shell as a table of spine centre and radius per height, for the ground shadow.
struct ShellTable {
    static constexpr int kLevels = 64;
    double y0 = 0, y1 = 0, innerRadii = 0.7, outerRadii = 1.1;
    Vec3 centre[kLevels];
    double radius[kLevels];
    BBox3 box;  // the shell's bounds
    ShellTable(const FunnelShape& s, double outer) : y0(s.bottomY()), y1(s.topY()), outerRadii(outer) {
        for (int k = 0; k < kLevels; ++k) {
            const double y = y0 + (y1 - y0) * k / (kLevels - 1);
            centre[k] = s.centreAt(y);
            radius[k] = s.radiusAt(y);
            const double r = outer * radius[k];
            box.expand(Vec3{centre[k].x - r, y, centre[k].z - r});
            box.expand(Vec3{centre[k].x + r, y, centre[k].z + r});
        }
        box.pad(1e-3);
    }
    /// [t0, t1] (m) where the ray p + t d crosses the shell's box; false when it misses.
    bool clip(const Vec3f& p, const Vec3f& d, float& t0, float& t1) const {
        t0 = 0.f;
        t1 = 1e30f;
        for (int a = 0; a < 3; ++a) {
            const float lo = float(box.min[a]), hi = float(box.max[a]);
            if (std::fabs(d[a]) < 1e-12f) {
                if (p[a] < lo || p[a] > hi) return false;
                continue;
            }
            float ta = (lo - p[a]) / d[a], tb = (hi - p[a]) / d[a];
            if (ta > tb) std::swap(ta, tb);
            t0 = std::fmax(t0, ta);
            t1 = std::fmin(t1, tb);
        }
        return t1 > t0;
    }
    /// Optical depth (unitless) toward the sun from ground point p (direction sun, unit, y > 0).
    /// Rays that miss the shell's box cost one box test.
    float shadowTau(const Vec3f& p, const Vec3f& sun) const {
        float tA = 0, tB = 0;
        if (sun.y <= 1e-4f || !clip(p, sun, tA, tB)) return 0.f;
        const int steps = 32;
        const float dt = (tB - tA) / float(steps);
        float tau = 0.f;
        for (int i = 0; i < steps; ++i) {
            const Vec3f q = p + sun * (tA + (float(i) + 0.5f) * dt);
            const double f = (double(q.y) - y0) / (y1 - y0) * (kLevels - 1);
            const int k = std::clamp(int(f), 0, kLevels - 2);
            const double w = std::clamp(f - k, 0.0, 1.0);
            const Vec3 c = centre[k] * (1 - w) + centre[k + 1] * w;
            const double rf = radius[k] * (1 - w) + radius[k + 1] * w;
            const double ex = double(q.x) - c.x, ez = double(q.z) - c.z, r = std::sqrt(ex * ex + ez * ez);
            // The wall (and sheath) is nearly opaque: about 8 optical depths per crossing.
            const double wall = (outerRadii - innerRadii) * rf;
            if (r > innerRadii * rf && r < outerRadii * rf && wall > 0) tau += float(8.0 * dt / wall);
        }
        return tau;
    }
};

}  // namespace

/// A particle projected to the screen.
struct SpriteRenderer::Splat {
    float px = 0, py = 0, radius = 0, depth = 0, cosR = 1, sinR = 0, opacity = 0;
    Vec3f colour;
    int sprite = 0;
    uint32_t id = 0;
};

Vec3f skyRadiance(const render::SkyOptions& sky, const Vec3f& dir) {
    const float w = std::sqrt(std::fmax(0.f, dir.y));
    return dir.y < 0 ? sky.horizon * 0.6f : sky.horizon * (1.f - w) + sky.zenith * w;
}

Vec3f groundAlbedo(const render::GroundOptions& g, const Vec3f& p) {
    const float s = float(1.0 / g.tileMeters);
    if (g.texture == render::GroundTexture::Solid) return g.color;
    const float fx = std::floor(p.x * s), fz = std::floor(p.z * s);
    if (g.texture == render::GroundTexture::Checker) return (long(fx) + long(fz)) % 2 == 0 ? g.color : g.color2;
    const uint64_t h = render::mix64(uint64_t(int64_t(fx)) * 0x9E3779B1ULL ^ uint64_t(int64_t(fz)));
    const float w = float(h >> 40) * (1.f / 16777216.f);
    return g.color * w + g.color2 * (1.f - w);
}

Vec3f FootageView::colourAt(const Vec3& p) const {
    if (!image || image->empty()) return Vec3f{};
    const double fx = (p.x / metersPerPixel + 0.5 * fitWidth) * scaleX - 0.5;
    const double fy = (bottomRow - p.y / metersPerPixel) * scaleY - 0.5;
    const int w = image->width(), h = image->height();
    const double cx = std::clamp(fx, 0.0, double(w - 1)), cy = std::clamp(fy, 0.0, double(h - 1));
    const int x0 = std::min(int(cx), w - 1), y0 = std::min(int(cy), h - 1);
    const int x1 = std::min(x0 + 1, w - 1), y1 = std::min(y0 + 1, h - 1);
    const float tx = float(cx - x0), ty = float(cy - y0);
    Vec3f c;
    for (int k = 0; k < 3; ++k)
        c[k] = (image->at(x0, y0, k) * (1 - tx) + image->at(x1, y0, k) * tx) * (1 - ty) +
               (image->at(x0, y1, k) * (1 - tx) + image->at(x1, y1, k) * tx) * ty;
    return c;
}

/// What the camera sees behind the funnel, traced once: per pixel the ground point (or none)
/// with its albedo, or the sky's radiance.
struct SpriteRenderer::Backdrop {
    std::vector<Vec3f> point, albedo;  // ground hit and albedo (albedo unused for sky pixels)
    std::vector<Vec3f> sky;            // sky radiance (0 for ground pixels and a hidden sky)
    std::vector<float> depth;          // camera depth of the ground hit, +inf for sky
    std::vector<char> ground;          // 1 = the ray hits the ground
};

SpriteRenderer::SpriteRenderer(const PreviewOptions& options, const SpriteAtlas& atlas, const render::Camera& camera)
    : o_(options), atlas_(atlas), camera_(camera), backdrop_(std::make_unique<Backdrop>()) {
    Backdrop& b = *backdrop_;
    const size_t n = size_t(o_.width) * size_t(o_.height);
    b.point.resize(n);
    b.albedo.resize(n);
    b.sky.resize(n);
    b.depth.assign(n, std::numeric_limits<float>::infinity());
    b.ground.assign(n, 0);
    const float h = float(o_.ground.heightMeters);
    tbb::parallel_for(tbb::blocked_range<int>(0, o_.height, 8), [&](const tbb::blocked_range<int>& rows) {
        for (int y = rows.begin(); y < rows.end(); ++y)
            for (int x = 0; x < o_.width; ++x) {
                const size_t i = size_t(y) * size_t(o_.width) + size_t(x);
                const render::Ray ray = camera.generateRay(float(x) + 0.5f, float(y) + 0.5f);
                // The renderer's ground is a square 20 km each way around the camera; rays past it see
                // the sky's below-horizon colour.
                const Vec3f p = ray.at((h - ray.origin.y) / ray.dir.y);
                const bool onPlane = std::fabs(p.x - camera.eye().x) <= kGroundHalfSize &&
                                     std::fabs(p.z - camera.eye().z) <= kGroundHalfSize;
                if (o_.ground.enabled && ray.dir.y < 0 && ray.origin.y > h && onPlane) {
                    b.point[i] = p;
                    b.albedo[i] = groundAlbedo(o_.ground, b.point[i]);
                    b.depth[i] = camera.depth(b.point[i]);
                    b.ground[i] = 1;
                } else if (o_.sky.visible) {
                    b.sky[i] = skyRadiance(o_.sky, ray.dir);
                }
            }
    });
}

SpriteRenderer::~SpriteRenderer() = default;

void SpriteRenderer::background(render::Framebuffer& fb, const FunnelShape& shape) const {
    double outer = 1.0;
    for (const ParticleLayer& l : o_.particles.layers) outer = std::fmax(outer, 1.0 + l.offsetRadii);
    const ShellTable shell(shape, outer + 0.1);
    const Vec3f sun = normalize(Vec3f(o_.sun.direction));
    const Vec3f sunE = o_.sun.color * (o_.sun.intensity * std::fmax(0.f, sun.y));
    const Vec3f ambient = (o_.sky.zenith + o_.sky.horizon) * (0.5f * o_.sky.ambient * render::kPi);
    const Backdrop& b = *backdrop_;
    tbb::parallel_for(tbb::blocked_range<int>(0, fb.height, 8), [&](const tbb::blocked_range<int>& rows) {
        for (int y = rows.begin(); y < rows.end(); ++y)
            for (int x = 0; x < fb.width; ++x) {
                const size_t i = size_t(y) * size_t(fb.width) + size_t(x);
                float* px = fb.px(fb.beauty, 4, x, y);
                if (b.ground[i]) {
                    // The renderer's ground: albedo (E cos T_sun + pi L_sky) / pi, T_sun through the shell.
                    const Vec3f direct = sun.y > 0 ? sunE * std::exp(-shell.shadowTau(b.point[i], sun)) : Vec3f{};
                    const Vec3f L = b.albedo[i] * (direct + ambient) * (1.f / render::kPi);
                    float* g = fb.px(fb.ground, 3, x, y);
                    for (int c = 0; c < 3; ++c) px[c] = g[c] = L[c];
                    px[3] = 1.f;
                    fb.depth[i] = b.depth[i];
                } else {
                    for (int c = 0; c < 3; ++c) px[c] = b.sky[i][c];
                }
            }
    });
}

std::vector<SpriteRenderer::Splat> SpriteRenderer::splats(const FunnelShape& shape,
                                                          const std::vector<ParticleInstance>& particles,
                                                          const FootageView& footage) const {
    const float topY = float(shape.topY()), topR = float(shape.radiusAt(shape.topY())), topR2 = topR * topR;
    const render::Camera& camera = camera_;
    // The camera's right axis is the first column of worldToCamera's rotation.
    const render::Mat44 m = camera.worldToCamera();
    const Vec3f right{m[0][0], m[1][0], m[2][0]};
    const Vec3f sun = normalize(Vec3f(o_.sun.direction));
    const Vec3f sunE = o_.sun.color * o_.sun.intensity;
    const Vec3f skyAvg = (o_.sky.zenith + o_.sky.horizon) * (0.5f * o_.sky.ambient);
    const float wrap = float(o_.colour.wrap), gain = float(o_.colour.footageGain), g = float(o_.colour.g);
    const float ms = float(o_.colour.multiScatter), ao = float(o_.colour.ambientOcclusion);
    std::vector<Splat> out(particles.size());
    std::vector<char> keep(particles.size(), 0);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, particles.size(), 512), [&](const tbb::blocked_range<size_t>& r) {
        for (size_t i = r.begin(); i < r.end(); ++i) {
            const ParticleInstance& q = particles[i];
            Splat& s = out[i];
            const Vec3f p(q.position);
            float ex = 0, ey = 0;
            if (q.opacity <= 0 || !camera.project(p, s.px, s.py) ||
                !camera.project(p + right * (0.5f * q.diameterMeters), ex, ey))
                continue;
            s.radius = std::hypot(ex - s.px, ey - s.py);
            if (s.px + s.radius < 0 || s.py + s.radius < 0 || s.px - s.radius > float(o_.width) ||
                s.py - s.radius > float(o_.height) || s.radius < 0.05f)
                continue;
            s.depth = camera.depth(p);
            s.cosR = std::cos(q.rotation);
            s.sinR = std::sin(q.rotation);
            s.opacity = q.opacity;
            s.sprite = q.sprite;
            s.id = q.id;
            if (footage.image) {
                s.colour = footage.colourAt(q.position) * gain;
            } else {
                // Single scattering off a thick dusty layer (Lommel-Seeliger: albedo E p mu0 /
                // (mu0 + mu), mu0 and mu the sun's and the viewer's cosines on the layer normal;
                // mu0 wrapped so the terminator is soft), boosted for multiple scattering, plus
                // the sky's light that the funnel lets through. The outer wall of a funnel that
                // widens upward faces down, under the wall above it: the ambient occlusion. The
                // inner wall, seen when the eye is on the axis side of the particle (from above,
                // or through the top), sees the sky through the top opening: its cosine-weighted
                // view factor a^2 / (a^2 + h^2) (a disk of the top radius a, h above). The
                // constant alone left the funnel's top and inside dark grey seen from above,
                // where the renderer (and its unbiased reference) shows them bright.
                const Vec3f n(q.normal);
                const Vec3f toEye = camera.generateRay(s.px, s.py).dir * -1.f;
                const float mu0 = std::fmax(0.f, (dot(n, sun) + wrap) / (1.f + wrap));
                const float mu = std::fmax(0.05f, std::fabs(dot(n, toEye)));
                const float phase = render::henyeyGreenstein(dot(-sun, toEye), g);
                const float h = std::fmax(0.f, topY - p.y), opening = topR2 / (topR2 + h * h);
                const float inside = std::clamp(0.5f - 5.f * dot(n, toEye), 0.f, 1.f);
                const float skyOpen = inside * opening;
                s.colour = o_.colour.albedo * (sunE * (phase * mu0 / (mu0 + mu) * ms) + skyAvg * std::fmax(ao, skyOpen));
            }
            keep[i] = 1;
        }
    });
    std::vector<Splat> visible;
    visible.reserve(particles.size());
    for (size_t i = 0; i < out.size(); ++i)
        if (keep[i]) visible.push_back(out[i]);
    // Back to front; ids break ties so the order (and the image) is unique.
    tbb::parallel_sort(visible.begin(), visible.end(), [](const Splat& a, const Splat& b) {
        return a.depth != b.depth ? a.depth > b.depth : a.id < b.id;
    });
    return visible;
}

/// A bin's pixels while sprites are composited into it (RGBA premultiplied + depth), kept small
/// and contiguous so the inner loop stays in cache.
struct SpriteRenderer::Tile {
    int x0, y0, x1, y1, w;
    std::vector<float> rgba, depth;
    Tile(int ax0, int ay0, int ax1, int ay1)
        : x0(ax0), y0(ay0), x1(ax1), y1(ay1), w(ax1 - ax0), rgba(size_t(w) * size_t(ay1 - ay0) * 4, 0.f),
          depth(size_t(w) * size_t(ay1 - ay0), std::numeric_limits<float>::infinity()) {}
    /// Copies the sprites into the volume layer and keeps the nearer depth.
    void store(render::Framebuffer& fb) const {
        for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1; ++x) {
                const size_t i = size_t(y - y0) * size_t(w) + size_t(x - x0);
                float* v = fb.px(fb.volume, 4, x, y);
                for (int c = 0; c < 4; ++c) v[c] = rgba[i * 4 + size_t(c)];
                float& z = fb.depth[size_t(y) * size_t(fb.width) + size_t(x)];
                z = std::fmin(z, depth[i]);
            }
    }
};

void SpriteRenderer::drawSplat(Tile& tile, const Splat& s) const {
    // Texel coordinates are affine in the pixel position: (fx, fy) = A (x + 0.5 - px, y + 0.5 - py) + c,
    // the rotation and scale of the sprite (sprite y up, screen y down).
    const float h = 0.5f * float(atlas_.resolution()), k = h / s.radius;
    const float axx = k * s.cosR, axy = k * s.sinR, ayx = -k * s.sinR, ayy = k * s.cosR, c0 = h - 0.5f;
    const int ya = std::max(tile.y0, int(std::floor(s.py - s.radius))), yb = std::min(tile.y1, int(std::ceil(s.py + s.radius)));
    const float r2 = s.radius * s.radius;
    for (int y = ya; y < yb; ++y) {
        const float dy = float(y) + 0.5f - s.py;
        if (dy * dy >= r2) continue;
        // Only the pixels inside the sprite's disc (puffs lie inside it).
        const float half = std::sqrt(r2 - dy * dy);
        const int xa = std::max(tile.x0, int(std::ceil(s.px - half - 0.5f)));
        const int xb = std::min(tile.x1, int(std::floor(s.px + half - 0.5f)) + 1);
        float* px = tile.rgba.data() + (size_t(y - tile.y0) * size_t(tile.w) + size_t(xa - tile.x0)) * 4;
        float* pz = tile.depth.data() + size_t(y - tile.y0) * size_t(tile.w) + size_t(xa - tile.x0);
        float dx = float(xa) + 0.5f - s.px;
        for (int x = xa; x < xb; ++x, dx += 1.f, px += 4, ++pz) {
            float alpha, lit;
            atlas_.sampleTexel(s.sprite, axx * dx + axy * dy + c0, ayx * dx + ayy * dy + c0, alpha, lit);
            const float a = alpha * s.opacity;
            if (a <= 0.f) continue;
            // Premultiplied "over", back to front: C = c a + C (1 - a).
            const float wl = lit * s.opacity, t = 1.f - a;
            px[0] = s.colour.x * wl + px[0] * t;
            px[1] = s.colour.y * wl + px[1] * t;
            px[2] = s.colour.z * wl + px[2] * t;
            px[3] = a + px[3] * t;
            if (a > 0.3f) *pz = std::fmin(*pz, s.depth);
        }
    }
}

void SpriteRenderer::composite(render::Framebuffer& fb, const std::vector<Splat>& splats) const {
    const int ts = o_.tileSize, tx = (fb.width + ts - 1) / ts, ty = (fb.height + ts - 1) / ts;
    // Bin splats by screen tile in depth order (sequential: the order inside a bin is the sort's).
    std::vector<std::vector<uint32_t>> bins(size_t(tx) * size_t(ty));
    for (size_t i = 0; i < splats.size(); ++i) {
        const Splat& s = splats[i];
        const int bx0 = std::max(0, int((s.px - s.radius) / float(ts))), by0 = std::max(0, int((s.py - s.radius) / float(ts)));
        const int bx1 = std::min(tx - 1, int((s.px + s.radius) / float(ts))), by1 = std::min(ty - 1, int((s.py + s.radius) / float(ts)));
        for (int by = by0; by <= by1; ++by)
            for (int bx = bx0; bx <= bx1; ++bx) bins[size_t(by) * size_t(tx) + size_t(bx)].push_back(uint32_t(i));
    }
    tbb::parallel_for(tbb::blocked_range<int>(0, tx * ty, 1), [&](const tbb::blocked_range<int>& r) {
        for (int t = r.begin(); t < r.end(); ++t) {
            const int x0 = (t % tx) * ts, y0 = (t / tx) * ts;
            const int x1 = std::min(x0 + ts, fb.width), y1 = std::min(y0 + ts, fb.height);
            Tile tile(x0, y0, x1, y1);
            for (uint32_t idx : bins[size_t(t)]) drawSplat(tile, splats[idx]);
            tile.store(fb);
            // Sprites over the background: beauty = volume + background * transmittance.
            for (int y = y0; y < y1; ++y)
                for (int x = x0; x < x1; ++x) {
                    const float* vol = fb.px(fb.volume, 4, x, y);
                    float* b = fb.px(fb.beauty, 4, x, y);
                    float* g = fb.px(fb.ground, 3, x, y);
                    const float T = 1.f - vol[3];
                    for (int c = 0; c < 3; ++c) {
                        b[c] = vol[c] + b[c] * T;
                        g[c] *= T;
                    }
                    b[3] = b[3] >= 1.f ? 1.f : vol[3];
                }
        }
    });
}

render::Framebuffer SpriteRenderer::render(const FunnelShape& shape, const std::vector<ParticleInstance>& particles,
                                           const FootageView& footage, PreviewStats* stats) const {
    const auto t0 = Clock::now();
    render::Framebuffer fb(o_.width, o_.height);
    background(fb, shape);
    const double tBackground = since(t0);
    const auto t1 = Clock::now();
    const std::vector<Splat> s = splats(shape, particles, footage);
    const double tParticles = since(t1);
    const auto t2 = Clock::now();
    composite(fb, s);
    if (stats) {
        stats->backgroundSeconds = tBackground;
        stats->particleSeconds = tParticles;
        stats->compositeSeconds = since(t2);
        stats->totalSeconds = since(t0);
        stats->particles = s.size();
    }
    return fb;
}

}  // namespace tornado::preview
