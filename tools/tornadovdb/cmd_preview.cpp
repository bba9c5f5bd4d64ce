// tornadovdb preview: fit.json (+ footage) -> sprite-preview EXR frames (the paper's fast look).
#include <cstdio>
#include <memory>

#include "commands.h"
#include "tornado/core/error.h"
#include "tornado/fit/fit_io.h"
#include "tornado/preview/preview_sequence.h"
#include "tornado/render/camera.h"
#include "tornado/shape/shape_export.h"
#include "view_flags.h"

namespace tornado::cli {
namespace {

using namespace ::tornado::render;
using ::tornado::preview::PreviewOptions;

/// Flag values parsed after CLI11 has run (the view flags are the renderer's).
struct PreviewFlags {
    ViewFlags view;
    std::string swirl = "ccw";
    bool matchFootage = false;
    int wallParticles = -1, sheathParticles = -1, skirtParticles = -1;
};

// --match-footage: the fit's own view (frontal orthographic, ground at the first frame's funnel
// bottom) in place of the camera flags.
void applyMatchFootage(const PreviewFlags& f, PreviewOptions& o) {
    if (!f.matchFootage) return;
    const FitSequence seq = readFitJson(o.fitPath);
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
    o.wind.direction = parseSwirlDirection(f.swirl);
    if (f.wallParticles >= 0) o.particles.layers[0].count = f.wallParticles;
    if (f.sheathParticles >= 0 && o.particles.layers.size() > 1) o.particles.layers[1].count = f.sheathParticles;
    if (f.skirtParticles >= 0 && o.particles.layers.size() > 2) o.particles.layers[2].count = f.skirtParticles;
}

void addOptions(CLI::App& app, PreviewOptions& o, PreviewFlags& f) {
    app.add_option("--fit", o.fitPath, "fit.json from `tornadovdb fit` (required without SCENE)");
    app.add_option("--out,-o", o.out, "EXR path, or a pattern like 'preview/tornado.####.exr'; with SCENE the output folder");
    app.add_option("--frames", o.frames, frameSpecHelp())->capture_default_str();
    app.add_option("--footage", o.colour.footagePath, "clip to colour the particles from (default: constant colour)");
    app.add_flag("--match-footage", f.matchFootage, "use the fit's view (frontal ortho at the fit's size and scale)");
    addResolutionFlag(app, f.view);
    addCameraFlags(app, o.camera, f.view);
    addSunSkyFlags(app, o.sun, o.sky, f.view);
    addGroundFlags(app, f.view);
    app.add_option("--height-m", o.shape.funnelHeightMeters, "first frame's funnel height (m), as `cache`")->capture_default_str();
    app.add_option("--peak-wind", o.wind.peakSpeed, "peak tangential wind (m/s): the swirl's speed")->capture_default_str();
    app.add_option("--swirl", f.swirl, "ccw or cw, seen from above")->capture_default_str();
    app.add_option("--rise", o.particles.riseMetersPerSecond, "upward particle speed (m/s)")->capture_default_str();
    app.add_option("--particles", f.wallParticles, "particles on the wall layer (default 4000)");
    app.add_option("--sheath-particles", f.sheathParticles, "particles on the outer sheath layer (default 1500)");
    app.add_option("--skirt-particles", f.skirtParticles, "particles in the dust skirt at the ground (default 700)");
    app.add_option("--sprites", o.sprites.count, "distinct dust sprites in the atlas")->capture_default_str();
    app.add_option("--seed", o.particles.seed, "particle seed")->capture_default_str();
    app.add_option("--tile", o.tileSize, "compositing bin size (pixels)")->capture_default_str();
    addImageFlags(app, o.aovs, f.view);
}

}  // namespace

void addPreviewCommand(CLI::App& root) {
    registerCommand(root, "preview",
                    "Sprite preview of a fitted sequence: particles on the funnel's layers with fBm dust "
                    "sprites, same camera/sun/ground and EXR layout as `render`, in a fraction of its time",
                    [](CLI::App& app) -> Runner {
                        auto o = std::make_shared<PreviewOptions>();
                        auto f = std::make_shared<PreviewFlags>();
                        addOptions(app, *o, *f);
                        auto scene = addSceneArgument(app, "preview");
                        return [o, f, scene]() {
                            if (!scene->file.empty())
                                return runSceneStage(*scene, "preview", o->out, o->frames == "all" ? "" : o->frames);
                            if (o->fitPath.empty() || o->out.empty())
                                throw UsageError("preview needs --fit fit.json and --out X.exr (or a SCENE.json)");
                            applyFlags(*f, *o);
                            const preview::PreviewReport r = preview::runPreview(*o);
                            for (const std::string& p : r.outputs) std::printf("%s\n", p.c_str());
                            const double per = r.renderSeconds / double(r.outputs.size());
                            std::printf("previewed %zu frame(s) in %.3f s (%.4f s/frame rendering, %.1f fps)\n",
                                        r.outputs.size(), r.seconds, per, per > 0 ? 1.0 / per : 0.0);
                            return 0;
                        };
                    });
}

}  // namespace tornado::cli
