// The volume + surface integrator. Radiance units follow the sun: a surface facing a sun of
// intensity E reflects E * albedo / pi; the medium scatters sigma_s * E * phase.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "tornado/render/renderer.h"
#include "tornado/render/shadow_cache.h"

namespace tornado::render {

Framebuffer::Framebuffer(int w, int h)
    : width(w), height(h), beauty(size_t(w) * h * 4, 0.f), volume(size_t(w) * h * 4, 0.f),
      ground(size_t(w) * h * 3, 0.f), debris(size_t(w) * h * 3, 0.f),
      depth(size_t(w) * h, std::numeric_limits<float>::infinity()) {}

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

/// One camera sample's result.
struct SampleResult {
    Vec3f volume, surface, sky;
    Vec3f T{1.f};
    SurfaceKind kind = SurfaceKind::None;
    float depth = kInf;
};

/// Per-tile scratch: a density cursor and a span list.
struct Scratch {
    explicit Scratch(const DensityField& f) : density(f) {}
    DensityField::Sampler density;
    std::vector<Span> spans, shadowSpans;
};

class Integrator {
public:
    Integrator(const FrameScene& scene, const Camera& camera, const RenderOptions& o)
        : scene_(scene), field_(scene.density), camera_(camera), o_(o), m_(o.medium) {
        sunDir_ = normalize(Vec3f(o.sun.direction));
        sunE_ = o.sun.color * o.sun.intensity;
        sigmaS_ = m_.sigmaS * m_.densityScale;
        sigmaT_ = (m_.sigmaS + m_.sigmaA) * m_.densityScale;
        skyAvg_ = (o.sky.zenith + o.sky.horizon) * (0.5f * o.sky.ambient);
        grey_ = sigmaT_.x == sigmaT_.y && sigmaT_.y == sigmaT_.z;
        voxel_ = float(field_.voxelSize());
        step_ = m_.stepVoxels * voxel_;
    }

    /// Bakes the transmittance caches the chosen modes need; returns the node count.
    size_t bake() {
        if (field_.empty()) return 0;
        const size_t maxCells = 8000000;
        const bool needSun = m_.mode == VolumeMode::March && m_.shadow == ShadowMode::Cache;
        if (needSun) sunCache_ = TransmittanceCache(field_, sunDir_, m_.cacheVoxels * voxel_, maxCells);
        if (maxComponent(skyAvg_) > 0)
            upCache_ = TransmittanceCache(field_, Vec3f{0, 1, 0}, 2.f * m_.cacheVoxels * voxel_, maxCells / 4);
        return sunCache_.nodes() + upCache_.nodes();
    }

    void renderTile(Framebuffer& fb, int x0, int y0, int x1, int y1) const {
        Scratch s(field_);
        for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1; ++x) renderPixel(fb, x, y, s);
    }

    SampleResult trace(const Ray& ray, PixelRng& rng, Scratch& s) const;
    Vec3f marchTransmittance(const Ray& ray, float t0, float t1, Scratch& s) const;
    Vec3f ratioTransmittance(const Ray& ray, float t0, float t1, PixelRng& rng, Scratch& s) const;

private:
    void renderPixel(Framebuffer& fb, int x, int y, Scratch& s) const;
    void marchVolume(const Ray& ray, float tEnd, PixelRng& rng, Scratch& s, SampleResult& r) const;
    void trackVolume(const Ray& ray, float tEnd, PixelRng& rng, Scratch& s, SampleResult& r) const;
    Vec3f inScatter(const Vec3f& p, const Ray& ray, PixelRng& rng, Scratch& s) const;
    Vec3f sunTransmittance(const Vec3f& p, PixelRng& rng, Scratch& s) const;
    float sunOpticalDepthRay(const Vec3f& p, PixelRng& rng, Scratch& s) const;
    Vec3f skyOcclusion(const Vec3f& p) const {
        return upCache_.empty() ? Vec3f{1.f} : expNeg(sigmaT_ * (0.5f * upCache_.opticalDepth(p)));
    }
    /// exp(-sigma * x) per channel; one exp when the medium is grey (the common case).
    Vec3f attenuation(const Vec3f& sigma, float x) const {
        if (grey_) return Vec3f{std::exp(-sigma.x * x)};
        return expNeg(sigma * x);
    }
    Vec3f shadeSurface(const SurfaceHit& hit, PixelRng& rng, Scratch& s) const;
    Vec3f groundAlbedo(const Vec3f& p) const;
    Vec3f skyRadiance(const Vec3f& dir) const;

