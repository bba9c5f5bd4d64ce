// tornadovdb shape: the 3D funnel of every fitted frame as meshes plus control points.
#include <cstdio>

#include "commands.h"
#include "tornado/core/frame_range.h"
#include "tornado/shape/shape_export.h"

namespace tornado::cli {

void addShapeCommand(CLI::App& root) {
    registerCommand(
        root, "shape",
        "Revolve fit.json into 3D funnels: DIR/funnel.####.obj (or .ply) per frame and "
        "DIR/control_points.json (each level's centre and radius in metres, Y up)",
        [](CLI::App& app) -> Runner {
            app.footer(helpFooter({
                                "tornadovdb shape fit/fit.json --out shape"}));
            struct Args {
                std::string fit, out, frames = "all";
                ShapeOptions shape;
                ShapeExportOptions mesh;
            };
            auto a = std::make_shared<Args>();
            app.add_option("fit", a->fit, "fit.json from `tornadovdb fit`")->required();
            app.add_option("--out,-o", a->out, "output folder")->required();
            app.add_option("--format", a->mesh.format, "mesh format")
                ->capture_default_str()
                ->check(CLI::IsMember({"obj", "ply"}));
            app.add_option("--height-m", a->shape.funnelHeightMeters,
                           "height of the first frame's funnel in metres (sets the scale)")
                ->capture_default_str()
                ->check(CLI::PositiveNumber);
            app.add_option("--depth-variation", a->shape.depthVariation,
                           "spine Z sway as a fraction of its X sway (0 = flat spine)")
                ->capture_default_str()
                ->check(CLI::Range(-10.0, 10.0));
            app.add_option("--frames", a->frames, "fit frames to export (1-90, 5,7,9, all)")->capture_default_str();
            app.add_option("--shot", a->shape.shot, "the shot of the fit to export: longest or its number (fit.json shots)")
                ->capture_default_str();
            app.add_option("--rings", a->mesh.rings, "mesh rings in height")->capture_default_str()->check(CLI::Range(2, 4096));
            app.add_option("--segments", a->mesh.segments, "mesh vertices around")
                ->capture_default_str()
                ->check(CLI::Range(3, 4096));
            return [a]() {
                const FitSequence seq = readFitShot(a->fit, a->shape.shot);
                std::vector<int> frames;
                if (a->frames != "all")
                    frames = parseFrameSpec(a->frames, seq.frames.back().frame, a->fit, seq.frames.front().frame);
                a->mesh.source = a->fit;
                const ShapeExportResult r = writeShapeExports(a->out, seq, a->shape, frames, a->mesh);
                std::printf("meshes: %zu (%s ... %s)\ncontrol points: %s\nmeters per pixel: %.6g\n",
                            r.meshes.size(), r.meshes.front().c_str(), r.meshes.back().c_str(),
                            r.controlPoints.c_str(), r.metersPerPixel);
                return 0;
            };
        });
}

}  // namespace tornado::cli
