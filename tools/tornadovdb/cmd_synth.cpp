// tornadovdb synth: synthetic footage with ground truth.
#include <cstdio>

#include "commands.h"
#include "tornado/synth/synth_clip.h"

namespace tornado::cli {

void addFootageFlags(CLI::App& app, FootageOptions& o) {
    app.add_option("--frames", o.frames, frameSpecHelp())->capture_default_str();
    app.add_option("--width", o.workingWidth,
                   "working width in pixels; frames are downscaled to it (0 = native)")
        ->capture_default_str()
        ->check(CLI::NonNegativeNumber);
    app.add_option("--fps", o.fps, "override the clip's frame rate (image sequences default to 24)")
        ->check(CLI::NonNegativeNumber);
}

void addSynthCommand(CLI::App& root) {
    registerCommand(root, "synth",
                    "Make a synthetic tornado clip with ground truth: DIR/clip.mp4 (or a PNG "
                    "sequence), DIR/truth/silhouette.####.png and DIR/truth.json",
                    [](CLI::App& app) -> Runner {
                        auto out = std::make_shared<std::string>();
                        auto o = std::make_shared<SynthOptions>();
                        auto png = std::make_shared<bool>(false);
                        app.add_option("--out,-o", *out, "output folder")->required();
                        app.add_option("--size", o->width, "frame width (even)")->capture_default_str();
                        app.add_option("--height", o->height, "frame height (even)")->capture_default_str();
                        app.add_option("--frames", o->frames, "number of frames")->capture_default_str()->check(CLI::Range(1, 100000));
                        app.add_option("--fps", o->fps, "frame rate")->capture_default_str()->check(CLI::PositiveNumber);
                        app.add_option("--seed", o->seed, "random seed")->capture_default_str();
                        app.add_option("--noise", o->noiseSigma, "sensor noise sigma in [0,1] units")->capture_default_str()->check(CLI::Range(0.0, 0.5));
                        app.add_option("--crf", o->crf, "H.264 quality, lower is better")->capture_default_str()->check(CLI::Range(0, 51));
                        app.add_option("--breathe", o->breathe, "relative radius oscillation")->capture_default_str()->check(CLI::Range(0.0, 0.5));
                        app.add_option("--sway", o->swayPixels, "spine sway amplitude in pixels (0 = 6% of the width)")->check(CLI::NonNegativeNumber);
                        app.add_flag("--png", *png, "write a PNG sequence instead of an mp4");
                        return [out, o, png]() {
                            o->video = !*png;
                            const SynthOutputs r = writeSynthClip(*out, *o);
                            std::printf("clip: %s\ntruth: %s\ntruth parameters: %s\n", r.clip.c_str(),
                                        r.truthDir.c_str(), r.truthJson.c_str());
                            return 0;
                        };
                    });
}

}  // namespace tornado::cli
