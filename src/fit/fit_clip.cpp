// Footage to fit in one pass: decode once, segment, fit and draw each frame as it comes.
#include "tornado/fit/fit_clip.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <tuple>
#include <utility>
#include <future>
#include <memory>

#include <nlohmann/json.hpp>

#include "tornado/core/atomic_file.h"
#include "tornado/core/background_writer.h"
#include "tornado/core/error.h"
#include "tornado/core/image_io.h"
#include "tornado/core/interrupt.h"
#include "tornado/core/log.h"
#include "tornado/fit/sequence_fitter.h"
#include "tornado/footage/footage.h"

namespace fs = std::filesystem;

namespace tornado {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

/// Frames on their way to the fitter and the pictures: each frame's background (8-bit RGB, or
/// empty) waits beside it until its fit is final; beyond the byte budget the oldest waiting
/// backgrounds are dropped (their overlays are drawn over the silhouette).
class FitFeed {
public:
    FitFeed(const ClipFitJob& job, FitPictureWriter& pictures, std::function<void(const FitFrame&)> onFit)
        : budget_(job.backgroundHoldBytes), fitter_(job.fitOptions, [this, &pictures](const FitFrame& f, const Mask& m) {
              Image<uint8_t> background = std::move(backgrounds_.front());
              backgrounds_.pop_front();
              bytes_ -= background.data().size();
              FitFrame drawn = f;
              std::tie(drawn.confidence, drawn.lowConfidence) = confidenceOf(f.frame);
              pictures.add(drawn, m, std::move(background));
          }, std::move(onFit)) {}

    /// `confidence`: the segmentation's in the silhouette (-1 unknown) and whether a silhouette
    /// was found but not trusted.
    void add(Mask silhouette, int frame, Image<uint8_t> background, const FrameCamera* camera,
             std::pair<double, bool> confidence) {
        confidence_[frame] = confidence;
        bytes_ += background.data().size();
        backgrounds_.push_back(std::move(background));
        for (Image<uint8_t>& b : backgrounds_) {
            if (bytes_ <= budget_) break;
            if (b.empty()) continue;
            bytes_ -= b.data().size();
            b = Image<uint8_t>();
            if (!warned_)
                logWarn("fit: frame " + std::to_string(frame) + ": more than " + std::to_string(budget_ >> 20) +
                        " MB of frames wait for the fit of frames without a funnel; their overlays are drawn over "
                        "the silhouettes");
            warned_ = true;
        }
        fitter_.add(std::move(silhouette), frame, camera);
    }
    FitSequence finish() {
        FitSequence seq = fitter_.finish();
        for (FitFrame& f : seq.frames) std::tie(f.confidence, f.lowConfidence) = confidenceOf(f.frame);
        return seq;
    }

private:
    std::pair<double, bool> confidenceOf(int frame) const {
        const auto it = confidence_.find(frame);
        return it == confidence_.end() ? std::pair<double, bool>{-1, false} : it->second;
    }
    std::map<int, std::pair<double, bool>> confidence_;
    size_t budget_, bytes_ = 0;
    bool warned_ = false;
    std::deque<Image<uint8_t>> backgrounds_;  // of the frames the fitter has not handed on
    SequenceFitter fitter_;
};

/// The working size of the fit: the footage's, or the first silhouette's.
void checkSizes(const ClipFitJob& job, const Mask& first) {
    const Footage* f = job.footage;
    if (f && (f->width() != first.width() || f->height() != first.height()))
        throw InputError(f->path() + ": working size " + std::to_string(f->width()) + "x" + std::to_string(f->height()) +
                         " differs from the silhouettes' " + std::to_string(first.width()) + "x" +
                         std::to_string(first.height()) + " (pass the --width the silhouettes were made with)");
}

}  // namespace

