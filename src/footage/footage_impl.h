#pragma once
// Internals shared by footage.cpp (opening, random access) and frame_stream.cpp (decoding a
// clip once, in order): the clip's state and the exact box resampler.

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "tornado/core/image.h"
#include "tornado/core/image_module.h"
#include "tornado/footage/footage.h"

namespace tornado {

/// Exact area-average (box) downscale from srcW x srcH to w x h, RGB. Separable: rows, then
/// columns; every output value is a fixed-order sum of weight * source value, so the result is
/// the same whatever the thread count and whatever the source's sample type, given the same
/// float samples: 8- and 16-bit v become v * (1/255) and v * (1/65535) as OpenImageIO converts
/// them, or v / 65535 as the tail decoder always converted the ffmpeg tool's 16-bit samples.
class BoxResampler {
public:
    /// Taps of one output sample: weights of the source samples first, first + 1, ...
    struct Taps {
        int first = 0;
        std::vector<float> weights;
    };
    BoxResampler() = default;
    BoxResampler(int srcW, int srcH, int w, int h);
    /// Float samples, `channels` per pixel (the first three used; one channel is grey).
    ImageF resample(const float* src, int channels) const;
    /// 8-bit RGB, rows packed, as OpenImageIO converts it.
    ImageF resample(const uint8_t* rgb) const;
    /// 16-bit RGB, rows packed: as OpenImageIO converts it, or (`divide`) as v / 65535.
    ImageF resample(const uint16_t* rgb, bool divide) const;

private:
    template <class RowToFloat>
    ImageF run(const RowToFloat& rowToFloat) const;
    void horizontal(const float* src, float* dst) const;
    int srcW_ = 0, srcH_ = 0, w_ = 0, h_ = 0;
    std::vector<Taps> xTaps_, yTaps_;
    int xFactor_ = 0;  ///< F when the rows shrink by a whole factor F (equal taps), else 0
};

struct Footage::Impl {
    std::string path;
    bool sequence = false;
    std::unique_ptr<imageio::Reader> movie;  // open movie (or single image)
    std::string format;                      // OpenImageIO's reader of the movie ("FFmpeg movie", ...)
    bool sixteenBit = false;                 // the reader delivers 16-bit samples
    int first = 1, last = 0;
    std::vector<int> frames;
    double fps = 24;
    int srcW = 0, srcH = 0, w = 0, h = 0;
    BoxResampler resampler;

    // OpenImageIO's ffmpeg reader mishandles the end of the stream: it does not drain the
    // decoder (the last frames, as many as the codec delays, come back as copies of an earlier
    // one), and on short clips reading into the end can corrupt the heap inside libavcodec.
    // So the last kTailFrames frames are never asked of it: the ffmpeg tool decodes them, once,
    // seeking to just before the end, to 16-bit RGB (its own conversion: tailCommand). A
    // FrameStream converts those frames the same way (MovieDecoder::Conversion::Tool), so the
    // two always agree.
    bool tailDecoded = false;
    bool tailToolRan = false;    // the ffmpeg tool started and decoded something, or failed
    std::string tailError;       // why the ffmpeg tool failed
    std::map<int, ImageF> tail;  // frame -> working-size RGB
    static constexpr int kTailFrames = 8;

    int streams = 0, reads = 0;  // Footage::decodeCounts (the caller's thread: stream() and read())

    /// Footage::read without counting it (a FrameStream's reads).
    ImageF readFrame(int frame);
    void openSequence();
    void openMovie();
    void decodeTailWithFfmpeg();
    void checkSize(int srcW, int srcH, int frame) const;

    /// True when the movie is read by OpenImageIO's ffmpeg reader, whose pixels
    /// imageio::MovieDecoder reproduces.
    bool ffmpegMovie() const { return !sequence && format == "FFmpeg movie"; }
    /// True for the frames decoded by the ffmpeg tool (the tail) rather than OpenImageIO.
    bool isTailFrame(int frame) const { return ffmpegMovie() && frame > last - kTailFrames; }
    /// The ffmpeg tool's command decoding the last `seconds` of the first video stream to raw
    /// 16-bit RGB at the source size (rgb48le, the tool's own conversion).
    std::vector<std::string> tailCommand(double seconds) const;
    /// Bytes of one raw RGB frame at the source size: as OpenImageIO's reader gives it (8 or 16
    /// bits per sample), or as the tail's (16 bits).
    size_t rawFrameBytes(bool tailFrame) const {
        return size_t(srcW) * size_t(srcH) * 3 * (sixteenBit || tailFrame ? 2 : 1);
    }
    /// A raw RGB frame at the source size (rawFrameBytes(tailFrame) bytes) at the working size.
    ImageF resampleRaw(const uint8_t* raw, bool tailFrame) const;
};

}  // namespace tornado
