// tornadovdb render: VDB caches -> EXR sequences.
#include <cstdio>
#include <memory>

#include "commands.h"
#include "tornado/core/error.h"
#include "tornado/render/camera.h"
#include "tornado/render/render_sequence.h"
#include "tornado/render/sequence_writer.h"
#include "option_flags.h"
#include "view_flags.h"

namespace tornado::cli {
namespace {

using namespace ::tornado::render;

/// Flag values that need parsing after CLI11 has run.
struct RenderFlags {
    ViewFlags view;
    std::string footage;
    double footageMpp = 0, footageGroundRow = -1;
    bool singleScatter = false;
};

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
    if (f.singleScatter) o.medium.multiScatterOctaves = 1;
}

void addOptions(CLI::App& app, RenderJob& j, RenderFlags& f) {
    RenderOptions& o = j.options;
    app.add_option("--vdb", j.vdb,
                   "VDB or NanoVDB (.nvdb) file, or a frame pattern like 'cache/tornado.####.vdb' (required without "
                   "SCENE)");
    app.add_option("--volume", j.volumes,
                   "another volume rendered with it, shadowing it and shadowed by it (e.g. the storm's deck, "
                   "'cache/deck.####.vdb'); repeatable");
    app.add_option(
        "--out,-o", j.out,
        "EXR path, or a pattern like 'render/tornado.####.exr' (--movie: and render/tornado.mp4 beside), or a movie "
        "alone (render.mp4); the extension chooses what is written: .exr (every layer), .png (8-bit sRGB beauty), "
        ".mp4/.mov (H.264), any other is refused; with SCENE the output folder");
    app.add_option("--frames", j.frames, frameSpecHelp() + " (with a pattern; default all found)");
    app.add_option("--frame", j.frame, "frame number of a single --vdb file (default: its trailing digits)");
    addTableFlags(app, renderTable(), o);
    addViewFlags(app, o.camera, o.sun, o.sky, o.ground, f.view);
    app.add_option("--footage", f.footage, "match the footage's view: WxH of the fitted frames (frontal, ortho)");
    app.add_option("--meters-per-pixel", f.footageMpp, "footage scale (m per pixel) for --footage");
    app.add_option("--ground-row", f.footageGroundRow, "footage pixel row of the ground (default: bottom row)");
    app.add_flag("--single-scatter", f.singleScatter, "no multiple-scattering approximation");
    app.add_option("--fps", o.debris.fps, "frame rate for the debris simulation")->capture_default_str();
}

}  // namespace

void addRenderCommand(CLI::App& root) {
    registerCommand(root, "render",
                    "Render VDB caches (fog volume + optional vel) to EXR frames with ground, debris "
                    "and AOVs", [](CLI::App& app) -> Runner {
                        app.footer(helpFooter({
                                    "tornadovdb render --vdb 'cache/tornado.####.vdb' --volume 'cache/deck.####.vdb' --out 'render/tornado.####.exr' --spp 16",
                                    "tornadovdb render --vdb cache/tornado.0001.nvdb --out render/tornado.0001.png --res 480x270",
                                    "tornadovdb render scenes/default.json --frames 1 --set render.samples=8"}));
                        auto job = std::make_shared<RenderJob>();
                        auto flags = std::make_shared<RenderFlags>();
                        addOptions(app, *job, *flags);
                        auto scene = addSceneArgument(app, "render");
                        return [job, flags, scene]() {
                            if (!scene->file.empty()) return runSceneStage(*scene, "render", job->out, job->frames);
                            if (job->vdb.empty() || job->out.empty())
                                throw UsageError("render needs --vdb FILE and --out X.exr (or a SCENE.json)");
                            if (checkOnly()) {
                                applyFlags(*flags, job->options);
                                job->options.check();
                                sequenceOutputs(job->out, job->options.aovs, 24);  // --out's extension
                                return reportChecked("render");
                            }
                            applyFlags(*flags, job->options);
                            const RenderReport r = renderSequence(*job);
                            for (const std::string& p : r.outputs) std::printf("%s\n", p.c_str());
                            std::printf("rendered %zu frame(s) in %.3f s (%.3f s rendering)\n", r.frames, r.seconds,
                                        r.renderSeconds);
                            return 0;
                        };
                    });
}

}  // namespace tornado::cli
