#include "tornado/render/exr_output.h"

#include <OpenEXR/ImfChannelList.h>

#include <algorithm>

#include <Imath/half.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfIntAttribute.h>
#include <OpenEXR/ImfMatrixAttribute.h>
#include <OpenEXR/openexr.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfStandardAttributes.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <OpenEXR/ImfThreading.h>
#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/info.h>
#include <tbb/parallel_for.h>

#if defined(__x86_64__)
#include <immintrin.h>
#endif
#include <cmath>
#include <ctime>
#include <exception>
#include <filesystem>
#include <mutex>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/image_io.h"
#include "tornado/core/large_buffer.h"

namespace tornado::render {
namespace {

/// A layer written as half channels: its name prefix ("" for the beauty), the layer, its channel
/// count and the names of its channels.
struct HalfLayer {
    const Framebuffer::Layer* layer;
    int channels;
    const char* const* names;
};

std::vector<HalfLayer> halfLayers(const Framebuffer& fb, const AovOptions& aovs) {
    static const char* const kBeauty[] = {"R", "G", "B", "A"};
    static const char* const kVolume[] = {"volume.R", "volume.G", "volume.B", "volume.A"};
    static const char* const kGround[] = {"ground.R", "ground.G", "ground.B"};
    static const char* const kDebris[] = {"debris.R", "debris.G", "debris.B"};
    static const char* const kFunnel[] = {"funnel.A"};  // the main volume's own opacity beside others
    std::vector<HalfLayer> l = {{&fb.beauty, 4, kBeauty}};
    if (aovs.layers) {
        l.push_back({&fb.volume, 4, kVolume});
        l.push_back({&fb.ground, 3, kGround});
        l.push_back({&fb.debris, 3, kDebris});
        if (!fb.mainAlpha.empty()) l.push_back({&fb.mainAlpha, 1, kFunnel});
    }
    return l;
}

/// dst[p] = half(src[p]) for p in [begin, end): F16C's conversion (8 at a time, round to nearest
/// even, as Imath's half(float)) where the CPU has it. Layers are converted whole, channels
/// interleaved as they are (OpenEXR takes strided slices), so the loads are contiguous.
#if defined(__x86_64__)
__attribute__((target("avx,f16c"))) void toHalfF16c(const float* src, half* dst, size_t begin, size_t end) {
    size_t p = begin;
    for (; p + 8 <= end; p += 8)
        _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + p),
                         _mm256_cvtps_ph(_mm256_loadu_ps(src + p), _MM_FROUND_TO_NEAREST_INT));
    for (; p < end; ++p) dst[p] = half(src[p]);
}
#endif

void toHalf(const float* src, half* dst, size_t begin, size_t end) {
#if defined(__x86_64__)
    static const bool f16c = __builtin_cpu_supports("f16c") && __builtin_cpu_supports("avx");
    if (f16c) return toHalfF16c(src, dst, begin, end);
#endif
    for (size_t p = begin; p < end; ++p) dst[p] = half(src[p]);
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

struct ExrWriter::Scratch {
    std::vector<LargeVector<half>> halves;  // one per half layer, kept between frames
};

ExrWriter::ExrWriter() : scratch_(std::make_unique<Scratch>()) {
    // OpenEXR compresses a file's line blocks on its own global thread pool, which has no
    // threads unless asked for (OpenImageIO asks; we use OpenEXR directly): without them the
    // zip compression ran on the writing thread alone. As many as --threads allows.
    static std::once_flag once;
    std::call_once(once, [] {
        const size_t n = tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism);
        if (Imf::globalThreadCount() < int(n)) Imf::setGlobalThreadCount(int(n));
    });
}
ExrWriter::~ExrWriter() = default;

void writeFrameExr(const std::string& path, const Framebuffer& fb, const Camera& camera,
                   const FrameMetadata& meta, const AovOptions& aovs) {
    ExrWriter().write(path, fb, camera, meta, aovs);
}

