// tornadovdb cache: fit.json -> animated density + vel VDB sequence.
#include <cstdio>
#include <memory>

#include "commands.h"
#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/vdb/vdb_cache.h"

namespace tornado::cli {

namespace {

/// String-valued enum flags, parsed after CLI11 so the error lists the valid names.
struct CacheEnumFlags {
    std::string wind = "burgers", swirl = "ccw", up = "y", precision = "half", compression = "blosc";
    int layers = -1;  // -1 = the default layers
    bool noSkirt = false;
};

void addCacheFlags(CLI::App& app, CacheOptions& o, CacheEnumFlags& e) {
    app.add_option("--fit", o.fitPath, "fit.json from `tornadovdb fit` (required without SCENE)");
    app.add_option("--out,-o", o.outDir, "output folder (required without SCENE)");
    app.add_option("--prefix", o.prefix, "file prefix: PREFIX.####.vdb")->capture_default_str();
    app.add_option("--frames", o.frames, frameSpecHelp())->capture_default_str();
    app.add_option("--voxel-size", o.voxelSizeMeters, "density voxel size in metres")->capture_default_str();
    app.add_option("--band", o.bandVoxels, "extra voxels kept around the shell")->capture_default_str();
    app.add_option("--vel-voxel-scale", o.velocityVoxelScale, "vel voxel = N x density voxel")->capture_default_str();
    app.add_option("--funnel-height", o.shape.funnelHeightMeters, "funnel height of the first frame in metres")->capture_default_str();
    app.add_option("--meters-per-pixel", o.shape.metersPerPixel, "scale (0 = from --funnel-height)")->capture_default_str();
    app.add_option("--depth-variation", o.shape.depthVariation, "spine depth sway / side sway")->capture_default_str();
    app.add_option("--octaves", o.density.fbm.octaves, "fBm octaves (fractional allowed)")->capture_default_str();
    app.add_option("--lacunarity", o.density.fbm.lacunarity, "fBm frequency ratio")->capture_default_str();
    app.add_option("--gain", o.density.fbm.gain, "fBm amplitude ratio")->capture_default_str();
    app.add_option("--layers", e.layers, "number of shell layers (1 = wall only, 2 = wall + sheath)")->check(CLI::Range(0, 2));
    app.add_flag("--no-skirt", e.noSkirt, "no dust skirt at the ground");
    app.add_option("--rise-speed", o.density.riseMetersPerSecond, "upward drift of the dust texture, m/s")->capture_default_str();
    app.add_option("--cutoff", o.density.cutoff, "density below this is pruned")->capture_default_str();
    app.add_option("--seed", o.density.seed, "noise seed")->capture_default_str();
    app.add_option("--swirl", e.swirl, "rotation seen from above: ccw or cw")->capture_default_str();
    app.add_option("--wind", e.wind, "vortex model: burgers, rankine or chain")->capture_default_str();
    app.add_option("--peak-speed", o.wind.peakSpeed, "peak tangential wind, m/s")->capture_default_str();
    app.add_option("--updraft", o.wind.updraftSpeed, "peak axial updraft, m/s")->capture_default_str();
    app.add_option("--core-scale", o.wind.coreRadiusScale, "radius of max wind / funnel radius")->capture_default_str();
    app.add_option("--up", e.up, "up axis in the files: y (Houdini) or z (Blender)")->capture_default_str();
    app.add_option("--precision", e.precision, "half or float")->capture_default_str();
    app.add_option("--compression", e.compression, "blosc, zip or none")->capture_default_str();
    app.add_flag("--nvdb", o.nanovdb, "also write PREFIX.####.nvdb (NanoVDB)");
    app.add_flag("--mesh", o.mesh, "also write funnel.####.obj and control_points.json (shape exports, Y up)");
    app.add_option("--memory-budget-gb", o.memoryBudgetGB, "refuse frames whose grids exceed this")->capture_default_str();
}

void applyEnumFlags(CacheOptions& o, const CacheEnumFlags& e) {
    o.wind.type = parseVortexType(e.wind);
    o.wind.direction = parseSwirlDirection(e.swirl);
    o.up = parseUpAxis(e.up);
    o.precision = parsePrecision(e.precision);
    o.compression = parseCompression(e.compression);
    if (e.layers >= 0) o.density.layers.resize(size_t(e.layers));
    if (e.noSkirt) o.density.skirt.enabled = false;
}

}  // namespace

void addCacheCommand(CLI::App& root) {
    registerCommand(root, "cache",
                    "Bake the fitted funnel into an animated VDB sequence: OUT/PREFIX.####.vdb with a "
                    "`density` fog volume (fBm hypertexture) and `vel` (vortex wind, m/s)",
                    [](CLI::App& app) -> Runner {
                        auto o = std::make_shared<CacheOptions>();
                        auto e = std::make_shared<CacheEnumFlags>();
                        auto motionFile = std::make_shared<std::string>();
                        addCacheFlags(app, *o, *e);
                        auto scene = addSceneArgument(app, "cache");
                        app.add_option("--motion", *motionFile,
                                       "JSON file of keyframed motion applied to the funnel (example: scenes/motion/path_and_spine.json): "
                                       "\"path\": {\"pivot\": [x,y,z] m, \"keys\": [{\"frame\", \"translate\": [x,y,z] m, "
                                       "\"rotate_y_deg\"}]} (rotation about +Y round the pivot, then the translation) and "
                                       "\"spine\": {\"keys\": [{\"frame\", \"offsets\": [[dx,dz], ...] m}]} (horizontal "
                                       "offsets at evenly spaced heights, bottom to top); Catmull-Rom between keys, held "
                                       "outside them");
                        return [o, e, motionFile, scene]() {
                            if (!scene->file.empty()) return runSceneStage(*scene, "cache", o->outDir, o->frames == "all" ? "" : o->frames);
                            if (o->fitPath.empty() || o->outDir.empty())
                                throw UsageError("cache needs --fit fit.json and --out DIR (or a SCENE.json)");
                            applyEnumFlags(*o, *e);
                            if (!motionFile->empty()) {
                                nlohmann::json j;
                                try {
                                    j = nlohmann::json::parse(readTextFile(*motionFile));
                                } catch (const nlohmann::json::exception& ex) {
                                    throw InputError(*motionFile + ": not valid JSON: " + ex.what());
                                }
                                o->motion = motionFromJson(j, *motionFile + ": ");
                            }
                            const std::vector<CacheFrameStats> stats = writeCache(*o);
                            size_t voxels = 0;
                            uintmax_t bytes = 0;
                            for (const CacheFrameStats& s : stats) {
                                voxels += s.densityVoxels;
                                bytes += s.fileBytes;
                            }
                            std::printf("wrote %zu frames to %s (%s.####.vdb), %zu density voxels, %.1f MB\n",
                                        stats.size(), o->outDir.c_str(), o->prefix.c_str(), voxels, double(bytes) / 1e6);
                            return 0;
                        };
                    });
}

}  // namespace tornado::cli
