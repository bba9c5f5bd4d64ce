#include "tornado/render/sequence_writer.h"

#include <cctype>
#include <chrono>
#include <filesystem>
#include <future>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/render/render_sequence.h"

namespace tornado::render {
namespace fs = std::filesystem;

std::string sequenceOutputExtensions() {
    return ".exr (OpenEXR, every layer), .png (8-bit sRGB beauty), .mp4 or .mov (H.264 movie of the beauty)";
}

SequenceOutputs sequenceOutputs(const std::string& out, const AovOptions& aovs, double fps) {
    SequenceOutputs o;
    o.aovs = aovs;
    o.movie.fps = fps;
    o.movie.crf = aovs.movieCrf;
    if (isMoviePath(out)) {
        o.moviePath = out;
        return o;
    }
    std::string ext = fs::path(out).extension().string();
    for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
    if (ext != ".exr" && ext != ".png")
        throw UsageError("--out '" + out + "': " +
                         (ext.empty() ? std::string("no file extension") : "the extension '" + ext + "' is not written") +
                         "; expected " + sequenceOutputExtensions());
    o.pngFrames = ext == ".png";
    o.framePattern = out;
    if (aovs.movie) o.moviePath = moviePathFor(out);
    return o;
}

struct SequenceWriter::Pending {
    std::future<void> done;
    std::unique_ptr<Framebuffer> fb;  // the frame being written; spare once written
};

SequenceWriter::SequenceWriter(SequenceOutputs outputs, int width, int height)
    : o_(std::move(outputs)), width_(width), height_(height) {
    if (!o_.framePattern.empty()) {
        const fs::path dir = fs::path(expandFramePattern(o_.framePattern, 1)).parent_path();
        ensureOutputDir(dir.empty() ? "." : dir.string());
    }
    if (!o_.moviePath.empty()) movie_ = std::make_unique<MovieWriter>(o_.moviePath, width, height, o_.movie);
}

SequenceWriter::~SequenceWriter() {
    if (pending_ && pending_->done.valid()) pending_->done.wait();  // its error is dropped: another one is leaving
}

void SequenceWriter::wait() {
    if (!pending_) return;
    std::unique_ptr<Pending> p = std::move(pending_);
    if (p->done.valid()) p->done.get();  // rethrows the writer's error
    // One spare is all a sequence drawing through framebuffer() needs (one frame drawn while the
    // other is written); a caller that brings its own framebuffers (render) leaves them here.
    if (spare_.empty()) spare_.push_back(std::move(p->fb));
}

std::unique_ptr<Framebuffer> SequenceWriter::framebuffer() {
    if (spare_.empty() && pending_ && pending_->done.valid() &&
        pending_->done.wait_for(std::chrono::seconds(0)) == std::future_status::ready)
        wait();
    if (!spare_.empty()) {
        std::unique_ptr<Framebuffer> fb = std::move(spare_.back());
        spare_.pop_back();
        return fb;
    }
    return std::make_unique<Framebuffer>(width_, height_);
}

void SequenceWriter::write(std::unique_ptr<Framebuffer> fb, const Camera& camera, const FrameMetadata& meta,
                           std::function<void(double)> written) {
    if (fb->width != width_ || fb->height != height_)
        throw InternalError("sequence writer: a " + std::to_string(fb->width) + "x" + std::to_string(fb->height) +
                            " frame in a " + std::to_string(width_) + "x" + std::to_string(height_) + " sequence");
    wait();  // one frame in flight
    std::string exr;
    if (!o_.framePattern.empty()) {
        exr = expandFramePattern(o_.framePattern, meta.frame);
        outputs_.push_back(exr);
    }
    pending_ = std::make_unique<Pending>();
    pending_->fb = std::move(fb);
    const Framebuffer* frame = pending_->fb.get();
    pending_->done = std::async(std::launch::async, [this, frame, camera, meta, exr, written = std::move(written)] {
        const auto t0 = std::chrono::steady_clock::now();
        if (!exr.empty() && o_.pngFrames) {
            writeFramePng(exr, *frame);
        } else if (!exr.empty()) {
            exr_.write(exr, *frame, camera, meta, o_.aovs);
            if (o_.aovs.png) writeFramePng(fs::path(exr).replace_extension(".png").string(), *frame);
        }
        if (movie_) movie_->addLinearFrame(frame->beauty.data(), 4);
        if (written) written(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    });
}

void SequenceWriter::finish() {
    wait();
    if (movie_) {
        movie_->finish();
        outputs_.push_back(movie_->path());
        movie_.reset();
    }
}

}  // namespace tornado::render
