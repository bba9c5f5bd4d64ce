#include "tornado/preview/preview_options.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "tornado/core/error.h"

namespace tornado::preview {
namespace {

std::string num(double v) {
    std::ostringstream os;
    os << v;
    return os.str();
}

bool finite3(const render::Vec3f& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
bool nonNegative3(const render::Vec3f& v) { return finite3(v) && v.x >= 0 && v.y >= 0 && v.z >= 0; }

/// `what` = value must lie in [lo, hi]; records a message naming the option when it does not.
void range(std::vector<std::string>& e, const std::string& what, double v, double lo, double hi) {
    if (!(v >= lo && v <= hi)) e.push_back(what + " " + num(v) + " is outside [" + num(lo) + ", " + num(hi) + "]");
}
void positive(std::vector<std::string>& e, const std::string& what, double v) {
    if (!(v > 0) || !std::isfinite(v)) e.push_back(what + " " + num(v) + " must be > 0");
}

void checkParticles(const ParticleOptions& p, std::vector<std::string>& e) {
    if (p.layers.empty()) e.push_back("particles.layers is empty (need at least one layer)");
    long total = 0;
    for (size_t k = 0; k < p.layers.size(); ++k) {
        const ParticleLayer& l = p.layers[k];
        const std::string at = "particles.layers[" + std::to_string(k) + "].";
        range(e, at + "offset_radii", l.offsetRadii, -0.9, 4);
        range(e, at + "count", l.count, 0, 2000000);
        if (!(l.opacity > 0 && l.opacity <= 1)) e.push_back(at + "opacity " + num(l.opacity) + " is outside (0, 1]");
        positive(e, at + "size_radii", l.sizeRadii);
        positive(e, at + "skirt_radius_scale", l.skirtRadiusScale);
        if (!(l.skirtHeightFraction > 0 && l.skirtHeightFraction <= 1))
            e.push_back(at + "skirt_height_fraction " + num(l.skirtHeightFraction) + " is outside (0, 1]");
        total += l.count;
    }
    if (!p.layers.empty() && total == 0) e.push_back("particles: every layer has count 0 (nothing to draw)");
    range(e, "particles.rise_meters_per_second", p.riseMetersPerSecond, 0, 1000);
    range(e, "particles.swirl_scale", p.swirlScale, 0, 100);
    positive(e, "particles.spin_up_seconds", p.spinUpSeconds);
    range(e, "particles.radial_jitter_radii", p.radialJitterRadii, 0, 0.5);
    positive(e, "particles.min_sprite_meters", p.minSpriteMeters);
    if (!(p.scaleWobble >= 0 && p.scaleWobble < 1))
        e.push_back("particles.scale_wobble " + num(p.scaleWobble) + " is outside [0, 1)");
    range(e, "particles.spin_radians_per_second", p.spinRadiansPerSecond, 0, 100);
}

void checkSprites(const SpriteOptions& s, std::vector<std::string>& e) {
    range(e, "sprites.count", s.count, 1, 64);
    range(e, "sprites.resolution", s.resolution, 8, 512);
    range(e, "sprites.fbm.octaves", s.fbm.octaves, 1, 10);
    if (!(s.fbm.lacunarity > 1)) e.push_back("sprites.fbm.lacunarity " + num(s.fbm.lacunarity) + " must be > 1");
    if (!(s.fbm.gain > 0 && s.fbm.gain < 1)) e.push_back("sprites.fbm.gain " + num(s.fbm.gain) + " is outside (0, 1)");
    range(e, "sprites.displacement", s.displacement, 0, 2);
    positive(e, "sprites.feature_radii", s.featureRadii);
    positive(e, "sprites.density", s.density);
}

}  // namespace

std::vector<ParticleLayer> ParticleOptions::defaultLayers() {
    ParticleLayer wall;
    ParticleLayer sheath;
    sheath.offsetRadii = 0.1;
    sheath.count = 1500;
    sheath.opacity = 0.3;
    sheath.sizeRadii = 0.4;
    ParticleLayer skirt;
    skirt.kind = LayerKind::Skirt;
    skirt.offsetRadii = 0;
    skirt.count = 700;
    skirt.opacity = 0.5;
    skirt.sizeRadii = 0.35;
    return {wall, sheath, skirt};
}

std::vector<std::string> PreviewOptions::validate() const {
    std::vector<std::string> e;
    if (fitPath.empty()) e.push_back("fit: no fit.json given (--fit)");
    if (out.empty()) e.push_back("out: no output given (--out)");
    if (width < 1 || height < 1 || width > 16384 || height > 16384)
        e.push_back("resolution " + std::to_string(width) + "x" + std::to_string(height) +
                    " is outside 1x1 .. 16384x16384" +
                    (width > 16384 || height > 16384
                         ? " (it would need about " + std::to_string(int64_t(estimateBytes() / 1e9)) + " GB)"
                         : std::string()));
    range(e, "tile size", tileSize, 8, 256);
    // Camera, sun, sky and ground are the renderer's; reuse its checks on a RenderOptions.
    render::RenderOptions r;  // its resolution check would repeat ours: keep it quiet
    r.width = 1;
    r.height = 1;
    r.camera = camera;
    r.aovs = aovs;  // the same EXR writer
    r.sun = sun;
    r.sky = sky;
    r.ground = ground;
    r.seed = particles.seed;  // written to the EXR header as the renderer's seed is
    for (const std::string& m : r.validate()) e.push_back(m);
    for (const std::string& m : density.validate("density")) e.push_back(m);
    for (const std::string& m : wind.validate("wind")) e.push_back(m);
    positive(e, "shape.funnel_height_meters", shape.funnelHeightMeters);
    checkParticles(particles, e);
    checkSprites(sprites, e);
    if (!nonNegative3(colour.albedo)) e.push_back("colour.albedo must be finite and >= 0");
    positive(e, "colour.footage_gain", colour.footageGain);
    range(e, "colour.wrap", colour.wrap, 0, 1);
    if (!(colour.g > -1 && colour.g < 1)) e.push_back("colour.g " + num(colour.g) + " is outside (-1, 1)");
    range(e, "colour.multi_scatter", colour.multiScatter, 1, 100);
    range(e, "colour.ambient_occlusion", colour.ambientOcclusion, 0, 1);
    return e;
}

double PreviewOptions::estimateBytes() const {
    // Per pixel: the film (beauty RGBA, volume RGBA, ground and debris RGB, Z: 15 floats), the
    // EXR writer's packed copy of it, and the background's ground point, albedo, sky radiance,
    // depth and mask (41 bytes).
    const double pixels = double(width) * double(height);
    const double film = pixels * (15 * 4.0 * 2.0 + 41.0);
    // The atlas (alpha and lit per texel) and the particles (~128 bytes each with their splat).
    const double atlas = double(sprites.count) * double(sprites.resolution) * double(sprites.resolution) * 8.0;
    double particleCount = 0;
    for (const ParticleLayer& l : particles.layers) particleCount += std::max(0, l.count);
    return film + atlas + particleCount * 128.0;
}

void PreviewOptions::check() const {
    const std::vector<std::string> e = validate();
    if (!e.empty()) {
        std::string msg = "invalid preview options:";
        for (const std::string& m : e) msg += "\n  " + m;
        throw UsageError(msg);
    }
    const double bytes = estimateBytes();
    if (bytes > memoryBudgetBytes) {
        throw ResourceError(overBudgetMessage("a " + std::to_string(width) + "x" + std::to_string(height) + " preview",
                                              bytes, memoryBudgetBytes, " for its film, background and sprites",
                                              "; use a smaller resolution"));
    }
}

}  // namespace tornado::preview
