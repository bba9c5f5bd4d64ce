#include "tornado/core/image_io.h"

#include <filesystem>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/image_module.h"

namespace tornado {

namespace {

void write8(const std::string& path, const void* pixels, bool isFloat, int w, int h, int channels) {
    AtomicFile file(path);
    std::string error;
    if (!imageio::module().write8(file.tempPath(), file.tempPath(), pixels, isFloat, w, h, channels, error))
        throw OutputError("cannot write " + path + ": " + error);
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

void writeImage8(const std::string& path, const ImageF& img) {
    write8(path, img.data().data(), true, img.width(), img.height(), img.channels());
}

void writeMask(const std::string& path, const Mask& mask) {
    write8(path, mask.data().data(), false, mask.width(), mask.height(), 1);
}

}  // namespace tornado
