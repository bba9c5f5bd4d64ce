#include "tornado/footage/footage.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>

#include "tornado/core/error.h"
#include "tornado/core/image_module.h"
#include "tornado/core/frame_range.h"
#include "tornado/core/log.h"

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

struct Footage::Impl {
    std::string path;
    bool sequence = false;
    std::unique_ptr<imageio::Reader> movie;  // open movie (or single image)
    int first = 1, last = 0;
    std::vector<int> frames;
    double fps = 24;
    int srcW = 0, srcH = 0, w = 0, h = 0;

    // OpenImageIO's ffmpeg reader mishandles the end of the stream: it does not drain the
    // decoder (the last frames, as many as the codec delays, come back as copies of an earlier
    // one), and on short clips reading into the end can corrupt the heap inside libavcodec.
    // So the last kTailFrames frames are never asked of it: the ffmpeg tool decodes them once.
    bool tailDecoded = false;
    bool tailToolRan = false;    // the ffmpeg tool started and decoded something
    std::map<int, ImageF> tail;  // frame -> working-size RGB
    static constexpr int kTailFrames = 8;

    void openSequence();
    void openMovie();
    void decodeTailWithFfmpeg();
    ImageF resizeToWorking(std::vector<float>& raw, int srcW, int srcH, int nc, int frame) const;
};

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

/// Exact area-average (box) resampling along one axis: output sample i covers source interval
/// [i*scale, (i+1)*scale). Weights are the overlap lengths, so a downscale keeps the mean.
std::vector<std::pair<int, float>> boxWeights(int src, int dst, std::vector<int>& start) {
    const double scale = double(src) / dst;
    std::vector<std::pair<int, float>> w;
    start.assign(size_t(dst) + 1, 0);
    for (int i = 0; i < dst; ++i) {
        start[size_t(i)] = int(w.size());
        const double a = i * scale, b = (i + 1) * scale;
        for (int k = int(std::floor(a)); k < int(std::ceil(b)) && k < src; ++k) {
            const double overlap = std::min(b, k + 1.0) - std::max(a, double(k));
            if (overlap > 0) w.emplace_back(k, float(overlap / scale));
        }
    }
    start[size_t(dst)] = int(w.size());
    return w;
}

}  // namespace

ImageF Footage::Impl::resizeToWorking(std::vector<float>& raw, int sw, int sh, int nc, int frame) const {
    if (sw != srcW || sh != srcH)
        throw InputError(path + ": frame " + std::to_string(frame) + " is " + std::to_string(sw) + "x" +
                         std::to_string(sh) + ", expected " + std::to_string(srcW) + "x" + std::to_string(srcH) +
                         " like the first frame");
    // Separable box filter: rows first into a w x sh buffer, then columns. Each output value is a
    // fixed-order sum, so the result does not depend on the thread count.
    std::vector<int> xs, ys;
    const auto wx = boxWeights(sw, w, xs);
    const auto wy = boxWeights(sh, h, ys);
    std::vector<float> tmp(size_t(w) * size_t(sh) * 3);
    tbb::parallel_for(0, sh, [&](int y) {
        const float* src = raw.data() + size_t(y) * size_t(sw) * size_t(nc);
        float* dst = tmp.data() + size_t(y) * size_t(w) * 3;
        for (int x = 0; x < w; ++x)
            for (int c = 0; c < 3; ++c) {
                const int sc = nc >= 3 ? c : 0;
                float acc = 0;
                for (int k = xs[size_t(x)]; k < xs[size_t(x) + 1]; ++k)
                    acc += wx[size_t(k)].second * src[size_t(wx[size_t(k)].first) * size_t(nc) + size_t(sc)];
                dst[size_t(x) * 3 + size_t(c)] = acc;
            }
    });
    ImageF out(w, h, 3);
    tbb::parallel_for(0, h, [&](int y) {
        float* dst = out.row(y);
        for (int x = 0; x < w * 3; ++x) {
            float acc = 0;
            for (int k = ys[size_t(y)]; k < ys[size_t(y) + 1]; ++k)
                acc += wy[size_t(k)].second * tmp[size_t(wy[size_t(k)].first) * size_t(w) * 3 + size_t(x)];
            dst[x] = acc;
        }
    });
    return out;
}

