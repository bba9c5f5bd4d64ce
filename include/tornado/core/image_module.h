#pragma once
/// \file image_module.h
/// OpenImageIO behind a module loaded on first use. OpenImageIO links ~260 shared libraries
/// (ffmpeg, codecs, OpenCV, GDAL, DICOM...); binding them is a start-up cost paid before main(),
/// which the renderer and the cache, which never read footage, should not pay. So all
/// OpenImageIO calls live in `libtornadovdb_oiio.so` (src/oiio/oiio_module.cpp), and this
/// interface loads it with dlopen the first time an image is read or written.
///
/// The module is found, in order: $TORNADO_MODULE_DIR, the running executable's folder, the
/// build tree it was built in, the install prefix's lib/tornadovdb. Both sides are built by the
/// same project with the same compiler, so the interface is plain C++ (checked by kAbi).

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace tornado::imageio {

inline constexpr int kAbi = 2;

/// What a reader reports about an opened file.
struct Spec {
    int width = 0, height = 0, channels = 0;
    int subimages = 0;                          ///< frames of a movie; 0 = the format does not say
    double fps = 0;                             ///< FramesPerSecond, 0 when absent
    std::string format;                         ///< the reader's format name ("FFmpeg movie", "png", ...)
    int bitsPerSample = 8;                      ///< bits of the pixel data as read (8, 16, 32)
    std::vector<std::string> channelNames;
    std::map<std::string, std::string> strings;  ///< string attributes
    std::map<std::string, float> floats;         ///< float and int attributes
    std::map<std::string, std::vector<float>> matrices;  ///< 4x4 float matrices (16 values)
};

/// An open image or movie. Errors come back as false plus a message; the caller throws.
class Reader {
public:
    virtual ~Reader() = default;
    virtual const Spec& spec() const = 0;
    /// True when subimage `index` exists (used to count the frames of formats that do not say).
    virtual bool hasSubimage(int index) = 0;
    /// Reads channels [0, channels) of subimage `index` as floats (8-bit values become [0, 1]).
    virtual bool readFloat(int index, int channels, float* out, std::string& error) = 0;
    /// Reads channel 0 of subimage 0 as 8-bit.
    virtual bool readByte(uint8_t* out, std::string& error) = 0;
};

/// A movie decoded once, in order, by libavcodec (with frame threads) inside the module. Each
/// frame is converted to packed RGB at the movie's size in one of two ways, each reproducing the
/// pixels of a reader the footage used before:
/// - Conversion::Reader as OpenImageIO's ffmpeg reader converts it (the same swscale call: its
///   area converter with swscale's default BT.601 matrix and limited range, to 8 bits per
///   sample, or 16 for 10- and 12-bit sources), so the pixels equal Reader::readFloat's;
/// - Conversion::Tool as the ffmpeg tool converts it to rgb48le (bicubic, the matrix and range
///   the frame is tagged with), the pixels of Footage's tail decoder.
/// Unlike OpenImageIO's reader it drains the decoder at the end: the last frames come out too.
class MovieDecoder {
public:
    enum class Conversion { None, Reader, Tool };
    virtual ~MovieDecoder() = default;
    virtual int width() const = 0;
    virtual int height() const = 0;
    virtual int bytesPerSample() const = 0;  ///< of Conversion::Reader: 1 or 2 (Tool: always 2)
    /// Decodes the next frame and converts it into `rgb` (width * height * 3 samples, rows
    /// packed; Conversion::None: frames not wanted are only decoded). Returns false after the
    /// last frame (error empty) or when the stream cannot be decoded further (error set).
    virtual bool next(void* rgb, Conversion conversion, std::string& error) = 0;
};

/// The module's entry points.
struct Module {
    int abi = 0;
    /// Opens `path`; null with `error` set when it cannot be read.
    std::unique_ptr<Reader> (*open)(const std::string& path, std::string& error) = nullptr;
    /// Writes an 8-bit image (format from the extension of `formatPath`) to `path` from floats in
    /// [0, 1] (`isFloat`) or bytes. `compressionLevel` 0-9 sets PNG's zlib level, `pngFilter`
    /// libpng's row filters (PNG_FILTER_NONE = 8, ...); -1: the writer's defaults.
    bool (*write8)(const std::string& path, const std::string& formatPath, const void* pixels, bool isFloat,
                   int width, int height, int channels, int compressionLevel, int pngFilter,
                   std::string& error) = nullptr;
    /// Opens a movie for MovieDecoder with `threads` decoding threads (0: as many as cores);
    /// null with `error` set when it cannot be decoded.
    std::unique_ptr<MovieDecoder> (*decodeMovie)(const std::string& path, int threads, std::string& error) = nullptr;
};

/// The loaded module (loaded once, thread-safe). Throws InternalError (a broken installation) naming the files looked for
/// when it cannot be found or loaded.
const Module& module();

}  // namespace tornado::imageio