    const FrameScene& scene_;
    const DensityField& field_;
    const Camera& camera_;
    const RenderOptions& o_;
    const MediumOptions& m_;
    Vec3f sunDir_, sunE_, sigmaS_, sigmaT_, skyAvg_;
    float voxel_ = 1, step_ = 1;
    bool grey_ = false;
    TransmittanceCache sunCache_, upCache_;
};

void Integrator::renderPixel(Framebuffer& fb, int x, int y, Scratch& s) const {
    const uint64_t pixel = uint64_t(y) * uint64_t(fb.width) + uint64_t(x);
    Vec3f vol, ground, debris, sky, T;
    float cover = 0, depth = kInf;
    for (int k = 0; k < o_.samples; ++k) {
        PixelRng rng(o_.seed, scene_.frame, pixel, uint32_t(k));
        const float jx = o_.samples == 1 ? 0.5f : rng.next(), jy = o_.samples == 1 ? 0.5f : rng.next();
        const SampleResult r = trace(camera_.generateRay(float(x) + jx, float(y) + jy), rng, s);
        vol += r.volume;
        T += r.T;
        sky += r.sky * r.T;
        if (r.kind == SurfaceKind::Ground) ground += r.surface * r.T;
        if (r.kind == SurfaceKind::Debris) debris += r.surface * r.T;
        cover += r.kind == SurfaceKind::None ? 1.f - average(r.T) : 1.f;
        depth = std::fmin(depth, r.depth);
    }
    const float inv = 1.f / float(o_.samples);
    vol *= inv; ground *= inv; debris *= inv; sky *= inv; T *= inv;
    const Vec3f beauty = vol + ground + debris + sky;
    float* b = fb.px(fb.beauty, 4, x, y);
    float* v = fb.px(fb.volume, 4, x, y);
    float* g = fb.px(fb.ground, 3, x, y);
    float* d = fb.px(fb.debris, 3, x, y);
    for (int c = 0; c < 3; ++c) {
        b[c] = beauty[c];
        v[c] = vol[c];
        g[c] = ground[c];
        d[c] = debris[c];
    }
    b[3] = cover * inv;
    v[3] = 1.f - average(T);
    fb.depth[size_t(y) * fb.width + x] = depth;
}

SampleResult Integrator::trace(const Ray& ray, PixelRng& rng, Scratch& s) const {
    SampleResult r;
    SurfaceHit hit;
    float tEnd = kInf;
    if (scene_.geometry && scene_.geometry->intersect(ray, 0.f, kInf, hit)) {
        tEnd = hit.t;
        r.kind = hit.kind;
    }
    if (!field_.empty()) {
        if (m_.mode == VolumeMode::Reference)
            trackVolume(ray, tEnd, rng, s, r);
        else
            marchVolume(ray, tEnd, rng, s, r);
    }
    if (r.kind != SurfaceKind::None) {
        r.surface = shadeSurface(hit, rng, s);
        r.depth = std::fmin(r.depth, camera_.depth(hit.position));
    } else if (o_.sky.visible) {
        r.sky = skyRadiance(ray.dir);
    }
    return r;
}

void Integrator::marchVolume(const Ray& ray, float tEnd, PixelRng& rng, Scratch& s, SampleResult& r) const {
    field_.spans(ray, 0.f, tEnd, s.spans);
    const float jitter = rng.next();
    long last = -1;
    for (const Span& span : s.spans) {
        // Fixed step lattice along the whole ray, one stratified sample per step.
        for (long k = std::max(last + 1, long(std::floor(span.t0 / step_))); float(k) * step_ < span.t1; ++k) {
            const float a = float(k) * step_, b = std::fmin(float(k + 1) * step_, tEnd);
            const float t = a + jitter * (b - a);
            if (t < span.t0) continue;
            if (t >= span.t1) break;
            last = k;
            const Vec3f p = ray.at(t);
            const float d = s.density(p);
            if (!(d > 0)) continue;
            const Vec3f sigT = sigmaT_ * d;
            const Vec3f Tstep = attenuation(sigmaT_, d * (b - a));
            const Vec3f Ls = inScatter(p, ray, rng, s);
            for (int c = 0; c < 3; ++c)
                if (sigT[c] > 0) r.volume[c] += r.T[c] * (1.f - Tstep[c]) * (sigmaS_[c] / sigmaT_[c]) * Ls[c];
            const float before = average(r.T);
            r.T *= Tstep;
            if (before >= 0.5f && average(r.T) < 0.5f) r.depth = camera_.depth(p);
            if (maxComponent(r.T) < m_.transmittanceCutoff) return;
        }
    }
}

