// tornadovdb render: VDB caches -> EXR sequences.
#include <cstdio>
#include <memory>

#include "commands.h"
#include "tornado/core/error.h"
#include "tornado/render/camera.h"
#include "tornado/render/render_sequence.h"
#include "view_flags.h"

namespace tornado::cli {
namespace {

using namespace ::tornado::render;

/// Flag values that need parsing after CLI11 has run.
struct RenderFlags {
    ViewFlags view;
    std::string sigmaS, sigmaA, mode = "march", shadows = "cache", sampler = "auto", vdbUp = "auto", footage;
    double footageMpp = 0, footageGroundRow = -1;
    bool singleScatter = false;
};

Vec3f vec3f(const std::string& s, const std::string& what) { return Vec3f(parseVec3(s, what)); }

// --footage: the fit's own view (frontal, orthographic) in place of the camera flags.
void applyFootageCamera(const RenderFlags& f, RenderOptions& o) {
    if (f.footage.empty()) return;
    int w = 0, h = 0;
    parseResolution(f.footage, w, h);
    if (!(f.footageMpp > 0)) throw UsageError("--footage needs --meters-per-pixel > 0");
    o.camera = footageCamera(w, h, f.footageMpp, f.footageGroundRow >= 0 ? f.footageGroundRow : h - 1.0);
    if (f.view.res.empty()) { o.width = w; o.height = h; }
}

void applyFlags(const RenderFlags& f, RenderOptions& o) {
    applyViewFlags(f.view, o);
    applyFootageCamera(f, o);
    if (!f.sigmaS.empty()) o.medium.sigmaS = vec3f(f.sigmaS, "--sigma-s");
    if (!f.sigmaA.empty()) o.medium.sigmaA = vec3f(f.sigmaA, "--sigma-a");
    if (f.mode != "march" && f.mode != "reference") throw UsageError("--mode '" + f.mode + "' is not one of: march, reference");
    o.medium.mode = f.mode == "reference" ? VolumeMode::Reference : VolumeMode::March;
    if (f.shadows != "cache" && f.shadows != "ray") throw UsageError("--shadows '" + f.shadows + "' is not one of: cache, ray");
    o.medium.shadow = f.shadows == "ray" ? ShadowMode::Ray : ShadowMode::Cache;
    if (f.sampler != "auto" && f.sampler != "blocks" && f.sampler != "nanovdb")
        throw UsageError("--sampler '" + f.sampler + "' is not one of: auto, blocks, nanovdb");
    o.medium.sampler = f.sampler == "blocks"    ? VolumeSampler::Blocks
                       : f.sampler == "nanovdb" ? VolumeSampler::NanoVdb
                                                : VolumeSampler::Auto;
    if (f.singleScatter) o.medium.multiScatterOctaves = 1;
    o.medium.up = parseVolumeUp(f.vdbUp);
}

void addOptions(CLI::App& app, RenderJob& j, RenderFlags& f) {
    RenderOptions& o = j.options;
    app.add_option("--vdb", j.vdb,
                   "VDB or NanoVDB (.nvdb) file, or a frame pattern like 'cache/tornado.####.vdb' (required without "
                   "SCENE)");
    app.add_option("--out,-o", j.out, "EXR path, or a pattern like 'render/tornado.####.exr'; with SCENE the output folder");
    app.add_option("--frames", j.frames, frameSpecHelp() + " (with a pattern; default all found)");
    app.add_option("--frame", j.frame, "frame number of a single --vdb file (default: its trailing digits)");
    addResolutionFlag(app, f.view);
    app.add_option("--spp", o.samples, "samples per pixel")->capture_default_str();
    app.add_option("--seed", o.seed, "random seed")->capture_default_str();
    app.add_option("--grid", o.medium.gridName, "density grid name (default: density, else the first float grid)");
    app.add_option("--vdb-up", f.vdbUp,
                   "up axis of the VDB files: auto (the file's up_axis metadata, which `cache --up z` writes; else y), "
                   "y or z (e.g. a Z-up .nvdb, which has no file metadata)")
        ->capture_default_str();
    addCameraFlags(app, o.camera, f.view);
    app.add_option("--footage", f.footage, "match the footage's view: WxH of the fitted frames (frontal, ortho)");
    app.add_option("--meters-per-pixel", f.footageMpp, "footage scale (m per pixel) for --footage");
    app.add_option("--ground-row", f.footageGroundRow, "footage pixel row of the ground (default: bottom row)");
    addSunSkyFlags(app, o.sun, o.sky, f.view);
    app.add_option("--sigma-s", f.sigmaS, "scattering r,g,b per metre at density 1");
    app.add_option("--sigma-a", f.sigmaA, "absorption r,g,b per metre at density 1");
    app.add_option("--density-scale", o.medium.densityScale, "density multiplier")->capture_default_str();
    app.add_option("--g", o.medium.g, "Henyey-Greenstein asymmetry")->capture_default_str();
    app.add_flag("--single-scatter", f.singleScatter, "no multiple-scattering approximation");
    app.add_option("--step", o.medium.stepVoxels, "march step (voxels)")->capture_default_str();
    app.add_option("--shadow-step", o.medium.shadowStepVoxels, "shadow-ray step (voxels)")->capture_default_str();
    app.add_option("--mode", f.mode, "march (fast) or reference (unbiased ratio tracking)")->capture_default_str();
    app.add_option("--shadows", f.shadows, "cache (per-frame transmittance cache) or ray")->capture_default_str();
    app.add_option("--sampler", f.sampler,
                   "density lookups: auto, blocks (dense 9^3 voxel blocks) or nanovdb (NanoVDB ReadAccessor)")
        ->capture_default_str();
    addGroundFlags(app, f.view);
    app.add_option("--debris", o.debris.count, "number of debris particles")->capture_default_str();
    app.add_option("--debris-obj", o.debris.objFiles, "extra debris meshes (OBJ)");
    app.add_option("--debris-size", o.debris.sizeMeters, "debris size (m)")->capture_default_str();
    app.add_option("--fps", o.debris.fps, "frame rate for the debris simulation")->capture_default_str();
    app.add_option("--tile", o.tileSize, "tile size: 16 or 32")->capture_default_str();
    addImageFlags(app, o.aovs, f.view);
}

}  // namespace

void addRenderCommand(CLI::App& root) {
    registerCommand(root, "render",
                    "Render VDB caches (fog volume + optional vel) to EXR frames with ground, debris "
                    "and AOVs", [](CLI::App& app) -> Runner {
                        auto job = std::make_shared<RenderJob>();
                        auto flags = std::make_shared<RenderFlags>();
                        addOptions(app, *job, *flags);
                        auto scene = addSceneArgument(app, "render");
                        return [job, flags, scene]() {
                            if (!scene->file.empty()) return runSceneStage(*scene, "render", job->out, job->frames);
                            if (job->vdb.empty() || job->out.empty())
                                throw UsageError("render needs --vdb FILE and --out X.exr (or a SCENE.json)");
                            applyFlags(*flags, job->options);
                            const RenderReport r = renderSequence(*job);
                            for (const std::string& p : r.outputs) std::printf("%s\n", p.c_str());
                            std::printf("rendered %zu frame(s) in %.3f s (%.3f s rendering)\n", r.outputs.size(),
                                        r.seconds, r.renderSeconds);
                            return 0;
                        };
                    });
}

}  // namespace tornado::cli
