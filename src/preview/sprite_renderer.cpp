#include "tornado/preview/sprite_renderer.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>

#if defined(__x86_64__)
#include <immintrin.h>
#endif

#include "tornado/core/error.h"
#include "tornado/core/interrupt.h"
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
    double levelsPerMeter = 0;  // (kLevels - 1) / (y1 - y0)
    ShellTable(const FunnelShape& s, double outer) : y0(s.bottomY()), y1(s.topY()), outerRadii(outer) {
        levelsPerMeter = y1 > y0 ? (kLevels - 1) / (y1 - y0) : 0.0;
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
        const float lo[3] = {float(box.min.x), float(box.min.y), float(box.min.z)};
        const float hi[3] = {float(box.max.x), float(box.max.y), float(box.max.z)};
        return clipToSlabs(p, d, lo, hi, t0, t1) && t1 > t0;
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
            const double f = (double(q.y) - y0) * levelsPerMeter;
            const int k = std::clamp(int(f), 0, kLevels - 2);
            const double w = std::clamp(f - k, 0.0, 1.0);
            const Vec3 c = centre[k] * (1 - w) + centre[k + 1] * w;
            const double rf = radius[k] * (1 - w) + radius[k + 1] * w;
            // Inside the shell: innerRadii rf < r < outerRadii rf, compared squared (no root).
            const double ex = double(q.x) - c.x, ez = double(q.z) - c.z, r2 = ex * ex + ez * ez;
            const double lo = innerRadii * rf, hi = outerRadii * rf;
            // The wall (and sheath) is nearly opaque: about 8 optical depths per crossing.
            const double wall = (outerRadii - innerRadii) * rf;
            if (r2 > lo * lo && r2 < hi * hi && wall > 0) tau += float(8.0 * dt / wall);
        }
        return tau;
    }
};

/// The irradiance on the ground at p: E cos T_sun + pi L_sky, T_sun through the shell (no shell:
/// the unshadowed sun). `sunE` is the sun's irradiance times its cosine on the ground.
Vec3f groundLight(const Vec3f& p, const Vec3f& sun, const Vec3f& sunE, const Vec3f& ambient, const ShellTable* shell) {
    const Vec3f direct = sun.y > 0 ? sunE * std::exp(-(shell ? shell->shadowTau(p, sun) : 0.f)) : Vec3f{};
    return direct + ambient;
}

/// The renderer's ground: albedo (E cos T_sun + pi L_sky) / pi.
Vec3f groundRadiance(const Vec3f& albedo, const Vec3f& p, const Vec3f& sun, const Vec3f& sunE, const Vec3f& ambient,
                     const ShellTable* shell) {
    return albedo * groundLight(p, sun, sunE, ambient, shell) * (1.f / render::kPi);
}

/// Extinction per unit layer density (1/m): the render's default medium's, as the render gives
/// the volume layers (they take the medium without the funnel's calibration).
float layerExtinction() {
    const render::MediumOptions m;
    return average(m.sigmaS + m.sigmaA);
}

