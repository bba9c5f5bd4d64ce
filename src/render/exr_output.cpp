#include "tornado/render/exr_output.h"

#include <OpenImageIO/imageio.h>

#include <Imath/half.h>

#include <cmath>
#include <cstring>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/image_io.h"

namespace tornado::render {
namespace {

using OIIO::TypeDesc;

/// A channel's source layer, component and on-disk type.
struct ChannelSrc {
    const char* name;
    const std::vector<float>* layer;
    int channels, component;
    bool isFloat;
};

std::vector<ChannelSrc> channelList(const Framebuffer& fb, const AovOptions& aovs) {
    std::vector<ChannelSrc> ch = {{"R", &fb.beauty, 4, 0, false}, {"G", &fb.beauty, 4, 1, false},
                                  {"B", &fb.beauty, 4, 2, false}, {"A", &fb.beauty, 4, 3, false}};
    if (aovs.depth) ch.push_back({"Z", &fb.depth, 1, 0, true});
    if (aovs.layers) {
        const char* vol[4] = {"volume.R", "volume.G", "volume.B", "volume.A"};
        for (int c = 0; c < 4; ++c) ch.push_back({vol[c], &fb.volume, 4, c, false});
        const char* gr[3] = {"ground.R", "ground.G", "ground.B"};
        const char* de[3] = {"debris.R", "debris.G", "debris.B"};
        for (int c = 0; c < 3; ++c) ch.push_back({gr[c], &fb.ground, 3, c, false});
        for (int c = 0; c < 3; ++c) ch.push_back({de[c], &fb.debris, 3, c, false});
    }
    return ch;
}

void setMetadata(OIIO::ImageSpec& spec, const Camera& camera, const FrameMetadata& meta,
                 const std::string& compression) {
    const Mat44 w2c = camera.worldToCamera(), w2n = camera.worldToNDC();
    float a[16], b[16];
    for (int i = 0; i < 16; ++i) {
        a[i] = w2c[size_t(i / 4)][size_t(i % 4)];
        b[i] = w2n[size_t(i / 4)][size_t(i % 4)];
    }
    spec.attribute("worldtocamera", TypeDesc::TypeMatrix44, a);
    spec.attribute("worldtoNDC", TypeDesc::TypeMatrix44, b);
    spec.attribute("compression", compression);
    spec.attribute("Software", std::string("tornadovdb ") + TORNADO_VERSION);
    spec.attribute("tornado:frame", meta.frame);
    spec.attribute("tornado:samples", meta.samples);
    spec.attribute("tornado:seed", std::to_string(meta.seed));
    spec.attribute("tornado:renderSeconds", float(meta.renderSeconds));
    spec.attribute("tornado:sourceCache", meta.sourceCache);
    spec.attribute("tornado:grid", meta.gridName);
    spec.attribute("tornado:volumeMode", meta.mode);
}

}  // namespace

void writeFrameExr(const std::string& path, const Framebuffer& fb, const Camera& camera,
                   const FrameMetadata& meta, const AovOptions& aovs) {
    const std::vector<ChannelSrc> ch = channelList(fb, aovs);
    OIIO::ImageSpec spec(fb.width, fb.height, int(ch.size()), TypeDesc::HALF);
    spec.channelnames.clear();
    spec.channelformats.clear();
    size_t pixelBytes = 0;
    for (const ChannelSrc& c : ch) {
        spec.channelnames.push_back(c.name);
        spec.channelformats.push_back(c.isFloat ? TypeDesc::FLOAT : TypeDesc::HALF);
        pixelBytes += c.isFloat ? 4 : 2;
    }
    spec.alpha_channel = 3;
    spec.z_channel = aovs.depth ? 4 : -1;
    setMetadata(spec, camera, meta, aovs.compression);
    // OIIO needs a tightly packed buffer when channels have different formats.
    std::vector<unsigned char> buf(pixelBytes * size_t(fb.width) * size_t(fb.height));
    unsigned char* o = buf.data();
    for (size_t p = 0; p < size_t(fb.width) * size_t(fb.height); ++p)
        for (const ChannelSrc& c : ch) {
            const float v = (*c.layer)[p * size_t(c.channels) + size_t(c.component)];
            if (c.isFloat) {
                std::memcpy(o, &v, 4);
                o += 4;
            } else {
                const half h(v);
                std::memcpy(o, &h, 2);
                o += 2;
            }
        }
    AtomicFile file(path);
    auto out = OIIO::ImageOutput::create(path);
    if (!out || !out->open(file.tempPath(), spec) || !out->write_image(TypeDesc::UNKNOWN, buf.data()) ||
        !out->close())
        throw OutputError("cannot write EXR '" + path + "': " + (out ? out->geterror() : OIIO::geterror()));
    file.commit();
}

void writeFramePng(const std::string& path, const Framebuffer& fb) {
    ImageF img(fb.width, fb.height, 3);
    for (int y = 0; y < fb.height; ++y)
        for (int x = 0; x < fb.width; ++x)
            for (int c = 0; c < 3; ++c) {
                const float v = std::fmin(1.f, std::fmax(0.f, fb.beauty[(size_t(y) * fb.width + x) * 4 + c]));
                img.at(x, y, c) = v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.f / 2.4f) - 0.055f;
            }
    writeImage8(path, img);
}

}  // namespace tornado::render
