#include "tornado/footage/footage.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cerrno>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>

#include "footage_impl.h"
#include "tornado/core/child_process.h"
#include "tornado/core/error.h"
#include "tornado/core/frame_range.h"
#include "tornado/core/log.h"
#include "tornado/core/movie_writer.h"

namespace fs = std::filesystem;

namespace tornado {

namespace {

uint64_t bigEndian(const unsigned char* b, int n) {
    uint64_t v = 0;
    for (int i = 0; i < n; ++i) v = (v << 8) | b[i];
    return v;
}

/// MP4/MOV (ISO BMFF) files are a sequence of boxes, each with its size up front; a file cut
/// short leaves its last box (usually mdat, the frames) reaching past the end. OpenImageIO's
/// ffmpeg reader does not notice, and on the missing frames libswscale aborts the process, so
/// such files are refused before it opens them. Returns what is wrong; "" when the boxes fit
/// the file or it is not ISO BMFF (other containers are left to the reader).
std::string isoBmffTruncation(const std::string& path) {
    std::error_code ec;
    const uint64_t size = fs::file_size(path, ec);
    std::ifstream in(path, std::ios::binary);
    if (ec || !in) return "";
    static const char* kFirstBoxes[] = {"ftyp", "moov", "mdat", "free", "skip", "wide", "pnot"};
    uint64_t pos = 0;
    for (int index = 0; pos < size; ++index) {
        unsigned char h[16];
        in.seekg(std::streamoff(pos));
        in.read(reinterpret_cast<char*>(h), 8);
        const std::string type(reinterpret_cast<const char*>(h + 4), 4);
        if (index == 0 && (!in || std::none_of(std::begin(kFirstBoxes), std::end(kFirstBoxes),
                                              [&](const char* t) { return type == t; })))
            return "";  // not ISO BMFF
        const std::string at = "box '" + type + "' at byte " + std::to_string(pos);
        if (!in) return "the file (" + std::to_string(size) + " bytes) ends inside a box header";
        uint64_t box = bigEndian(h, 4), header = 8;
        if (box == 1) {  // 64-bit size follows
            if (!in.read(reinterpret_cast<char*>(h + 8), 8)) return "the file ends inside the header of " + at;
            box = bigEndian(h + 8, 8);
            header = 16;
        } else if (box == 0) {
            box = size - pos;  // runs to the end of the file
        }
        if (box < header) return at + " has an impossible size " + std::to_string(box);
        if (box > size - pos)
            return at + " needs " + std::to_string(pos + box) + " bytes, the file has " + std::to_string(size);
        pos += box;
    }
    return "";
}

// A printf-style %0Nd / %d or a run of '#' marks the frame number in a sequence pattern.
const std::regex kPrintfToken(R"(%(0?)(\d*)d)");
const std::regex kHashToken(R"(#+)");

bool findToken(const std::string& s, std::smatch& m, bool& isHash) {
    if (std::regex_search(s, m, kPrintfToken)) { isHash = false; return true; }
    if (std::regex_search(s, m, kHashToken)) { isHash = true; return true; }
    return false;
}

int tokenDigits(const std::smatch& m, bool isHash) {
    if (isHash) return int(m.length(0));
    return m[2].length() ? std::stoi(m[2].str()) : 1;
}

}  // namespace

bool isSequencePattern(const std::string& path) {
    std::smatch m;
    bool hash = false;
    const std::string name = fs::path(path).filename().string();
    return findToken(name, m, hash);
}

std::string expandSequencePattern(const std::string& pattern, int frame) {
    const fs::path p(pattern);
    const std::string name = p.filename().string();
    std::smatch m;
    bool hash = false;
    if (!findToken(name, m, hash)) return pattern;
    char num[32];
    std::snprintf(num, sizeof num, "%0*d", tokenDigits(m, hash), frame);
    return (p.parent_path() / (m.prefix().str() + num + m.suffix().str())).string();
}

void Footage::Impl::openSequence() {
    // Scan the folder for files matching the pattern; their numbers are the frame numbers.
    const fs::path p(path);
    const fs::path dir = p.parent_path().empty() ? fs::path(".") : p.parent_path();
    const std::string name = p.filename().string();
    std::smatch m;
    bool hash = false;
    findToken(name, m, hash);
    const std::regex fileRe("^" + std::regex_replace(m.prefix().str(), std::regex(R"([.^$|()\[\]{}*+?\\])"), R"(\$&)") +
                            "(\\d+)" + std::regex_replace(m.suffix().str(), std::regex(R"([.^$|()\[\]{}*+?\\])"), R"(\$&)") + "$");
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) throw InputError(path + ": folder " + dir.string() + " does not exist");
    first = 0;
    last = -1;
    for (const auto& entry : fs::directory_iterator(dir, ec)) {
        std::smatch fm;
        const std::string fn = entry.path().filename().string();
        if (!std::regex_match(fn, fm, fileRe)) continue;
        const int n = std::stoi(fm[1].str());
        if (last < first) first = last = n;
        first = std::min(first, n);
        last = std::max(last, n);
    }
    if (last < first) throw InputError(path + ": no files match this image-sequence pattern (zero frames)");
    std::string error;
    auto in = imageio::module().open(expandSequencePattern(path, first), error);
    if (!in) throw InputError(expandSequencePattern(path, first) + ": not a readable image (" + error + ")");
    srcW = in->spec().width;
    srcH = in->spec().height;
}

