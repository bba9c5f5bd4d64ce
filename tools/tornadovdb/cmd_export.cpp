// tornadovdb export: a scene's shot (cache, camera, plate, sky and sun) for Blender, Houdini, Nuke.
#include <cstdio>
#include <filesystem>
#include <memory>

#include "commands.h"
#include "tornado/core/error.h"
#include "tornado/export/shot_export.h"

namespace tornado::cli {

namespace {

struct ExportArgs {
    std::string scene;
    std::vector<std::string> sets;
    exporter::ExportJob job;
    bool noRun = false;
};

}  // namespace

void addExportCommand(CLI::App& root) {
    registerCommand(
        root, "export",
        "Export a scene's shot to other tools, per frame, following the footage's (handheld) camera as the render "
        "does: --chan (Nuke/Houdini camera), --json (any tool), --blender (a Blender script, and the .blend it saves)",
        [](CLI::App& app) -> Runner {
            auto a = std::make_shared<ExportArgs>();
            app.add_option("scene", a->scene, "SCENE.json whose run has made its fit and cache")->required();
            app.add_option("--out,-o", a->job.outDir,
                           "folder to write to (default: the scene's output folder's export/)");
            app.add_flag("--chan", a->job.chan,
                         "camera.chan (Nuke's import chan file: frame tx ty tz rx ry rz vfov, degrees, rotation "
                         "order ZXY) and camera.lens.txt (frame focal_mm haperture_mm vaperture_mm win_translate_x "
                         "win_translate_y)");
            app.add_flag("--json", a->job.json,
                         "shot.json: every frame's camera (camera_to_world, ZXY rotation, focal mm and px, aperture, "
                         "principal point, fov), resolution, fps, frame range, units, up axis, the cache's file "
                         "patterns and grids (radiance_grids: a Cd that is the radiance to show), sky, sun, plate");
            app.add_flag("--blender", a->job.blender,
                         "shot_blender.py, a Blender script building the shot (volumes with Principled Volume on "
                         "density and Cd; the storm base, whose Cd is the plate's radiance, absorbing and emitting "
                         "its Cd; the camera animated, the world from the sky and sun, the plate as the "
                         "camera's background), and shot.blend saved by running it headless when Blender is found "
                         "(blender on the PATH, or TORNADO_BLENDER)");
            app.add_flag("--no-blend", a->noRun, "with --blender: write the script only, do not run Blender");
            app.add_option("--set", a->sets,
                           "override a scene value, PATH=VALUE as for run (output=DIR reads another run's folder); "
                           "repeatable");
            app.footer("Reads <output>/fit and <output>/cache of a finished run (tornadovdb run SCENE.json); every "
                       "frame's cache files must be there and whole (exit 3 names the first missing, and nothing is "
                       "written). A scene without a footage camera (camera.match_footage off) exports render.camera "
                       "with a warning. Outputs are written under temporary names and renamed when complete.\n\n" +
                       helpFooter({"tornadovdb export scenes/default.json --chan --json --blender"}));
            return [a]() {
                const Scene scene = loadSceneWithOverrides(a->scene, "", a->sets);
                exporter::ExportJob job = a->job;
                if (job.outDir.empty()) job.outDir = (std::filesystem::path(scene.outputDir) / "export").string();
                job.runBlender = !a->noRun;
                const exporter::ExportReport r = exporter::exportShot(scene, job);
                for (const std::string& p : r.outputs) std::printf("%s\n", p.c_str());
                std::printf("exported %zu file(s) in %.3f s%s\n", r.outputs.size(), r.seconds,
                            r.plainCamera ? " (a plain camera: the scene has no footage camera)" : "");
                return 0;
            };
        });
}

}  // namespace tornado::cli
