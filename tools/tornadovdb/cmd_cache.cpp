// tornadovdb cache: fit.json -> animated density + vel VDB sequence.
#include <cstdio>
#include <memory>

#include "commands.h"
#include "option_flags.h"
#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/vdb/vdb_cache.h"

namespace tornado::cli {

namespace {

/// Flags that set several values, applied after CLI11 ran.
struct CacheEnumFlags {
    int layers = -1;  // -1 = the default layers
    bool noSkirt = false;
};

void addCacheFlags(CLI::App& app, CacheOptions& o, CacheEnumFlags& e) {
    app.add_option("--fit", o.fitPath, "fit.json from `tornadovdb fit` (required without SCENE)");
    app.add_option("--out,-o", o.outDir, "output folder (required without SCENE)");
    app.add_option("--frames", o.frames, frameSpecHelp())->capture_default_str();
    addTableFlags(app, cacheTable(), o);
    addTableFlags(app, shapeTable(), o.shape);
    addTableFlags(app, densityTable(), o.density);
    app.add_option("--layers", e.layers, "number of shell layers (1 = wall only, 2 = wall + sheath)")->check(CLI::Range(0, 2));
    app.add_flag("--no-skirt", e.noSkirt, "no dust skirt at the ground");
    addLayerFlags(app, o.layers);
    addTableFlags(app, windTable(), o.wind);
}

void applyEnumFlags(CacheOptions& o, const CacheEnumFlags& e) {
    if (e.layers >= 0) o.density.layers.resize(size_t(e.layers));
    if (e.noSkirt) o.density.skirt.enabled = false;
}

}  // namespace

void addCacheCommand(CLI::App& root) {
    registerCommand(root, "cache",
                    "Bake the fitted funnel into an animated VDB sequence: OUT/PREFIX.####.vdb with a "
                    "`density` fog volume (fBm hypertexture) and `vel` (vortex wind, m/s)",
                    [](CLI::App& app) -> Runner {
                        app.footer(helpFooter({
                                    "tornadovdb cache --fit fit/fit.json --out cache --frames 1-3 --voxel-size 0.5",
                                    "tornadovdb cache scenes/default.json --set cache.voxel_size_m=0.5 --frames 1"}));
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
                            if (checkOnly()) return reportChecked("cache");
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
                            // Each layer's files and voxels, in the registry's order.
                            std::string files, layerVoxels;
                            for (const VolumeLayer* layer : enabledLayers(o->layers)) {
                                size_t n = 0;
                                for (const CacheFrameStats& s : stats)
                                    for (const CacheFrameStats::ExtraFile& x : s.extraFiles)
                                        if (x.volume == layer->name()) n += x.voxels, bytes += x.bytes;
                                files += " + " + layer->filePattern();
                                layerVoxels += " + " + std::to_string(n) + " " + layer->name() + " voxels";
                            }
                            std::printf("wrote %zu frames to %s (%s.####.vdb%s), %zu density voxels%s, %.1f MB\n",
                                        stats.size(), o->outDir.c_str(), o->prefix.c_str(), files.c_str(), voxels,
                                        layerVoxels.c_str(), double(bytes) / 1e6);
                            return 0;
                        };
                    });
}

}  // namespace tornado::cli
