// Scene sections of the stages after the fit: extension, shape, motion, density, wind, cache.
#include "tornado/scene/scene_stages.h"

#include "tornado/core/error.h"

namespace tornado {

using nlohmann::json;

namespace {

void readFbm(JsonFields f, FbmParams& o) {
    f.get("octaves", o.octaves, 1, 12);
    f.get("lacunarity", o.lacunarity, 1.01, 4);
    f.get("gain", o.gain, 0.01, 0.99);
    f.finish();
}

void readSkirt(JsonFields f, DustSkirt& o) {
    f.get("enabled", o.enabled);
    f.get("radius_scale", o.radiusScale, 0.01, 100);
    f.get("height_fraction", o.heightFraction, 0.001, 1);
    f.get("thickness_radii", o.thicknessRadii, 0.001, 10);
    f.get("displacement_radii", o.displacementRadii, 0, 10);
    f.get("feature_m", o.featureMeters, 0.01, 1e4);
    f.get("density", o.density, 0, 1e3);
    f.finish();
}

void readLayers(JsonFields& f, const nlohmann::json* root, const std::string& path, std::vector<DensityLayer>& layers,
                JsonDiagnostics& diag) {
    if (!root || !root->contains("layers")) { f.markKnown("layers"); return; }
    f.markKnown("layers");
    const json& arr = root->at("layers");
    if (!arr.is_array() || arr.empty() || arr.size() > 8) {
        diag.error(path + ".layers", "expected an array of 1 to 8 layer objects, found " + arr.dump().substr(0, 80));
        return;
    }
    std::vector<DensityLayer> out;
    for (size_t i = 0; i < arr.size(); ++i) {
        DensityLayer l = i < layers.size() ? layers[i] : DensityLayer{};
        JsonFields lf(&arr[i], path + ".layers[" + std::to_string(i) + "]", diag);
        lf.get("offset_radii", l.offsetRadii, -10, 10);
        lf.get("thickness_radii", l.thicknessRadii, 0.001, 10);
        lf.get("displacement_radii", l.displacementRadii, 0, 10);
        lf.get("feature_m", l.featureMeters, 0.01, 1e4);
        lf.get("density", l.density, 0, 1e3);
        lf.get("bias", l.bias, 0.001, 0.999);
        lf.get("gain", l.gain, 0.001, 0.999);
        lf.finish();
        out.push_back(l);
    }
    layers = out;
}

}  // namespace

void readShapeSection(JsonFields f, ShapeOptions& o) {
    f.get("funnel_height_m", o.funnelHeightMeters, 1, 1e5);
    f.get("meters_per_pixel", o.metersPerPixel, 0, 1e4);
    f.get("depth_variation", o.depthVariation, 0, 10);
    f.finish();
}

void readDensitySection(JsonFields f, const json* root, JsonDiagnostics& diag, DensityParams& o) {
    readLayers(f, root, f.path(), o.layers, diag);
    readSkirt(f.object("skirt"), o.skirt);
    readFbm(f.object("fbm"), o.fbm);
    f.get("rise_m_per_s", o.riseMetersPerSecond, -1e3, 1e3);
    f.get("swirl_scale", o.swirlScale, 0, 100);
    f.get("edge_radii", o.edgeRadii, 0, 10);
    f.get("edge_voxels", o.edgeVoxels, 0, 100);
    f.get("top_fade_fraction", o.topFadeFraction, 0, 1);
    f.get("cutoff", o.cutoff, 0, 1);
    f.get("seed", o.seed);
    f.finish();
}

void readWindSection(JsonFields f, WindModel& o) {
    const int type = f.getEnum("model", {"burgers_rott", "rankine", "segment_chain"});
    if (type >= 0) o.type = VortexType(type);
    const int dir = f.getEnum("swirl", {"ccw", "cw"});
    if (dir >= 0) o.direction = dir == 0 ? SwirlDirection::CounterClockwise : SwirlDirection::Clockwise;
    f.get("peak_speed_m_per_s", o.peakSpeed, 0.1, 200);
    f.get("core_radius_scale", o.coreRadiusScale, 0.01, 100);
    f.get("updraft_m_per_s", o.updraftSpeed, 0, 200);
    f.get("inflow_radii", o.inflowRadii, 0.01, 100);
    f.finish();
}

void readCacheSection(JsonFields f, CacheOptions& o, bool& enabled) {
    f.get("enabled", enabled);
    f.get("prefix", o.prefix);
    f.get("voxel_size_m", o.voxelSizeMeters, 1e-3, 1e3);
    f.get("band_voxels", o.bandVoxels, 0, 64);
    f.get("velocity_voxel_scale", o.velocityVoxelScale, 1, 8);
    const int up = f.getEnum("up", {"y", "z"});
    if (up >= 0) o.up = up == 0 ? UpAxis::Y : UpAxis::Z;
    const int prec = f.getEnum("precision", {"half", "float"});
    if (prec >= 0) o.precision = prec == 0 ? Precision::Half : Precision::Float;
    const int comp = f.getEnum("compression", {"blosc", "zip", "none"});
    if (comp >= 0) o.compression = Compression(comp);
    f.get("nanovdb", o.nanovdb);
    f.get("mesh", o.mesh);
    f.get("memory_budget_gb", o.memoryBudgetGB, 0.001, 1e4);
    f.finish();
}

void readExtendSection(JsonFields f, int& frames, ExtendOptions& o) {
    f.get("frames", frames, 0, 10000000);
    f.get("seed", o.seed);
    f.get("alpha", o.alpha, 0, 0.99999);
    f.get("sigma_factor", o.sigmaFactor, 1e-4, 100);
    f.get("mean_run_frames", o.meanRunFrames, 2, 1e6);
    f.get("blend_frames", o.blendFrames, 1, 1000);
    f.finish();
}

void readMotionSection(const json* root, const std::string& file, JsonDiagnostics& diag, Motion& m) {
    if (!root || !root->contains("motion")) return;
    try {
        m = motionFromJson(root->at("motion"), "$.motion.");
    } catch (const InputError& e) {
        std::string msg = e.what();
        diag.error("$.motion", msg);
    }
    (void)file;
}

json stagesToJson(const Scene& s) {
    const CacheOptions& c = s.cache;
    json layers = json::array();
    for (const DensityLayer& l : c.density.layers)
        layers.push_back({{"offset_radii", l.offsetRadii}, {"thickness_radii", l.thicknessRadii},
                          {"displacement_radii", l.displacementRadii}, {"feature_m", l.featureMeters},
                          {"density", l.density}, {"bias", l.bias}, {"gain", l.gain}});
    const DustSkirt& k = c.density.skirt;
    const WindModel& w = c.wind;
    static const char* kModels[] = {"burgers_rott", "rankine", "segment_chain"};
    return {
        {"extend", {{"frames", s.extendFrames}, {"seed", s.extend.seed}, {"alpha", s.extend.alpha}, {"sigma_factor", s.extend.sigmaFactor},
                    {"mean_run_frames", s.extend.meanRunFrames}, {"blend_frames", s.extend.blendFrames}}},
        {"shape", {{"funnel_height_m", c.shape.funnelHeightMeters}, {"meters_per_pixel", c.shape.metersPerPixel},
                   {"depth_variation", c.shape.depthVariation}}},
        {"motion", motionToJson(c.motion)},
        {"density", {{"layers", layers},
                     {"skirt", {{"enabled", k.enabled}, {"radius_scale", k.radiusScale},
                                {"height_fraction", k.heightFraction}, {"thickness_radii", k.thicknessRadii},
                                {"displacement_radii", k.displacementRadii}, {"feature_m", k.featureMeters},
                                {"density", k.density}}},
                     {"fbm", {{"octaves", c.density.fbm.octaves}, {"lacunarity", c.density.fbm.lacunarity},
                              {"gain", c.density.fbm.gain}}},
                     {"rise_m_per_s", c.density.riseMetersPerSecond}, {"swirl_scale", c.density.swirlScale},
                     {"edge_radii", c.density.edgeRadii}, {"edge_voxels", c.density.edgeVoxels},
                     {"top_fade_fraction", c.density.topFadeFraction}, {"cutoff", c.density.cutoff},
                     {"seed", c.density.seed}}},
        {"wind", {{"model", kModels[int(w.type)]},
                  {"swirl", w.direction == SwirlDirection::CounterClockwise ? "ccw" : "cw"},
                  {"peak_speed_m_per_s", w.peakSpeed}, {"core_radius_scale", w.coreRadiusScale},
                  {"updraft_m_per_s", w.updraftSpeed}, {"inflow_radii", w.inflowRadii}}},
        {"cache", {{"enabled", s.cacheEnabled}, {"prefix", c.prefix}, {"voxel_size_m", c.voxelSizeMeters},
                   {"band_voxels", c.bandVoxels}, {"velocity_voxel_scale", c.velocityVoxelScale},
                   {"up", c.up == UpAxis::Y ? "y" : "z"}, {"precision", precisionName(c.precision)},
                   {"compression", compressionName(c.compression)}, {"nanovdb", c.nanovdb}, {"mesh", c.mesh},
                   {"memory_budget_gb", c.memoryBudgetGB}}},
    };
}

}  // namespace tornado

