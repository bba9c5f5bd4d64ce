// tornadovdb preview: fit.json (+ footage) -> sprite-preview EXR frames (the paper's fast look).
#include <cstdio>
#include <memory>

#include "commands.h"
#include "tornado/core/error.h"
#include "tornado/fit/fit_io.h"
#include "tornado/preview/preview_sequence.h"
#include "tornado/render/camera.h"
#include "tornado/render/sequence_writer.h"
#include "tornado/shape/shape_export.h"
#include "option_flags.h"
#include "view_flags.h"

namespace tornado::cli {
namespace {

using namespace ::tornado::render;
using ::tornado::preview::PreviewOptions;

/// Flag values parsed after CLI11 has run (the view flags are the renderer's).
struct PreviewFlags {
    ViewFlags view;
    bool matchFootage = false;
    int wallParticles = -1, sheathParticles = -1, skirtParticles = -1;
};

// --match-footage: the fit's own view (frontal orthographic, ground at the first frame's funnel
// bottom) in place of the camera flags.
void applyMatchFootage(const PreviewFlags& f, PreviewOptions& o) {
    if (!f.matchFootage) return;
    const FitSequence seq = readFitShot(o.fitPath, o.shape.shot);
    const double mpp = metersPerPixelFor(seq, o.shape);
    const double groundRow = seq.frames.front().params.y;
    o.camera = footageCamera(seq.imageWidth, seq.imageHeight, mpp, groundRow);
    if (f.view.res.empty()) {
        o.width = seq.imageWidth;
        o.height = seq.imageHeight;
    }
    std::fprintf(stderr, "matched camera; render the same view with: --footage %dx%d --meters-per-pixel %.9g "
                 "--ground-row %.9g\n", seq.imageWidth, seq.imageHeight, mpp, groundRow);
}

void applyFlags(const PreviewFlags& f, PreviewOptions& o) {
    applyViewFlags(f.view, o);
    applyMatchFootage(f, o);
    if (f.wallParticles >= 0) o.particles.layers[0].count = f.wallParticles;
    if (f.sheathParticles >= 0 && o.particles.layers.size() > 1) o.particles.layers[1].count = f.sheathParticles;
    if (f.skirtParticles >= 0 && o.particles.layers.size() > 2) o.particles.layers[2].count = f.skirtParticles;
}

void addOptions(CLI::App& app, PreviewOptions& o, PreviewFlags& f) {
    app.add_option("--fit", o.fitPath, "fit.json from `tornadovdb fit` (required without SCENE)");
    app.add_option(
        "--out,-o", o.out,
        "EXR path, or a pattern like 'preview/tornado.####.exr' (--movie: and preview/tornado.mp4 beside), or an "
        "H.264 flipbook alone (preview.mp4); the extension chooses what is written: .exr (every layer), .png (8-bit "
        "sRGB beauty), .mp4/.mov (H.264), any other is refused; with SCENE the output folder");
    app.add_option("--frames", o.frames, frameSpecHelp())->capture_default_str();
    app.add_option("--footage", o.colour.footagePath, "clip to colour the particles from (default: constant colour)");
    app.add_flag("--match-footage", f.matchFootage, "use the fit's view (frontal ortho at the fit's size and scale)");
    addTableFlags(app, preview::previewTable(), o);
    addViewFlags(app, o.camera, o.sun, o.sky, o.ground, f.view);
    addTableFlags(app, shapeTable(), o.shape);
    app.add_option("--voxel-size", o.voxelSizeMeters, "the cache's density voxel (m): an auto-framed camera frames "
                   "the funnel's bounds at it, as `render` frames the cache's")->capture_default_str();
    addTableFlags(app, windTable(), o.wind);
    addLayerFlags(app, o.layers);
    app.add_option("--particles", f.wallParticles, "particles on the wall layer (default 4000)");
    app.add_option("--sheath-particles", f.sheathParticles, "particles on the outer sheath layer (default 1500)");
    app.add_option("--skirt-particles", f.skirtParticles, "particles in the dust skirt at the ground (default 700)");
}

}  // namespace

void addPreviewCommand(CLI::App& root) {
    registerCommand(root, "preview",
                    "Sprite preview of a fitted sequence: particles on the funnel's layers with fBm dust "
                    "sprites, same camera/sun/ground and EXR layout as `render`, in a fraction of its time",
                    [](CLI::App& app) -> Runner {
                        app.footer(helpFooter({
                                    "tornadovdb preview --fit fit/fit.json --out 'preview/tornado.####.exr' --frames 1-24",
                                    "tornadovdb preview --fit fit/fit.json --out preview/flipbook.mp4",
                                    "tornadovdb preview scenes/default.json --frames 1"}));
                        auto o = std::make_shared<PreviewOptions>();
                        auto f = std::make_shared<PreviewFlags>();
                        addOptions(app, *o, *f);
                        auto scene = addSceneArgument(app, "preview");
                        return [o, f, scene]() {
                            if (!scene->file.empty())
                                return runSceneStage(*scene, "preview", o->out, o->frames == "all" ? "" : o->frames);
                            if (o->fitPath.empty() || o->out.empty())
                                throw UsageError("preview needs --fit fit.json and --out X.exr (or a SCENE.json)");
                            if (checkOnly()) {
                                o->check();
                                render::sequenceOutputs(o->out, o->aovs, 24);  // --out's extension
                                return reportChecked("preview");
                            }
                            applyFlags(*f, *o);
                            const preview::PreviewReport r = preview::runPreview(*o);
                            for (const std::string& p : r.outputs) std::printf("%s\n", p.c_str());
                            const size_t n = r.frameSeconds.size();
                            const double per = n ? r.renderSeconds / double(n) : 0.0;
                            std::printf(
                                "previewed %zu frame(s) in %.3f s = %.1f fps, files included (%.4f s/frame "
                                "drawing, %.1f fps)\n",
                                n, r.seconds, r.seconds > 0 ? double(n) / r.seconds : 0.0, per,
                                per > 0 ? 1.0 / per : 0.0);
                            return 0;
                        };
                    });
}

}  // namespace tornado::cli
