#include "tornado/render/render_options.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <cstdio>
#include <sstream>

#include "tornado/core/error.h"

namespace tornado::render {
namespace {

bool finite3(const Vec3f& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
bool nonNegative3(const Vec3f& v) { return finite3(v) && v.x >= 0 && v.y >= 0 && v.z >= 0; }

/// A colour (or a coefficient per channel) that must be finite and >= 0.
template <class T>
void nonNegativeColour(OptionTable<T>& t, const std::string& key, Vec3f T::*m) {
    t.check([key, m](const T& o, const std::string& path, std::vector<std::string>& e) {
        if (!nonNegative3(o.*m)) e.push_back(OptionTable<T>::join(path, key) + " must be finite and >= 0");
    });
}

}  // namespace

const EnumNames& projectionNames() {
    static const EnumNames n("camera projection", {"perspective", "orthographic"});
    return n;
}
const EnumNames& groundTextureNames() {
    static const EnumNames n("ground texture", {"solid", "checker", "fields", "plate"});
    return n;
}
const EnumNames& backgroundNames() {
    static const EnumNames n("background", {"plate", "clean", "sky", "none"});
    return n;
}
const EnumNames& volumeModeNames() {
    static const EnumNames n("volume mode", {"march", "reference"});
    return n;
}
const EnumNames& shadowModeNames() {
    static const EnumNames n("shadow mode", {"cache", "ray"});
    return n;
}
const EnumNames& volumeSamplerNames() {
    static const EnumNames n("density sampler", {"auto", "blocks", "nanovdb"});
    return n;
}
const EnumNames& volumeUpNames() {
    static const EnumNames n("up axis", {"auto", "y", "z"});
    return n;
}

const OptionTable<CameraOptions>& cameraTable() {
    static const OptionTable<CameraOptions> t = [] {
        using C = CameraOptions;
        OptionTable<C> t("camera");
        t.choice("projection", &C::projection, projectionNames(), "camera projection", "--camera");
        // A position or look-at point in the scene means a placed camera (auto_frame may say otherwise).
        typename OptionTable<C>::Entry placed;
        placed.read = [](JsonFields& f, C& c) {
            if (f.has("position") || f.has("look_at")) c.autoFrame = false;
        };
        placed.write = [](nlohmann::json&, const C&) {};
        t.custom(placed);
        t.value("auto_frame", &C::autoFrame, "frame the volume's bounds from the front (ignore position/look_at)");
        t.value("position", &C::position, "camera position x,y,z (m)");
        t.value("look_at", &C::lookAt, "camera target x,y,z (m)");
        t.value("up", &C::up, "camera up vector", {}, "--up");
        t.value("fov_deg", &C::fovDegrees, "horizontal field of view (degrees, perspective)", {0.1, 179}, "--fov");
        t.value("focal_length_mm", &C::focalLengthMm, "focal length (mm) instead of fov_deg; 0 = use fov_deg",
                {0, 1e4}, "--focal");
        t.value("film_width_mm", &C::filmWidthMm, "film back width for focal_length_mm (mm)", {0.1, 1e3});
        t.value("ortho_width_m", &C::orthoWidthMeters, "orthographic frame width (m); 0 = from the bounds",
                {0, 1e6}, "--ortho-width");
        t.check([](const C& c, const std::string&, std::vector<std::string>& e) {
            if (c.autoFrame) return;
            if (length(c.lookAt - c.position) <= 0) e.push_back("camera position equals look-at point");
            else if (length(cross(normalize(c.lookAt - c.position), normalize(c.up))) < 1e-6)
                e.push_back("camera up vector is parallel to the view direction");
        });
        return t;
    }();
    return t;
}

const OptionTable<SunOptions>& sunTable() {
    static const OptionTable<SunOptions> t = [] {
        using S = SunOptions;
        OptionTable<S> t("sun");
        t.value("direction", &S::direction, "direction toward the sun x,y,z", {}, "--sun-dir");
        t.value("color", &S::color, "sun colour r,g,b (linear)", {}, "--sun-color");
        t.value("intensity", &S::intensity, "sun irradiance scale", {0, 1e6}, "--sun-intensity");
        t.value("from_plate", &S::fromPlate,
                "with footage and camera.match_footage (run): the direction from the clip's lit side (look.json)");
        t.value("plate_elevation_deg", &S::plateElevationDegrees,
                "the sun's elevation when its direction comes from the plate (degrees)", {0, 90});
        nonNegativeColour(t, "color", &S::color);
        t.check([](const S& s, const std::string& path, std::vector<std::string>& e) {
            if (!(length(s.direction) > 0)) e.push_back(path + ".direction must not be zero");
        });
        return t;
    }();
    return t;
}

const OptionTable<SkyOptions>& skyTable() {
    static const OptionTable<SkyOptions> t = [] {
        using S = SkyOptions;
        OptionTable<S> t("sky");
        t.value("zenith", &S::zenith, "sky radiance straight up r,g,b (linear)");
        t.value("horizon", &S::horizon, "sky radiance at the horizon r,g,b (linear)");
        t.value("ambient", &S::ambient, "scale of the sky's ambient light", {0, 1e3}, "--sky-ambient");
        t.value("visible", &S::visible, "draw the sky behind everything (else transparent)");
        t.value("from_plate", &S::fromPlate,
                "with footage and camera.match_footage (run): zenith and horizon from the clip (look.json)");
        nonNegativeColour(t, "zenith", &S::zenith);
        nonNegativeColour(t, "horizon", &S::horizon);
        return t;
    }();
    return t;
}

const OptionTable<GroundOptions>& groundTable() {
    static const OptionTable<GroundOptions> t = [] {
        using G = GroundOptions;
        OptionTable<G> t("ground");
        t.value("enabled", &G::enabled, "a ground plane that receives shadows");
        t.value("height_m", &G::heightMeters, "ground height (m)", {-1e5, 1e5});
        t.choice("texture", &G::texture, groundTextureNames(), "ground texture", "--ground-texture");
        t.value("color", &G::color, "ground albedo r,g,b");
        t.value("color2", &G::color2, "second albedo of checker/fields");
        t.value("tile_m", &G::tileMeters, "checker/fields feature size (m)", {0.01, 1e5});
        nonNegativeColour(t, "color", &G::color);
        nonNegativeColour(t, "color2", &G::color2);
        return t;
    }();
    return t;
}

const OptionTable<MediumOptions>& mediumTable() {
    static const OptionTable<MediumOptions> t = [] {
        using M = MediumOptions;
        OptionTable<M> t("medium");
        t.value("grid", &M::gridName, "float grid rendered (\"\" = density, else the first float grid)", {}, "--grid");
        t.value("velocity_grid", &M::velocityGridName, "Vec3 wind grid for debris (\"\" = none)");
        t.value("colour_grid", &M::colourGridName,
                "Vec3 colour grid tinting the scattered light, relative to its mean (\"\" = none)", {}, "--colour-grid");
        t.value("sigma_s", &M::sigmaS, "scattering r,g,b per metre at density 1", {}, "--sigma-s");
        t.value("sigma_a", &M::sigmaA, "absorption r,g,b per metre at density 1", {}, "--sigma-a");
        t.value("density_scale", &M::densityScale, "density multiplier", {0, 1e6}, "--density-scale");
        t.value("wall_optical_depth", &M::wallOpticalDepth,
                "optical depth through the funnel's wall (caches with a density_scale_hint; 0 = the density as it is)",
                {0, 1000}, "--wall-optical-depth");
        t.value("match_plate", &M::matchPlate,
                "scale the funnel's light to the plate's brightness where it covers the frame (the matched view)");
        t.value("exposure", &M::exposure, "the funnel's scattered light x 2^exposure (stops)", {-10, 10},
                "--exposure");
        t.value("g", &M::g, "Henyey-Greenstein asymmetry", {-0.99, 0.99}, "--g");
        t.value("multi_scatter_octaves", &M::multiScatterOctaves, "multiple-scattering octaves (1 = single)",
                {1, 8});
        t.value("step_voxels", &M::stepVoxels, "march step (voxels)", {0.05, 16}, "--step");
        t.value("shadow_step_voxels", &M::shadowStepVoxels, "shadow-ray step (voxels, shadows = ray)", {0.05, 32},
                "--shadow-step");
        t.value("cache_voxels", &M::cacheVoxels, "transmittance-cache cell (voxels)", {0.25, 16});
        t.value("transmittance_cutoff", &M::transmittanceCutoff, "stop marching below this transmittance",
                {0, 0.49});
        t.choice("mode", &M::mode, volumeModeNames(), "march (fast) or reference (unbiased ratio tracking)",
                 "--mode");
        t.choice("shadows", &M::shadow, shadowModeNames(), "per-frame transmittance cache or shadow rays",
                 "--shadows");
        t.choice("sampler", &M::sampler, volumeSamplerNames(),
                 "density lookups: dense 9^3 blocks, NanoVDB's ReadAccessor, or auto", "--sampler");
        t.choice("vdb_up", &M::up, volumeUpNames(),
                 "up axis of the VDB files: auto (a .vdb's up_axis metadata, which `cache --up z` writes; a .nvdb's grid "
                 "map, which `cache --up z --nvdb` turns Z up; else y), y or z (e.g. another tool's Z-up .nvdb)",
                 "--vdb-up");
        nonNegativeColour(t, "sigma_s", &M::sigmaS);
        nonNegativeColour(t, "sigma_a", &M::sigmaA);
        return t;
    }();
    return t;
}

const OptionTable<DebrisOptions>& debrisTable() {
    static const OptionTable<DebrisOptions> t = [] {
        using D = DebrisOptions;
        OptionTable<D> t("debris");
        t.value("count", &D::count, "debris particles (0 = none)", {0, 100000}, "--debris");
        t.value("obj_files", &D::objFiles, "extra debris meshes (OBJ)", {}, "--debris-obj");
        t.value("size_m", &D::sizeMeters, "typical debris size (m)", {0.01, 100}, "--debris-size");
        t.value("min_pixels", &D::minPixels,
                "each piece drawn at least this many pixels long (scaled up where the camera is far; 0 = as simulated)",
                {0, 64}, "--debris-min-pixels");
        t.value("drag_s", &D::dragSeconds, "median aerodynamic response time of a piece of size_m (s)", {0.001, 100});
        t.value("drag_spread", &D::dragSpread, "log-normal spread (sigma of the log) of the response times", {0, 3});
        t.value("turbulence", &D::turbulence, "gust standard deviation / local wind speed (0 = no gusts)", {0, 3});
        t.value("gust_s", &D::gustSeconds, "time scale of the gusts (s)", {0.001, 100});
        t.value("friction", &D::friction, "sliding friction coefficient on the ground", {0, 10});
        t.value("spawn_radius_m", &D::spawnRadiusMeters, "start radius around the ground contact (m, 0 = auto)",
                {0, 1e5});
        t.value("substeps", &D::substeps, "integration steps per frame", {1, 1000});
        t.value("pre_roll_s", &D::preRollSeconds, "simulated before the first frame (s)", {0, 1e3});
        t.value("emit_s", &D::emitSeconds, "release time from the pre-roll start (s)", {0, 1e3});
        t.check([](const D& d, const std::string&, std::vector<std::string>& e) {
            if (d.count == 0 && !d.objFiles.empty())
                e.push_back("debris meshes given (--debris-obj " + d.objFiles.front() +
                            ") but the debris count is 0, so none would be drawn: give --debris N");
        });
        return t;
    }();
    return t;
}

const OptionTable<AovOptions>& aovTable() {
    static const OptionTable<AovOptions> t = [] {
        using A = AovOptions;
        OptionTable<A> t("aovs");
        t.value("depth", &A::depth, "write Z (camera depth, m)");
        t.value("layers", &A::layers, "write the volume.*, ground.*, debris.* layers");
        t.value("png", &A::png, "also write an sRGB PNG beside each EXR", {}, "--png");
        t.value("compression", &A::compression, "EXR compression (none, rle, zips, zip, piz, pxr24, b44, b44a, "
                "dwaa, dwab)", {}, "--compression");
        t.value("zip_level", &A::zipLevel, "zlib level for zip/zips: 1 fastest .. 9 smallest", {1, 9}, "--zip-level");
        t.value("movie", &A::movie,
                "also write the sequence as an H.264 movie beside the frames (R/NAME.mp4 for "
                "'R/NAME.####.exr'; --out X.mp4 writes the movie alone)",
                {}, "--movie");
        t.value("movie_crf", &A::movieCrf, "the movie's x264 quality: 0 lossless .. 51 worst, 18 looks lossless",
                {0, 51}, "--movie-crf");
        t.check([](const A& a, const std::string& path, std::vector<std::string>& e) {
            static const char* kCompressions[] = {"none", "rle", "zips", "zip", "piz", "pxr24", "b44", "b44a", "dwaa", "dwab"};
            if (std::find(std::begin(kCompressions), std::end(kCompressions), a.compression) == std::end(kCompressions))
                e.push_back(path + ".compression '" + a.compression +
                            "' is not one of: none, rle, zips, zip, piz, pxr24, b44, b44a, dwaa, dwab");
        });
        return t;
    }();
    return t;
}

const OptionTable<RenderOptions>& renderTable() {
    static const OptionTable<RenderOptions> t = [] {
        using R = RenderOptions;
        OptionTable<R> t("render");
        // Width and height are checked together (resolutionProblem), with the memory they need.
        t.value("width", &R::width, "image width (pixels)", {1, 16384}).rangeCheckedElsewhere();
        t.value("height", &R::height, "image height (pixels)", {1, 16384}).rangeCheckedElsewhere();
        t.value("samples", &R::samples, "samples per pixel", {1, 65536}, "--spp");
        // [0, 2^31 - 1]: the EXR header stores it as an int (tornado:seed), as tornado:samples.
        t.value("seed", &R::seed, "random seed", {0, 2147483647}, "--seed");
        t.value("tile_size", &R::tileSize, "tile size: 16 or 32", {}, "--tile");
        t.choice("background", &R::background, backgroundNames(),
                 "what the render shows behind the scene: plate (the footage), clean (the footage without its "
                 "funnel, plate/clean.####.exr), both through the matched camera on a sky dome (elsewhere, or "
                 "without footage, the sky); sky (the procedural sky); none (transparent)",
                 "--background");
        t.section("medium", &R::medium, mediumTable());
        t.section("debris", &R::debris, debrisTable());
        t.section("aovs", &R::aovs, aovTable());
        t.check([](const R& o, const std::string&, std::vector<std::string>& e) {
            if (o.tileSize != 16 && o.tileSize != 32) e.push_back("tile size must be 16 or 32");
            if (!(o.debris.fps > 0)) e.push_back("debris fps must be > 0");
            const std::string res = resolutionProblem(o.width, o.height, o.estimateBytes());
            if (!res.empty()) e.push_back(res);
        });
        return t;
    }();
    return t;
}

std::string resolutionProblem(int width, int height, double bytes) {
    if (width >= 1 && height >= 1 && width <= 16384 && height <= 16384) return "";
    return "resolution " + std::to_string(width) + "x" + std::to_string(height) + " is outside 1x1 .. 16384x16384" +
           (width > 16384 || height > 16384 ? " (it would need about " + std::to_string(int64_t(bytes / 1e9)) + " GB)"
                                            : std::string());
}

std::vector<std::string> validateView(const CameraOptions& camera, const SunOptions& sun, const SkyOptions& sky,
                                      const GroundOptions& ground) {
    std::vector<std::string> e = cameraTable().validate(camera);
    sunTable().validateInto(sun, "sun", e);
    skyTable().validateInto(sky, "sky", e);
    groundTable().validateInto(ground, "ground", e);
    return e;
}

std::vector<std::string> RenderOptions::validate() const {
    std::vector<std::string> e = renderTable().validate(*this);
    for (const std::string& m : validateView(camera, sun, sky, ground)) e.push_back(m);
    return e;
}

double RenderOptions::estimateBytes() const {
    // Film: beauty RGBA + 3 layer RGB + volume alpha + Z as floats, plus the packed output copy.
    const double pixels = double(width) * double(height);
    const double film = pixels * (4 + 9 + 1 + 1) * 4.0 * 2.0;
    // The transmittance caches are capped at 8 M cells each (sun and zenith).
    const double cache = 2.0 * 8.0e6 * 4.0;
    return film + cache;
}

void RenderOptions::check() const {
    const std::vector<std::string> problems = validate();
    if (!problems.empty()) {
        std::string msg = "invalid render options:";
        for (const std::string& p : problems) msg += "\n  - " + p;
        throw UsageError(msg);
    }
    const double bytes = estimateBytes();
    if (bytes > memoryBudgetBytes) {
        throw ResourceError(overBudgetMessage("a " + std::to_string(width) + "x" + std::to_string(height) + " render",
                                              bytes, memoryBudgetBytes, " for its film and caches"));
    }
}

void parseResolution(const std::string& text, int& width, int& height) {
    const size_t x = text.find_first_of("xX");
    char* end = nullptr;
    if (x == std::string::npos) throw UsageError("resolution '" + text + "' is not WxH (e.g. 960x540)");
    const long w = std::strtol(text.c_str(), &end, 10);
    if (end != text.c_str() + x) throw UsageError("resolution '" + text + "' is not WxH (e.g. 960x540)");
    const long h = std::strtol(text.c_str() + x + 1, &end, 10);
    if (*end != '\0' || end == text.c_str() + x + 1)
        throw UsageError("resolution '" + text + "' is not WxH (e.g. 960x540)");
    if (w < 1 || h < 1 || w > 1000000 || h > 1000000)
        throw UsageError("resolution '" + text + "' must be positive");
    width = int(w);
    height = int(h);
}

}  // namespace tornado::render