namespace tornado {

namespace {

Vec3 toVec3(const std::vector<double>& v) { return {v[0], v[1], v[2]}; }
render::Vec3f toVec3f(const std::vector<double>& v) { return {float(v[0]), float(v[1]), float(v[2])}; }
json vecJson(const Vec3& v) { return json::array({v.x, v.y, v.z}); }
json vecJson(const render::Vec3f& v) { return json::array({v.x, v.y, v.z}); }
/// render.medium.sampler's names, in VolumeSampler's order.
const std::vector<std::string> kSamplerNames{"auto", "blocks", "nanovdb"};

void readVec3(JsonFields& f, const std::string& key, Vec3& out) {
    std::vector<double> v;
    f.getNumbers(key, v, 3);
    if (v.size() == 3) out = toVec3(v);
}
void readColor(JsonFields& f, const std::string& key, render::Vec3f& out) {
    std::vector<double> v;
    f.getNumbers(key, v, 3);
    if (v.size() == 3) out = toVec3f(v);
}

}  // namespace

void readViewSections(JsonFields& top, SceneView& v) {
    {
        JsonFields f = top.object("camera");
        const int proj = f.getEnum("projection", {"perspective", "orthographic"});
        if (proj >= 0) v.camera.projection = proj == 0 ? render::Projection::Perspective : render::Projection::Orthographic;
        if (f.has("position") || f.has("look_at")) v.camera.autoFrame = false;
        f.get("auto_frame", v.camera.autoFrame);
        f.get("match_footage", v.matchFootage);
        readVec3(f, "position", v.camera.position);
        readVec3(f, "look_at", v.camera.lookAt);
        readVec3(f, "up", v.camera.up);
        f.get("fov_deg", v.camera.fovDegrees, 0.1, 179);
        f.get("focal_length_mm", v.camera.focalLengthMm, 0, 1e4);
        f.get("film_width_mm", v.camera.filmWidthMm, 0.1, 1e3);
        f.get("ortho_width_m", v.camera.orthoWidthMeters, 0, 1e6);
        f.finish();
    }
    {
        JsonFields f = top.object("sun");
        readVec3(f, "direction", v.sun.direction);
        readColor(f, "color", v.sun.color);
        double intensity = v.sun.intensity;
        f.get("intensity", intensity, 0, 1e6);
        v.sun.intensity = float(intensity);
        f.finish();
    }
    {
        JsonFields f = top.object("sky");
        readColor(f, "zenith", v.sky.zenith);
        readColor(f, "horizon", v.sky.horizon);
        double ambient = v.sky.ambient;
        f.get("ambient", ambient, 0, 1e3);
        v.sky.ambient = float(ambient);
        f.get("visible", v.sky.visible);
        f.finish();
    }
    {
        JsonFields f = top.object("ground");
        f.get("enabled", v.ground.enabled);
        f.get("height_m", v.ground.heightMeters, -1e5, 1e5);
        const int tex = f.getEnum("texture", {"solid", "checker", "fields"});
        if (tex >= 0) v.ground.texture = render::GroundTexture(tex);
        readColor(f, "color", v.ground.color);
        readColor(f, "color2", v.ground.color2);
        f.get("tile_m", v.ground.tileMeters, 0.01, 1e5);
        f.finish();
    }
}

void readRenderSection(JsonFields f, render::RenderOptions& o, bool& enabled, std::string& vdb, std::string& frames) {
    f.get("enabled", enabled);
    f.get("vdb", vdb);
    f.get("frames", frames);
    f.get("width", o.width, 1, 16384);
    f.get("height", o.height, 1, 16384);
    f.get("samples", o.samples, 1, 65536);
    f.get("seed", o.seed);
    {
        JsonFields m = f.object("medium");
        readColor(m, "sigma_s", o.medium.sigmaS);
        readColor(m, "sigma_a", o.medium.sigmaA);
        double scale = o.medium.densityScale, g = o.medium.g, step = o.medium.stepVoxels;
        m.get("density_scale", scale, 0, 1e6);
        m.get("g", g, -0.99, 0.99);
        m.get("step_voxels", step, 0.01, 100);
        o.medium.densityScale = float(scale);
        o.medium.g = float(g);
        o.medium.stepVoxels = float(step);
        m.get("multi_scatter_octaves", o.medium.multiScatterOctaves, 1, 8);
        const int mode = m.getEnum("mode", {"march", "reference"});
        if (mode >= 0) o.medium.mode = mode == 0 ? render::VolumeMode::March : render::VolumeMode::Reference;
        const int shadows = m.getEnum("shadows", {"cache", "ray"});
        if (shadows >= 0) o.medium.shadow = shadows == 0 ? render::ShadowMode::Cache : render::ShadowMode::Ray;
        const int sampler = m.getEnum("sampler", kSamplerNames);
        if (sampler >= 0) o.medium.sampler = render::VolumeSampler(sampler);
        m.finish();
    }
    {
        JsonFields d = f.object("debris");
        d.get("count", o.debris.count, 0, 1000000);
        d.get("size_m", o.debris.sizeMeters, 0.01, 100);
        d.get("drag_s", o.debris.dragSeconds, 0.001, 100);
        d.finish();
    }
    {
        JsonFields a = f.object("aovs");
        a.get("depth", o.aovs.depth);
        a.get("layers", o.aovs.layers);
        a.get("png", o.aovs.png);
        a.get("compression", o.aovs.compression);
        a.get("zip_level", o.aovs.zipLevel, 1, 9);
        a.finish();
    }
    f.finish();
}

void readPreviewSection(JsonFields f, preview::PreviewOptions& o, bool& enabled, bool& colourFromFootage) {
    f.get("enabled", enabled);
    f.get("width", o.width, 1, 16384);
    f.get("height", o.height, 1, 16384);
    f.get("colour_from_footage", colourFromFootage);
    f.get("seed", o.particles.seed);
    f.get("sprites", o.sprites.count, 1, 64);
    f.get("sprite_resolution", o.sprites.resolution, 8, 512);
    f.get("rise_m_per_s", o.particles.riseMetersPerSecond, 0, 1e3);  // particles only rise (respawn at the top)
    f.get("swirl_scale", o.particles.swirlScale, 0, 100);
    f.get("png", o.aovs.png);
    f.finish();
}

void readCompareSection(JsonFields f, std::string& frames, bool& enabled) {
    f.get("enabled", enabled);
    f.get("frames", frames);
    f.finish();
}

json viewToJson(const SceneView& v) {
    return {{"camera", {{"match_footage", v.matchFootage}, {"projection", v.camera.projection == render::Projection::Perspective ? "perspective" : "orthographic"},
                        {"auto_frame", v.camera.autoFrame}, {"position", vecJson(v.camera.position)},
                        {"look_at", vecJson(v.camera.lookAt)}, {"up", vecJson(v.camera.up)},
                        {"fov_deg", v.camera.fovDegrees}, {"focal_length_mm", v.camera.focalLengthMm},
                        {"film_width_mm", v.camera.filmWidthMm}, {"ortho_width_m", v.camera.orthoWidthMeters}}},
            {"sun", {{"direction", vecJson(v.sun.direction)}, {"color", vecJson(v.sun.color)}, {"intensity", v.sun.intensity}}},
            {"sky", {{"zenith", vecJson(v.sky.zenith)}, {"horizon", vecJson(v.sky.horizon)},
                     {"ambient", v.sky.ambient}, {"visible", v.sky.visible}}},
            {"ground", {{"enabled", v.ground.enabled}, {"height_m", v.ground.heightMeters},
                        {"texture", std::vector<std::string>{"solid", "checker", "fields"}[size_t(v.ground.texture)]},
                        {"color", vecJson(v.ground.color)}, {"color2", vecJson(v.ground.color2)},
                        {"tile_m", v.ground.tileMeters}}}};
}

json renderPreviewToJson(const Scene& s) {
    const render::RenderOptions& r = s.render;
    const preview::PreviewOptions& p = s.preview;
    json j = viewToJson(SceneView{r.camera, r.sun, r.sky, r.ground, s.matchFootageCamera});
    j["render"] = {{"enabled", s.renderEnabled}, {"vdb", s.renderVdb}, {"frames", s.renderFrames}, {"width", r.width}, {"height", r.height}, {"samples", r.samples},
                   {"seed", r.seed},
                   {"medium", {{"sigma_s", vecJson(r.medium.sigmaS)}, {"sigma_a", vecJson(r.medium.sigmaA)},
                               {"density_scale", r.medium.densityScale}, {"g", r.medium.g},
                               {"step_voxels", r.medium.stepVoxels},
                               {"multi_scatter_octaves", r.medium.multiScatterOctaves},
                               {"mode", r.medium.mode == render::VolumeMode::March ? "march" : "reference"},
                               {"shadows", r.medium.shadow == render::ShadowMode::Cache ? "cache" : "ray"},
                               {"sampler", kSamplerNames[size_t(r.medium.sampler)]}}},
                   {"debris", {{"count", r.debris.count}, {"size_m", r.debris.sizeMeters}, {"drag_s", r.debris.dragSeconds}}},
                   {"aovs", {{"depth", r.aovs.depth}, {"layers", r.aovs.layers}, {"png", r.aovs.png},
                             {"compression", r.aovs.compression}, {"zip_level", r.aovs.zipLevel}}}};
    j["preview"] = {{"enabled", s.previewEnabled}, {"width", p.width}, {"height", p.height},
                    {"colour_from_footage", s.previewColourFromFootage}, {"seed", p.particles.seed},
                    {"sprites", p.sprites.count}, {"sprite_resolution", p.sprites.resolution},
                    {"rise_m_per_s", p.particles.riseMetersPerSecond}, {"swirl_scale", p.particles.swirlScale},
                    {"png", p.aovs.png}};
    j["compare"] = {{"enabled", s.compareEnabled}, {"frames", s.compareFrames}};
    return j;
}

}  // namespace tornado
