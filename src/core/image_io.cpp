#include "tornado/core/image_io.h"

#include <OpenImageIO/imageio.h>

#include <filesystem>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"

namespace tornado {

namespace {

template <class T>
void writeWithOIIO(const std::string& path, const T* pixels, int w, int h, int channels,
                   OIIO::TypeDesc srcType) {
    AtomicFile file(path);
    auto out = OIIO::ImageOutput::create(file.tempPath());
    if (!out) throw OutputError("cannot write " + path + ": no image writer for this extension");
    OIIO::ImageSpec spec(w, h, channels, OIIO::TypeDesc::UINT8);
    if (!out->open(file.tempPath(), spec))
        throw OutputError("cannot write " + path + ": " + out->geterror());
    if (!out->write_image(srcType, pixels)) {
        const std::string err = out->geterror();
        out->close();
        throw OutputError("writing " + path + " failed: " + err);
    }
    if (!out->close()) throw OutputError("writing " + path + " failed: " + out->geterror());
    file.commit();
}

std::unique_ptr<OIIO::ImageInput> openImage(const std::string& path) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) throw InputError(path + ": no such file");
    auto in = OIIO::ImageInput::open(path);
    if (!in) throw InputError(path + ": not a readable image (" + OIIO::geterror() + ")");
    return in;
}

}  // namespace

ImageF readImageRGB(const std::string& path) {
    auto in = openImage(path);
    const OIIO::ImageSpec& spec = in->spec();
    const int w = spec.width, h = spec.height, nc = spec.nchannels;
    std::vector<float> raw(size_t(w) * size_t(h) * size_t(nc));
    if (!in->read_image(0, 0, 0, nc, OIIO::TypeDesc::FLOAT, raw.data()))
        throw InputError(path + ": cannot decode image (" + in->geterror() + ")");
    ImageF img(w, h, 3);
    for (size_t i = 0; i < size_t(w) * size_t(h); ++i)
        for (int c = 0; c < 3; ++c) img.data()[i * 3 + size_t(c)] = raw[i * size_t(nc) + size_t(nc >= 3 ? c : 0)];
    return img;
}

Mask readMask(const std::string& path) {
    auto in = openImage(path);
    const OIIO::ImageSpec& spec = in->spec();
    const int w = spec.width, h = spec.height;
    std::vector<uint8_t> raw(size_t(w) * size_t(h));
    if (!in->read_image(0, 0, 0, 1, OIIO::TypeDesc::UINT8, raw.data()))
        throw InputError(path + ": cannot decode mask (" + in->geterror() + ")");
    Mask m(w, h, 1);
    for (size_t i = 0; i < raw.size(); ++i) m.data()[i] = raw[i] > 127 ? 255 : 0;
    return m;
}

void writeImage8(const std::string& path, const ImageF& img) {
    writeWithOIIO(path, img.data().data(), img.width(), img.height(), img.channels(),
                  OIIO::TypeDesc::FLOAT);
}

void writeMask(const std::string& path, const Mask& mask) {
    writeWithOIIO(path, mask.data().data(), mask.width(), mask.height(), 1, OIIO::TypeDesc::UINT8);
}

}  // namespace tornado