/// The ground points (x, z) whose ray toward the sun can cross the shell's box: the box (above
/// the ground) projected along the sun onto the ground lies inside this rectangle, padded. Every
/// other ground point sees the unshadowed sun (ShellTable::shadowTau is 0 there).
struct ShadowRegion {
    bool any = false;
    float x0 = 0, x1 = 0, z0 = 0, z1 = 0;
    ShadowRegion(const ShellTable& shell, const Vec3f& sun, double groundY) {
        if (sun.y <= 1e-4f) return;  // shadowTau is 0 everywhere
        const BBox3& b = shell.box;
        const double ylo = std::max(b.min.y, groundY), yhi = b.max.y;
        if (!(yhi > groundY)) return;
        double lx = 1e300, hx = -1e300, lz = 1e300, hz = -1e300;
        for (const double y : {ylo, yhi})
            for (const double x : {b.min.x, b.max.x})
                for (const double z : {b.min.z, b.max.z}) {
                    const double t = (y - groundY) / double(sun.y);
                    const double px = x - double(sun.x) * t, pz = z - double(sun.z) * t;
                    lx = std::min(lx, px);
                    hx = std::max(hx, px);
                    lz = std::min(lz, pz);
                    hz = std::max(hz, pz);
                }
        // Generous against the float rounding of the rays (~1e-4 m at these distances).
        const double pad = 0.5 + 1e-4 * std::max(hx - lx, hz - lz);
        any = true;
        x0 = float(lx - pad);
        x1 = float(hx + pad);
        z0 = float(lz - pad);
        z1 = float(hz + pad);
    }
    bool contains(const Vec3f& p) const { return any && p.x >= x0 && p.x <= x1 && p.z >= z0 && p.z <= z1; }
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
    const Point2 q = toFrame({p.x / metersPerPixel + 0.5 * fitWidth, bottomRow - p.y / metersPerPixel});
    const double fx = q.x * scaleX - 0.5, fy = q.y * scaleY - 0.5;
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
/// with its albedo, and the background as a frame without the funnel shows it (the sky's
/// radiance, or the ground lit by the unshadowed sun and the sky). Per frame only the ground
/// pixels that can lie in the funnel's shadow are lit again.
struct SpriteRenderer::Backdrop {
    std::vector<Vec3f> point, albedo;  // ground hit and albedo (unused for sky pixels)
    std::vector<float> beauty;  // RGBA: sky radiance (A 0; 0 for a hidden sky), or the unshadowed ground (A 1)
    std::vector<Vec3f> groundL;  // the unshadowed ground's radiance (0 for sky pixels)
    std::vector<float> depth;          // camera depth of the ground hit, +inf for sky
    std::vector<char> ground;          // 1 = the ray hits the ground
    Vec3f sun, sunE, ambient;  // the light of the ground's shading
};

SpriteRenderer::SpriteRenderer(const PreviewOptions& options, const SpriteAtlas& atlas, const render::Camera& camera)
    : o_(options), atlas_(atlas), camera_(camera), backdrop_(std::make_unique<Backdrop>()) {
    Backdrop& b = *backdrop_;
    const size_t n = size_t(o_.width) * size_t(o_.height);
    b.point.resize(n);
    b.albedo.resize(n);
    b.beauty.assign(n * 4, 0.f);
    b.groundL.resize(n);
    b.depth.assign(n, std::numeric_limits<float>::infinity());
    b.ground.assign(n, 0);
    b.sun = normalize(Vec3f(o_.sun.direction));
    b.sunE = o_.sun.color * (o_.sun.intensity * std::fmax(0.f, b.sun.y));
    b.ambient = (o_.sky.zenith + o_.sky.horizon) * (0.5f * o_.sky.ambient * render::kPi);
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
                float* bg = &b.beauty[i * 4];
                if (o_.ground.enabled && ray.dir.y < 0 && ray.origin.y > h && onPlane) {
                    b.point[i] = p;
                    b.albedo[i] = groundAlbedo(o_.ground, b.point[i]);
                    b.depth[i] = camera.depth(b.point[i]);
                    b.ground[i] = 1;
                    const Vec3f L = groundRadiance(b.albedo[i], b.point[i], b.sun, b.sunE, b.ambient, nullptr);
                    for (int c = 0; c < 3; ++c) bg[c] = L[c];
                    bg[3] = 1.f;
                    b.groundL[i] = L;
                } else if (o_.sky.visible) {
                    const Vec3f L = skyRadiance(o_.sky, ray.dir);
                    for (int c = 0; c < 3; ++c) bg[c] = L[c];
                }
            }
    });
}

SpriteRenderer::~SpriteRenderer() = default;

int layerNodePixels(int width) { return std::max(1, width / 120); }