void Footage::Impl::openMovie() {
    std::error_code ec;
    if (!fs::exists(path, ec)) throw InputError(path + ": no such file");
    if (fs::is_directory(path, ec))
        throw InputError(path + ": is a folder; give a clip or a sequence pattern such as frame.####.png");
    const std::string truncation = isoBmffTruncation(path);
    if (!truncation.empty()) throw InputError(path + ": truncated or corrupt video: " + truncation);
    std::string error;
    movie = imageio::module().open(path, error);
    if (!movie) throw InputError(path + ": not a video or image that OpenImageIO can read (" + error + ")");
    const imageio::Spec& spec = movie->spec();
    srcW = spec.width;
    srcH = spec.height;
    format = spec.format;
    sixteenBit = spec.bitsPerSample == 16;
    int count = spec.subimages;
    if (count <= 0) {
        // Not every reader sets the count (gif): walk the subimages.
        count = 0;
        while (movie->hasSubimage(count)) ++count;
        movie->hasSubimage(0);
    }
    if (count <= 0 || srcW <= 0 || srcH <= 0) throw InputError(path + ": the clip has zero frames");
    first = 1;
    last = count;
    if (spec.fps > 0) fps = spec.fps;
}

namespace {

/// Exact area-average (box) taps along one axis: output sample i covers the source interval
/// [i*scale, (i+1)*scale); its taps are the source samples it overlaps, weighted by the overlap
/// length (so a downscale keeps the mean), from `first` on.
std::vector<BoxResampler::Taps> boxTaps(int src, int dst) {
    const double scale = double(src) / dst;
    std::vector<BoxResampler::Taps> taps(static_cast<size_t>(dst));
    for (int i = 0; i < dst; ++i) {
        const double a = i * scale, b = (i + 1) * scale;
        BoxResampler::Taps& t = taps[size_t(i)];
        for (int k = int(std::floor(a)); k < int(std::ceil(b)) && k < src; ++k) {
            const double overlap = std::min(b, k + 1.0) - std::max(a, double(k));
            if (overlap <= 0) continue;
            if (t.weights.empty()) t.first = k;
            t.weights.push_back(float(overlap / scale));
        }
    }
    return taps;
}

}  // namespace

namespace {

// The common case of a whole factor (1920 -> 480): every output sample has `F` taps of the same
// weight starting at x * F. The same products and sums as the general loop, unrolled.
template <int F>
void horizontalUniform(const float* __restrict src, float* __restrict dst, int w, float weight) {
    for (int x = 0; x < w; ++x) {
        const float* s = src + size_t(x) * F * 3;
        for (int c = 0; c < 3; ++c) {
            float acc = 0;
            for (int t = 0; t < F; ++t) acc += weight * s[t * 3 + c];
            dst[size_t(x) * 3 + size_t(c)] = acc;
        }
    }
}

// F when every tap list is F equal weights starting at i * F, else 0.
int uniformFactor(const std::vector<BoxResampler::Taps>& taps) {
    const int f = taps.empty() ? 0 : int(taps[0].weights.size());
    for (size_t i = 0; i < taps.size(); ++i) {
        const auto& t = taps[i];
        if (int(t.weights.size()) != f || t.first != int(i) * f) return 0;
        for (float wt : t.weights)
            if (wt != taps[0].weights[0]) return 0;
    }
    return f;
}

}  // namespace

