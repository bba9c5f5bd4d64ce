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
    f.get("alpha", o.alpha, 0.5, 0.99999);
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
        {"extend", {{"frames", s.extendFrames}, {"seed", s.extend.seed}, {"alpha", s.extend.alpha},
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
