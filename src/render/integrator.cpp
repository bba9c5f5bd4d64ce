// The volume + surface integrator. Radiance units follow the sun: a surface facing a sun of
// intensity E reflects E * albedo / pi; the medium scatters sigma_s * E * phase.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#ifdef __SSE2__
#include <emmintrin.h>
#endif
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <thread>

#include "lit_blocks.h"
#include "lit_march.h"
#include "simd.h"
#include "tornado/core/interrupt.h"
#include "tornado/render/renderer.h"
#include "tornado/render/shadow_cache.h"

namespace tornado::render {

Framebuffer::Framebuffer(int w, int h)
    : width(w), height(h), beauty(size_t(w) * h * 4), volume(size_t(w) * h * 4), ground(size_t(w) * h * 3),
      debris(size_t(w) * h * 3), depth(size_t(w) * h, std::numeric_limits<float>::infinity()) {}

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

/// One camera sample's result.
struct SampleResult {
    Vec3f volume, surface, sky;
    Vec3f T{1.f};
    /// The main volume's opacity as seen (with other volumes): the light it stops, held out by
    /// what lies in front of it (the sum over its windows of T before the window times its opacity).
    Vec3f Amain{0.f};
    SurfaceKind kind = SurfaceKind::None;
    float depth = kInf;
};

/// Per-tile scratch: a density cursor and a span list.
struct Scratch {
    explicit Scratch(const VolumeGrid& f) : density(f) {}
    VolumeGrid::Sampler density;
    std::vector<Span> spans, shadowSpans;
};

/// Where `ray` is inside world box `b`: [t0, t1] with t0 >= 0; false when it misses.
bool rayBox(const Ray& ray, const BBox3& b, float& t0, float& t1) {
    if (b.empty()) return false;
    t0 = 0.f;
    t1 = kInf;
    const float lo[3] = {float(b.min.x), float(b.min.y), float(b.min.z)}, hi[3] = {float(b.max.x), float(b.max.y), float(b.max.z)};
    return clipToSlabs(ray.origin, ray.dir, lo, hi, t0, t1) && t1 >= t0;
}

/// The fraction of the sky's light that reaches under another volume whatever its depth: the
/// sky around the horizon, which lights a funnel and the ground from below a storm's deck.
constexpr float kOpenSkyUnderOthers = 0.35f;

/// A volume of its own (FrameScene::volumes): its grid, its caches toward the sun and up, and its
/// lit blocks, at its own voxel size.
struct Medium {
    const VolumeGrid* grid = nullptr;
    /// The volume's scattering: the medium's; its colour (Cd: the storm base as the plate shows
    /// it) tints it voxel by voxel in the lit blocks, relative to its mean.
    Vec3f sigmaS;
    const ColourVolume* colour = nullptr;
    float voxel = 1, step = 1;
    TransmittanceCache sun, up;
    LitBlocks lit;
    int rect[4] = {0, 0, 0, 0};
};

class Integrator {
public:
    Integrator(const FrameScene& scene, const Camera& camera, const RenderOptions& o)
        : scene_(scene), field_(scene.density), camera_(camera), o_(o), m_(o.medium) {
        sunDir_ = normalize(Vec3f(o.sun.direction));
        sunE_ = o.sun.color * o.sun.intensity;
        // The other volumes at the medium's own scale, the main one with the frame's calibration.
        sigmaS0_ = m_.sigmaS * m_.densityScale;
        sigmaT0_ = (m_.sigmaS + m_.sigmaA) * m_.densityScale;
        sigmaS_ = sigmaS0_ * scene.densityScale;
        sigmaT_ = sigmaT0_ * scene.densityScale;
        mainToOther_ = scene.densityScale;
        otherToMain_ = scene.densityScale > 0 ? 1.f / scene.densityScale : 0.f;
        skyAvg_ = (o.sky.zenith + o.sky.horizon) * (0.5f * o.sky.ambient);
        grey_ = sigmaT_.x == sigmaT_.y && sigmaT_.y == sigmaT_.z;
        voxel_ = float(field_.voxelSize());
        step_ = m_.stepVoxels * voxel_;
        nOct_ = std::min(std::max(1, m_.multiScatterOctaves), 8);
        for (int i = 0; i < nOct_; ++i) {
            octWeight_[i] = std::ldexp(1.f, -i);
            octG_[i] = std::ldexp(m_.g, -i);
        }
    }

    /// Whether volumes beside the main one are rendered (after bake()).
    bool rendersOtherVolumes() const { return !extras_.empty(); }