void SpriteRenderer::drawLayers(const PreviewBackdrop& bd, ScreenLayer& layer) const {
    const int W = o_.width, H = o_.height, step = layerNodePixels(W);
    const int nx = (W - 1) / step + 2, ny = (H - 1) / step + 2;  // nodes at pixels 0, step, ... past the last
    constexpr size_t kNode = 6;  // premultiplied RGBA, depth (Z), where it lies along the ray
    std::vector<float> node(size_t(nx) * size_t(ny) * kNode, 0.f);
    const float sigmaT = layerExtinction();
    const float inf = std::numeric_limits<float>::infinity();
    tbb::parallel_for(tbb::blocked_range<int>(0, ny, 1), [&](const tbb::blocked_range<int>& rows) {
        struct Hit {
            float alpha, depth, at;
            Vec3f colour;
        };
        std::vector<Hit> hits;
        for (int j = rows.begin(); j < rows.end(); ++j)
            for (int i = 0; i < nx; ++i) {
                float* n = &node[(size_t(j) * size_t(nx) + size_t(i)) * kNode];
                n[4] = n[5] = inf;
                const render::Ray ray = camera_.generateRay(float(i * step) + 0.5f, float(j * step) + 0.5f);
                hits.clear();
                for (const PreviewBackdrop::Layer& l : bd.layers) {
                    const LayerHit h = l.layer->previewHit(*l.source, ray.origin.toDouble(), ray.dir.toDouble(), sigmaT);
                    if (!(h.alpha > 0)) continue;
                    const Vec3f c = l.field ? Vec3f(l.field->colour(h.point)) : l.colour * float(h.shade);
                    hits.push_back({h.alpha, h.alpha > 0.5f ? camera_.depth(Vec3f(h.point)) : inf,
                                    camera_.depth(Vec3f(h.middle)), c});
                }
                // Front to back by where each lies along the ray.
                std::sort(hits.begin(), hits.end(), [](const Hit& a, const Hit& b) { return a.at < b.at; });
                float T = 1;
                for (const Hit& h : hits) {
                    for (int k = 0; k < 3; ++k) n[k] += T * (h.colour[k] * h.alpha);
                    n[3] += T * h.alpha;
                    T *= 1 - h.alpha;
                    n[4] = std::fmin(n[4], h.depth);
                    n[5] = std::fmin(n[5], h.at);
                }
            }
    });
    // Every pixel: bilinear between its four nodes (depth: the nearest node's; where it lies: the
    // nodes' that have any layer, bilinear).
    layer.rgba.assign(size_t(W) * size_t(H) * 4, 0.f);
    layer.depth.assign(size_t(W) * size_t(H), inf);
    layer.at.assign(size_t(W) * size_t(H), inf);
    layer.step = step;
    layer.nx = nx;
    layer.nodeAt.resize(size_t(nx) * size_t(ny));
    for (size_t k = 0; k < layer.nodeAt.size(); ++k) layer.nodeAt[k] = node[k * kNode + 5];
    tbb::parallel_for(tbb::blocked_range<int>(0, H, 8), [&](const tbb::blocked_range<int>& rows) {
        for (int y = rows.begin(); y < rows.end(); ++y) {
            const int j = y / step;
            const float fy = float(y - j * step) / float(step);
            for (int x = 0; x < W; ++x) {
                const int i = x / step;
                const float fx = float(x - i * step) / float(step);
                const float* n00 = &node[(size_t(j) * size_t(nx) + size_t(i)) * kNode];
                const float *n10 = n00 + kNode, *n01 = n00 + size_t(nx) * kNode, *n11 = n01 + kNode;
                float* out = &layer.rgba[(size_t(y) * size_t(W) + size_t(x)) * 4];
                const float w00 = (1 - fx) * (1 - fy), w10 = fx * (1 - fy), w01 = (1 - fx) * fy, w11 = fx * fy;
                for (int k = 0; k < 4; ++k) out[k] = w00 * n00[k] + w10 * n10[k] + w01 * n01[k] + w11 * n11[k];
                const float* nearest = fy < 0.5f ? (fx < 0.5f ? n00 : n10) : (fx < 0.5f ? n01 : n11);
                layer.depth[size_t(y) * size_t(W) + size_t(x)] = nearest[4];
                if (!(out[3] > 0)) continue;
                const float* ns[4] = {n00, n10, n01, n11};
                const float ws[4] = {w00, w10, w01, w11};
                float at = 0, wAt = 0;
                for (int q = 0; q < 4; ++q)
                    if (ws[q] > 0 && ns[q][5] < inf) at += ws[q] * ns[q][5], wAt += ws[q];
                if (wAt > 0) layer.at[size_t(y) * size_t(W) + size_t(x)] = at / wAt;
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

/// A bin's pixels while sprites are composited into it (premultiplied R, G, B, A of the sprites in
/// front of the layers, and depth, one plane each, rows of w; R, G, B, A of those behind it, made
/// when the first is drawn), kept small and contiguous so the inner loop stays in cache. Without
/// layers every sprite is in front.
struct SpriteRenderer::Tile {
    int x0, y0, x1, y1, w;
    size_t n;  // pixels
    std::vector<float> planes;  // R, G, B, A, depth
    std::vector<float> behind;  // R, G, B, A of the sprites behind the layers (empty: none)
    /// Where the layers lies along each pixel's ray (ScreenLayer::at, the frame's rows of `stride`),
    /// and its least and greatest over the tile; null without layers.
    const float* layerAt = nullptr;
    size_t stride = 0;
    float layerMin = 0, layerMax = 0;
    Tile(int ax0, int ay0, int ax1, int ay1)
        : x0(ax0), y0(ay0), x1(ax1), y1(ay1), w(ax1 - ax0), n(size_t(w) * size_t(ay1 - ay0)), planes(n * 5, 0.f) {
        std::fill(planes.begin() + std::ptrdiff_t(4 * n), planes.end(), std::numeric_limits<float>::infinity());
    }
    float* plane(int c) { return planes.data() + size_t(c) * n; }
    const float* plane(int c) const { return planes.data() + size_t(c) * n; }
    /// Plane c (0..3) of the sprites behind the layers, made on first use.
    float* behindPlane(int c) {
        if (behind.empty()) behind.assign(n * 4, 0.f);
        return behind.data() + size_t(c) * n;
    }
};

namespace {

/// One row of a sprite over a tile row: pixels x in [xa, xb), texel coordinates affine in the
/// pixel's offset dx = x + 0.5 - px from the sprite's centre (dy fixed for the row).
struct SpanParams {
    const float* texels;  // the sprite's texels [y][x][alpha, lit]
    int res;
    float axx, axyDy, ayx, ayyDy, c0;  // fx = axx dx + (axy dy) + c0, fy = ayx dx + (ayy dy) + c0
    float px, opacity, depth;
    Vec3f colour;
};

/// Premultiplied "over", back to front: C = c a + C (1 - a), for the pixels of one span (R, G, B,
/// A, Z point at xa's pixel in the tile's planes). The scalar loop is the reference; the AVX2
/// one does the same float operations in the same order, eight pixels at a time (bit-identical).
void drawSpanScalar(const SpanParams& p, int xa, int xb, float* R, float* G, float* B, float* A, float* Z) {
    const int res = p.res;
    for (int x = xa; x < xb; ++x, ++R, ++G, ++B, ++A, ++Z) {
        const float dx = float(x) + 0.5f - p.px;
        const float fx = p.axx * dx + p.axyDy + p.c0, fy = p.ayx * dx + p.ayyDy + p.c0;
        // SpriteAtlas::sampleTexel: bilinear, the border texels empty.
        const float flx = std::floor(fx), fly = std::floor(fy);
        const int x0 = int(flx), y0 = int(fly);
        if (x0 < 0 || y0 < 0 || x0 + 1 >= res || y0 + 1 >= res) continue;
        const float tx = fx - flx, ty = fy - fly;
        const float* t0 = p.texels + (size_t(y0) * size_t(res) + size_t(x0)) * 2;
        const float* t1 = t0 + 2 * size_t(res);
        const float w00 = (1.f - tx) * (1.f - ty), w10 = tx * (1.f - ty), w01 = (1.f - tx) * ty, w11 = tx * ty;
        const float alpha = w00 * t0[0] + w10 * t0[2] + w01 * t1[0] + w11 * t1[2];
        const float lit = w00 * t0[1] + w10 * t0[3] + w01 * t1[1] + w11 * t1[3];
        const float a = alpha * p.opacity;
        if (a <= 0.f) continue;
        const float wl = lit * p.opacity, t = 1.f - a;
        *R = p.colour.x * wl + *R * t;
        *G = p.colour.y * wl + *G * t;
        *B = p.colour.z * wl + *B * t;
        *A = a + *A * t;
        if (a > 0.3f) *Z = *Z < p.depth ? *Z : p.depth;
    }
}

#if defined(__x86_64__)
__attribute__((target("avx2"))) void drawSpanAvx2(const SpanParams& p, int xa, int xb, float* R, float* G, float* B,
                                                  float* A, float* Z) {
    const __m256 one = _mm256_set1_ps(1.f), zero = _mm256_setzero_ps();
    const __m256 axx = _mm256_set1_ps(p.axx), axyDy = _mm256_set1_ps(p.axyDy), ayx = _mm256_set1_ps(p.ayx),
                 ayyDy = _mm256_set1_ps(p.ayyDy), c0 = _mm256_set1_ps(p.c0), half = _mm256_set1_ps(0.5f),
                 px = _mm256_set1_ps(p.px), opacity = _mm256_set1_ps(p.opacity), depth = _mm256_set1_ps(p.depth),
                 cr = _mm256_set1_ps(p.colour.x), cg = _mm256_set1_ps(p.colour.y), cb = _mm256_set1_ps(p.colour.z),
                 deep = _mm256_set1_ps(0.3f);
    const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7), below = _mm256_set1_epi32(p.res - 1),
                  minus1 = _mm256_set1_epi32(-1), res2 = _mm256_set1_epi32(2 * p.res);
    for (int x = xa; x < xb; x += 8, R += 8, G += 8, B += 8, A += 8, Z += 8) {
        const __m256i xi = _mm256_add_epi32(_mm256_set1_epi32(x), lane);
        const __m256i inSpan = _mm256_cmpgt_epi32(_mm256_set1_epi32(xb), xi);  // lanes with x < xb
        const __m256 dx = _mm256_sub_ps(_mm256_add_ps(_mm256_cvtepi32_ps(xi), half), px);
        const __m256 fx = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(axx, dx), axyDy), c0);
        const __m256 fy = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(ayx, dx), ayyDy), c0);
        const __m256 flx = _mm256_floor_ps(fx), fly = _mm256_floor_ps(fy);
        const __m256i x0 = _mm256_cvttps_epi32(flx), y0 = _mm256_cvttps_epi32(fly);
        // 0 <= x0 <= res - 2 and the same for y0 (floats beyond int range convert to INT_MIN: outside).
        const __m256i inside =
            _mm256_and_si256(_mm256_and_si256(_mm256_cmpgt_epi32(x0, minus1), _mm256_cmpgt_epi32(y0, minus1)),
                             _mm256_and_si256(_mm256_cmpgt_epi32(below, x0), _mm256_cmpgt_epi32(below, y0)));
        const __m256i live = _mm256_and_si256(inside, inSpan);
        if (_mm256_testz_si256(live, live)) continue;
        const __m256 tx = _mm256_sub_ps(fx, flx), ty = _mm256_sub_ps(fy, fly);
        // Texel index of (x0, y0): (y0 res + x0) 2, dead lanes at 0.
        const __m256i idx = _mm256_and_si256(
            live, _mm256_slli_epi32(_mm256_add_epi32(_mm256_mullo_epi32(y0, _mm256_set1_epi32(p.res)), x0), 1));
        const float* t = p.texels;
        const __m256 a00 = _mm256_i32gather_ps(t, idx, 4), l00 = _mm256_i32gather_ps(t + 1, idx, 4);
        const __m256 a10 = _mm256_i32gather_ps(t + 2, idx, 4), l10 = _mm256_i32gather_ps(t + 3, idx, 4);
        const __m256i idx1 = _mm256_add_epi32(idx, res2);
        const __m256 a01 = _mm256_i32gather_ps(t, idx1, 4), l01 = _mm256_i32gather_ps(t + 1, idx1, 4);
        const __m256 a11 = _mm256_i32gather_ps(t + 2, idx1, 4), l11 = _mm256_i32gather_ps(t + 3, idx1, 4);
        const __m256 ux = _mm256_sub_ps(one, tx), uy = _mm256_sub_ps(one, ty);
        const __m256 w00 = _mm256_mul_ps(ux, uy), w10 = _mm256_mul_ps(tx, uy), w01 = _mm256_mul_ps(ux, ty),
                     w11 = _mm256_mul_ps(tx, ty);
        const __m256 alpha = _mm256_add_ps(
            _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(w00, a00), _mm256_mul_ps(w10, a10)), _mm256_mul_ps(w01, a01)),
            _mm256_mul_ps(w11, a11));
        const __m256 lit = _mm256_add_ps(
            _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(w00, l00), _mm256_mul_ps(w10, l10)), _mm256_mul_ps(w01, l01)),
            _mm256_mul_ps(w11, l11));
        const __m256 a = _mm256_mul_ps(alpha, opacity);
        const __m256 draw = _mm256_and_ps(_mm256_castsi256_ps(live), _mm256_cmp_ps(a, zero, _CMP_GT_OQ));
        if (_mm256_testz_ps(draw, draw)) continue;
        const __m256i store = _mm256_castps_si256(draw);
        const __m256 wl = _mm256_mul_ps(lit, opacity), tr = _mm256_sub_ps(one, a);
        const __m256 r = _mm256_maskload_ps(R, store), g = _mm256_maskload_ps(G, store),
                     b = _mm256_maskload_ps(B, store), al = _mm256_maskload_ps(A, store),
                     z = _mm256_maskload_ps(Z, store);
        _mm256_maskstore_ps(R, store, _mm256_add_ps(_mm256_mul_ps(cr, wl), _mm256_mul_ps(r, tr)));
        _mm256_maskstore_ps(G, store, _mm256_add_ps(_mm256_mul_ps(cg, wl), _mm256_mul_ps(g, tr)));
        _mm256_maskstore_ps(B, store, _mm256_add_ps(_mm256_mul_ps(cb, wl), _mm256_mul_ps(b, tr)));
        _mm256_maskstore_ps(A, store, _mm256_add_ps(a, _mm256_mul_ps(al, tr)));
        // z < depth ? z : depth, where a > 0.3.
        const __m256i nearer = _mm256_castps_si256(_mm256_and_ps(draw, _mm256_cmp_ps(a, deep, _CMP_GT_OQ)));
        _mm256_maskstore_ps(Z, nearer, _mm256_blendv_ps(depth, z, _mm256_cmp_ps(z, depth, _CMP_LT_OQ)));
    }
}
#endif

