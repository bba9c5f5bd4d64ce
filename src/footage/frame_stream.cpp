// FrameStream: a clip decoded once, in order. For a movie, a decoder thread runs libavcodec
// (imageio::MovieDecoder, with its own frame threads) into a small pool of RGB frame buffers at
// the source size, a resampler thread turns each into a working-size frame, and next() hands
// those out in order. Everything in between is bounded: two raw frames and
// FrameStream::kWindow working frames.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <exception>
#include <mutex>
#include <optional>
#include <thread>

#include <tbb/global_control.h>

#include "footage_impl.h"
#include "tornado/core/bounded_queue.h"
#include "tornado/core/error.h"
#include "tornado/core/log.h"

namespace tornado {
namespace {

struct RawFrame {
    int frame = 0;
    bool tailFrame = false;  // converted as the tail decoder converts (16 bits, v / 65535)
    std::vector<uint8_t> bytes;
};

struct WorkingFrame {
    int frame = 0;
    ImageF image;
};

}  // namespace

struct FrameStream::State {
    Footage& footage;
    Footage::Impl& clip;
    std::vector<int> frames;
    std::unique_ptr<imageio::MovieDecoder> decoder;
    BoundedQueue<RawFrame> raw{2};               // decoded, not yet resampled
    BoundedQueue<std::vector<uint8_t>> pool{3};  // raw buffers to reuse
    BoundedQueue<WorkingFrame> ready{size_t(FrameStream::kWindow)};
    std::thread reader, resampler;
    std::mutex errorMutex;
    std::exception_ptr error;  // the first failure; next() throws it after the frames before it
    double waited = 0;
    std::atomic<long long> decodeNs{0}, resampleNs{0};  // busy time of the two threads

    static long long nanosecondsSince(std::chrono::steady_clock::time_point t0) {
        return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() - t0).count();
    }

    State(Footage& f, std::vector<int> fr) : footage(f), clip(*f.impl_), frames(std::move(fr)) {}

    void fail(std::exception_ptr e) {
        std::lock_guard<std::mutex> lock(errorMutex);
        if (!error) error = e;
    }

    // Decodes the movie from its first frame to the last one wanted, converting those wanted
    // (the tail's frames as the tail decoder converts them, see Footage::Impl).
    void decode() {
        using Conversion = imageio::MovieDecoder::Conversion;
        try {
            size_t want = 0;
            std::string error;
            for (int f = clip.first; want < frames.size(); ++f) {
                const bool wanted = f == frames[want], tailFrame = clip.isTailFrame(f);
                std::optional<std::vector<uint8_t>> buf = pool.pop();
                if (!buf) break;  // stopped
                // libswscale's SIMD rows may write a few bytes past a frame whose row is not a
                // multiple of 16 bytes (a 200 px wide RGB24 frame): the buffer has room for them.
                constexpr size_t kScalerSlack = 64;
                buf->resize(clip.rawFrameBytes(tailFrame) + kScalerSlack);
                const Conversion conversion = !wanted ? Conversion::None : tailFrame ? Conversion::Tool : Conversion::Reader;
                const auto t0 = std::chrono::steady_clock::now();
                const bool decoded = decoder->next(buf->data(), conversion, error);
                decodeNs += nanosecondsSince(t0);
                if (!decoded)
                    throw InputError(clip.path + ": frame " + std::to_string(frames[want]) +
                                     " cannot be decoded (truncated or corrupt video?): " +
                                     (error.empty() ? "the video ends after frame " + std::to_string(f - 1) : error));
                if (!wanted) {
                    pool.push(std::move(*buf));
                    continue;
                }
                ++want;
                if (!raw.push(RawFrame{f, tailFrame, std::move(*buf)})) break;
            }
        } catch (...) {
            fail(std::current_exception());
        }
        raw.close();
    }

    // Turns raw frames into working frames, in order.
    void resampleRaw() {
        try {
            while (std::optional<RawFrame> r = raw.pop()) {
                const auto t0 = std::chrono::steady_clock::now();
                WorkingFrame w{r->frame, clip.resampleRaw(r->bytes.data(), r->tailFrame)};
                resampleNs += nanosecondsSince(t0);
                pool.push(std::move(r->bytes));
                if (!ready.push(std::move(w))) break;
            }
        } catch (...) {
            fail(std::current_exception());
        }
        ready.close();
    }