    /// Bakes the transmittance caches the chosen modes need; returns the node count.
    size_t bake() {
        computeVolumeRect(field_, voxel_, volumeRect_);
        const size_t maxCells = 8000000;
        const bool sky = maxComponent(skyAvg_) > 0;
        // The other volumes: always lit by the march (their caches shadow the main one too).
        for (size_t vi = 0; vi < scene_.volumes.size(); ++vi) {
            const VolumeGrid& g = scene_.volumes[vi];
            if (g.empty() || !g.blocks()) continue;
            auto md = std::make_unique<Medium>();
            md->grid = &g;
            md->sigmaS = sigmaS0_;
            if (vi < scene_.volumeColours.size() && scene_.volumeColours[vi] && !m_.colourGridName.empty())
                md->colour = &*scene_.volumeColours[vi];
            md->sigmaS *= scene_.gainOfVolume(vi);  // a gain on their light (after the albedo's bound)
            md->voxel = float(g.voxelSize());
            md->step = m_.stepVoxels * md->voxel;
            md->sun = TransmittanceCache(g, sunDir_, m_.cacheVoxels * md->voxel, maxCells);
            if (sky) md->up = TransmittanceCache(g, Vec3f{0, 1, 0}, 2.f * m_.cacheVoxels * md->voxel, maxCells / 4);
            computeVolumeRect(g, md->voxel, md->rect);
            extras_.push_back(std::move(md));
        }
        size_t nodes = 0;
        for (const auto& md : extras_) nodes += md->sun.nodes() + md->up.nodes();
        if (!field_.empty()) {
            const bool needSun = m_.mode == VolumeMode::March && m_.shadow == ShadowMode::Cache;
            if (needSun) sunCache_ = TransmittanceCache(field_, sunDir_, m_.cacheVoxels * voxel_, maxCells);
            if (sky) upCache_ = TransmittanceCache(field_, Vec3f{0, 1, 0}, 2.f * m_.cacheVoxels * voxel_, maxCells / 4);
            if (needSun) bakeLit();
            nodes += sunCache_.nodes() + upCache_.nodes();
        }
        sigmaSLit_ = litScattering();
        if (scene_.colour && !m_.colourGridName.empty()) {
            const float lum = luminance(scene_.colour->mean());
            if (lum > 1e-6f) tint_ = &*scene_.colour, tintScale_ = 1.f / lum;
        }
        // Each other volume is lit by its own caches and shadowed by every other volume's.
        for (size_t i = 0; i < extras_.size(); ++i) {
            Medium& md = *extras_[i];
            LitBlocks::Lighting l{md.grid, &md.sun, &md.up, sigmaT0_, octWeight_[nOct_ - 1], skyAvg_};
            l.openSky = kOpenSkyUnderOthers;
            l.ownOpenSky = kOpenSkyUnderOthers;
            if (!sunCache_.empty()) l.otherSun.push_back({&sunCache_, mainToOther_});
            if (!upCache_.empty()) l.otherUp.push_back({&upCache_, mainToOther_});
            for (size_t j = 0; j < extras_.size(); ++j)
                if (j != i) {
                    l.otherSun.push_back({&extras_[j]->sun, 1.f});
                    if (!extras_[j]->up.empty()) l.otherUp.push_back({&extras_[j]->up, 1.f});
                }
            setTint(l, md.colour);
            md.lit.init(*md.grid->blocks(), l);
        }
        return nodes;
    }

    void renderTile(Framebuffer& fb, int x0, int y0, int x1, int y1) const {
        Scratch s(field_);
        for (int y = y0; y < y1; ++y)
            for (int x = x0; x < x1; ++x) {
                // With no geometry, a pixel whose rays cannot reach the volume sees only the sky.
                bool traced = scene_.geometry || inRect(volumeRect_, x, y);
                for (size_t i = 0; i < extras_.size() && !traced; ++i) traced = inRect(extras_[i]->rect, x, y);
                renderPixel(fb, x, y, s, traced);
            }
    }