void ExrWriter::write(const std::string& path, const Framebuffer& fb, const Camera& camera, const FrameMetadata& meta,
                      const AovOptions& aovs) {
    // OpenEXR directly (not OpenImageIO): no image module to load, and its zip blocks compress
    // on all cores.
    Imf::Header header(fb.width, fb.height);
    header.compression() = exrCompression(aovs.compression);
    header.zipCompressionLevel() = aovs.zipLevel;
    Imf::FrameBuffer frame;
    const size_t n = size_t(fb.width) * size_t(fb.height);
    const std::vector<HalfLayer> layers = halfLayers(fb, aovs);
    std::vector<LargeVector<half>>& halves = scratch_->halves;
    if (halves.size() < layers.size()) halves.resize(layers.size());
    for (size_t i = 0; i < layers.size(); ++i) {
        const HalfLayer& l = layers[i];
        const size_t count = n * size_t(l.channels);
        LargeVector<half>& h = halves[i];
        if (h.size() != count) {  // sized once from empty (LargeVector: no zeroing pass)
            h.clear();
            h.shrink_to_fit();
            h.resize(count);
        }
        const float* src = l.layer->data();
        tbb::parallel_for(tbb::blocked_range<size_t>(0, count, 65536),
                          [&](const tbb::blocked_range<size_t>& r) { toHalf(src, h.data(), r.begin(), r.end()); });
        for (int c = 0; c < l.channels; ++c) {
            header.channels().insert(l.names[c], Imf::Channel(Imf::HALF));
            frame.insert(l.names[c],
                         Imf::Slice(Imf::HALF, reinterpret_cast<char*>(h.data() + c), sizeof(half) * size_t(l.channels),
                                    sizeof(half) * size_t(l.channels) * size_t(fb.width)));
        }
    }
    if (aovs.depth) {  // float, straight from the layer
        header.channels().insert("Z", Imf::Channel(Imf::FLOAT));
        frame.insert("Z", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(const_cast<float*>(fb.depth.data())),
                                     sizeof(float), sizeof(float) * size_t(fb.width)));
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
    // An int like tornado:samples, so readers get a number; the options refuse seeds beyond int32.
    header.insert("tornado:seed", Imf::IntAttribute(int(std::min<uint64_t>(meta.seed, 2147483647ULL))));
    header.insert("tornado:renderSeconds", Imf::FloatAttribute(float(meta.renderSeconds)));
    header.insert("tornado:sourceCache", Imf::StringAttribute(meta.sourceCache));
    header.insert("tornado:grid", Imf::StringAttribute(meta.gridName));
    header.insert("tornado:volumeMode", Imf::StringAttribute(meta.mode));
    if (!meta.sampler.empty()) header.insert("tornado:sampler", Imf::StringAttribute(meta.sampler));
    AtomicFile file(path);
    try {
        Imf::OutputFile out(file.tempPath().c_str(), header, Imf::globalThreadCount());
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

std::string exrFileProblem(const std::string& path) {
    // OpenEXR's own completeness test only looks for empty offset-table entries: a file cut
    // short keeps its table. Every scanline chunk's header is read and must end inside the file.
    std::error_code ec;
    const uint64_t size = std::filesystem::file_size(path, ec);
    exr_context_initializer_t init = EXR_DEFAULT_CONTEXT_INITIALIZER;
    init.error_handler_fn = [](exr_const_context_t, exr_result_t, const char*) {};  // reported below
    exr_context_t ctxt = nullptr;
    exr_result_t rv = exr_start_read(&ctxt, path.c_str(), &init);
    std::string problem;
    int parts = 0;
    if (rv != EXR_ERR_SUCCESS || exr_get_count(ctxt, &parts) != EXR_ERR_SUCCESS)
        problem = path + ": cannot be read as an EXR: " + exr_get_default_error_message(rv);
    for (int part = 0; part < parts && problem.empty(); ++part) {
        exr_storage_t storage = EXR_STORAGE_LAST_TYPE;
        int32_t lines = 0;
        exr_attr_box2i_t window{};
        if (exr_get_storage(ctxt, part, &storage) != EXR_ERR_SUCCESS || storage != EXR_STORAGE_SCANLINE ||
            exr_get_scanlines_per_chunk(ctxt, part, &lines) != EXR_ERR_SUCCESS || lines <= 0 ||
            exr_get_data_window(ctxt, part, &window) != EXR_ERR_SUCCESS)
            continue;  // tiled and deep parts: the header was read, that is all we check
        for (int y = window.min.y; y <= window.max.y && problem.empty(); y += lines) {
            exr_chunk_info_t chunk{};
            if (exr_read_scanline_chunk_info(ctxt, part, y, &chunk) != EXR_ERR_SUCCESS ||
                chunk.data_offset + chunk.packed_size > size)
                problem = path + ": chunks of its pixels are missing (the file was cut short)";
        }
    }
    if (ctxt) exr_finish(&ctxt);
    return problem;
}

void writePlateExr(const std::string& path, const ImageF& img, int frame) {
    const int W = img.width(), H = img.height(), C = img.channels();
    std::vector<half> px(size_t(W) * size_t(H) * 3);
    if (C == 3) {
        for (size_t i = 0; i < px.size(); ++i) px[i] = half(img.data()[i]);
    } else {
        for (size_t i = 0; i < size_t(W) * size_t(H); ++i)
            for (size_t c = 0; c < 3; ++c) px[i * 3 + c] = half(img.data()[i * size_t(C) + std::min<size_t>(c, size_t(C) - 1)]);
    }
    Imf::Header header(W, H);
    // Uncompressed: a plate is written for every frame the run makes, and a noisy plate
    // compresses little (PIZ took most of the plate's time for half its size); a frame's plate
    // is small beside its VDBs.
    header.compression() = Imf::NO_COMPRESSION;
    Imf::FrameBuffer fb;
    const char* names[3] = {"R", "G", "B"};
    for (int c = 0; c < 3; ++c) {
        header.channels().insert(names[c], Imf::Channel(Imf::HALF));
        fb.insert(names[c], Imf::Slice(Imf::HALF, reinterpret_cast<char*>(px.data() + c), sizeof(half) * 3,
                                       sizeof(half) * 3 * size_t(W)));
    }
    header.insert("Software", Imf::StringAttribute(std::string("tornadovdb ") + TORNADO_VERSION));
    header.insert("tornado:frame", Imf::IntAttribute(frame));
    AtomicFile file(path);
    try {
        Imf::OutputFile out(file.tempPath().c_str(), header, Imf::globalThreadCount());
        out.setFrameBuffer(fb);
        out.writePixels(H);
    } catch (const std::exception& e) {
        throw OutputError("cannot write EXR '" + path + "': " + e.what());
    }
    file.commit();
}

ImageF readPlateExr(const std::string& path) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) throw InputError(path + ": no such file");
    try {
        Imf::InputFile in(path.c_str(), Imf::globalThreadCount());
        const Imath::Box2i dw = in.header().dataWindow();
        const int W = dw.max.x - dw.min.x + 1, H = dw.max.y - dw.min.y + 1;
        ImageF img(W, H, 3);
        Imf::FrameBuffer fb;
        const char* names[3] = {"R", "G", "B"};
        char* base = reinterpret_cast<char*>(img.data().data()) -
                     (size_t(dw.min.y) * size_t(W) + size_t(dw.min.x)) * 3 * sizeof(float);
        for (int c = 0; c < 3; ++c)
            fb.insert(names[c], Imf::Slice(Imf::FLOAT, base + size_t(c) * sizeof(float), sizeof(float) * 3,
                                           sizeof(float) * 3 * size_t(W), 1, 1, 0.0));
        in.setFrameBuffer(fb);
        in.readPixels(dw.min.y, dw.max.y);
        return img;
    } catch (const std::exception& e) {
        throw InputError(path + ": cannot be read as an EXR plate: " + e.what());
    }
}

}  // namespace tornado::render