std::atomic<bool> gScalarSprites{false};

}  // namespace

void useScalarSprites(bool scalar) { gScalarSprites = scalar; }

void SpriteRenderer::drawSplat(Tile& tile, const Splat& s) const {
    // Texel coordinates are affine in the pixel position: (fx, fy) = A (x + 0.5 - px, y + 0.5 - py) + c,
    // the rotation and scale of the sprite (sprite y up, screen y down).
    const float h = 0.5f * float(atlas_.resolution()), k = h / s.radius;
    const float axx = k * s.cosR, axy = k * s.sinR, ayx = -k * s.sinR, ayy = k * s.cosR, c0 = h - 0.5f;
    const int ya = std::max(tile.y0, int(std::floor(s.py - s.radius))), yb = std::min(tile.y1, int(std::ceil(s.py + s.radius)));
    const float r2 = s.radius * s.radius;
#if defined(__x86_64__)
    static const bool avx2 = __builtin_cpu_supports("avx2");
    const bool simd = avx2 && !gScalarSprites.load(std::memory_order_relaxed);
#else
    const bool simd = false;
#endif
    SpanParams p{
        atlas_.texel(s.sprite, 0, 0), atlas_.resolution(), axx, 0, ayx, 0, c0, s.px, s.opacity, s.depth, s.colour};
    // Pixels [a, b) of the row whose first is tile pixel `at`, into the sprites in front of the
    // layers or behind them (the depth plane is theirs together).
    const auto span = [&](bool behind, int a, int b, size_t at) {
        float* C = behind ? tile.behindPlane(0) : tile.plane(0);  // R; G, B, A n apart
        float *R = C + at, *G = C + tile.n + at, *B = C + 2 * tile.n + at, *A = C + 3 * tile.n + at,
              *Z = tile.plane(4) + at;
#if defined(__x86_64__)
        if (simd) return drawSpanAvx2(p, a, b, R, G, B, A, Z);
#endif
        drawSpanScalar(p, a, b, R, G, B, A, Z);
    };
    // In front of the layers over the whole tile, behind it, or each pixel as its layers lies.
    const bool front = !tile.layerAt || s.depth < tile.layerMin, behind = !front && !(s.depth < tile.layerMax);
    for (int y = ya; y < yb; ++y) {
        const float dy = float(y) + 0.5f - s.py;
        if (dy * dy >= r2) continue;
        // Only the pixels inside the sprite's disc (puffs lie inside it).
        const float half = std::sqrt(r2 - dy * dy);
        const int xa = std::max(tile.x0, int(std::ceil(s.px - half - 0.5f)));
        const int xb = std::min(tile.x1, int(std::floor(s.px + half - 0.5f)) + 1);
        if (xa >= xb) continue;
        p.axyDy = axy * dy;
        p.ayyDy = ayy * dy;
        const size_t at = size_t(y - tile.y0) * size_t(tile.w) + size_t(xa - tile.x0);
        if (front || behind) {
            span(behind, xa, xb, at);
            continue;
        }
        // The runs of pixels on either side of the layers.
        const float* layerAt = tile.layerAt + size_t(y) * tile.stride;
        for (int a = xa; a < xb;) {
            const bool back = !(s.depth < layerAt[a]);
            int b = a + 1;
            while (b < xb && !(s.depth < layerAt[b]) == back) ++b;
            span(back, a, b, at + size_t(a - xa));
            a = b;
        }
    }
}