    SampleResult trace(const Ray& ray, PixelRng& rng, Scratch& s) const;
    Vec3f marchTransmittance(const Ray& ray, float t0, float t1, Scratch& s) const;
    Vec3f ratioTransmittance(const Ray& ray, float t0, float t1, PixelRng& rng, Scratch& s) const;

private:
    /// `traced` false: the pixel's rays miss the volume and there is no geometry (sky only).
    void renderPixel(Framebuffer& fb, int x, int y, Scratch& s, bool traced = true) const;
    /// The pixels whose rays may reach `field`'s bounds, from the projection of the bounds'
    /// corners (a convex box wholly in front of the camera projects inside their hull), one voxel
    /// and one pixel of margin for the jitter; the whole image when a corner is behind the camera.
    void computeVolumeRect(const VolumeGrid& field, float voxel, int rect[4]) const;
    static bool inRect(const int rect[4], int x, int y) {
        return x >= rect[0] && x < rect[2] && y >= rect[1] && y < rect[3];
    }
    void marchVolume(const Ray& ray, float tEnd, PixelRng& rng, Scratch& s, SampleResult& r) const;
    /// Every volume along the ray up to tEnd, front to back: where their boxes overlap (a wall
    /// cloud around the funnel's top) the march alternates between them every two of the coarser
    /// voxels, so each shadows what lies behind it in the other. `marchMain` marches the main
    /// volume whole (its modes other than the lit march have no windows: box order there).
    template <class MarchMain>
    void marchAll(const Ray& ray, float tEnd, PixelRng& rng, Scratch& s, SampleResult& r, const MarchMain& marchMain) const;
    /// The lit march through `lit`'s blocks of `field` (voxel and step in metres), continuing
    /// r's transmittance and adding to its radiance.
    void marchLit(const Ray& ray, float tEnd, PixelRng& rng, SampleResult& r, const LitBlocks& lit,
                  const VolumeGrid& field, float voxel, float step, const Vec3f& sigmaS, const Vec3f& sigmaT,
                  float from = 0.f, float to = kInf, float jitter = -1.f) const;
    /// The other volumes' optical depth toward the sun at p (in the main volume's density units),
    /// and the share of the sky's light they let reach p.
    float othersSunDepth(const Vec3f& p) const {
        float tau = 0;
        for (const auto& md : extras_) tau += md->sun.opticalDepth(p);
        return tau * otherToMain_;
    }
    float othersSkyOpen(const Vec3f& p) const {
        if (extras_.empty()) return 1.f;
        float tau = 0;
        for (const auto& md : extras_)
            if (!md->up.empty()) tau += md->up.opticalDepth(p);
        return kOpenSkyUnderOthers + (1.f - kOpenSkyUnderOthers) * std::exp(-average(sigmaT0_) * tau);
    }
    void bakeLit();
    /// sigmaS_ times scene.volumeGain; with the main volume's colour grid, also divided by the
    /// chroma (colour over luminance) of the light that reaches the volume's centre from the sun
    /// (through the other volumes, at the phase toward the camera) and the sky: Cd is the colour
    /// the footage shows, so the light's own colour must not tint it a second time (a warm sky
    /// greyed the clip's blue funnel).
    Vec3f litScattering() const;
    static void setTint(LitBlocks::Lighting& l, const ColourVolume* colour);
    /// The main volume's scattering at p outside the lit march (the reference mode's tracking,
    /// the march with shadow rays): the lit march's (sigmaSLit_: the light gain, the light's chroma
    /// divided out) tinted by the colour grid at p as the lit blocks tint it (relative to the
    /// grid's mean luminance, clamped to [0, kMaxTint]).
    Vec3f scatteringAt(const Vec3f& p) const {
        if (!tint_) return sigmaSLit_;
        Vec3f c;
        tint_->sampleRow(p, Vec3f{}, 1, &c);
        c = c * tintScale_;
        return sigmaSLit_ * Vec3f{std::clamp(c.x, 0.f, LitBlocks::kMaxTint), std::clamp(c.y, 0.f, LitBlocks::kMaxTint),
                                  std::clamp(c.z, 0.f, LitBlocks::kMaxTint)};
    }
    void trackVolume(const Ray& ray, float tEnd, PixelRng& rng, Scratch& s, SampleResult& r) const;
    Vec3f inScatter(const Vec3f& p, const Ray& ray, PixelRng& rng, Scratch& s) const;
    Vec3f sunTransmittance(const Vec3f& p, PixelRng& rng, Scratch& s) const;
    float sunOpticalDepthRay(const Vec3f& p, PixelRng& rng, Scratch& s) const;
    Vec3f skyOcclusion(const Vec3f& p) const {
        const Vec3f own = upCache_.empty() ? Vec3f{1.f} : expNeg(sigmaT_ * (0.5f * upCache_.opticalDepth(p)));
        return extras_.empty() ? own : own * othersSkyOpen(p);
    }
    /// exp(-sigma * x) per channel; one exp when the medium is grey (the common case).
    Vec3f attenuation(const Vec3f& sigma, float x) const {
        if (grey_) return Vec3f{std::exp(-sigma.x * x)};
        return expNeg(sigma * x);
    }
    Vec3f shadeSurface(const SurfaceHit& hit, PixelRng& rng, Scratch& s) const;
    Vec3f groundAlbedo(const Vec3f& p) const;
    /// The plate's (linear) colour where the plate camera saw ground point p; false outside it
    /// (or without ground.texture plate).
    bool plateColour(const Vec3f& p, Vec3f& colour) const {
        return scene_.plate && scene_.plateCamera && o_.ground.texture == GroundTexture::Plate &&
               plateColourAt(*scene_.plate, *scene_.plateCamera, p, colour);
    }
    Vec3f skyRadiance(const Vec3f& dir) const;
    /// What a ray leaving the scene sees: the background plate where the plate camera saw the
    /// ray's point on the sky dome, else the sky.
    Vec3f backgroundRadiance(const Ray& ray) const;
    bool skyShown() const { return o_.sky.visible && o_.background != Background::None; }

