// Movies through the ffmpeg tool: a child process (core/child_process.h) reading raw RGB frames
// on its stdin and encoding into AtomicFile's temporary, renamed only after ffmpeg exits 0.
#include "tornado/core/movie_writer.h"

#include <signal.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "tornado/core/atomic_file.h"
#include "tornado/core/child_process.h"
#include "tornado/core/color.h"
#include "tornado/core/error.h"
#include "tornado/core/interrupt.h"

namespace fs = std::filesystem;

namespace tornado {

std::string ffmpegProgram() {
    const char* env = std::getenv("TORNADO_FFMPEG");
    return env && *env ? env : "ffmpeg";
}

bool isMoviePath(const std::string& path) {
    std::string ext = fs::path(path).extension().string();
    for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
    return ext == ".mp4" || ext == ".mov";
}

std::string moviePathFor(const std::string& pattern) {
    const fs::path p(pattern);
    std::string stem = p.stem().string();
    const size_t a = stem.find('#');
    if (a != std::string::npos) {
        size_t b = a;
        while (b < stem.size() && stem[b] == '#') ++b;
        size_t from = a;
        if (from > 0 && (stem[from - 1] == '.' || stem[from - 1] == '_' || stem[from - 1] == '-')) --from;
        stem = stem.substr(0, from) + stem.substr(b);
    }
    if (stem.empty()) stem = "movie";
    return (p.parent_path() / (stem + ".mp4")).string();
}

struct MovieWriter::Process {
    explicit Process(const std::string& path) : movie(path) {}
    AtomicFile movie;  // ffmpeg writes the temporary; committed by finish()
    std::unique_ptr<ChildProcess> child;  // reads raw frames on its stdin

    /// Waits for the child; returns "" when it exited 0, else what happened.
    std::string wait() { return child ? child->wait() : ""; }
};

MovieWriter::MovieWriter(std::string path, int width, int height, MovieOptions o)
    : path_(std::move(path)), width_(width), height_(height) {
    if (width < 1 || height < 1)
        throw UsageError("movie " + path_ + ": size " + std::to_string(width) + "x" + std::to_string(height) +
                         " (expected at least 1x1)");
    if (!(o.fps > 0) || o.crf < 0 || o.crf > 51)
        throw UsageError("movie " + path_ + ": fps must be > 0 and crf in [0, 51]");
    const fs::path parent = fs::path(path_).parent_path();
    ensureOutputDir(parent.empty() ? "." : parent.string());
    // A reader that went away must not kill us with SIGPIPE: write() then fails with EPIPE and
    // the error names ffmpeg's exit instead.
    signal(SIGPIPE, SIG_IGN);
    proc_ = std::make_unique<Process>(path_);
    const std::string ext = fs::path(path_).extension().string();
    const std::string container = ext == ".mov" ? "mov" : "mp4";

    char size[64], fps[64], crf[16];
    std::snprintf(size, sizeof size, "%dx%d", width, height);
    std::snprintf(fps, sizeof fps, "%.6g", o.fps);
    std::snprintf(crf, sizeof crf, "%d", o.crf);
    const std::string program = ffmpegProgram();
    // Full-range sRGB in, BT.709 4:2:0 out (what players expect), tagged so decoders convert back
    // with the same matrix; odd sizes padded to even.
    std::vector<std::string> args = {program, "-nostdin", "-hide_banner", "-loglevel", "error", "-y",
                                     "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", size, "-r", fps, "-i", "pipe:0",
                                     "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2,scale=out_color_matrix=bt709:out_range=tv,format=yuv420p",
                                     "-c:v", "libx264", "-preset", o.preset, "-crf", crf,
                                     "-colorspace", "bt709", "-color_primaries", "bt709", "-color_trc", "iec61966-2-1",
                                     "-color_range", "tv", "-movflags", "+faststart", "-f", container,
                                     proc_->movie.tempPath()};
    std::string error;
    proc_->child = ChildProcess::start(args, ChildProcess::Pipe::ToStdin, "ffmpeg", error);
    if (!proc_->child)
        throw OutputError("cannot write the movie " + path_ + ": the ffmpeg tool ('" + program +
                          "') could not be started: " + error + " (install it: tools/install_deps.sh)");
    row_.resize(size_t(width) * 3 * size_t(height));
}

MovieWriter::~MovieWriter() = default;  // Process kills ffmpeg; the AtomicFiles remove the temporaries

void MovieWriter::fail(const std::string& what) {
    const std::string why = proc_->wait();
    const std::string msg = "cannot write the movie " + path_ + " (frame " + std::to_string(frames_ + 1) +
                            "): " + (why.empty() ? what : why);
    proc_.reset();
    throw OutputError(msg);
}

void MovieWriter::addFrame(const uint8_t* rgb, size_t stride) {
    if (!proc_) throw OutputError("movie " + path_ + ": frame added after the movie was finished or failed");
    throwIfInterrupted();  // the encoder is stopped and its temporary removed as the writer goes
    const size_t rowBytes = size_t(width_) * 3;
    if (stride == 0) stride = rowBytes;
    const uint8_t* data = rgb;
    if (stride != rowBytes) {  // pack the rows: one write per frame
        for (int y = 0; y < height_; ++y)
            std::memcpy(row_.data() + size_t(y) * rowBytes, rgb + size_t(y) * stride, rowBytes);
        data = row_.data();
    }
    size_t left = rowBytes * size_t(height_);
    while (left > 0) {
        const ssize_t n = write(proc_->child->fd(), data, left);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) fail(std::string("ffmpeg stopped reading frames: ") + std::strerror(errno));
        data += n;
        left -= size_t(n);
    }
    ++frames_;
}

