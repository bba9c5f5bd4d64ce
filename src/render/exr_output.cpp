#include "tornado/render/exr_output.h"

#include <OpenEXR/ImfChannelList.h>

#include <algorithm>

#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfIntAttribute.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfMatrixAttribute.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStandardAttributes.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <Imath/half.h>
#include <tbb/blocked_range.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>

#if defined(__x86_64__)
#include <immintrin.h>
#endif
#include <cmath>
#include <ctime>
#include <exception>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/image_io.h"
#include "tornado/core/large_buffer.h"

namespace tornado::render {
namespace {

/// A channel's source layer, component and on-disk type.
struct ChannelSrc {
    const char* name;
    const Framebuffer::Layer* layer;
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

/// dst[p] = half(src[p * stride]) for p in [begin, end): F16C's conversion (8 at a time, round
/// to nearest even, as Imath's half(float)) where the CPU has it.
#if defined(__x86_64__)
__attribute__((target("avx,f16c"))) void toHalfF16c(const float* src, size_t stride, half* dst, size_t begin,
                                                     size_t end) {
    size_t p = begin;
    for (; p + 8 <= end; p += 8) {
        const float* s = src + p * stride;
        const __m256 v = _mm256_set_ps(s[7 * stride], s[6 * stride], s[5 * stride], s[4 * stride], s[3 * stride],
                                       s[2 * stride], s[stride], s[0]);
        _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + p), _mm256_cvtps_ph(v, _MM_FROUND_TO_NEAREST_INT));
    }
    for (; p < end; ++p) dst[p] = half(src[p * stride]);
}
#endif

void toHalf(const float* src, size_t stride, half* dst, size_t begin, size_t end) {
#if defined(__x86_64__)
    static const bool f16c = __builtin_cpu_supports("f16c") && __builtin_cpu_supports("avx");
    if (f16c) return toHalfF16c(src, stride, dst, begin, end);
#endif
    for (size_t p = begin; p < end; ++p) dst[p] = half(src[p * stride]);
}

Imath::M44f toM44f(const Mat44& m) {
    Imath::M44f r;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) r[i][j] = float(m[size_t(i)][size_t(j)]);
    return r;
}

Imf::Compression exrCompression(const std::string& name) {
    static const std::pair<const char*, Imf::Compression> kNames[] = {
        {"none", Imf::NO_COMPRESSION}, {"rle", Imf::RLE_COMPRESSION},   {"zips", Imf::ZIPS_COMPRESSION},
        {"zip", Imf::ZIP_COMPRESSION},  {"piz", Imf::PIZ_COMPRESSION},   {"pxr24", Imf::PXR24_COMPRESSION},
        {"b44", Imf::B44_COMPRESSION},  {"b44a", Imf::B44A_COMPRESSION}, {"dwaa", Imf::DWAA_COMPRESSION},
        {"dwab", Imf::DWAB_COMPRESSION}};
    for (const auto& [n, c] : kNames)
        if (name == n) return c;
    throw UsageError("EXR compression '" + name + "' is not one of: none, rle, zips, zip, piz, pxr24, b44, b44a, dwaa, dwab");
}

}  // namespace

void writeFrameExr(const std::string& path, const Framebuffer& fb, const Camera& camera,
                   const FrameMetadata& meta, const AovOptions& aovs) {
    // OpenEXR directly (not OpenImageIO): no image module to load, and its zip blocks compress
    // on all cores.
    Imf::Header header(fb.width, fb.height);
    header.compression() = exrCompression(aovs.compression);
    header.zipCompressionLevel() = aovs.zipLevel;
    const std::vector<ChannelSrc> ch = channelList(fb, aovs);
    Imf::FrameBuffer frame;
    const size_t n = size_t(fb.width) * size_t(fb.height);
    std::vector<LargeVector<half>> halves(ch.size());  // filled below: no zeroing pass
    for (size_t i = 0; i < ch.size(); ++i) {
        const ChannelSrc& c = ch[i];
        header.channels().insert(c.name, Imf::Channel(c.isFloat ? Imf::FLOAT : Imf::HALF));
        if (c.isFloat) {  // float slices straight from the layer
            char* base = reinterpret_cast<char*>(const_cast<float*>(c.layer->data() + c.component));
            frame.insert(c.name, Imf::Slice(Imf::FLOAT, base, sizeof(float) * size_t(c.channels),
                                            sizeof(float) * size_t(c.channels) * size_t(fb.width)));
            continue;
        }
        halves[i].resize(n);
        const float* src = c.layer->data() + c.component;
        tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 16384), [&](const tbb::blocked_range<size_t>& r) {
            toHalf(src, size_t(c.channels), halves[i].data(), r.begin(), r.end());
        });
        frame.insert(c.name, Imf::Slice(Imf::HALF, reinterpret_cast<char*>(halves[i].data()), sizeof(half),
                                        sizeof(half) * size_t(fb.width)));
    }
    Imf::addWorldToCamera(header, toM44f(camera.worldToCamera()));
    Imf::addWorldToNDC(header, toM44f(camera.worldToNDC()));
    header.insert("Software", Imf::StringAttribute(std::string("tornadovdb ") + TORNADO_VERSION));
    char date[32];
    const std::time_t now = std::time(nullptr);
    std::tm tm{};
    localtime_r(&now, &tm);
    std::strftime(date, sizeof date, "%Y:%m:%d %H:%M:%S", &tm);
    Imf::addCapDate(header, date);
    header.insert("tornado:frame", Imf::IntAttribute(meta.frame));
    header.insert("tornado:samples", Imf::IntAttribute(meta.samples));
    // An int like tornado:samples (it was a string); the options refuse seeds beyond int32.
    header.insert("tornado:seed", Imf::IntAttribute(int(std::min<uint64_t>(meta.seed, 2147483647ULL))));
    header.insert("tornado:renderSeconds", Imf::FloatAttribute(float(meta.renderSeconds)));
    header.insert("tornado:sourceCache", Imf::StringAttribute(meta.sourceCache));
    header.insert("tornado:grid", Imf::StringAttribute(meta.gridName));
    header.insert("tornado:volumeMode", Imf::StringAttribute(meta.mode));
    if (!meta.sampler.empty()) header.insert("tornado:sampler", Imf::StringAttribute(meta.sampler));
    AtomicFile file(path);
    try {
        Imf::OutputFile out(file.tempPath().c_str(), header, tbb::info::default_concurrency());
        out.setFrameBuffer(frame);
        out.writePixels(fb.height);
    } catch (const std::exception& e) {
        throw OutputError("cannot write EXR '" + path + "': " + e.what());
    }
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