std::string ClipFitTimes::summary() const {
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "decode %.2f s, resample %.2f s (threads of their own; waited %.2f s for frames), %s %.2f s, "
                  "camera track %.2f s, fit %.2f s, pictures %.2f s (drawing %.2f s, PNG writes %.2f CPU-s, movie "
                  "encoding %.2f CPU-s)",
                  decode, resample, decodeWait, readSilhouettes > 0 ? "reading silhouettes" : "segment",
                  readSilhouettes > 0 ? readSilhouettes : segment, track, fit, draw + pngs + encode, draw, pngs, encode);
    std::string line = buf;
    if (look > 0) {
        std::snprintf(buf, sizeof buf, ", look %.2f s (a thread of its own)", look);
        line += buf;
    }
    std::snprintf(buf, sizeof buf, "; %.2f s in all", wall);
    return line + buf;
}

namespace {

/// One fitClip call: the job's silhouettes (segmented from the footage as it decodes, or read
/// from files) fed frame by frame, each through the camera track, to the fitter and the pictures.
class ClipFit {
public:
    explicit ClipFit(const ClipFitJob& job) : job_(job), t_(result_.times), tracker_(job.trackOptions) {}

    ClipFitResult run() {
        const auto start = Clock::now();
        TORNADO_CHECK(job_.footage || !job_.segment);
        if (plateLook() && job_.plateOptions.sampleFrames < 1)  // as analysePlate says it, before any decoding
            throw UsageError("plate analysis: sample frames must be at least 1");
        ensureOutputDir(job_.fitDir);
        // The first silhouette (when reading them) fixes the size before the movie starts.
        Mask first;
        if (!job_.segment) {
            if (job_.frames.empty()) throw InputError(job_.silhouetteDir + ": no silhouettes to fit");
            const auto t0 = Clock::now();
            first = readMask(silhouettePath(job_.frames.front()));
            t_.readSilhouettes += since(t0);
            checkSizes(job_, first);
        } else {
            ensureOutputDir(job_.silhouetteDir);
        }
        const int width = job_.segment ? job_.footage->width() : first.width();
        const int height = job_.segment ? job_.footage->height() : first.height();
        FitPictureWriter pictures(job_.fitDir, job_.pictures, width, height, job_.fps);
        FitFeed feed(job_, pictures, progressReporter());
        if (job_.segment) segmentAndFeed(feed);
        else readAndFeed(feed, std::move(first));
        finish(feed.finish(), pictures);
        t_.wall = since(start);
        return std::move(result_);
    }

private:
    bool plateLook() const { return job_.segment && job_.plateLook; }
    bool backgrounds() const { return job_.footage && (job_.pictures.movie || job_.pictures.framePngs); }
    bool tracking() const { return job_.trackCamera && job_.footage; }
    std::string silhouettePath(int f) const { return framePath(job_.silhouetteDir, "silhouette", f, "png"); }

    /// Segmentation reports each frame; without it, the fit does.
    std::function<void(const FitFrame&)> progressReporter() {
        if (job_.segment) return nullptr;
        progress_ = std::make_unique<Progress>("fit", job_.frames.size());
        return [this](const FitFrame& f) {
            char note[128];
            if (f.noFunnel) std::snprintf(note, sizeof note, "frame %d no funnel (held)", f.frame);
            else std::snprintf(note, sizeof note, "frame %d iou %.3f cost %.0f %.1f ms", f.frame, f.iou, f.cost, f.seconds * 1e3);
            progress_->done(note);
        };
    }

    /// The camera track, frame by frame before each fit (a shot's first frame is fitted cold).
    FrameCamera trackFrame(int frame, const ImageF& luminance, const Mask& mask) {
        const auto t0 = Clock::now();
        FrameCamera cam = tracker_.add(frame, luminance, mask);
        t_.track += since(t0);
        if (cam.shotStart && frame != tracker_.shots().front().first)
            logInfo("fit: frame " + std::to_string(frame) + " starts shot " + std::to_string(cam.shot + 1) + " (" +
                    (cam.cut == "cut" ? "the histogram jumped" : "the background did not register to frame " +
                                                                      std::to_string(tracker_.shots()[size_t(cam.shot) - 1].last)) +
                    ", correlation " + std::to_string(cam.correlationPrevious).substr(0, 5) + "): " +
                    (job_.segment ? "segmented and fitted cold" : "fitted cold"));
        return cam;
    }

