#pragma once
/// \file movie_writer.h
/// H.264 movies written straight from memory: 8-bit sRGB frames are piped to the ffmpeg tool,
/// which encodes into a hidden temporary beside the movie (AtomicFile's name); the movie appears
/// under its name only when ffmpeg has finished it. A missing ffmpeg, an ffmpeg that dies or is
/// killed, or a writer destroyed before finish() leaves no movie that looks finished, and the
/// error says why (ffmpeg's own message included). The one place that encodes movies: render,
/// preview and compare sequences and the fit's overlays all use it.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "tornado/core/image.h"

namespace tornado {

/// Encoder settings of a movie.
struct MovieOptions {
    double fps = 24;  ///< frames per second (> 0)
    int crf = 18;  ///< x264 constant rate factor (0..51; 18 is visually lossless)
    std::string preset = "veryfast";  ///< x264 preset (ultrafast .. veryslow)
};

/// True when `path` names a movie the writer makes (.mp4 or .mov, any case).
bool isMoviePath(const std::string& path);
/// The movie beside a frame pattern: the '#' run and the '.', '_' or '-' before it dropped, the
/// extension .mp4 ("render/tornado.####.exr" -> "render/tornado.mp4"; "r/####.exr" -> "r/movie.mp4").
std::string moviePathFor(const std::string& framePattern);

/// The ffmpeg program the writer starts: $TORNADO_FFMPEG when set (tests point it at a stand-in),
/// else `ffmpeg` on the PATH.
std::string ffmpegProgram();

/// One movie being written. Frames must all have the size given at construction; odd sizes are
/// padded by one pixel to the even size H.264's 4:2:0 needs.
class MovieWriter {
public:
    /// Starts ffmpeg writing `path` (.mp4 or .mov). Throws OutputError when ffmpeg cannot be
    /// started (naming the program and how to install it) or the folder is not writable.
    MovieWriter(std::string path, int width, int height, MovieOptions options = {});
    /// Without finish(): stops ffmpeg and removes the temporary (nothing is left behind).
    ~MovieWriter();
    MovieWriter(const MovieWriter&) = delete;
    MovieWriter& operator=(const MovieWriter&) = delete;

    /// Appends a frame of 8-bit sRGB RGB pixels, rows top first, `strideBytes` apart (0 = 3 * width).
    /// Throws OutputError (with ffmpeg's message) when ffmpeg has stopped.
    void addFrame(const uint8_t* rgb, size_t strideBytes = 0);
    /// Appends a display-referred image (values in [0,1], already sRGB-encoded; 1, 3 or 4
    /// channels, alpha ignored) of the movie's size, rounded to 8 bits.
    void addFrame(const ImageF& display);
    /// Appends a scene-linear frame (a render's beauty: `channels` floats a pixel, 3 or 4, alpha
    /// ignored, rows top first), clamped to [0,1] and sRGB-encoded as the frames' PNGs are
    /// (srgbEncode8Fast; rows converted in parallel).
    void addLinearFrame(const float* linear, int channels);
    /// Closes the stream, waits for ffmpeg and moves the movie into place. Throws OutputError when
    /// ffmpeg failed (its exit status or signal and its message); the temporary is removed.
    void finish();

    const std::string& path() const { return path_; }
    int frames() const { return frames_; }
    int width() const { return width_; }
    int height() const { return height_; }
    /// CPU seconds ffmpeg spent encoding; known after finish(), else 0.
    double encoderSeconds() const;

private:
    struct Process;
    void fail(const std::string& what);
    std::string path_;
    int width_, height_;
    int frames_ = 0;
    double encoderSeconds_ = 0;
    std::vector<uint8_t> row_;
    std::unique_ptr<Process> proc_;
};

}  // namespace tornado
