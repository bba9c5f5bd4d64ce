// The camera/sun/sky/ground/image flags shared by `render` and `preview`.
#include "view_flags.h"

#include "option_flags.h"
#include "tornado/core/error.h"

namespace tornado::cli {

using namespace ::tornado::render;

void addViewFlags(CLI::App& app, CameraOptions& camera, SunOptions& sun, SkyOptions& sky, GroundOptions& ground,
                  ViewFlags& f) {
    app.add_option("--res", f.res, "resolution WxH (default 960x540)");
    addTableFlags(app, cameraTable(), camera);
    app.add_option("--position", f.position, "camera position x,y,z (m); with --look-at");
    app.add_option("--look-at", f.lookAt, "camera target x,y,z (m)");
    addTableFlags(app, sunTable(), sun);
    addTableFlags(app, skyTable(), sky);
    app.add_flag("--no-sky", f.noSky, "transparent background and no sky light");
    addTableFlags(app, groundTable(), ground);
    app.add_flag("--no-ground", f.noGround, "no ground plane");
    app.add_flag("--no-layers", f.noLayers, "beauty and Z only");
}

namespace {

// RenderOptions and PreviewOptions hold the view under the same names.
template <class Options>
void applyView(const ViewFlags& f, Options& o) {
    if (!f.res.empty()) parseResolution(f.res, o.width, o.height);
    if (!f.position.empty() || !f.lookAt.empty()) {
        if (f.position.empty() || f.lookAt.empty()) throw UsageError("--position and --look-at go together");
        o.camera.autoFrame = false;
        o.camera.position = OptionValue<Vec3>::parse(f.position, "--position");
        o.camera.lookAt = OptionValue<Vec3>::parse(f.lookAt, "--look-at");
    }
    if (f.noGround) o.ground.enabled = false;
    if (f.noSky) {
        o.sky.visible = false;
        o.sky.ambient = 0;
    }
    if (f.noLayers) o.aovs.layers = false;
}

}  // namespace

void applyViewFlags(const ViewFlags& f, RenderOptions& o) { applyView(f, o); }
void applyViewFlags(const ViewFlags& f, preview::PreviewOptions& o) { applyView(f, o); }

}  // namespace tornado::cli