BoxResampler::BoxResampler(int srcW, int srcH, int w, int h)
    : srcW_(srcW), srcH_(srcH), w_(w), h_(h), xTaps_(boxTaps(srcW, w)), yTaps_(boxTaps(srcH, h)),
      xFactor_(uniformFactor(xTaps_)) {}

void BoxResampler::horizontal(const float* src, float* dst) const {
    // Each output value is the sum of its taps in source order, starting from 0 (as a running
    // `acc += weight * value`), so the result never depends on how rows are split over threads.
    const float weight = xTaps_.empty() ? 0.f : xTaps_[0].weights[0];
    switch (xFactor_) {
    case 1: return horizontalUniform<1>(src, dst, w_, weight);
    case 2: return horizontalUniform<2>(src, dst, w_, weight);
    case 3: return horizontalUniform<3>(src, dst, w_, weight);
    case 4: return horizontalUniform<4>(src, dst, w_, weight);
    case 6: return horizontalUniform<6>(src, dst, w_, weight);
    case 8: return horizontalUniform<8>(src, dst, w_, weight);
    default: break;
    }
    for (int x = 0; x < w_; ++x) {
        const Taps& t = xTaps_[size_t(x)];
        const float* s = src + size_t(t.first) * 3;
        for (int c = 0; c < 3; ++c) {
            float acc = 0;
            for (size_t k = 0; k < t.weights.size(); ++k) acc += t.weights[k] * s[k * 3 + size_t(c)];
            dst[size_t(x) * 3 + size_t(c)] = acc;
        }
    }
}

template <class RowToFloat>
ImageF BoxResampler::run(const RowToFloat& rowToFloat) const {
    // Rows first (each source row to the output width), then columns, fused per output row:
    // each source row an output row needs is filtered and added in at once, in tap order.
    ImageF out(w_, h_, 3);
    tbb::parallel_for(tbb::blocked_range<int>(0, h_, 8), [&](const tbb::blocked_range<int>& rows) {
        const size_t n = size_t(w_) * 3;
        std::vector<float> srcRow(size_t(srcW_) * 3), filtered(n);
        for (int y = rows.begin(); y < rows.end(); ++y) {
            const Taps& t = yTaps_[size_t(y)];
            float* __restrict acc = out.row(y);
            std::fill(acc, acc + n, 0.f);
            for (size_t k = 0; k < t.weights.size(); ++k) {
                rowToFloat(t.first + int(k), srcRow.data());
                horizontal(srcRow.data(), filtered.data());
                const float weight = t.weights[k];
                const float* __restrict f = filtered.data();
                for (size_t i = 0; i < n; ++i) acc[i] += weight * f[i];
            }
        }
    });
    return out;
}

ImageF BoxResampler::resample(const float* src, int channels) const {
    return run([&](int y, float* row) {
        const float* s = src + size_t(y) * size_t(srcW_) * size_t(channels);
        for (int x = 0; x < srcW_; ++x)
            for (int c = 0; c < 3; ++c) row[size_t(x) * 3 + size_t(c)] = s[size_t(x) * size_t(channels) + size_t(channels >= 3 ? c : 0)];
    });
}

ImageF BoxResampler::resample(const uint8_t* rgb) const {
    // v * (1/255): how OpenImageIO turns 8-bit samples into floats, so frames decoded here equal
    // those it decoded.
    constexpr float k = 1.f / 255.f;
    return run([&](int y, float* row) {
        const uint8_t* s = rgb + size_t(y) * size_t(srcW_) * 3;
        for (size_t i = 0; i < size_t(srcW_) * 3; ++i) row[i] = float(s[i]) * k;
    });
}

ImageF BoxResampler::resample(const uint16_t* rgb, bool divide) const {
    constexpr float k = 1.f / 65535.f;
    return run([&](int y, float* row) {
        const uint16_t* s = rgb + size_t(y) * size_t(srcW_) * 3;
        if (divide)
            for (size_t i = 0; i < size_t(srcW_) * 3; ++i) row[i] = float(s[i]) / 65535.f;
        else
            for (size_t i = 0; i < size_t(srcW_) * 3; ++i) row[i] = float(s[i]) * k;
    });
}

