// The fit's pictures and files: fit.json, model masks, overlays and the parameter plot.
#include "tornado/fit/fit_outputs.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <mutex>
#include <optional>
#include <thread>

#include "tornado/core/atomic_file.h"
#include "tornado/core/background_writer.h"
#include "tornado/core/bounded_queue.h"
#include "tornado/core/error.h"
#include "tornado/core/movie_writer.h"
#include "tornado/core/image_io.h"
#include "tornado/core/raster.h"
#include "tornado/plot/plot.h"

namespace fs = std::filesystem;

namespace tornado {

ImageF fitOverlay(ImageF base, const Mask& silhouette, const FitFrame& f, const Mask* model) {
    const RGB cyan{0.1f, 0.9f, 0.95f}, red{1.0f, 0.15f, 0.1f}, yellow{1.0f, 0.85f, 0.1f};
    drawMaskOutline(base, silhouette, cyan, 1);
    const FunnelParams& p = f.params;
    drawMaskOutline(base, model ? *model : rasterizeModel(p, base.width(), base.height()), red, 1);
    for (int k = 0; k <= p.segments(); ++k) {
        // Spine through the level centres, and a tick at each level's left and right end.
        const float ly = float(p.levelY(k));
        if (k < p.segments())
            drawLine(base, float(p.centreX(k)), ly, float(p.centreX(k + 1)), float(p.levelY(k + 1)), yellow);
        const float l = float(p.x + p.left[size_t(k)]), r = float(p.x + p.right[size_t(k)]);
        drawLine(base, l - 2, ly, l + 2, ly, red);
        drawLine(base, r - 2, ly, r + 2, ly, red);
    }
    char label[128];
    // A silhouette found but not trusted is told apart from an empty one: an orange frame round
    // the picture and its confidence in the label.
    const bool lowConfidence = f.held && f.lowConfidence;
    if (lowConfidence) {
        const RGB orange{1.0f, 0.55f, 0.0f};
        const int w = base.width(), h = base.height(), t = std::max(2, w / 160);
        fillRect(base, 0, 0, w, t, orange), fillRect(base, 0, h - t, w, h, orange);
        fillRect(base, 0, 0, t, h, orange), fillRect(base, w - t, 0, w, h, orange);
        std::snprintf(label, sizeof label, "frame %d  low confidence %.2f - held", f.frame, f.confidence);
        drawText(base, 4, 4, label, orange, 1);
        return base;
    }
    std::snprintf(label, sizeof label, "frame %d  iou %.3f  cost %.0f%s", f.frame, f.iou, f.cost,
                  f.held ? "  held (no funnel)" : "");
    drawText(base, 4, 4, label, {1, 1, 1}, 1);
    return base;
}

ImageF fitParamsPlot(const FitSequence& seq) {
    PlotSeries x{"x", {}, {}, {0.1f, 0.3f, 0.8f}}, y{"y", {}, {}, {0.8f, 0.2f, 0.1f}};
    PlotSeries h{"height", {}, {}, {0.1f, 0.6f, 0.2f}};
    PlotSeries iou{"iou", {}, {}, {0.1f, 0.1f, 0.1f}};
    const int ns = seq.segments;
    const int levels[3] = {0, ns / 2, ns};
    const RGB colours[3] = {{0.1f, 0.3f, 0.8f}, {0.8f, 0.5f, 0.1f}, {0.5f, 0.1f, 0.7f}};
    std::vector<PlotSeries> widths;
    for (int i = 0; i < 3; ++i) widths.push_back({"width level " + std::to_string(levels[i]), {}, {}, colours[i]});
    auto add = [](PlotSeries& s, double t, double v) {
        s.x.push_back(t);
        s.y.push_back(v);
    };
    std::vector<PlotMarker> cuts;
    for (size_t i = 1; i < seq.shots.size(); ++i)
        cuts.push_back({double(seq.shots[i].first), "cut " + std::to_string(seq.shots[i].first), {0.9f, 0.1f, 0.6f}});
    for (const FitFrame& f : seq.frames) {
        add(x, f.frame, f.params.x);
        add(y, f.frame, f.params.y);
        add(h, f.frame, f.params.height);
        for (int i = 0; i < 3; ++i) add(widths[size_t(i)], f.frame, f.params.width(levels[i]));
        add(iou, f.frame, f.iou);
    }
    return stackVertical({plotLines("spine x, bottom y, height", {x, y, h}, 720, 240, "frame", "pixels", cuts),
                          plotLines("widths", widths, 720, 240, "frame", "pixels", cuts),
                          plotLines("IoU of model vs silhouette", {iou}, 720, 200, "frame", "IoU", cuts)});
}

Image<uint8_t> warpToReference(const Image<uint8_t>& img, const Affine2& toReference) {
    if (toReference.isIdentity()) return img;
    const int w = img.width(), h = img.height(), c = img.channels();
    Image<uint8_t> out(w, h, c, 0);
    const Affine2 from = toReference.inverse();  // reference pixels -> this frame's
    for (int y = 0; y < h; ++y) {
        uint8_t* o = out.row(y);
        for (int x = 0; x < w; ++x) {
            const Point2 q = from({x + 0.5, y + 0.5});
            const double u = q.x - 0.5, v = q.y - 0.5;
            if (!(u >= 0 && v >= 0 && u <= w - 1 && v <= h - 1)) continue;
            const int x0 = std::min(int(u), w - 2 < 0 ? 0 : w - 2), y0 = std::min(int(v), h - 2 < 0 ? 0 : h - 2);
            const int x1 = std::min(x0 + 1, w - 1), y1 = std::min(y0 + 1, h - 1);
            const double fx = u - x0, fy = v - y0;
            for (int k = 0; k < c; ++k) {
                const double top = img.at(x0, y0, k) + fx * (img.at(x1, y0, k) - img.at(x0, y0, k));
                const double bot = img.at(x0, y1, k) + fx * (img.at(x1, y1, k) - img.at(x0, y1, k));
                o[size_t(x) * size_t(c) + size_t(k)] = uint8_t(std::lround(std::clamp(top + fy * (bot - top), 0.0, 255.0)));
            }
        }
    }
    return out;
}

struct FitPictureWriter::Outputs {
    struct Job {
        FitFrame frame;
        Mask silhouette;
        Image<uint8_t> background;
    };
    std::unique_ptr<MovieWriter> movie, stabilised;
    int lastShot = 0;  // of the frame drawn last (the drawing thread's)
    BackgroundWriter pngs;  // used by the drawing thread only, until it has ended
    BoundedQueue<Job> jobs{4};
    std::thread drawer;
    std::mutex errorMutex;
    std::exception_ptr error;  // the drawing thread's first failure
    std::atomic<long long> drawNanoseconds{0};

