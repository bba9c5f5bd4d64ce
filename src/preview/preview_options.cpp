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
    positive(e, "particles.spin_up_seconds", p.spinUpSeconds);
    range(e, "particles.radial_jitter_radii", p.radialJitterRadii, 0, 0.5);
    positive(e, "particles.min_sprite_meters", p.minSpriteMeters);
    if (!(p.scaleWobble >= 0 && p.scaleWobble < 1))
        e.push_back("particles.scale_wobble " + num(p.scaleWobble) + " is outside [0, 1)");
    range(e, "particles.spin_radians_per_second", p.spinRadiansPerSecond, 0, 100);
}

void checkSprites(const SpriteOptions& s, std::vector<std::string>& e) {
    fbmTable().validateInto(s.fbm, "sprites.fbm", e);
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

const OptionTable<ColourOptions>& colourTable() {
    static const OptionTable<ColourOptions> t = [] {
        using C = ColourOptions;
        OptionTable<C> t("colour");
        t.value("albedo", &C::albedo, "dust albedo r,g,b when there is no footage");
        t.value("footage_gain", &C::footageGain, "multiplier on footage texels (linear)", {1e-3, 1e3});
        t.value("wrap", &C::wrap, "wrap-lighting softness of the sun's cosine", {0, 1});
        t.value("g", &C::g, "Henyey-Greenstein asymmetry of the dust", {-0.99, 0.99});
        t.value("multi_scatter", &C::multiScatter, "multiplier for light scattered more than once", {1, 100});
        t.value("ambient_occlusion", &C::ambientOcclusion, "fraction of the sky's light reaching the dust", {0, 1});
        t.check([](const C& c, const std::string& path, std::vector<std::string>& e) {
            if (!nonNegative3(c.albedo)) e.push_back(path + ".albedo must be finite and >= 0");
        });
        return t;
    }();
    return t;
}

const OptionTable<PreviewOptions>& previewTable() {
    static const OptionTable<PreviewOptions> t = [] {
        using P = PreviewOptions;
        OptionTable<P> t("preview");
        // Width and height are checked together (render::resolutionProblem), with their memory.
        t.value("width", &P::width, "image width (pixels)", {1, 16384}).rangeCheckedElsewhere();
        t.value("height", &P::height, "image height (pixels)", {1, 16384}).rangeCheckedElsewhere();
        t.value("tile_size", &P::tileSize, "compositing bin size (pixels)", {8, 256}, "--tile");
        // [0, 2^31 - 1]: the EXR header stores it as an int (tornado:seed), as the renderer's.
        t.value<uint64_t>("seed", [](P& o) -> uint64_t& { return o.particles.seed; }, "particle seed",
                          {0, 2147483647}, "--seed");
        t.value<int>("sprites", [](P& o) -> int& { return o.sprites.count; }, "distinct dust sprites in the atlas",
                     {1, 64}, "--sprites");
        t.value<int>("sprite_resolution", [](P& o) -> int& { return o.sprites.resolution; },
                     "pixels per sprite side", {8, 512});
        t.value<double>("rise_m_per_s", [](P& o) -> double& { return o.particles.riseMetersPerSecond; },
                        "upward particle speed (m/s; particles respawn at the base)", {0, 1e3}, "--rise");
        t.value<double>("swirl_scale", [](P& o) -> double& { return o.particles.swirlScale; },
                        "multiplier on the wind's angular speed", {0, 100});
        t.section("aovs", &P::aovs, render::aovTable());
        t.section("colour", &P::colour, colourTable());
        t.check([](const P& o, const std::string&, std::vector<std::string>& e) {
            const std::string res = render::resolutionProblem(o.width, o.height, o.estimateBytes());
            if (!res.empty()) e.push_back(res);
        });
        return t;
    }();
    return t;
}

std::vector<std::string> PreviewOptions::validate() const {
    std::vector<std::string> e;
    if (fitPath.empty()) e.push_back("fit: no fit.json given (--fit)");
    if (out.empty()) e.push_back("out: no output given (--out)");
    previewTable().validateInto(*this, "preview", e);
    for (const std::string& m : render::validateView(camera, sun, sky, ground)) e.push_back(m);
    shapeTable().validateInto(shape, "shape", e);
    positive(e, "voxel size (m)", voxelSizeMeters);
    densityTable().validateInto(density, "density", e);
    validateLayers(layers, e);
    windTable().validateInto(wind, "wind", e);
    checkParticles(particles, e);
    checkSprites(sprites, e);
    return e;
}

double PreviewOptions::estimateBytes() const {
    // Per pixel: two films (beauty RGBA, volume RGBA, ground and debris RGB, Z, and with volume
    // layers funnel.A: 16 floats; one drawn while the other is written), the EXR writer's half copy
    // of 15 of its channels, the movie's 8-bit RGB, the background's ground point, albedo, lit RGBA
    // and ground radiance, depth and mask (57 bytes), and the layers' screen layer (RGBA and
    // depth, 20).
    const double pixels = double(width) * double(height);
    const double film = pixels * (16 * 4.0 * 2.0 + 15 * 2.0 + 3.0 + 57.0 + 20.0);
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
