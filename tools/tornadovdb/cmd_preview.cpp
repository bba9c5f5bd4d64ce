// tornadovdb preview: fit.json (+ footage) -> sprite-preview EXR frames (the paper's fast look).
#include <cstdio>
#include <memory>

#include "commands.h"
#include "tornado/core/error.h"
#include "tornado/fit/fit_io.h"
#include "tornado/preview/preview_sequence.h"
#include "tornado/render/camera.h"
#include "tornado/shape/shape_export.h"

namespace tornado::cli {
namespace {

using namespace ::tornado::render;
using ::tornado::preview::PreviewOptions;

/// Flag values parsed after CLI11 has run (the renderer's camera/sun/ground flags).
struct PreviewFlags {
    std::string res, cameraType = "persp", position, lookAt, up = "0,1,0", sunDir, sunColor, groundTexture = "fields";
    std::string swirl = "ccw";
    bool matchFootage = false, noGround = false, noSky = false, noLayers = false;
    int wallParticles = -1, sheathParticles = -1, skirtParticles = -1;
};

void applyCamera(const PreviewFlags& f, PreviewOptions& o) {
    CameraOptions& c = o.camera;
    if (f.cameraType != "persp" && f.cameraType != "ortho")
        throw UsageError("--camera '" + f.cameraType + "' is not one of: persp, ortho");
    c.projection = f.cameraType == "ortho" ? Projection::Orthographic : Projection::Perspective;
    if (!f.position.empty() || !f.lookAt.empty()) {
        if (f.position.empty() || f.lookAt.empty()) throw UsageError("--position and --look-at go together");
        c.autoFrame = false;
        c.position = parseVec3(f.position, "--position");
        c.lookAt = parseVec3(f.lookAt, "--look-at");
        c.up = parseVec3(f.up, "--up");
    }
    if (f.matchFootage) {
        // The fit's own view: frontal orthographic, ground at the first frame's funnel bottom.
        const FitSequence seq = readFitJson(o.fitPath);
        const double mpp = metersPerPixelFor(seq, o.shape);
        const double groundRow = seq.frames.front().params.y;
        c = footageCamera(seq.imageWidth, seq.imageHeight, mpp, groundRow);
        if (f.res.empty()) {
            o.width = seq.imageWidth;
            o.height = seq.imageHeight;
        }
        std::fprintf(stderr, "matched camera; render the same view with: --footage %dx%d --meters-per-pixel %.9g "
                     "--ground-row %.9g\n", seq.imageWidth, seq.imageHeight, mpp, groundRow);
    }
}

void applyFlags(const PreviewFlags& f, PreviewOptions& o) {
    if (!f.res.empty()) parseResolution(f.res, o.width, o.height);
    applyCamera(f, o);
    if (!f.sunDir.empty()) o.sun.direction = parseVec3(f.sunDir, "--sun-dir");
    if (!f.sunColor.empty()) o.sun.color = Vec3f(parseVec3(f.sunColor, "--sun-color"));
    o.ground.enabled = !f.noGround;
    o.ground.texture = parseGroundTexture(f.groundTexture);
    if (f.noSky) {
        o.sky.visible = false;
        o.sky.ambient = 0;
    }
    o.aovs.layers = !f.noLayers;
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
    app.add_option("--res", f.res, "resolution WxH (default 960x540)");
    app.add_option("--camera", f.cameraType, "persp or ortho")->capture_default_str();
    app.add_option("--position", f.position, "camera position x,y,z (m); with --look-at");
    app.add_option("--look-at", f.lookAt, "camera target x,y,z (m)");
    app.add_option("--up", f.up, "camera up vector")->capture_default_str();
    app.add_option("--fov", o.camera.fovDegrees, "horizontal field of view (degrees)")->capture_default_str();
    app.add_option("--focal", o.camera.focalLengthMm, "focal length (mm, 36 mm film) instead of --fov");
    app.add_option("--ortho-width", o.camera.orthoWidthMeters, "orthographic frame width (m)");
    app.add_option("--sun-dir", f.sunDir, "direction toward the sun x,y,z (default 0.3,0.3,0)");
    app.add_option("--sun-color", f.sunColor, "sun colour r,g,b (linear)");
    app.add_option("--sun-intensity", o.sun.intensity, "sun irradiance scale")->capture_default_str();
    app.add_option("--sky-ambient", o.sky.ambient, "sky ambient scale")->capture_default_str();
    app.add_flag("--no-sky", f.noSky, "transparent background and no sky light");
    app.add_flag("--no-ground", f.noGround, "no ground plane");
    app.add_option("--ground-texture", f.groundTexture, "solid, checker or fields")->capture_default_str();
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
    app.add_flag("--png", o.aovs.png, "also write an sRGB PNG beside each EXR");
    app.add_flag("--no-layers", f.noLayers, "beauty and Z only");
    app.add_option("--compression", o.aovs.compression, "EXR compression (zip, piz, dwab, none)")->capture_default_str();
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
                            if (!scene->empty())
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