    void rethrow() {
        std::lock_guard<std::mutex> lock(errorMutex);
        if (error) std::rethrow_exception(error);
    }
    void stop() {
        jobs.close(true);
        if (drawer.joinable()) drawer.join();
    }
};

FitPictureWriter::FitPictureWriter(std::string dir, FitPictures pictures, int width, int height, double fps)
    : dir_(std::move(dir)), pictures_(pictures), width_(width), height_(height), out_(std::make_unique<Outputs>()) {
    ensureOutputDir(dir_);
    if (pictures_.movie) {
        MovieOptions options;
        options.fps = fps > 0 ? fps : 24;
        out_->movie = std::make_unique<MovieWriter>((fs::path(dir_) / "overlay.mp4").string(), width, height, options);
        if (pictures_.stabilised)
            out_->stabilised = std::make_unique<MovieWriter>((fs::path(dir_) / "stabilised.mp4").string(), width, height, options);
    }
    if (pictures_.movie || pictures_.framePngs)
        out_->drawer = std::thread([this] {
            Outputs& o = *out_;
            auto keepError = [&o] {
                std::lock_guard<std::mutex> lock(o.errorMutex);
                if (!o.error) o.error = std::current_exception();
                o.jobs.close(true);
            };
            try {
                while (std::optional<Outputs::Job> job = o.jobs.pop()) {
                    const auto t0 = std::chrono::steady_clock::now();
                    draw(job->frame, job->silhouette, job->background);
                    o.drawNanoseconds += std::chrono::duration_cast<std::chrono::nanoseconds>(
                                             std::chrono::steady_clock::now() - t0).count();
                }
            } catch (...) {
                keepError();
            }
            // The PNG writes were queued from this thread, so they are waited for here, also
            // after a failure (with no worker threads they run only when this thread waits).
            try {
                o.pngs.wait();
            } catch (...) {
                keepError();
            }
        });
}

FitPictureWriter::~FitPictureWriter() { out_->stop(); }  // an unfinished movie is removed

void FitPictureWriter::add(const FitFrame& f, const Mask& silhouette, Image<uint8_t> background) {
    if (!pictures_.movie && !pictures_.framePngs) return;
    TORNADO_CHECK_EQ(silhouette.width(), width_);
    TORNADO_CHECK_EQ(silhouette.height(), height_);
    if (!background.empty()) TORNADO_CHECK_EQ(background.width(), width_);
    out_->rethrow();
    if (!out_->jobs.push(Outputs::Job{f, silhouette, std::move(background)})) out_->rethrow();
}

void FitPictureWriter::draw(const FitFrame& f, const Mask& silhouette, const Image<uint8_t>& background) {
    Mask model = rasterizeModel(f.params, width_, height_);
    ImageF base;
    if (background.empty()) {
        base = maskToRGB(silhouette);
        for (float& v : base.data()) v *= 0.35f;  // dim the silhouette so the outlines show
    } else {
        base = fromBytes(background);
    }
    ImageF overlay = fitOverlay(std::move(base), silhouette, f, &model);
    // The cuts: a shot's first frame framed in magenta, every frame after the first cut labelled
    // with its shot (a clip of one shot carries no label).
    if (f.shot > 0) {
        const RGB magenta{0.95f, 0.1f, 0.7f};
        if (f.shot != out_->lastShot) {
            fillRect(overlay, 0, 0, width_ - 1, 3, magenta);
            fillRect(overlay, 0, height_ - 4, width_ - 1, height_ - 1, magenta);
            fillRect(overlay, 0, 0, 3, height_ - 1, magenta);
            fillRect(overlay, width_ - 4, 0, width_ - 1, height_ - 1, magenta);
        }
        drawText(overlay, 4, 16, std::string(f.shot != out_->lastShot ? "CUT: " : "") + "shot " + std::to_string(f.shot + 1),
                 magenta, 1);
    }
    out_->lastShot = f.shot;
    if (out_->movie) out_->movie->addFrame(overlay);
    if (out_->stabilised) {
        // Without the frame (not kept), the silhouette stands in for it.
        const Image<uint8_t> frame = background.empty() ? toBytes(maskToRGB(silhouette)) : background;
        const Image<uint8_t> warped = warpToReference(frame, f.toReference);
        out_->stabilised->addFrame(warped.data().data());
    }
    if (pictures_.framePngs)
        out_->pngs.submit([this, frame = f.frame, model = std::move(model), overlay = std::move(overlay)] {
            writeMask(framePath(dir_, "model", frame, "png"), model, kFastPngLevel);
            writeImage8(framePath(dir_, "overlay", frame, "png"), overlay, kFastPngLevel);
        });
}

void FitPictureWriter::finish(const FitSequence& seq) {
    out_->jobs.close();
    if (out_->drawer.joinable()) out_->drawer.join();
    out_->rethrow();
    if (out_->movie) out_->movie->finish();
    if (out_->stabilised) out_->stabilised->finish();
    if (pictures_.params) writeImage8((fs::path(dir_) / "params.png").string(), fitParamsPlot(seq));
}

double FitPictureWriter::drawSeconds() const { return double(out_->drawNanoseconds.load()) * 1e-9; }
double FitPictureWriter::pngSeconds() const { return out_->pngs.busySeconds(); }
double FitPictureWriter::encodeSeconds() const {
    return (out_->movie ? out_->movie->encoderSeconds() : 0) + (out_->stabilised ? out_->stabilised->encoderSeconds() : 0);
}

}  // namespace tornado