void Footage::Impl::checkSize(int sw, int sh, int frame) const {
    if (sw != srcW || sh != srcH)
        throw InputError(path + ": frame " + std::to_string(frame) + " is " + std::to_string(sw) + "x" +
                         std::to_string(sh) + ", expected " + std::to_string(srcW) + "x" + std::to_string(srcH) +
                         " like the first frame");
}

std::vector<std::string> Footage::Impl::tailCommand(double seconds) const {
    char from[32];
    std::snprintf(from, sizeof from, "-%.3f", seconds);
    // Frames pass through one by one (no rate conversion), converted by the tool's automatic
    // scaler; MovieDecoder::Conversion::Tool reproduces that conversion.
    return {ffmpegProgram(), "-nostdin", "-hide_banner", "-loglevel", "error", "-sseof", from, "-i", path,
            "-map", "0:v:0", "-vsync", "passthrough", "-f", "rawvideo", "-pix_fmt", "rgb48le", "pipe:1"};
}

ImageF Footage::Impl::resampleRaw(const uint8_t* raw, bool tailFrame) const {
    if (tailFrame) return resampler.resample(reinterpret_cast<const uint16_t*>(raw), true);
    if (sixteenBit) return resampler.resample(reinterpret_cast<const uint16_t*>(raw), false);
    return resampler.resample(raw);
}

namespace {

// Reads exactly `size` bytes from `fd` (retrying short reads); false at end of file or error.
bool readFully(int fd, uint8_t* data, size_t size) {
    while (size > 0) {
        const ssize_t n = ::read(fd, data, size);
        if (n < 0 && errno == EINTR) continue;
        if (n <= 0) return false;
        data += n;
        size -= size_t(n);
    }
    return true;
}

}  // namespace

void Footage::Impl::decodeTailWithFfmpeg() {
    tailDecoded = true;
    // Seek to a little more than the tail's length before the end and keep the last frames that
    // come out: they are the clip's last frames (every frame passes through, none repeated).
    const double seconds = (kTailFrames + 4) / std::max(1.0, fps) + 0.5;
    std::string error;
    auto child = ChildProcess::start(tailCommand(seconds), ChildProcess::Pipe::FromStdout, "ffmpeg", error);
    if (!child) {
        logWarn(path + ": the ffmpeg tool could not be started to decode the last frames (" + error +
                "); reading them through OpenImageIO (they may repeat); install ffmpeg (tools/install_deps.sh)");
        return;
    }
    // Each frame is resampled as it arrives; the last kTailFrames are kept.
    std::deque<ImageF> frames;
    std::vector<uint8_t> buf(rawFrameBytes(true));
    while (readFully(child->fd(), buf.data(), buf.size())) {
        frames.push_back(resampleRaw(buf.data(), true));
        if (frames.size() > size_t(kTailFrames)) frames.pop_front();
    }
    const std::string why = child->wait();
    tailToolRan = !frames.empty() || !why.empty();
    if (!why.empty()) {
        // Frames from a run that failed may stop short of the end: none of them is used.
        tailError = why;
        return;
    }
    const int count = std::min<int>(int(frames.size()), last - first + 1);
    for (int i = 0; i < count; ++i) tail[last - count + 1 + i] = std::move(frames[frames.size() - size_t(count - i)]);
    if (tail.empty())
        logWarn(path + ": the ffmpeg tool decoded none of the last frames; reading them through OpenImageIO (they may repeat)");
    else
        logDebug(path + ": decoded frames " + std::to_string(last - count + 1) + "-" + std::to_string(last) +
                 " with the ffmpeg tool");
}