void SpriteRenderer::composite(render::Framebuffer& fb, const FunnelShape& shape, const std::vector<Splat>& splats,
                               bool beautyOnly, const PreviewBackdrop& bd, const ScreenLayer* layers) const {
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
    // The funnel's shadow on the ground: only the ground pixels in its region are lit again.
    double outer = 1.0;
    for (const ParticleLayer& l : o_.particles.layers) outer = std::fmax(outer, 1.0 + l.offsetRadii);
    const ShellTable shell(shape, outer + 0.1);
    const Backdrop& b = *backdrop_;
    const ShadowRegion region(shell, b.sun, o_.ground.heightMeters);
    const size_t W = size_t(fb.width);
    tbb::parallel_for(tbb::blocked_range<int>(0, tx * ty, 1), [&](const tbb::blocked_range<int>& r) {
        for (int t = r.begin(); t < r.end(); ++t) {
            throwIfInterrupted();  // TBB cancels the other tiles and rethrows it here
            const int x0 = (t % tx) * ts, y0 = (t / tx) * ts;
            const int x1 = std::min(x0 + ts, fb.width), y1 = std::min(y0 + ts, fb.height);
            Tile tile(x0, y0, x1, y1);
            if (layers) {
                // Bounds of where the layers lies over the tile from the nodes its pixels are
                // interpolated from (a pixel's is between its nodes', or +inf where one is).
                tile.layerAt = layers->at.data();
                tile.stride = W;
                tile.layerMin = std::numeric_limits<float>::infinity();
                tile.layerMax = -tile.layerMin;
                for (int j = y0 / layers->step; j <= (y1 - 1) / layers->step + 1; ++j)
                    for (int i = x0 / layers->step; i <= (x1 - 1) / layers->step + 1; ++i) {
                        const float a = layers->nodeAt[size_t(j) * size_t(layers->nx) + size_t(i)];
                        tile.layerMin = std::fmin(tile.layerMin, a);
                        tile.layerMax = std::fmax(tile.layerMax, a);
                    }
            }
            for (uint32_t idx : bins[size_t(t)]) drawSplat(tile, splats[idx]);
            const float* behind = tile.behind.empty() ? nullptr : tile.behind.data();
            // Every pixel: the sprites in front of the layers over the layers over the sprites behind it
            // over the background (beauty), the sprites and the layers (volume; the sprites as seen,
            // held out by the layers, in mainAlpha), the ground behind them (times their
            // transmittance), the nearer depth. No debris: that layer stays as it is (zeros).
            for (int y = y0; y < y1; ++y)
                for (int x = x0; x < x1; ++x) {
                    const size_t i = size_t(y) * W + size_t(x);
                    const size_t k = size_t(y - y0) * size_t(tile.w) + size_t(x - x0);
                    float vol[4] = {tile.plane(0)[k], tile.plane(1)[k], tile.plane(2)[k], tile.plane(3)[k]};
                    float spriteAlpha = vol[3];
                    float z = tile.plane(4)[k];
                    if (behind) {
                        const float* d = &layers->rgba[i * 4];
                        const float* back = behind + k;  // planes n apart
                        const float Ts = 1.f - vol[3], Td = 1.f - d[3], Ab = back[3 * tile.n];
                        for (int c = 0; c < 3; ++c) vol[c] += (d[c] + back[size_t(c) * tile.n] * Td) * Ts;
                        spriteAlpha = vol[3] + Ab * Ts * Td;  // funnel.A: held out by the layers in front (the render's)
                        vol[3] = 1.f - Ts * Td * (1.f - Ab);
                        z = std::fmin(z, layers->depth[i]);
                    } else if (layers) {
                        const float* d = &layers->rgba[i * 4];
                        const float Ts = 1.f - vol[3];
                        for (int c = 0; c < 3; ++c) vol[c] += d[c] * Ts;
                        vol[3] = 1.f - Ts * (1.f - d[3]);
                        z = std::fmin(z, layers->depth[i]);
                    }
                    const float* bg = &b.beauty[i * 4];
                    Vec3f gl = b.groundL[i];
                    Vec3f lit;
                    if (b.ground[i]) {
                        const bool shadowed = region.contains(b.point[i]);
                        Vec3f plate;
                        if (bd.plate && render::plateColourAt(*bd.plate, *bd.plateCamera, b.point[i], plate)) {
                            // The render's plate ground: darkened by the funnel's shadow alone.
                            lit = shadowed ? render::plateGround(
                                                 plate, groundLight(b.point[i], b.sun, b.sunE, b.ambient, &shell),
                                                 groundLight(b.point[i], b.sun, b.sunE, b.ambient, nullptr))
                                           : plate;
                            gl = lit;
                            bg = nullptr;
                        } else if (shadowed) {
                            lit = groundRadiance(b.albedo[i], b.point[i], b.sun, b.sunE, b.ambient, &shell);
                            gl = lit;
                            bg = nullptr;
                        }
                    }
                    float* out = fb.beauty.data() + i * 4;
                    const float T = 1.f - vol[3];
                    for (int c = 0; c < 3; ++c) out[c] = vol[c] + (bg ? bg[c] : lit[c]) * T;
                    out[3] = (bg ? bg[3] : 1.f) >= 1.f ? 1.f : vol[3];
                    if (beautyOnly) continue;
                    float* v = fb.volume.data() + i * 4;
                    float* g = fb.ground.data() + i * 3;
                    for (int c = 0; c < 3; ++c) {
                        v[c] = vol[c];
                        g[c] = gl[c] * T;
                    }
                    v[3] = vol[3];
                    if (layers) fb.mainAlpha[i] = spriteAlpha;
                    fb.depth[i] = b.depth[i] < z ? b.depth[i] : z;
                }
        }
    });
}

