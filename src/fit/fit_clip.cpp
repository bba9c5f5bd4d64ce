// Footage to fit in one pass: decode once, segment, fit and draw each frame as it comes.
#include "tornado/fit/fit_clip.h"

#include <chrono>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <future>
#include <memory>

#include "tornado/core/atomic_file.h"
#include "tornado/core/background_writer.h"
#include "tornado/core/error.h"
#include "tornado/core/image_io.h"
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
              pictures.add(f, m, std::move(background));
          }, std::move(onFit)) {}

    void add(Mask silhouette, int frame, Image<uint8_t> background, const FrameCamera* camera) {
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
    FitSequence finish() { return fitter_.finish(); }

private:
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

ClipFitResult fitClip(const ClipFitJob& job) {
    const auto start = Clock::now();
    TORNADO_CHECK(job.footage || !job.segment);
    const bool plateLook = job.segment && job.plateLook;
    if (plateLook && job.plateOptions.sampleFrames < 1)  // as analysePlate says it, before any decoding
        throw UsageError("plate analysis: sample frames must be at least 1");
    ClipFitResult result;
    ClipFitTimes& t = result.times;
    ensureOutputDir(job.fitDir);
    const bool backgrounds = job.footage && (job.pictures.movie || job.pictures.framePngs);
    const auto silhouettePath = [&](int f) { return framePath(job.silhouetteDir, "silhouette", f, "png"); };

    // The first silhouette (when reading them) fixes the size before the movie starts.
    Mask first;
    if (!job.segment) {
        if (job.frames.empty()) throw InputError(job.silhouetteDir + ": no silhouettes to fit");
        const auto t0 = Clock::now();
        first = readMask(silhouettePath(job.frames.front()));
        t.readSilhouettes += since(t0);
        checkSizes(job, first);
    } else {
        ensureOutputDir(job.silhouetteDir);
    }
    const int width = job.segment ? job.footage->width() : first.width();
    const int height = job.segment ? job.footage->height() : first.height();
    FitPictureWriter pictures(job.fitDir, job.pictures, width, height, job.fps);

    std::unique_ptr<Progress> progress;
    std::function<void(const FitFrame&)> onFit;
    if (!job.segment) {
        // Segmentation reports each frame; without it, the fit does.
        progress = std::make_unique<Progress>("fit", job.frames.size());
        onFit = [&](const FitFrame& f) {
            char note[128];
            if (f.noFunnel) std::snprintf(note, sizeof note, "frame %d no funnel (held)", f.frame);
            else std::snprintf(note, sizeof note, "frame %d iou %.3f cost %.0f %.1f ms", f.frame, f.iou, f.cost, f.seconds * 1e3);
            progress->done(note);
        };
    }
    FitFeed feed(job, pictures, onFit);
    // The camera track, frame by frame before each fit (a shot's first frame is fitted cold).
    const bool tracking = job.trackCamera && job.footage;
    CameraTracker tracker(job.trackOptions);
    auto trackFrame = [&](int frame, const ImageF& luminance, const Mask& mask) {
        const auto t0 = Clock::now();
        FrameCamera cam = tracker.add(frame, luminance, mask);
        t.track += since(t0);
        if (cam.shotStart && frame != tracker.shots().front().first)
            logInfo("fit: frame " + std::to_string(frame) + " starts shot " + std::to_string(cam.shot + 1) + " (" +
                    (cam.cut == "cut" ? "the histogram jumped" : "the background did not register to frame " +
                                                                      std::to_string(tracker.shots()[size_t(cam.shot) - 1].last)) +
                    ", correlation " + std::to_string(cam.correlationPrevious).substr(0, 5) + "): " +
                    (job.segment ? "segmented and fitted cold" : "fitted cold"));
        return cam;
    };
    BackgroundWriter silhouetteWriter;
    // The plate analysis (look.json) on a thread of its own once segmentation is done, beside
    // the fit's and the pictures' last work; waited for before returning.
    std::vector<SegmentedFrame> plate;  // the sampled frames, kept as they pass
    std::future<double> look;
    if (job.segment) {
        // The frames analysePlate(footage, ...) would read again: the same indices of the selection.
        std::vector<int> plateFrames;
        if (plateLook) {
            const std::vector<int>& all = job.footage->frameNumbers();
            for (size_t i : plateSampleIndices(all.size(), job.plateOptions.sampleFrames)) plateFrames.push_back(all[i]);
        }
        SegmentTimes st;
        FrameCamera cam;  // of the frame being segmented
        result.report = segmentFootage(
            *job.footage, job.segmentOptions,
            [&](SegmentedFrame&& s) {
                silhouetteWriter.submit([&, frame = s.frame, mask = s.mask] { writeSilhouette(job.silhouetteDir, frame, mask); });
                if (!s.image.empty()) {
                    SegmentedFrame kept;
                    kept.frame = s.frame;
                    kept.mask = s.mask;
                    kept.info = s.info;
                    kept.image = std::move(s.image);
                    plate.push_back(std::move(kept));
                }
                feed.add(std::move(s.mask), s.frame, std::move(s.display), tracking ? &cam : nullptr);
            },
            backgrounds, &st, plateFrames,
            // The track runs as each frame is segmented: a frame that starts a shot is segmented
            // again cold (the silhouette it hands on is that one).
            tracking ? std::function<bool(const SegmentedFrame&)>([&](const SegmentedFrame& s) {
                cam = trackFrame(s.frame, s.luminance, s.mask);
                return cam.shotStart;
            })
                     : nullptr);
        silhouetteWriter.wait();
        writeSegmentReport(job.silhouetteDir, result.report, job.segmentOptions);
        if (plateLook) {
            TORNADO_CHECK_EQ(plate.size(), plateFrames.size());
            look = std::async(std::launch::async, [&] {
                const auto t0 = Clock::now();
                std::vector<PlateFrame> frames;
                for (const SegmentedFrame& k : plate)
                    frames.push_back({k.frame, &k.image, &k.mask, k.info.cloudBaseRow, k.info.groundRow});
                PlateOptions named = job.plateOptions;  // named as analysePlate(footage, ...) names it
                if (named.what == PlateOptions{}.what) named.what = "'" + job.footage->path() + "'";
                writeTextFileAtomic((fs::path(job.silhouetteDir) / "look.json").string(),
                                    plateLookText(analysePlate(frames, named)));
                return since(t0);
            });
        }
        t.decode = st.decode;
        t.resample = st.resample;
        t.decodeWait = st.decodeWait;
        t.segment = st.prepare + st.segment;
    } else {
        std::unique_ptr<FrameStream> stream = backgrounds || tracking ? job.footage->stream(job.frames) : nullptr;
        for (size_t i = 0; i < job.frames.size(); ++i) {
            const int f = job.frames[i];
            Mask mask;
            if (i == 0) {
                mask = std::move(first);
            } else {
                const auto t0 = Clock::now();
                mask = readMask(silhouettePath(f));
                t.readSilhouettes += since(t0);
            }
            Image<uint8_t> background;
            FrameCamera cam;
            if (stream) {
                int decoded = 0;
                ImageF rgb;
                if (!stream->next(decoded, rgb)) throw InternalError("the footage stream ended before frame " + std::to_string(f));
                TORNADO_CHECK_EQ(decoded, f);
                if (backgrounds) background = toBytes(rgb);
                if (tracking) cam = trackFrame(f, Segmenter::luminanceOf(rgb), mask);
            }
            feed.add(std::move(mask), f, std::move(background), tracking ? &cam : nullptr);
        }
        if (stream) {
            t.decode = stream->decodeSeconds();
            t.resample = stream->resampleSeconds();
            t.decodeWait = stream->waitSeconds();
        }
    }
    FitSequence seq = feed.finish();
    if (progress) progress->finish();
    seq.fps = job.fps;
    seq.sourceClip = job.sourceClip;
    seq.silhouetteDir = job.silhouetteDir;
    if (tracking) {
        seq.shots = tracker.shots();
        if (seq.shots.size() > 1) logInfo("fit: " + std::to_string(seq.shots.size()) + " shots: " + describeShots(seq.shots));
    }
    for (const FitFrame& f : seq.frames) t.fit += f.seconds;
    writeFitJson((fs::path(job.fitDir) / "fit.json").string(), seq);
    pictures.finish(seq);
    t.draw = pictures.drawSeconds();
    t.pngs = pictures.pngSeconds() + silhouetteWriter.busySeconds();
    t.encode = pictures.encodeSeconds();
    if (look.valid()) t.look = look.get();
    t.wall = since(start);
    result.fit = std::move(seq);
    return result;
}

}  // namespace tornado