    /// Decodes and segments the footage, each frame tracked (a frame that starts a shot is
    /// segmented again cold: the silhouette it hands on is that one), written and fed as it comes.
    void segmentAndFeed(FitFeed& feed) {
        // The frames analysePlate(footage, ...) would read again: the same indices of the selection.
        std::vector<int> plateFrames;
        if (plateLook()) {
            const std::vector<int>& all = job_.footage->frameNumbers();
            for (size_t i : plateSampleIndices(all.size(), job_.plateOptions.sampleFrames)) plateFrames.push_back(all[i]);
        }
        SegmentTimes st;
        FrameCamera cam;  // of the frame being segmented
        const bool track = tracking();
        result_.report = segmentFootage(
            *job_.footage, job_.segmentOptions,
            [&](SegmentedFrame&& s) {
                silhouetteWriter_.submit(
                    [&, frame = s.frame, mask = s.mask] { writeSilhouette(job_.silhouetteDir, frame, mask); });
                if (!s.image.empty()) {
                    SegmentedFrame kept;
                    kept.frame = s.frame;
                    kept.mask = s.mask;
                    kept.info = s.info;
                    kept.image = std::move(s.image);
                    plate_.push_back(std::move(kept));
                }
                if (job_.onFrame) job_.onFrame(s.frame, s.display);
                feed.add(std::move(s.mask), s.frame, backgrounds() ? std::move(s.display) : Image<uint8_t>(),
                         track ? &cam : nullptr, {s.info.confidence, s.info.lowConfidence});
            },
            backgrounds() || job_.onFrame, &st, plateFrames,
            track ? std::function<bool(const SegmentedFrame&)>([&](const SegmentedFrame& s) {
                cam = trackFrame(s.frame, s.luminance, s.mask);
                return cam.shotStart;
            })
                  : nullptr);
        silhouetteWriter_.wait();
        writeSegmentReport(job_.silhouetteDir, result_.report, job_.segmentOptions);
        if (const std::string warning = lowConfidenceWarning(result_.report, job_.footage->path()); !warning.empty())
            logWarn("fit: " + warning);
        if (plateLook()) {
            TORNADO_CHECK_EQ(plate_.size(), plateFrames.size());
            startPlateLook();
        }
        t_.decode = st.decode;
        t_.resample = st.resample;
        t_.decodeWait = st.decodeWait;
        t_.segment = st.prepare + st.segment;
    }

    /// The plate analysis (look.json) on a thread of its own once segmentation is done, beside the
    /// fit's and the pictures' last work; waited for in finish().
    void startPlateLook() {
        look_ = std::async(std::launch::async, [this] {
            const auto t0 = Clock::now();
            std::vector<PlateFrame> frames;
            for (const SegmentedFrame& k : plate_)
                frames.push_back({k.frame, &k.image, &k.mask, k.info.cloudBaseRow, k.info.groundRow,
                                  &result_.report.overlay.mask});
            PlateOptions named = job_.plateOptions;  // named as analysePlate(footage, ...) names it
            if (named.what == PlateOptions{}.what) named.what = "'" + job_.footage->path() + "'";
            writeTextFileAtomic((fs::path(job_.silhouetteDir) / "look.json").string(),
                                plateLookText(analysePlate(frames, named)));
            return since(t0);
        });
    }

