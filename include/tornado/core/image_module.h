#pragma once
/// \file image_module.h
/// OpenImageIO behind a module loaded on first use. OpenImageIO links ~260 shared libraries
/// (ffmpeg, codecs, OpenCV, GDAL, DICOM...); binding them costs every process ~0.2 s before
/// main(), which the renderer and the cache, which never read footage, should not pay. So all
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

inline constexpr int kAbi = 1;

/// What a reader reports about an opened file.
struct Spec {
    int width = 0, height = 0, channels = 0;
    int subimages = 0;                          ///< frames of a movie; 0 = the format does not say
    double fps = 0;                             ///< FramesPerSecond, 0 when absent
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

/// The module's entry points.
struct Module {
    int abi = 0;
    /// Opens `path`; null with `error` set when it cannot be read.
    std::unique_ptr<Reader> (*open)(const std::string& path, std::string& error) = nullptr;
    /// Writes an 8-bit image (format from the extension of `formatPath`) to `path` from floats in
    /// [0, 1] (`isFloat`) or bytes.
    bool (*write8)(const std::string& path, const std::string& formatPath, const void* pixels, bool isFloat,
                   int width, int height, int channels, std::string& error) = nullptr;
};

/// The loaded module (loaded once, thread-safe). Throws InternalError (a broken installation) naming the files looked for
/// when it cannot be found or loaded.
const Module& module();

}  // namespace tornado::imageio