void MovieWriter::addFrame(const ImageF& img) {
    if (img.width() != width_ || img.height() != height_)
        throw InternalError("movie " + path_ + ": frame of " + std::to_string(img.width()) + "x" +
                            std::to_string(img.height()) + " in a " + std::to_string(width_) + "x" +
                            std::to_string(height_) + " movie");
    const int ch = img.channels();
    for (int y = 0; y < height_; ++y) {
        const float* src = img.row(y);
        uint8_t* dst = row_.data() + size_t(y) * size_t(width_) * 3;
        if (ch == 3) {
            for (int i = 0; i < width_ * 3; ++i) dst[i] = unitToByte(src[i]);
            continue;
        }
        for (int x = 0; x < width_; ++x)
            for (int c = 0; c < 3; ++c) dst[size_t(x) * 3 + c] = unitToByte(src[size_t(x) * ch + (ch >= 3 ? c : 0)]);
    }
    addFrame(row_.data(), 0);
}

void MovieWriter::addLinearFrame(const float* linear, int ch) {
    if (ch < 3) throw InternalError("movie " + path_ + ": a linear frame needs 3 or 4 channels");
    const size_t w = size_t(width_);
    tbb::parallel_for(tbb::blocked_range<int>(0, height_, 16), [&](const tbb::blocked_range<int>& rows) {
        for (int y = rows.begin(); y < rows.end(); ++y) {
            const float* src = linear + size_t(y) * w * size_t(ch);
            uint8_t* dst = row_.data() + size_t(y) * w * 3;
            for (size_t x = 0; x < w; ++x, src += ch, dst += 3) {
                dst[0] = srgbEncode8Fast(src[0]);
                dst[1] = srgbEncode8Fast(src[1]);
                dst[2] = srgbEncode8Fast(src[2]);
            }
        }
    });
    addFrame(row_.data(), 0);
}

void MovieWriter::finish() {
    if (!proc_) throw OutputError("movie " + path_ + ": finished twice or after a failure");
    if (frames_ == 0) {
        proc_.reset();
        throw OutputError("movie " + path_ + ": no frames were given");
    }
    const std::string why = proc_->wait();
    encoderSeconds_ = proc_->child ? proc_->child->cpuSeconds() : 0;
    if (!why.empty()) {
        proc_.reset();
        throw OutputError("cannot write the movie " + path_ + ": " + why);
    }
    std::error_code ec;
    if (fs::file_size(proc_->movie.tempPath(), ec) == 0 || ec) {
        proc_.reset();
        throw OutputError("cannot write the movie " + path_ + ": ffmpeg exited without writing it");
    }
    proc_->movie.commit();
    proc_.reset();
}

double MovieWriter::encoderSeconds() const { return encoderSeconds_; }

}  // namespace tornado