void Integrator::trackVolume(const Ray& ray, float tEnd, PixelRng& rng, Scratch& s, SampleResult& r) const {
    // Ratio tracking on the majorant's Poisson process: every tentative collision adds
    // T * sigma_s * L / sigma_bar (unbiased by Campbell/Mecke), then T *= 1 - sigma_t / sigma_bar.
    field_.spans(ray, 0.f, tEnd, s.spans);
    const float sigMax = maxComponent(sigmaT_);
    for (const Span& span : s.spans) {
        const float sBar = span.majorant * sigMax;
        if (!(sBar > 0)) continue;
        for (float t = span.t0;;) {
            t -= std::log(1.f - rng.next()) / sBar;
            if (t >= span.t1) break;
            const Vec3f p = ray.at(t);
            const float d = s.density(p);
            if (!(d > 0)) continue;
            const Vec3f Ls = inScatter(p, ray, rng, s);
            r.volume += r.T * sigmaS_ * Ls * (d / sBar);
            const float before = average(r.T);
            r.T *= Vec3f{1.f} - sigmaT_ * (d / sBar);
            if (before >= 0.5f && average(r.T) < 0.5f) r.depth = camera_.depth(p);
            if (maxComponent(r.T) < 0.05f) {  // Russian roulette keeps the estimator unbiased
                if (rng.next() < 0.5f) {
                    r.T = Vec3f{0.f};
                    return;
                }
                r.T *= 2.f;
            }
        }
    }
}

Vec3f Integrator::inScatter(const Vec3f& p, const Ray& ray, PixelRng& rng, Scratch& s) const {
    const float cosTheta = dot(sunDir_, ray.dir);
    Vec3f sun;
    if (m_.mode == VolumeMode::Reference || m_.shadow == ShadowMode::Ray || m_.multiScatterOctaves == 1) {
        sun = sunTransmittance(p, rng, s) * henyeyGreenstein(cosTheta, m_.g);
    } else {
        // Wrenninge's multiple-scattering octaves: octave i scatters a^i as much, sees b^i of the
        // optical depth and a phase of c^i g (a = b = c = 1/2).
        const float tau = sunCache_.opticalDepth(p);
        float a = 1, b = 1, c = 1;
        for (int i = 0; i < m_.multiScatterOctaves; ++i, a *= 0.5f, b *= 0.5f, c *= 0.5f)
            sun += attenuation(sigmaT_, b * tau) * (a * henyeyGreenstein(cosTheta, c * m_.g));
    }
    return sun * sunE_ + skyAvg_ * skyOcclusion(p);
}

Vec3f Integrator::sunTransmittance(const Vec3f& p, PixelRng& rng, Scratch& s) const {
    if (field_.empty()) return Vec3f{1.f};
    if (m_.mode == VolumeMode::Reference) return ratioTransmittance({p, sunDir_}, 0.f, kInf, rng, s);
    if (m_.shadow == ShadowMode::Cache) return attenuation(sigmaT_, sunCache_.opticalDepth(p));
    return attenuation(sigmaT_, sunOpticalDepthRay(p, rng, s));
}

float Integrator::sunOpticalDepthRay(const Vec3f& p, PixelRng& rng, Scratch& s) const {
    const Ray ray{p, sunDir_};
    field_.spans(ray, 0.f, kInf, s.shadowSpans);
    const float h = m_.shadowStepVoxels * voxel_, jitter = rng.next();
    const float tauMax = 7.f / std::fmax(1e-6f, std::fmin(sigmaT_.x, std::fmin(sigmaT_.y, sigmaT_.z)));
    float tau = 0;
    for (const Span& span : s.shadowSpans) {
        for (float t = span.t0 + jitter * h; t < span.t1; t += h) tau += h * s.density(ray.at(t));
        if (tau > tauMax) break;
    }
    return tau;
}

Vec3f Integrator::ratioTransmittance(const Ray& ray, float t0, float t1, PixelRng& rng, Scratch& s) const {
    field_.spans(ray, t0, t1, s.shadowSpans);
    const float sigMax = maxComponent(sigmaT_);
    Vec3f T{1.f};
    for (const Span& span : s.shadowSpans) {
        const float sBar = span.majorant * sigMax;
        if (!(sBar > 0)) continue;
        for (float t = span.t0;;) {
            t -= std::log(1.f - rng.next()) / sBar;
            if (t >= span.t1) break;
            T *= Vec3f{1.f} - sigmaT_ * (s.density(ray.at(t)) / sBar);
            if (maxComponent(T) < 0.05f) {
                if (rng.next() < 0.5f) return Vec3f{0.f};
                T *= 2.f;
            }
        }
    }
    return T;
}