void SpriteRenderer::render(const FunnelShape& shape, const std::vector<ParticleInstance>& particles,
                            const FootageView& footage, render::Framebuffer& fb, PreviewStats* stats,
                            bool beautyOnly, const PreviewBackdrop& backdrop) const {
    if (fb.width != o_.width || fb.height != o_.height)
        throw InternalError("sprite preview: a " + std::to_string(fb.width) + "x" + std::to_string(fb.height) +
                            " framebuffer for a " + std::to_string(o_.width) + "x" + std::to_string(o_.height) +
                            " preview");
    const auto t0 = Clock::now();
    const std::vector<Splat> s = splats(shape, particles, footage);
    const double tParticles = since(t0);
    const auto tLayers = Clock::now();
    ScreenLayer layers;
    if (!backdrop.layers.empty()) {
        drawLayers(backdrop, layers);
        if (!beautyOnly && fb.mainAlpha.size() != size_t(fb.width) * size_t(fb.height))
            fb.mainAlpha.resize(size_t(fb.width) * size_t(fb.height));
    }
    const double layerSeconds = since(tLayers);
    const auto t1 = Clock::now();
    composite(fb, shape, s, beautyOnly, backdrop, backdrop.layers.empty() ? nullptr : &layers);
    if (stats) {
        stats->backgroundSeconds = 0;
        stats->layerSeconds = layerSeconds;
        stats->particleSeconds = tParticles;
        stats->compositeSeconds = since(t1);
        stats->totalSeconds = since(t0);
        stats->particles = s.size();
    }
}

render::Framebuffer SpriteRenderer::render(const FunnelShape& shape, const std::vector<ParticleInstance>& particles,
                                           const FootageView& footage, PreviewStats* stats,
                                           const PreviewBackdrop& backdrop) const {
    render::Framebuffer fb(o_.width, o_.height);
    render(shape, particles, footage, fb, stats, false, backdrop);
    return fb;
}

}  // namespace tornado::preview
