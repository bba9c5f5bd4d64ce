#pragma once
/// \file sequence_writer.h
/// The files of a rendered sequence, for `render` and `preview` alike: each frame's EXR (and
/// PNG) under a '#' pattern and/or one H.264 movie of the beauty (core/movie_writer.h), written
/// on a second thread while the next frame is drawn. One frame is in flight at most; the
/// framebuffers it is done with come back for the next frames, so a sequence draws into warm
/// memory. Every file is atomic: an EXR or PNG appears when complete, the movie when ffmpeg has
/// finished it (finish()); an error (a full disk, an ffmpeg that dies) is rethrown by the next
/// call, and a writer destroyed before finish() leaves no movie.

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "tornado/core/movie_writer.h"
#include "tornado/render/exr_output.h"

namespace tornado::render {

/// What a sequence writes.
struct SequenceOutputs {
    std::string framePattern;  ///< EXR or PNG path or '#' pattern; "" = no frame files
    bool pngFrames = false;    ///< framePattern names PNGs: 8-bit sRGB beauty, no EXR
    std::string moviePath;     ///< .mp4/.mov; "" = no movie
    AovOptions aovs;           ///< EXR layers, compression, PNGs
    MovieOptions movie;        ///< the movie's frame rate and quality
};

/// The outputs of one job, and how it names them: `--out X.mp4` is a movie alone, `--out
/// 'D/t.####.exr'` EXR frames, `--out 'D/t.####.png'` 8-bit sRGB PNG frames, and with
/// aovs.movie the movie beside them (moviePathFor: D/t.mp4). Any other extension is refused
/// (UsageError naming --out and the extensions written): the file holds what its name says.
SequenceOutputs sequenceOutputs(const std::string& out, const AovOptions& aovs, double fps);
/// The extensions sequenceOutputs writes, for messages: ".exr (OpenEXR), .png (...), ...".
std::string sequenceOutputExtensions();

class SequenceWriter {
public:
    /// Frames of width x height. Starts the movie (ffmpeg) before any frame is drawn, so a
    /// missing ffmpeg is reported (OutputError) before the work starts.
    SequenceWriter(SequenceOutputs outputs, int width, int height);
    /// Waits for the frame in flight; without finish() the movie is abandoned (nothing left).
    ~SequenceWriter();
    SequenceWriter(const SequenceWriter&) = delete;
    SequenceWriter& operator=(const SequenceWriter&) = delete;

    /// A framebuffer to draw the next frame into: one whose frame has been written (its
    /// contents are that frame's), else a new one (zeros, depth +inf).
    std::unique_ptr<Framebuffer> framebuffer();
    /// Waits for the previous frame's files (rethrowing its error), then writes `fb` as frame
    /// meta.frame on the second thread: EXR, PNG, movie frame, in that order; `written` runs
    /// there after them with the seconds they took (a progress line). `camera` is copied (a
    /// moving camera is a new one each frame); what `written` uses must outlive the writer.
    void write(std::unique_ptr<Framebuffer> fb, const Camera& camera, const FrameMetadata& meta,
               std::function<void(double seconds)> written = {});
    /// Waits for the last frame and finishes the movie. Throws OutputError.
    void finish();

    /// Every file written or being written, in order (frame files, then the movie).
    const std::vector<std::string>& outputs() const { return outputs_; }
    const SequenceOutputs& options() const { return o_; }

private:
    struct Pending;
    void wait();
    SequenceOutputs o_;
    int width_, height_;
    ExrWriter exr_;
    std::unique_ptr<MovieWriter> movie_;
    std::unique_ptr<Pending> pending_;
    std::vector<std::unique_ptr<Framebuffer>> spare_;
    std::vector<std::string> outputs_;
};

}  // namespace tornado::render