Footage::Footage(const std::string& path, const FootageOptions& options) : impl_(std::make_unique<Impl>()) {
    impl_->path = path;
    impl_->sequence = isSequencePattern(path) && !fs::exists(path);
    if (impl_->sequence) impl_->openSequence();
    else impl_->openMovie();
    if (options.fps > 0) impl_->fps = options.fps;
    if (options.workingWidth < 0) throw UsageError("working width must be >= 0, found " + std::to_string(options.workingWidth));
    if (options.workingWidth > 0 && options.workingWidth < impl_->srcW) {
        impl_->w = options.workingWidth;
        impl_->h = std::max(1, int(std::lround(double(impl_->srcH) * options.workingWidth / impl_->srcW)));
    } else {
        impl_->w = impl_->srcW;
        impl_->h = impl_->srcH;
    }
    impl_->frames = parseFrameSpec(options.frames, impl_->last, path, impl_->first);
    impl_->resampler = BoxResampler(impl_->srcW, impl_->srcH, impl_->w, impl_->h);
    logDebug(path + ": " + std::to_string(impl_->srcW) + "x" + std::to_string(impl_->srcH) + ", frames " +
             std::to_string(impl_->first) + "-" + std::to_string(impl_->last) + ", " + std::to_string(impl_->fps) + " fps");
}

Footage::~Footage() = default;
Footage::Footage(Footage&&) noexcept = default;
Footage& Footage::operator=(Footage&&) noexcept = default;

const std::string& Footage::path() const { return impl_->path; }
const std::vector<int>& Footage::frameNumbers() const { return impl_->frames; }

int clipFrameFor(int frame, const std::vector<int>& clipFrames, const std::map<int, int>& sourceFrames) {
    int f = frame;
    if (const auto it = sourceFrames.find(f); it != sourceFrames.end()) f = it->second;
    if (clipFrames.empty()) return f;
    const auto at = std::lower_bound(clipFrames.begin(), clipFrames.end(), f);
    if (at == clipFrames.end()) return clipFrames.back();
    return at != clipFrames.begin() && *at - f > f - *(at - 1) ? *(at - 1) : *at;
}
int Footage::sourceFirstFrame() const { return impl_->first; }
int Footage::sourceLastFrame() const { return impl_->last; }
double Footage::fps() const { return impl_->fps; }
int Footage::sourceWidth() const { return impl_->srcW; }
int Footage::sourceHeight() const { return impl_->srcH; }
int Footage::width() const { return impl_->w; }
int Footage::height() const { return impl_->h; }
bool Footage::isSequence() const { return impl_->sequence; }

ImageF Footage::read(int frame) {
    ++impl_->reads;
    return impl_->readFrame(frame);
}

Footage::DecodeCounts Footage::decodeCounts() const { return {impl_->streams, impl_->reads}; }

ImageF Footage::Impl::readFrame(int frame) {
    Impl& d = *this;
    if (frame < d.first || frame > d.last)
        throw InputError(d.path + ": frame " + std::to_string(frame) + " is outside the clip's frames " +
                         std::to_string(d.first) + "-" + std::to_string(d.last));
    if (d.sequence) {
        const std::string file = expandSequencePattern(d.path, frame);
        std::error_code ec;
        if (!fs::exists(file, ec)) throw InputError(file + ": frame " + std::to_string(frame) + " of the sequence is missing");
        std::string error;
        auto in = imageio::module().open(file, error);
        if (!in) throw InputError(file + ": frame " + std::to_string(frame) + " is not a readable image (" + error + ")");
        const imageio::Spec& s = in->spec();
        std::vector<float> raw(size_t(s.width) * size_t(s.height) * size_t(s.channels));
        if (!in->readFloat(0, s.channels, raw.data(), error))
            throw InputError(file + ": frame " + std::to_string(frame) + " cannot be decoded (" + error + ")");
        d.checkSize(s.width, s.height, frame);
        return d.resampler.resample(raw.data(), s.channels);
    }
    if (d.isTailFrame(frame)) {
        if (!d.tailDecoded) d.decodeTailWithFfmpeg();
        const auto it = d.tail.find(frame);
        if (it != d.tail.end()) return it->second;
        if (d.tailToolRan)
            throw InputError(d.path + ": frame " + std::to_string(frame) + " cannot be decoded (truncated or corrupt video?)" +
                             (d.tailError.empty() ? "" : ": " + d.tailError));
    }
    const imageio::Spec& s = d.movie->spec();
    std::vector<float> raw(size_t(s.width) * size_t(s.height) * size_t(s.channels));
    std::string error;
    if (!d.movie->readFloat(frame - 1, s.channels, raw.data(), error))
        throw InputError(d.path + ": frame " + std::to_string(frame) + " cannot be decoded (truncated or corrupt video?) " +
                         error);
    d.checkSize(s.width, s.height, frame);
    return d.resampler.resample(raw.data(), s.channels);
}

}  // namespace tornado
