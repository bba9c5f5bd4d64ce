// tornadovdb compare: preview vs volume render, per frame metrics, images and a contact sheet.
#include <cstdio>
#include <memory>

#include "commands.h"
#include "tornado/core/error.h"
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
                        auto vdb = std::make_shared<std::string>();
                        auto volumes = std::make_shared<std::vector<std::string>>();
                        app.add_option("--vdb", *vdb,
                                       "the cache the render was made from ('cache/tornado.####.vdb'): also render each "
                                       "frame from 45 and 90 degrees round the funnel (the render EXR's camera turned "
                                       "about the funnel's axis, same distance and height; default render settings) as "
                                       "contact-sheet rows and hero_DDD.####.png, with their detail figures");
                        app.add_option("--volume", *volumes, "another volume of the cache (the deck, 'cache/deck.####.vdb'); repeatable");
                        app.add_option("--hero-spp", j->heroSamples, "samples per pixel of the hero views (at least the render's)")
                            ->capture_default_str();
                        app.add_flag("--turntable", j->turntable,
                                     "with --vdb: also DIR/turntable.mp4, the middle frame seen from a full turn round the funnel");
                        app.add_option("--turntable-frames", j->turntableFrames, "views in the turntable's turn")->capture_default_str();
                        return [j, vdb, volumes]() {
                            if (!vdb->empty()) {
                                render::RenderJob h;
                                h.vdb = *vdb;
                                h.volumes = *volumes;
                                j->heroRender = h;
                                j->heroCameraFromRender = true;
                            } else if (!volumes->empty()) {
                                throw UsageError("compare --volume needs --vdb (the cache the render was made from)");
                            }
                            const preview::CompareReport r = preview::runCompare(*j);
                            std::printf("%s", preview::compareMarkdown(*j, r).c_str());
                            std::printf("summary: %s, %s\n", r.summaryMarkdown.c_str(), r.summaryJson.c_str());
                            for (const std::string& m : r.movies)
                                std::printf("movie: %s (%d frames)\n", m.c_str(), r.movieFrames);
                            if (!r.turntable.empty())
                                std::printf("turntable: %s (%d frames)\n", r.turntable.c_str(), r.turntableFrames);
                            return 0;
                        };
                    });
}

}  // namespace tornado::cli
