// tornadovdb fit: the paper's 2D revolute model fitted to every frame's silhouette.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <regex>
#include <sstream>

#include "commands.h"
#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/frame_range.h"
#include "tornado/core/image_io.h"
#include "tornado/core/log.h"
#include "tornado/fit/fit_io.h"
#include "tornado/fit/fit_clip.h"
#include "tornado/fit/fitter.h"
#include "tornado/footage/footage.h"

namespace fs = std::filesystem;

namespace tornado::cli {
namespace {

struct FitArgs {
    std::string clip, out, silhouettes, hierarchy, warmOptimizer = "blockwise";
    FootageOptions footage;
    SegmentOptions segment;
    FitOptions fit;
    bool noImages = false, noMovie = false, pngs = false;
};

std::vector<int> parseHierarchy(const std::string& text, int segments) {
    std::vector<int> levels;
    if (text.empty()) {
        // Default: halve while the coarse level keeps at least 5 segments (20 -> 5, 10, 20).
        levels.push_back(segments);
        while (levels.front() % 2 == 0 && levels.front() / 2 >= 5) levels.insert(levels.begin(), levels.front() / 2);
        return levels;
    }
    std::stringstream ss(text);
    std::string item;
    while (std::getline(ss, item, ',')) {
        try {
            size_t used = 0;
            levels.push_back(std::stoi(item, &used));
            if (used != item.size()) throw std::invalid_argument(item);
        } catch (const std::exception&) {
            throw UsageError("--hierarchy: found \"" + text + "\", expected comma-separated segment counts like 5,10,20");
        }
    }
    return levels;
}

// The frames of DIR/silhouette.####.png the spec selects (spec over the frames present).
std::vector<int> silhouetteFrames(const std::string& dir, const std::string& spec) {
    if (!fs::is_directory(dir)) throw InputError(dir + ": not a folder (expected silhouette.####.png files)");
    const std::regex name(R"(silhouette\.(\d+)\.png)");
    std::vector<int> present;
    for (const auto& e : fs::directory_iterator(dir)) {
        std::smatch m;
        const std::string file = e.path().filename().string();
        if (std::regex_match(file, m, name)) present.push_back(std::stoi(m[1].str()));
    }
    std::sort(present.begin(), present.end());
    if (present.empty()) throw InputError(dir + ": found no silhouette.####.png files");
    std::vector<int> frames;
    for (int f : parseFrameSpec(spec, present.back(), dir)) {
        if (!std::binary_search(present.begin(), present.end(), f)) {
            if (spec == "all") continue;
            throw InputError(framePath(dir, "silhouette", f, "png") + ": missing (frame " + std::to_string(f) +
                             " was requested by --frames " + spec + ")");
        }
        frames.push_back(f);
    }
    return frames;
}

std::string frameListSpec(const std::vector<int>& frames) {
    std::string s;
    for (int f : frames) s += (s.empty() ? "" : ",") + std::to_string(f);
    return s;
}

int runFit(FitArgs& a) {
    // Validate everything before decoding a frame.
    a.fit.hierarchy = parseHierarchy(a.hierarchy, a.fit.segments);
    a.fit.warmOptimizer = warmOptimizerNames().parse<WarmOptimizer>(a.warmOptimizer, "--warm-optimizer");
    a.fit.validate();
    if (a.clip.empty() && a.silhouettes.empty())
        throw UsageError("fit: give a CLIP to segment and fit, or --silhouettes DIR");
    if (!a.clip.empty() && !fs::exists(a.clip) && !isSequencePattern(a.clip))
        throw InputError(a.clip + ": clip not found");
    ensureOutputDir(a.out);

    ClipFitJob job;
    std::unique_ptr<Footage> footage;
    if (!a.silhouettes.empty()) {
        job.segment = false;
        job.silhouetteDir = a.silhouettes;
        job.frames = silhouetteFrames(a.silhouettes, a.footage.frames);
        if (!a.clip.empty()) {
            FootageOptions fo = a.footage;
            fo.frames = frameListSpec(job.frames);
            footage = std::make_unique<Footage>(a.clip, fo);
        }
    } else {
        footage = std::make_unique<Footage>(a.clip, a.footage);
        job.silhouetteDir = (fs::path(a.out) / "silhouettes").string();
        job.plateLook = true;  // silhouettes/look.json, as run's segment stage writes it
    }
    job.footage = footage.get();
    job.segmentOptions = a.segment;
    job.fitOptions = a.fit;
    job.fitDir = a.out;
    if (a.noImages) job.pictures = FitPictures{false, false, false};
    job.pictures.movie = job.pictures.movie && !a.noMovie;
    job.pictures.stabilised = footage != nullptr;  // the clip warped by its camera track
    job.pictures.framePngs = job.pictures.framePngs || (a.pngs && !a.noImages);
    job.fps = a.footage.fps > 0 ? a.footage.fps : footage && footage->fps() > 0 ? footage->fps() : 24.0;
    job.sourceClip = a.clip;
    const ClipFitResult r = fitClip(job);
    logInfo("fit: " + r.times.summary());

    std::vector<double> ious;
    int held = 0;
    for (const FitFrame& f : r.fit.frames) {
        if (f.held) ++held;
        else ious.push_back(f.iou);
    }
    std::sort(ious.begin(), ious.end());
    const std::string json = (fs::path(a.out) / "fit.json").string();
    std::printf("fit: %s (%zu frames, Ns %d, IoU median %.3f min %.3f, %d held)\n", json.c_str(), r.fit.frames.size(),
                r.fit.segments, ious[ious.size() / 2], ious.front(), held);
    if (r.fit.shots.size() > 1) std::printf("shots: %s\n", describeShots(r.fit.shots).c_str());
    std::string pictures;
    const auto add = [&](bool on, const std::string& name) {
        if (on) pictures += (pictures.empty() ? "" : ", ") + (fs::path(a.out) / name).string();
    };
    add(job.pictures.movie, "overlay.mp4");
    add(job.pictures.movie && job.pictures.stabilised, "stabilised.mp4");
    add(job.pictures.framePngs, "overlay.####.png");
    add(job.pictures.framePngs, "model.####.png");
    add(job.pictures.params, "params.png");
    if (!pictures.empty()) std::printf("pictures: %s\n", pictures.c_str());
    return 0;
}

}  // namespace

void addFitCommand(CLI::App& root) {
    registerCommand(
        root, "fit",
        "Fit the segmented revolute funnel to each frame (Nelder-Mead on a continuous XOR cost). "
        "Writes DIR/fit.json, DIR/overlay.mp4 (the frames with the silhouette in cyan, the model in red, "
        "the spine in yellow; --pngs adds DIR/overlay.####.png and DIR/model.####.png) and DIR/params.png. "
        "With a CLIP and no --silhouettes the clip is decoded once, segmented (into DIR/silhouettes/, with "
        "the clip's look measured from the plate in DIR/silhouettes/look.json) and fitted frame by frame.",
        [](CLI::App& app) -> Runner {
            app.footer(helpFooter({
                                "tornadovdb fit storm.mp4 --out fit"}));
            auto a = std::make_shared<FitArgs>();
            app.add_option("clip", a->clip, "clip to segment and fit; with --silhouettes, only the overlay background");
            app.add_option("--out,-o", a->out, "output folder")->required();
            app.add_option("--silhouettes", a->silhouettes,
                           "fit DIR/silhouette.####.png instead of segmenting (frame numbers from the names)");
            addFootageFlags(app, a->footage);
            addSegmentFlags(app, a->segment);
            app.add_option("--segments", a->fit.segments, "segments Ns of the fitted model")
                ->capture_default_str()->check(CLI::Range(1, 1000));
            app.add_option("--hierarchy", a->hierarchy,
                           "first-frame levels, comma-separated, ending at --segments (default: halvings, 5,10,20)");
            app.add_option("--max-width-fraction", a->fit.maxWidthFraction,
                           "constraint (c): funnel width at most this fraction of the image width")
                ->capture_default_str()->check(CLI::Range(0.01, 1.0));
            app.add_option("--penalty-weight", a->fit.penaltyWeight,
                           "constraint weight, XOR pixels per pixel of violation and row of a segment")
                ->capture_default_str()->check(CLI::NonNegativeNumber);
            app.add_option("--monotone-weight", a->fit.monotoneWeight,
                           "constraint (d) weight (widths non-decreasing upward); below 1 the silhouette may win")
                ->capture_default_str()->check(CLI::NonNegativeNumber);
            app.add_option("--smooth", a->fit.smoothSigma, "Gaussian temporal smoothing sigma in frames (0 = off)")
                ->capture_default_str()->check(CLI::NonNegativeNumber);
            app.add_option("--restarts", a->fit.restarts, "Nelder-Mead restarts from the best vertex, at most")
                ->capture_default_str()->check(CLI::Range(0, 100));
            app.add_option("--tolerance", a->fit.tolerancePixels, "simplex-size stop test in pixels (first frame)")
                ->capture_default_str()->check(CLI::PositiveNumber);
            app.add_option("--warm-optimizer", a->warmOptimizer,
                           "warm-started frames: blockwise ((y, height) by a 2-D simplex, then each edge alone) "
                           "or simplex (Nelder-Mead over all parameters, as the first frame)")
                ->capture_default_str();
            app.add_option("--warm-tolerance", a->fit.warmTolerancePixels,
                           "stop test in pixels (warm-started frames): the (y, height) simplex's size and the "
                           "smallest edge step (blockwise), or the simplex's size (simplex)")
                ->capture_default_str()->check(CLI::PositiveNumber);
            app.add_option("--max-evaluations", a->fit.maxEvaluations, "cost evaluations per level and frame, at most")
                ->capture_default_str()->check(CLI::Range(10, 100000000));
            app.add_flag("--pngs", a->pngs, "also write each frame's overlay and model as DIR/overlay.####.png and DIR/model.####.png");
            app.add_flag("--no-movie", a->noMovie, "no DIR/overlay.mp4 (nor DIR/stabilised.mp4)");
            app.add_flag("--no-images", a->noImages, "write fit.json only (no movie, PNGs or params.png)");
            return [a]() { return runFit(*a); };
        });
}

}  // namespace tornado::cli
