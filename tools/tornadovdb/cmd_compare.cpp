// tornadovdb compare: preview vs volume render, per frame metrics, images and a contact sheet.
#include <cstdio>
#include <memory>

#include "commands.h"
#include "tornado/preview/compare.h"

namespace tornado::cli {

void addCompareCommand(CLI::App& root) {
    registerCommand(root, "compare",
                    "Compare preview and render EXRs: RMSE, PSNR, SSIM, alpha IoU, times; side-by-side, "
                    "difference, Fig. 6 contact sheet, summary.md/.json",
                    [](CLI::App& app) -> Runner {
                        app.footer(helpFooter({
                                    "tornadovdb compare --preview 'preview/tornado.####.exr' --render 'render/tornado.####.exr' --frames 1,24,48 --out compare"}));
                        auto j = std::make_shared<preview::CompareJob>();
                        app.add_option("--preview", j->preview, "preview EXRs: a pattern ('p/tornado.####.exr') or the folder holding them")->required();
                        app.add_option("--render", j->render, "render EXRs: a pattern ('r/tornado.####.exr') or the folder holding them")->required();
                        app.add_option("--frames", j->frames, "frames to compare, e.g. 1,12,24")->required();
                        app.add_option("--out,-o", j->out, "output folder")->required();
                        app.add_option("--footage", j->footage, "input clip (input-frame row of the contact sheet)");
                        app.add_option("--silhouettes", j->silhouettes, "folder of silhouette.####.png (row + reprojection IoU)");
                        app.add_option("--fit", j->fit, "fit.json (fitted-model row)");
                        app.add_option("--alpha-threshold", j->alphaThreshold, "alpha above this is inside, for IoUs")
                            ->capture_default_str();
                        app.add_option("--panel-width", j->panelWidth, "contact-sheet panel width (pixels)")->capture_default_str();
                        app.add_flag(
                            "--movie", j->movie,
                            "also write DIR/preview_vs_render.mp4 and, with --footage, DIR/input_vs_render.mp4: "
                            "every frame both sequences have, side by side (H.264)");
                        return [j]() {
                            const preview::CompareReport r = preview::runCompare(*j);
                            std::printf("%s", preview::compareMarkdown(*j, r).c_str());
                            std::printf("summary: %s, %s\n", r.summaryMarkdown.c_str(), r.summaryJson.c_str());
                            for (const std::string& m : r.movies)
                                std::printf("movie: %s (%d frames)\n", m.c_str(), r.movieFrames);
                            return 0;
                        };
                    });
}

}  // namespace tornado::cli