Vec3f Integrator::marchTransmittance(const Ray& ray, float t0, float t1, Scratch& s) const {
    field_.spans(ray, t0, t1, s.spans);
    Vec3f tau;
    for (const Span& span : s.spans)
        for (long k = long(std::floor(span.t0 / step_)); float(k) * step_ < span.t1; ++k) {
            const float a = std::fmax(float(k) * step_, span.t0), b = std::fmin(float(k + 1) * step_, span.t1);
            if (b > a) tau += sigmaT_ * (s.density(ray.at(0.5f * (a + b))) * (b - a));
        }
    return expNeg(tau);
}

Vec3f Integrator::shadeSurface(const SurfaceHit& hit, PixelRng& rng, Scratch& s) const {
    const Vec3f albedo = hit.kind == SurfaceKind::Ground ? groundAlbedo(hit.position)
                                                         : scene_.geometry->debrisAlbedo(hit.instance);
    const Vec3f p = hit.position + hit.normal * (1e-3f + 1e-5f * hit.t);
    const float cosS = dot(hit.normal, sunDir_);
    Vec3f direct;
    if (cosS > 0 && !scene_.geometry->occluded({p, sunDir_}, 0.f, kInf))
        direct = sunE_ * sunTransmittance(p, rng, s) * cosS;
    // A uniform sky of radiance L gives pi * L irradiance on an open surface.
    const Vec3f ambient = skyAvg_ * skyOcclusion(p) * kPi;
    return albedo * (direct + ambient) * (1.f / kPi);
}

Vec3f Integrator::groundAlbedo(const Vec3f& p) const {
    const GroundOptions& g = o_.ground;
    const float s = float(1.0 / g.tileMeters);
    if (g.texture == GroundTexture::Solid) return g.color;
    const float fx = std::floor(p.x * s), fz = std::floor(p.z * s);
    if (g.texture == GroundTexture::Checker)
        return (long(fx) + long(fz)) % 2 == 0 ? g.color : g.color2;
    // "Fields": a patchwork of plots, each a mix of the two colours from a hash of the plot.
    const uint64_t h = mix64(uint64_t(int64_t(fx)) * 0x9E3779B1ULL ^ uint64_t(int64_t(fz)));
    const float w = float(h >> 40) * (1.f / 16777216.f);
    return g.color * w + g.color2 * (1.f - w);
}

Vec3f Integrator::skyRadiance(const Vec3f& dir) const {
    const float up = std::fmax(0.f, dir.y);
    const float w = std::sqrt(up);
    const Vec3f c = o_.sky.horizon * (1.f - w) + o_.sky.zenith * w;
    return dir.y < 0 ? o_.sky.horizon * 0.6f : c;
}

}  // namespace

Framebuffer renderFrame(const FrameScene& scene, const Camera& camera, const RenderOptions& o, RenderStats* stats) {
    using clock = std::chrono::steady_clock;
    const auto start = clock::now();
    Integrator integrator(scene, camera, o);
    const size_t nodes = integrator.bake();
    const auto baked = clock::now();
    Framebuffer fb(o.width, o.height);
    const int ts = o.tileSize, tx = (o.width + ts - 1) / ts, ty = (o.height + ts - 1) / ts;
    tbb::parallel_for(tbb::blocked_range<int>(0, tx * ty, 1), [&](const tbb::blocked_range<int>& r) {
        for (int t = r.begin(); t < r.end(); ++t) {
            const int x0 = (t % tx) * ts, y0 = (t / tx) * ts;
            integrator.renderTile(fb, x0, y0, std::min(x0 + ts, o.width), std::min(y0 + ts, o.height));
        }
    });
    if (stats) {
        stats->cacheNodes = nodes;
        stats->cacheSeconds = std::chrono::duration<double>(baked - start).count();
        stats->renderSeconds = std::chrono::duration<double>(clock::now() - baked).count();
    }
    return fb;
}

Vec3f volumeTransmittance(const DensityField& field, const RenderOptions& o, const Ray& ray, float t0,
                          float t1, bool reference, int samples) {
    FrameScene scene;
    scene.density = field;
    const Camera camera(o.camera, o.width, o.height, field.bounds());
    Integrator integrator(scene, camera, o);
    Scratch s(field);
    if (!reference) return integrator.marchTransmittance(ray, t0, t1, s);
    Vec3f sum;
    for (int k = 0; k < samples; ++k) {
        PixelRng rng(o.seed, 0, 0, uint32_t(k));
        sum += integrator.ratioTransmittance(ray, t0, t1, rng, s);
    }
    return sum / float(samples);
}

}  // namespace tornado::render