void Footage::Impl::decodeTailWithFfmpeg() {
    tailDecoded = true;
    const int first0 = std::max(0, last - kTailFrames);  // 0-based index of the first tail frame
    char cmd[4096];
    std::snprintf(cmd, sizeof cmd,
                  "ffmpeg -nostdin -loglevel error -i '%s' -vf \"select=gte(n\\,%d)\" -vsync passthrough "
                  "-f rawvideo -pix_fmt rgb48le - 2>/dev/null",
                  path.c_str(), first0);
    FILE* pipe = popen(cmd, "r");
    if (!pipe) {
        logWarn(path + ": the ffmpeg tool could not be started to decode the last frames; "
                       "reading them through OpenImageIO (they may repeat)");
        return;
    }
    const size_t n = size_t(srcW) * size_t(srcH) * 3;
    std::vector<uint16_t> buf(n);
    std::vector<float> rgb(n);
    for (int f = first0 + 1; f <= last; ++f) {
        if (std::fread(buf.data(), sizeof(uint16_t), n, pipe) != n) break;
        for (size_t i = 0; i < n; ++i) rgb[i] = float(buf[i]) / 65535.f;
        tail[f] = resizeToWorking(rgb, srcW, srcH, 3, f);
    }
    pclose(pipe);
    tailToolRan = !tail.empty();
    if (tail.empty())
        logWarn(path + ": the ffmpeg tool could not decode the last frames; reading them through "
                       "OpenImageIO (they may repeat); install ffmpeg (tools/install_deps.sh)");
    else
        logDebug(path + ": decoded frames " + std::to_string(first0 + 1) + "-" + std::to_string(last) +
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
    logDebug(path + ": " + std::to_string(impl_->srcW) + "x" + std::to_string(impl_->srcH) + ", frames " +
             std::to_string(impl_->first) + "-" + std::to_string(impl_->last) + ", " + std::to_string(impl_->fps) + " fps");
}

Footage::~Footage() = default;
Footage::Footage(Footage&&) noexcept = default;
Footage& Footage::operator=(Footage&&) noexcept = default;

const std::string& Footage::path() const { return impl_->path; }
const std::vector<int>& Footage::frameNumbers() const { return impl_->frames; }
int Footage::sourceFirstFrame() const { return impl_->first; }
int Footage::sourceLastFrame() const { return impl_->last; }
double Footage::fps() const { return impl_->fps; }
int Footage::sourceWidth() const { return impl_->srcW; }
int Footage::sourceHeight() const { return impl_->srcH; }
int Footage::width() const { return impl_->w; }
int Footage::height() const { return impl_->h; }
bool Footage::isSequence() const { return impl_->sequence; }

ImageF Footage::read(int frame) {
    Impl& d = *impl_;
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
        return d.resizeToWorking(raw, s.width, s.height, s.channels, frame);
    }
    if (frame > d.last - Impl::kTailFrames) {
        if (!d.tailDecoded) d.decodeTailWithFfmpeg();
        const auto it = d.tail.find(frame);
        if (it != d.tail.end()) return it->second;
        if (d.tailToolRan)
            throw InputError(d.path + ": frame " + std::to_string(frame) +
                             " cannot be decoded (truncated or corrupt video?)");
    }
    const imageio::Spec& s = d.movie->spec();
    std::vector<float> raw(size_t(s.width) * size_t(s.height) * size_t(s.channels));
    std::string error;
    if (!d.movie->readFloat(frame - 1, s.channels, raw.data(), error))
        throw InputError(d.path + ": frame " + std::to_string(frame) + " cannot be decoded (truncated or corrupt video?) " +
                         error);
    return d.resizeToWorking(raw, s.width, s.height, s.channels, frame);
}

}  // namespace tornado