    const FrameScene& scene_;
    const VolumeGrid& field_;
    const Camera& camera_;
    const RenderOptions& o_;
    const MediumOptions& m_;
    Vec3f sunDir_, sunE_, sigmaS_, sigmaT_, skyAvg_;
    /// The main volume's scattering in the lit march: sigmaS_ times the frame's light gain and,
    /// with a colour grid, the light's chroma divided out (litScattering()).
    Vec3f sigmaSLit_;
    Vec3f sigmaS0_, sigmaT0_;                // the other volumes' (no calibration)
    float mainToOther_ = 1, otherToMain_ = 1;  // the main volume's extinction relative to theirs, and back
    float voxel_ = 1, step_ = 1;
    int nOct_ = 1;                      // multiple-scattering octaves of the lit march
    float octWeight_[8] = {}, octG_[8] = {};  // octave i: weight and optical depth 2^-i, phase g 2^-i
    bool grey_ = false;
    int volumeRect_[4] = {0, 0, 0, 0};  // x0, y0, x1, y1 (exclusive)
    TransmittanceCache sunCache_, upCache_;
    LitBlocks lit_;  // lit lazily by the rendering threads (ensureLit)
    std::vector<std::unique_ptr<Medium>> extras_;  // FrameScene::volumes
    const ColourVolume* tint_ = nullptr;  // the main volume's colour grid (scatteringAt), with
    float tintScale_ = 1;                 // 1 / its mean luminance
};

/// A volume's colour as a tint relative to its mean luminance: the footage gives the hue and how
/// the colour varies over the volume (the lit side, the dark base); the lighting gives the level.
/// A radiance colour (the storm base from the plate) is the light itself.
void Integrator::setTint(LitBlocks::Lighting& l, const ColourVolume* colour) {
    if (!colour) return;
    if (colour->isRadiance()) {  // shown as it is: no level to take from the lighting
        l.colour = colour;
        l.colourScale = 1.f;
        l.radiance = true;
        return;
    }
    const float lum = luminance(colour->mean());
    if (!(lum > 1e-6f)) return;
    l.colour = colour;
    l.colourScale = 1.f / lum;
}

Vec3f Integrator::litScattering() const {
    Vec3f s = sigmaS_ * scene_.volumeGain;
    if (field_.empty() || !scene_.colour || m_.colourGridName.empty()) return s;
    const BBox3 b = field_.bounds();
    const Vec3f c(Vec3{(b.min.x + b.max.x) * 0.5, (b.min.y + b.max.y) * 0.5, (b.min.z + b.max.z) * 0.5});
    const Vec3f toCam = normalize(camera_.eye() - c);
    float phase = 0;
    for (int i = 0; i < nOct_; ++i) phase += octWeight_[i] * henyeyGreenstein(dot(sunDir_, -toCam), octG_[i]);
    const float sunT = extras_.empty() ? 1.f : std::exp(-average(sigmaT_) * othersSunDepth(c));
    const Vec3f light = sunE_ * (phase * sunT) + skyAvg_ * othersSkyOpen(c);
    const float lum = luminance(light);
    if (!(lum > 1e-6f)) return s;
    for (int k = 0; k < 3; ++k) s[k] *= light[k] > 0 ? std::clamp(lum / light[k], 0.5f, 2.f) : 1.f;
    return s;
}

void Integrator::bakeLit() {
    const VoxelBlocks* vb = field_.blocks();
    if (!vb || sunCache_.empty()) return;
    LitBlocks::Lighting l{&field_, &sunCache_, &upCache_, sigmaT_, octWeight_[nOct_ - 1], skyAvg_};
    l.openSky = kOpenSkyUnderOthers;
    // Under a deck the sky's light comes from around the horizon, from the side: the funnel's own
    // column above hides no more of it from its body than from its flare (else the flare, with
    // nothing of the funnel above it, shone and the body under it went dark: the reverse of a
    // funnel under its storm, darkest just under the base).
    if (!extras_.empty()) l.ownOpenSky = kOpenSkyUnderOthers;
    setTint(l, scene_.colour && !m_.colourGridName.empty() ? &*scene_.colour : nullptr);
    for (const auto& md : extras_) {
        l.otherSun.push_back({&md->sun, otherToMain_});
        if (!md->up.empty()) l.otherUp.push_back({&md->up, otherToMain_});
    }
    lit_.init(*vb, l);
}

void Integrator::marchLit(const Ray& ray, float tEnd, PixelRng& rng, SampleResult& r, const LitBlocks& lb,
                          const VolumeGrid& fld, float vox, float stp, const Vec3f& sigS, const Vec3f& sigTv,
                          float from, float to, float jitterIn) const {
    const VoxelBlocks& vb = *lb.blocks;
    // The ray in index space (an axis-aligned grid keeps its plain scaling: the same samples).
    march::Lattice l;
    l.qo = fld.indexOf(ray.origin);
    l.qd = fld.indexTransform().rotated ? fld.indexDirectionOf(ray.dir) : ray.dir * (1.f / vox);
    l.step = stp;
    l.tEnd = tEnd;
    // Only the samples in [from, to) (the lattice is the whole ray's, so windows add up to it).
    float tA = from, tB = tEnd < to ? tEnd : to;
    if (!march::clipToBlocks(vb, l.qo, l.qd, tA, tB)) return;
    l.invQd = Vec3f(l.qd.x != 0.f ? 1.f / l.qd.x : 0.f, l.qd.y != 0.f ? 1.f / l.qd.y : 0.f,
                    l.qd.z != 0.f ? 1.f / l.qd.z : 0.f);
    // One lattice offset per ray and volume: windows of one march share it, so they add up to it.
    l.jitter = jitterIn >= 0.f ? jitterIn : rng.next();
    march::LitShader shade(lb, r.T, sigS, sigTv, sunE_, octWeight_, octG_, nOct_, dot(sunDir_, ray.dir),
                           m_.transmittanceCutoff);
    march::BlockSamples samples;
    for (long k = long(std::floor(tA / stp)); float(k) * stp < tB; ++k) {
        const float t = l.at(k);
        if (t < tA) continue;
        if (t >= tB) break;
        const Vec3f q = l.qo + l.qd * t;
        VoxelBlocks::Cell c;
        if (!vb.locate(q.x, q.y, q.z, c)) {
            k = march::skipEmpty(vb, l, q, k, tB);  // jump past the empty block or 32^3 cell
            continue;
        }
        // Entered a stored block: light it if no ray has yet, find where the ray leaves it.
        const size_t blockBase = c.base - c.base % VoxelBlocks::kVoxels;
        lb.ensureLit(blockBase / VoxelBlocks::kVoxels);
        const uint64_t* blockCells = lb.cells.data() + blockBase / VoxelBlocks::kVoxels * 8;
        float blockMin[3], blockExit = tB;
        for (int ax = 0; ax < 3; ++ax) {
            const int rel = VoxelBlocks::floorInt(q[ax]) - vb.origin[ax];
            blockMin[ax] = float(vb.origin[ax] + (rel & ~7));
            if (l.qd[ax] == 0.f) continue;
            const float te = (blockMin[ax] + (l.qd[ax] > 0 ? 8.f : 0.f) - l.qo[ax]) * l.invQd[ax];
            blockExit = te < blockExit ? te : blockExit;
        }
        samples.n = 0;
        k = march::gatherBlock(l, k, blockMin, blockExit, tB, blockCells, samples) - 1;  // ++k continues after it
        bool alive = true;
        for (int i = 0; i < samples.n && alive; ++i) {
            c.base = blockBase + samples.offset[i];
            c.fx = samples.fx[i];
            c.fy = samples.fy[i];
            c.fz = samples.fz[i];
            bool crossedHalf;
            alive = shade(c, samples.dt[i], crossedHalf);
            if (crossedHalf) r.depth = camera_.depth(ray.at(samples.t[i]));
        }
        if (!alive) break;
    }
    const Vec3f T = shade.transmittance();
    r.volume += shade.radiance();
    if (&lb == &lit_)  // the light the main volume stops over this window
        for (int c = 0; c < 3; ++c) r.Amain[c] += r.T[c] - T[c];
    r.T = T;
}

void Integrator::computeVolumeRect(const VolumeGrid& field, float voxel, int rect[4]) const {
    int* volumeRect_ = rect;
    volumeRect_[0] = volumeRect_[1] = 0;
    volumeRect_[2] = o_.width;
    volumeRect_[3] = o_.height;
    if (field.empty()) {  // nothing to reach
        volumeRect_[2] = volumeRect_[3] = 0;
        return;
    }
    const BBox3 b = field.bounds();
    const float pad = voxel;
    float lo[2] = {kInf, kInf}, hi[2] = {-kInf, -kInf};
    for (int c = 0; c < 8; ++c) {
        const Vec3f p(float(c & 1 ? b.max.x + pad : b.min.x - pad), float(c & 2 ? b.max.y + pad : b.min.y - pad),
                      float(c & 4 ? b.max.z + pad : b.min.z - pad));
        float px, py;
        if (!camera_.project(p, px, py) || !std::isfinite(px) || !std::isfinite(py)) return;
        lo[0] = std::fmin(lo[0], px);
        lo[1] = std::fmin(lo[1], py);
        hi[0] = std::fmax(hi[0], px);
        hi[1] = std::fmax(hi[1], py);
    }
    const int W = o_.width, H = o_.height;
    const auto clampTo = [](float v, int n) { return int(std::fmin(std::fmax(v, 0.f), float(n))); };
    volumeRect_[0] = clampTo(std::floor(lo[0]) - 1.f, W);
    volumeRect_[1] = clampTo(std::floor(lo[1]) - 1.f, H);
    volumeRect_[2] = clampTo(std::ceil(hi[0]) + 1.f, W);
    volumeRect_[3] = clampTo(std::ceil(hi[1]) + 1.f, H);
}

void Integrator::renderPixel(Framebuffer& fb, int x, int y, Scratch& s, bool traced) const {
    const uint64_t pixel = uint64_t(y) * uint64_t(fb.width) + uint64_t(x);
    Vec3f vol, ground, debris, sky, T, Amain;
    float cover = 0, depth = kInf;
    for (int k = 0; k < o_.samples; ++k) {
        SampleResult r;  // untraced: transmittance 1, no volume, no surface
        if (traced || skyShown()) {
            PixelRng rng(o_.seed, scene_.frame, pixel, uint32_t(k));
            const float jx = o_.samples == 1 ? 0.5f : rng.next(), jy = o_.samples == 1 ? 0.5f : rng.next();
            const Ray ray = camera_.generateRay(float(x) + jx, float(y) + jy);
            if (traced)
                r = trace(ray, rng, s);
            else
                r.sky = backgroundRadiance(ray);
        }
        vol += r.volume;
        T += r.T;
        Amain += r.Amain;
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
    if (!fb.mainAlpha.empty()) fb.mainAlpha[size_t(y) * fb.width + x] = average(Amain * inv);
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
    const auto marchMain = [&] {
        if (field_.empty()) return;
        if (lit_.blocks && m_.mode != VolumeMode::Reference) {
            marchLit(ray, tEnd, rng, r, lit_, field_, voxel_, step_, sigmaSLit_, sigmaT_);  // adds to Amain
            return;
        }
        const Vec3f T0 = r.T;
        if (m_.mode == VolumeMode::Reference)
            trackVolume(ray, tEnd, rng, s, r);
        else
            marchVolume(ray, tEnd, rng, s, r);
        for (int c = 0; c < 3; ++c) r.Amain[c] += T0[c] - r.T[c];
    };
    if (extras_.empty()) {
        marchMain();
    } else {
        marchAll(ray, tEnd, rng, s, r, marchMain);
    }
    if (r.kind != SurfaceKind::None) {
        r.surface = shadeSurface(hit, rng, s);
        r.depth = std::fmin(r.depth, camera_.depth(hit.position));
    } else if (skyShown()) {
        r.sky = backgroundRadiance(ray);
    }
    return r;
}

template <class MarchMain>
void Integrator::marchAll(const Ray& ray, float tEnd, PixelRng& rng, Scratch&, SampleResult& r,
                          const MarchMain& marchMain) const {
    struct Interval {
        float t0, t1;
        int index;  // -1: the main field
    };
    Interval iv[9];
    int n = 0;
    float t0, t1;
    const bool mainLit = lit_.blocks && m_.mode != VolumeMode::Reference;
    if (!field_.empty() && rayBox(ray, field_.bounds(), t0, t1) && t0 < tEnd) iv[n++] = {t0, std::fmin(t1, tEnd), -1};
    for (size_t i = 0; i < extras_.size() && n < 9; ++i)
        if (rayBox(ray, extras_[i]->grid->bounds(), t0, t1) && t0 < tEnd) iv[n++] = {t0, std::fmin(t1, tEnd), int(i)};
    float jitters[9];
    for (int i = 0; i < n; ++i) jitters[i] = rng.next();
    const auto jitterOf = [&](int index) {
        for (int i = 0; i < n; ++i)
            if (iv[i].index == index) return jitters[i];
        return 0.5f;
    };
    const auto marchOne = [&](int index, float a, float b) {
        if (index < 0) {
            marchLit(ray, tEnd, rng, r, lit_, field_, voxel_, step_, sigmaSLit_, sigmaT_, a, b, jitterOf(index));
        } else {
            const Medium& md = *extras_[size_t(index)];
            marchLit(ray, tEnd, rng, r, md.lit, *md.grid, md.voxel, md.step, md.sigmaS, sigmaT0_, a, b, jitterOf(index));
        }
    };
    if (!mainLit) {  // box order
        std::sort(iv, iv + n, [](const Interval& a, const Interval& b) { return a.t0 < b.t0 || (a.t0 == b.t0 && a.index < b.index); });
        for (int i = 0; i < n && maxComponent(r.T) >= m_.transmittanceCutoff; ++i) {
            if (iv[i].index < 0) marchMain();
            else marchOne(iv[i].index, 0.f, kInf);
        }
        return;
    }
    // The intervals' ends cut the ray into pieces; each piece marches the volumes over it.
    float cuts[18];
    int nc = 0;
    for (int i = 0; i < n; ++i) {
        cuts[nc++] = iv[i].t0;
        cuts[nc++] = iv[i].t1;
    }
    std::sort(cuts, cuts + nc);
    for (int c = 0; c + 1 < nc && maxComponent(r.T) >= m_.transmittanceCutoff; ++c) {
        const float a = cuts[c], b = cuts[c + 1];
        if (!(b > a)) continue;
        const float mid = 0.5f * (a + b);
        int active[9], na = 0;
        float chunk = 0;
        for (int i = 0; i < n; ++i)
            if (iv[i].t0 <= mid && mid < iv[i].t1) {
                active[na++] = iv[i].index;
                chunk = std::fmax(chunk, 2.f * (iv[i].index < 0 ? voxel_ : extras_[size_t(iv[i].index)]->voxel));
            }
        if (na == 0) continue;  // between the boxes
        if (na == 1) {
            marchOne(active[0], a, b);
            continue;
        }
        for (float x = a; x < b && maxComponent(r.T) >= m_.transmittanceCutoff; x += chunk) {
            const float y = std::fmin(x + chunk, b);
            for (int i = 0; i < na; ++i) marchOne(active[i], x, y);
        }
    }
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
            const Vec3f Ls = inScatter(p, ray, rng, s), sigS = scatteringAt(p);
            for (int c = 0; c < 3; ++c)
                if (sigT[c] > 0) r.volume[c] += r.T[c] * (1.f - Tstep[c]) * (sigS[c] / sigmaT_[c]) * Ls[c];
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
            r.volume += r.T * scatteringAt(p) * Ls * (d / sBar);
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
        const float tau = sunCache_.opticalDepth(p) + (extras_.empty() ? 0.f : othersSunDepth(p));
        float a = 1, b = 1, c = 1;
        for (int i = 0; i < m_.multiScatterOctaves; ++i, a *= 0.5f, b *= 0.5f, c *= 0.5f)
            sun += attenuation(sigmaT_, b * tau) * (a * henyeyGreenstein(cosTheta, c * m_.g));
    }
    return sun * sunE_ + skyAvg_ * skyOcclusion(p);
}

Vec3f Integrator::sunTransmittance(const Vec3f& p, PixelRng& rng, Scratch& s) const {
    if (field_.empty()) return extras_.empty() ? Vec3f{1.f} : attenuation(sigmaT_, othersSunDepth(p));
    if (m_.mode == VolumeMode::Reference) {
        const Vec3f T = ratioTransmittance({p, sunDir_}, 0.f, kInf, rng, s);
        return extras_.empty() ? T : T * attenuation(sigmaT_, othersSunDepth(p));
    }
    const float others = extras_.empty() ? 0.f : othersSunDepth(p);
    if (m_.shadow == ShadowMode::Cache) return attenuation(sigmaT_, sunCache_.opticalDepth(p) + others);
    return attenuation(sigmaT_, sunOpticalDepthRay(p, rng, s) + others);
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
    Vec3f plate;
    const bool projected = hit.kind == SurfaceKind::Ground && plateColour(hit.position, plate);
    const Vec3f albedo = hit.kind == SurfaceKind::Ground ? (projected ? plate : groundAlbedo(hit.position))
                                                         : scene_.geometry->debrisAlbedo(hit.instance);
    const Vec3f p = hit.position + hit.normal * (1e-3f + 1e-5f * hit.t);
    const float cosS = dot(hit.normal, sunDir_);
    Vec3f direct;
    const bool sunVisible = cosS > 0 && !scene_.geometry->occluded({p, sunDir_}, 0.f, kInf);
    if (sunVisible) direct = sunE_ * sunTransmittance(p, rng, s) * cosS;
    // A uniform sky of radiance L gives pi * L irradiance on an open surface.
    const Vec3f ambient = skyAvg_ * skyOcclusion(p) * kPi;
    if (projected) {
        // The plate is the ground as lit in the footage, under the storm's deck: the light the
        // other volumes let through. What the funnel (and debris) take away from that darkens it.
        Vec3f ref = skyAvg_ * (othersSkyOpen(p) * kPi);
        if (cosS > 0) ref += sunE_ * (cosS * std::exp(-average(sigmaT_) * othersSunDepth(p)));
        return plateGround(plate, direct + ambient, ref);
    }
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

/// The sky dome the background plate is projected on: as far as the storm behind the funnel, so
/// a camera moved by tens of metres sees it where the footage's camera did, with a little parallax.
constexpr float kSkyDomeMeters = 20000.f;

Vec3f Integrator::backgroundRadiance(const Ray& ray) const {
    Vec3f c;
    if (scene_.background && scene_.plateCamera &&
        plateColourAt(*scene_.background, *scene_.plateCamera, ray.at(kSkyDomeMeters), c))
        return c;
    return skyRadiance(ray.dir);
}

Vec3f Integrator::skyRadiance(const Vec3f& dir) const {
    const float up = std::fmax(0.f, dir.y);
    const float w = std::sqrt(up);
    const Vec3f c = o_.sky.horizon * (1.f - w) + o_.sky.zenith * w;
    return dir.y < 0 ? o_.sky.horizon * 0.6f : c;
}

}  // namespace

bool plateColourAt(const ImageF& im, const Camera& plateCamera, const Vec3f& p, Vec3f& colour) {
    float px, py;
    if (!plateCamera.project(p, px, py)) return false;
    // On the plate when inside its picture, [0, w] x [0, h]: the outer half of each edge pixel
    // takes the edge pixel (a pixel-centre ray of the same camera lands there by rounding).
    if (!(px >= 0.f && py >= 0.f && px <= float(im.width()) && py <= float(im.height()))) return false;
    const float x = std::clamp(px - 0.5f, 0.f, float(im.width() - 1)), y = std::clamp(py - 0.5f, 0.f, float(im.height() - 1));
    const int x0 = std::min(int(x), im.width() - 2 < 0 ? 0 : im.width() - 2), y0 = std::min(int(y), im.height() - 2 < 0 ? 0 : im.height() - 2);
    const int x1 = std::min(x0 + 1, im.width() - 1), y1 = std::min(y0 + 1, im.height() - 1);
    const float fx = x - float(x0), fy = y - float(y0);
    for (int c = 0; c < 3; ++c) {
        const float a = im.at(x0, y0, c) + (im.at(x1, y0, c) - im.at(x0, y0, c)) * fx;
        const float b = im.at(x0, y1, c) + (im.at(x1, y1, c) - im.at(x0, y1, c)) * fx;
        colour[c] = a + (b - a) * fy;
    }
    return true;
}

Vec3f plateGround(const Vec3f& plate, const Vec3f& lit, const Vec3f& ref) {
    Vec3f out;
    for (int c = 0; c < 3; ++c) out[c] = ref[c] > 1e-6f ? plate[c] * std::fmin(lit[c] / ref[c], 1.f) : plate[c];
    return out;
}

Framebuffer renderFrame(const FrameScene& scene, const Camera& camera, const RenderOptions& o, RenderStats* stats) {
    using clock = std::chrono::steady_clock;
    const auto start = clock::now();
    Integrator integrator(scene, camera, o);
    const size_t nodes = integrator.bake();
    const auto baked = clock::now();
    Framebuffer fb(o.width, o.height);
    if (integrator.rendersOtherVolumes()) fb.mainAlpha.resize(size_t(o.width) * size_t(o.height));
    const int ts = o.tileSize, tx = (o.width + ts - 1) / ts, ty = (o.height + ts - 1) / ts;
    tbb::parallel_for(tbb::blocked_range<int>(0, tx * ty, 1), [&](const tbb::blocked_range<int>& r) {
        for (int t = r.begin(); t < r.end(); ++t) {
            throwIfInterrupted();  // TBB cancels the other tiles and rethrows it here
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

Vec3f volumeTransmittance(const VolumeGrid& field, const RenderOptions& o, const Ray& ray, float t0,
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
