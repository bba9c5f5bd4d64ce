// tornadovdb segment: funnel silhouettes from footage.
#include <cstdio>
#include <memory>
#include <sstream>

#include "commands.h"
#include "tornado/core/atomic_file.h"
#include "tornado/core/background_writer.h"
#include "tornado/core/error.h"
#include "tornado/core/log.h"
#include "tornado/segment/segmenter.h"

namespace tornado::cli {
namespace {

// Parses "a,b,c" into exactly `n` integers; throws CLI::ValidationError naming the flag.
template <size_t N>
std::array<int, N> parseInts(const std::string& flag, const std::string& text) {
    std::array<int, N> v{};
    std::stringstream ss(text);
    std::string item;
    size_t i = 0;
    while (std::getline(ss, item, ',')) {
        size_t used = 0;
        int value = 0;
        try {
            value = std::stoi(item, &used);
        } catch (const std::exception&) {
            used = 0;
        }
        if (used == 0 || used != item.size() || i >= N) i = N + 1;
        if (i >= N) break;
        v[i++] = value;
    }
    if (i != N)
        throw CLI::ValidationError(flag, "expected " + std::to_string(N) + " comma-separated integers, found '" +
                                             text + "'");
    return v;
}

// Checks the pixel hints against the working frame size, reporting every problem at once.
void validateHints(const SegmentOptions& o, int width, int height, const std::string& clip) {
    std::vector<std::string> problems;
    if (o.roi) {
        const auto& r = *o.roi;
        if (r[0] < 0 || r[1] < 0 || r[2] >= width || r[3] >= height || r[0] >= r[2] || r[1] >= r[3])
            problems.push_back("--roi " + std::to_string(r[0]) + "," + std::to_string(r[1]) + "," +
                               std::to_string(r[2]) + "," + std::to_string(r[3]) +
                               " must satisfy 0 <= x0 < x1 < width and 0 <= y0 < y1 < height");
    }
    if (o.groundRow && (*o.groundRow < 1 || *o.groundRow > height))
        problems.push_back("--ground-row " + std::to_string(*o.groundRow) + " must lie in [1, height]");
    if (o.cloudBaseRow && (*o.cloudBaseRow < 0 || *o.cloudBaseRow >= height))
        problems.push_back("--cloud-base-row " + std::to_string(*o.cloudBaseRow) + " must lie in [0, height)");
    if (o.groundRow && o.cloudBaseRow && *o.cloudBaseRow >= *o.groundRow)
        problems.push_back("--cloud-base-row must lie above --ground-row");
    if (o.seed && ((*o.seed)[0] < 0 || (*o.seed)[1] < 0 || (*o.seed)[0] >= width || (*o.seed)[1] >= height))
        problems.push_back("--seed must be a pixel inside the frame");
    for (const std::string& p : segmentTable().validate(o)) problems.push_back(p);
    for (size_t i = 0; i + 3 < o.overlay.boxes.size(); i += 4) {
        const int* b = &o.overlay.boxes[i];
        if (b[0] >= width || b[1] >= height || b[2] >= width || b[3] >= height)
            problems.push_back("--overlay-box " + std::to_string(b[0]) + "," + std::to_string(b[1]) + "," +
                               std::to_string(b[2]) + "," + std::to_string(b[3]) + " must lie inside the frame");
    }
    if (problems.empty()) return;
    std::string msg = "segmentation hints do not fit the working frames of " + clip + " (" +
                      std::to_string(width) + "x" + std::to_string(height) + " pixels):";
    for (const std::string& p : problems) msg += "\n  " + p;
    throw UsageError(msg);
}

}  // namespace

void addSegmentFlags(CLI::App& app, SegmentOptions& o) {
    app.add_option_function<double>(
           "--threshold", [&o](const double& t) { o.threshold = t; },
           "manual luminance threshold in [0,1] (default: the split of the sampled frames' histogram, Otsu's or "
           "the lower or upper of three classes, whose silhouettes the sky bounds best)")
        ->check(CLI::Range(0.0, 1.0));
    app.add_option_function<std::string>(
           "--polarity",
           [&o](const std::string& p) { o.polarity = Polarity(polarityNames().find(CLI::detail::to_lower(p))); },
           "funnel darker (dark) or brighter (bright) than the sky, or auto (the default): dark, unless "
           "the sky bounds no dark silhouette on the calibration frames and a bright one better")
        ->check(CLI::IsMember(polarityNames().names(), CLI::ignore_case));
    app.add_option("--histogram-frames", o.histogramFrames, "frames sampled for the global histogram")
        ->capture_default_str()
        ->check(CLI::Range(1, 1000));
    app.add_option_function<std::string>(
        "--roi", [&o](const std::string& s) { o.roi = parseInts<4>("--roi", s); },
        "x0,y0,x1,y1: the funnel lies inside this box (working pixels, inclusive)");
    app.add_option_function<int>(
           "--ground-row", [&o](const int& r) { o.groundRow = r; },
           "first image row of the ground (working pixels), instead of detecting it")
        ->check(CLI::NonNegativeNumber);
    app.add_option_function<int>(
           "--cloud-base-row", [&o](const int& r) { o.cloudBaseRow = r; },
           "first image row below the cloud base (working pixels), instead of detecting it")
        ->check(CLI::NonNegativeNumber);
    app.add_option_function<std::string>(
        "--seed", [&o](const std::string& s) { o.seed = parseInts<2>("--seed", s); },
        "x,y: a pixel inside the funnel (working pixels)");
    app.add_option("--open-radius", o.openRadius, "morphological opening radius in pixels")
        ->capture_default_str()
        ->check(CLI::Range(0, 50));
    app.add_option("--close-radius", o.closeRadius, "morphological closing radius in pixels")
        ->capture_default_str()
        ->check(CLI::Range(0, 50));
    app.add_flag_function(
        "--no-temporal", [&o](std::int64_t) { o.temporal = false; },
        "segment every frame on its own (no threshold smoothing, no previous-mask prior)");
    app.add_flag_function(
        "--no-follow-into-cloud", [&o](std::int64_t) { o.followIntoCloud = false; },
        "stop every silhouette at the cloud-base row, even where the funnel stays darker than the cloud above it");
    app.add_flag_function(
        "--no-overlay", [&o](std::int64_t) { o.overlay.enabled = false; },
        "do not look for static overlays (logos, frame counters, watermarks, letterbox bars); --overlay-box still applies");
    app.add_option_function<std::vector<std::string>>(
        "--overlay-box",
        [&o](const std::vector<std::string>& boxes) {
            for (const std::string& b : boxes)
                for (int v : parseInts<4>("--overlay-box", b)) o.overlay.boxes.push_back(v);
        },
        "x0,y0,x1,y1: a box always taken as a static overlay, kept out of every region (working pixels, inclusive; "
        "repeatable)");
}

void addSegmentCommand(CLI::App& root) {
    registerCommand(
        root, "segment",
        "Funnel silhouettes from a clip: DIR/silhouette.####.png (255 = funnel, #### = source "
        "frame), DIR/segment_report.json and DIR/histogram.png",
        [](CLI::App& app) -> Runner {
            app.footer(helpFooter({
                                "tornadovdb segment storm.mp4 --out segment --frames 1-24"}));
            auto clip = std::make_shared<std::string>();
            auto out = std::make_shared<std::string>();
            auto footageOptions = std::make_shared<FootageOptions>();
            auto options = std::make_shared<SegmentOptions>();
            app.add_option("clip", *clip, "input clip (mp4/mov/... or a frame.####.png sequence)")->required();
            app.add_option("--out,-o", *out, "output folder")->required();
            addFootageFlags(app, *footageOptions);
            addSegmentFlags(app, *options);
            return [clip, out, footageOptions, options]() {
                ensureOutputDir(*out);  // fail on an unwritable folder before decoding anything
                Footage footage(*clip, *footageOptions);
                validateHints(*options, footage.width(), footage.height(), *clip);
                // Each silhouette is written (in the background) as soon as it is segmented.
                BackgroundWriter writer;
                SegmentTimes times;
                const SegmentReport report = segmentFootage(
                    footage, *options,
                    [&](SegmentedFrame&& f) {
                        writer.submit([&, frame = f.frame, mask = std::move(f.mask)] { writeSilhouette(*out, frame, mask); });
                    },
                    false, &times, {}, options->temporal ? cameraCutTest() : nullptr);
                writer.wait();
                char split[256];
                std::snprintf(split, sizeof split,
                              "segment: waited %.2f s for decoded frames; luminance %.2f s, segmentation %.2f s; "
                              "silhouettes written in the background (%.2f CPU-s)",
                              times.decodeWait, times.prepare, times.segment, writer.busySeconds());
                logInfo(split);
                writeSegmentReport(*out, report, *options);
                size_t none = 0;
                for (const SegmentFrameInfo& f : report.frames) none += f.noFunnel;
                if (const std::string warning = lowConfidenceWarning(report, *clip); !warning.empty())
                    logWarn("segment: " + warning);
                if (!report.frames.empty() && none == report.frames.size())
                    throw InputError(*clip + ": no funnel found in any of the " + std::to_string(none) +
                                     " frames selected (each silhouette empty, below the minimum area, or not "
                                     "bounded by sky); segment_report.json in " + *out + " has each frame's confidence");
                std::printf("segmented %zu frames of %s: threshold %.4f (%s), %zu without a funnel\n"
                            "silhouettes, segment_report.json, histogram.png: %s\n",
                            report.frames.size(), clip->c_str(), report.threshold,
                            report.manualThreshold ? "manual" : "Otsu", none, out->c_str());
                return 0;
            };
        });
}

}  // namespace tornado::cli