    // Other clips (image sequences, movies OpenImageIO reads without ffmpeg), or when the
    // movie cannot be decoded here: frame by frame through Footage::read.
    void readFrames() {
        try {
            for (int f : frames) {
                const auto t0 = std::chrono::steady_clock::now();
                WorkingFrame w{f, clip.readFrame(f)};
                decodeNs += nanosecondsSince(t0);
                if (!ready.push(std::move(w))) break;
            }
        } catch (...) {
            fail(std::current_exception());
        }
        ready.close();
    }
};

FrameStream::FrameStream(Footage& footage, std::vector<int> frames)
    : state_(std::make_unique<State>(footage, std::move(frames))) {
    State& s = *state_;
    if (s.frames.empty()) {
        s.ready.close();
        return;
    }
    if (s.clip.ffmpegMovie()) {
        std::string error;
        // The decoder's own frame threads get the cores the resampler and the caller leave:
        // none of them on two cores (three busy threads already keep both cores busy, and frame
        // threads cost CPU of their own), more on more.
        const int cores = int(tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism));
        const int threads = std::max(1, cores - 2);
        s.decoder = imageio::module().decodeMovie(s.clip.path, threads, error);
        if (s.decoder && (s.decoder->width() != s.clip.srcW || s.decoder->height() != s.clip.srcH ||
                          (s.decoder->bytesPerSample() == 2) != s.clip.sixteenBit)) {
            error = "its decoder sees " + std::to_string(s.decoder->width()) + "x" + std::to_string(s.decoder->height()) +
                    " pixels, OpenImageIO " + std::to_string(s.clip.srcW) + "x" + std::to_string(s.clip.srcH);
            s.decoder.reset();
        }
        if (s.decoder) {
            for (int i = 0; i < 3; ++i) s.pool.push({});
            s.reader = std::thread([&s] { s.decode(); });
            s.resampler = std::thread([&s] { s.resampleRaw(); });
            return;
        }
        logWarn(s.clip.path + ": cannot be decoded in order (" + error +
                "); reading it frame by frame through OpenImageIO, which is much slower");
    }
    s.resampler = std::thread([&s] { s.readFrames(); });
}

FrameStream::~FrameStream() {
    // Unblock both threads: each stops at its next frame.
    State& s = *state_;
    s.ready.close(true);
    s.raw.close(true);
    s.pool.close(true);
    if (s.reader.joinable()) s.reader.join();
    if (s.resampler.joinable()) s.resampler.join();
}

bool FrameStream::next(int& frame, ImageF& image) {
    State& s = *state_;
    const auto t0 = std::chrono::steady_clock::now();
    std::optional<WorkingFrame> w = s.ready.pop();
    s.waited += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!w) {
        std::lock_guard<std::mutex> lock(s.errorMutex);
        if (s.error) std::rethrow_exception(s.error);
        return false;
    }
    frame = w->frame;
    image = std::move(w->image);
    return true;
}

double FrameStream::waitSeconds() const { return state_->waited; }
double FrameStream::decodeSeconds() const { return double(state_->decodeNs.load()) * 1e-9; }
double FrameStream::resampleSeconds() const { return double(state_->resampleNs.load()) * 1e-9; }

std::unique_ptr<FrameStream> Footage::stream(std::vector<int> frames) {
    if (frames.empty()) frames = impl_->frames;
    for (size_t i = 0; i < frames.size(); ++i)
        if (frames[i] < impl_->first || frames[i] > impl_->last || (i && frames[i] <= frames[i - 1]))
            throw InternalError(impl_->path + ": stream() wants ascending frames within " + std::to_string(impl_->first) +
                                "-" + std::to_string(impl_->last) + ", found " + std::to_string(frames[i]));
    ++impl_->streams;
    return std::unique_ptr<FrameStream>(new FrameStream(*this, std::move(frames)));
}

}  // namespace tornado