    /// Each frame's confidence in the silhouettes' segment_report.json, when it is there and
    /// readable (silhouettes from elsewhere have none: their frames' confidence is unknown).
    std::map<int, std::pair<double, bool>> reportedConfidence() const {
        std::map<int, std::pair<double, bool>> out;
        std::ifstream in(fs::path(job_.silhouetteDir) / "segment_report.json");
        if (!in) return out;
        const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
        if (j.is_discarded() || !j.contains("frames") || !j["frames"].is_array()) return out;
        for (const auto& f : j["frames"])
            if (f.is_object() && f.contains("frame") && f["frame"].is_number_integer() && f.contains("confidence") &&
                f["confidence"].is_number())
                out[f["frame"].get<int>()] = {std::clamp(f["confidence"].get<double>(), 0.0, 1.0),
                                              f.contains("low_confidence") && f["low_confidence"].is_boolean() &&
                                                  f["low_confidence"].get<bool>()};
        return out;
    }

    /// Reads the silhouettes from files (the first one read already), with the footage decoded
    /// beside them for the pictures' backgrounds and the camera track.
    void readAndFeed(FitFeed& feed, Mask first) {
        const bool track = tracking();
        const std::map<int, std::pair<double, bool>> confidence = reportedConfidence();
        std::unique_ptr<FrameStream> stream =
            backgrounds() || track || (job_.onFrame && job_.footage) ? job_.footage->stream(job_.frames) : nullptr;
        for (size_t i = 0; i < job_.frames.size(); ++i) {
            throwIfInterrupted();
            const int f = job_.frames[i];
            Mask mask;
            if (i == 0) {
                mask = std::move(first);
            } else {
                const auto t0 = Clock::now();
                mask = readMask(silhouettePath(f));
                t_.readSilhouettes += since(t0);
            }
            Image<uint8_t> background;
            FrameCamera cam;
            if (stream) {
                int decoded = 0;
                ImageF rgb;
                if (!stream->next(decoded, rgb)) throw InternalError("the footage stream ended before frame " + std::to_string(f));
                TORNADO_CHECK_EQ(decoded, f);
                if (backgrounds() || job_.onFrame) background = toBytes(rgb);
                if (job_.onFrame) job_.onFrame(f, background);
                if (!backgrounds()) background = Image<uint8_t>();
                if (track) cam = trackFrame(f, Segmenter::luminanceOf(rgb), mask);
            }
            const auto c = confidence.find(f);
            feed.add(std::move(mask), f, std::move(background), track ? &cam : nullptr,
                     c == confidence.end() ? std::pair<double, bool>{-1, false} : c->second);
        }
        if (stream) {
            t_.decode = stream->decodeSeconds();
            t_.resample = stream->resampleSeconds();
            t_.decodeWait = stream->waitSeconds();
        }
    }

    /// fit.json, the pictures' last frames and movie, the look, and where the time went.
    void finish(FitSequence seq, FitPictureWriter& pictures) {
        if (progress_) progress_->finish();
        seq.fps = job_.fps;
        seq.sourceClip = job_.sourceClip;
        seq.silhouetteDir = job_.silhouetteDir;
        if (tracking()) {
            seq.shots = tracker_.shots();
            if (seq.shots.size() > 1) logInfo("fit: " + std::to_string(seq.shots.size()) + " shots: " + describeShots(seq.shots));
        }
        for (const FitFrame& f : seq.frames) t_.fit += f.seconds;
        writeFitJson((fs::path(job_.fitDir) / "fit.json").string(), seq);
        pictures.finish(seq);
        t_.draw = pictures.drawSeconds();
        t_.pngs = pictures.pngSeconds() + silhouetteWriter_.busySeconds();
        t_.encode = pictures.encodeSeconds();
        if (look_.valid()) t_.look = look_.get();
        result_.fit = std::move(seq);
    }

    const ClipFitJob& job_;
    ClipFitResult result_;
    ClipFitTimes& t_;
    CameraTracker tracker_;
    std::unique_ptr<Progress> progress_;
    BackgroundWriter silhouetteWriter_;
    std::vector<SegmentedFrame> plate_;  // the plate analysis's sampled frames, kept as they pass
    std::future<double> look_;
};

}  // namespace

ClipFitResult fitClip(const ClipFitJob& job) { return ClipFit(job).run(); }

}  // namespace tornado
