#pragma once
/// \file footage.h
/// Reading a clip: a movie (mp4/mov/avi/gif/... through OpenImageIO's ffmpeg reader, one
/// subimage per frame) or an image sequence (`frame.%04d.png`, `frame.####.png`).
/// Frames are numbered from 1 as in the source, whatever range is selected. Frames come one at
/// a time (read, random access) or all in order from one decoding pass (stream).

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "tornado/core/option_table.h"
#include "tornado/core/image.h"

namespace tornado {

/// How to open a clip.
struct FootageOptions {
    std::string frames = "all";  ///< frame spec, see parseFrameSpec ("1-241", "5,7,9", "all")
    int workingWidth = 480;      ///< downscale so frames are this wide (0 = native size)
    double fps = 0;              ///< override the clip's rate (image sequences default to 24)
};

/// The clip frame output frame `frame` shows: sourceFrames[frame] when listed (an extended
/// sequence's frames[].extend.source_frame), else the frame itself; then the nearest of
/// `clipFrames` (ascending, not empty), so a frame past the clip's ends reads its first or last.
/// The cache's Cd, the render's plate and the preview's colours all read their frame through it.
int clipFrameFor(int frame, const std::vector<int>& clipFrames, const std::map<int, int>& sourceFrames = {});

/// An opened clip with a selected frame set. Reads frames on demand, as float RGB in [0,1],
/// resized to the working size.
class Footage {
public:
    /// Opens `path`; throws InputError naming the file for a missing file, something that is not
    /// a video or image sequence, zero frames, or a frame spec outside the clip.
    Footage(const std::string& path, const FootageOptions& options = {});
    ~Footage();
    Footage(Footage&&) noexcept;
    Footage& operator=(Footage&&) noexcept;

    const std::string& path() const;
    /// Selected 1-based frame numbers, ascending.
    const std::vector<int>& frameNumbers() const;
    /// First and last frame numbers of the source (a clip runs 1..N; a sequence as numbered).
    int sourceFirstFrame() const;
    int sourceLastFrame() const;
    double fps() const;
    int sourceWidth() const;
    int sourceHeight() const;
    /// Working size (after the optional downscale).
    int width() const;
    int height() const;
    bool isSequence() const;

    /// Reads one frame (1-based source number). Throws InputError naming the file and frame
    /// when it cannot be decoded (truncated video, unreadable image in a sequence).
    ImageF read(int frameNumber);

    /// Decodes `frames` (ascending source numbers; empty = the selection) once, in order, ahead
    /// of the caller: see FrameStream. The Footage must outlive the stream and not be read
    /// while it runs.
    std::unique_ptr<class FrameStream> stream(std::vector<int> frames = {});

    /// How often this Footage has decoded so far (for tests and logs): decoding passes started
    /// (stream()) and frames read at random (read(); a stream's own frame-by-frame reads of a
    /// clip it cannot decode in order are counted as its pass, not here).
    struct DecodeCounts {
        int streams = 0;
        int reads = 0;
    };
    DecodeCounts decodeCounts() const;

private:
    friend class FrameStream;
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

/// The frames of a clip, decoded once and in order on threads of their own while the caller
/// works on the previous ones: a movie by libavcodec with frame threads (the pixels
/// OpenImageIO's reader and Footage's tail decoder give, so every frame equals Footage::read's),
/// resampled to the working size as they arrive; other clips through Footage::read. At most
/// kWindow decoded frames wait to be taken (plus three source-size frames in flight), whatever
/// the clip's length.
class FrameStream {
public:
    static constexpr int kWindow = 3;
    ~FrameStream();  ///< stops the decoding threads when frames are left
    FrameStream(const FrameStream&) = delete;
    FrameStream& operator=(const FrameStream&) = delete;

    /// The next frame: its source number and the working-size RGB image. False after the last.
    /// Throws InputError naming the clip and the frame when that frame cannot be decoded (a
    /// truncated or corrupt video ends the stream there; the frames before it come first).
    bool next(int& frame, ImageF& image);
    /// Seconds the caller spent waiting in next() for frames not decoded yet.
    double waitSeconds() const;
    /// Seconds the stream's own threads spent decoding (and converting to RGB) and resampling
    /// to the working size so far (for a clip read frame by frame, all of it is decoding).
    double decodeSeconds() const;
    double resampleSeconds() const;

private:
    friend class Footage;
    FrameStream(Footage& footage, std::vector<int> frames);
    struct State;
    std::unique_ptr<State> state_;
};

/// True when `path` looks like an image-sequence pattern (contains %0Nd or a run of '#').
bool isSequencePattern(const std::string& path);
/// Expands a sequence pattern for one frame number ("f.####.png", 7 -> "f.0007.png").
std::string expandSequencePattern(const std::string& pattern, int frame);

/// The `footage` section's keys, ranges and flags (the clip path and synthetic footage are the
/// scene's own keys).
const OptionTable<FootageOptions>& footageTable();

}  // namespace tornado
