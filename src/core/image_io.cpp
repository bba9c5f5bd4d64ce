#include "tornado/core/image_io.h"

#include <sys/resource.h>

#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/image_module.h"

namespace tornado {

namespace {

/// Why a write of `path` came out short: the file-size limit, a full disk, or unknown.
std::string shortWriteReason(const std::string& path) {
    std::error_code ec;
    const uintmax_t size = std::filesystem::file_size(path, ec);
    rlimit limit{};
    if (!ec && getrlimit(RLIMIT_FSIZE, &limit) == 0 && limit.rlim_cur != RLIM_INFINITY && size >= limit.rlim_cur)
        return std::string(std::strerror(EFBIG)) + " (the file-size limit is " + std::to_string(limit.rlim_cur) + " bytes)";
    const std::filesystem::space_info space = std::filesystem::space(std::filesystem::path(path).parent_path(), ec);
    if (!ec && space.available == 0) return std::strerror(ENOSPC);
    return "the file is incomplete (disk full?)";
}

/// True when `path` ends with a PNG's IEND chunk. OpenImageIO's PNG writer does not report
/// errors of its buffered writes (a full disk, a file-size limit): the file is just short.
bool pngIsComplete(const std::string& path) {
    static const unsigned char kIend[12] = {0, 0, 0, 0, 'I', 'E', 'N', 'D', 0xAE, 0x42, 0x60, 0x82};
    std::ifstream in(path, std::ios::binary | std::ios::ate);
    if (!in || in.tellg() < std::streamoff(sizeof kIend)) return false;
    in.seekg(-std::streamoff(sizeof kIend), std::ios::end);
    unsigned char tail[sizeof kIend];
    in.read(reinterpret_cast<char*>(tail), sizeof tail);
    return in && std::memcmp(tail, kIend, sizeof kIend) == 0;
}

void write8(const std::string& path, const void* pixels, bool isFloat, int w, int h, int channels, int pngLevel,
            int pngFilter) {
    AtomicFile file(path);
    std::string error;
    if (!imageio::module().write8(file.tempPath(), file.tempPath(), pixels, isFloat, w, h, channels, pngLevel, pngFilter,
                                  error))
        throw OutputError("cannot write " + path + ": " + error);
    std::string ext = std::filesystem::path(path).extension().string();
    for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
    if (ext == ".png" && !pngIsComplete(file.tempPath()))
        throw OutputError("writing " + path + " failed: " + shortWriteReason(file.tempPath()));
    file.commit();
}

std::unique_ptr<imageio::Reader> openImage(const std::string& path) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) throw InputError(path + ": no such file");
    std::string error;
    auto in = imageio::module().open(path, error);
    if (!in) throw InputError(path + ": not a readable image (" + error + ")");
    return in;
}

}  // namespace

ImageF readImageRGB(const std::string& path) {
    auto in = openImage(path);
    const imageio::Spec& spec = in->spec();
    const int w = spec.width, h = spec.height, nc = spec.channels;
    std::vector<float> raw(size_t(w) * size_t(h) * size_t(nc));
    std::string error;
    if (!in->readFloat(0, nc, raw.data(), error)) throw InputError(path + ": cannot decode image (" + error + ")");
    ImageF img(w, h, 3);
    for (size_t i = 0; i < size_t(w) * size_t(h); ++i)
        for (int c = 0; c < 3; ++c) img.data()[i * 3 + size_t(c)] = raw[i * size_t(nc) + size_t(nc >= 3 ? c : 0)];
    return img;
}

Mask readMask(const std::string& path) {
    auto in = openImage(path);
    const imageio::Spec& spec = in->spec();
    const int w = spec.width, h = spec.height;
    std::vector<uint8_t> raw(size_t(w) * size_t(h));
    std::string error;
    if (!in->readByte(raw.data(), error)) throw InputError(path + ": cannot decode mask (" + error + ")");
    Mask m(w, h, 1);
    for (size_t i = 0; i < raw.size(); ++i) m.data()[i] = raw[i] > 127 ? 255 : 0;
    return m;
}

void writeImage8(const std::string& path, const ImageF& img, int pngLevel) {
    write8(path, img.data().data(), true, img.width(), img.height(), img.channels(), pngLevel, -1);
}

void writeMask(const std::string& path, const Mask& mask, int pngLevel) {
    // Row filters only cost time on two-level images: with a fast level, none (libpng's
    // PNG_FILTER_NONE; the files come out no larger).
    write8(path, mask.data().data(), false, mask.width(), mask.height(), 1, pngLevel, pngLevel >= 0 ? 8 : -1);
}

}  // namespace tornado
