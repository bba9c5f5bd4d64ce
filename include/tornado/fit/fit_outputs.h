#pragma once
/// \file fit_outputs.h
/// The pictures and files a fit leaves for people to look at: per-frame model masks and
/// overlays (footage with silhouette and model outlines), and a plot of the parameters.

#include <memory>
#include <string>
#include <vector>

#include "tornado/core/image.h"
#include "tornado/fit/fit_io.h"

namespace tornado {

/// The frame with the silhouette outline (cyan) and the fitted model's outline (red), spine and
/// level ticks, and a caption with frame, IoU and cost. `model` is the frame's
/// rasterizeModel at the image size when the caller has it (else it is rasterised here).
ImageF fitOverlay(ImageF base, const Mask& silhouette, const FitFrame& frame, const Mask* model = nullptr);
/// Parameters over frames (x, y, height, widths at a few levels) and IoU, stacked; each shot
/// after the first is marked by a vertical line at its first frame ("cut").
ImageF fitParamsPlot(const FitSequence& seq);
/// `image` (display RGB, 8 bits) warped into its reference frame's pixels by `toReference`
/// (bilinear; black where the frame does not reach).
Image<uint8_t> warpToReference(const Image<uint8_t>& image, const Affine2& toReference);

/// Which pictures a fit leaves (all off: fit.json only).
struct FitPictures {
    bool movie = true;       ///< DIR/overlay.mp4: the overlays in frame order, H.264 (MovieWriter)
    bool framePngs = false;  ///< DIR/overlay.####.png and DIR/model.####.png, one pair per frame
    bool params = true;      ///< DIR/params.png
    /// DIR/stabilised.mp4 (with the movie, when the frames are there): each frame warped into
    /// its shot's reference frame by the camera track, so a held track shows a still background.
    bool stabilised = true;
    bool any() const { return movie || framePngs || params; }
};

/// The fit's pictures, frame by frame as frames become final (in frame order, as
/// SequenceFitter hands them on): a thread of its own draws each overlay and feeds the movie
/// while the caller goes on with the next frames (at most 4 frames wait), the PNGs are written
/// on worker threads (zlib level 1), params.png at the end. Everything is written atomically.
class FitPictureWriter {
public:
    /// Starts the movie (at `fps`) when asked for, so a missing ffmpeg fails before any frame
    /// is decoded: throws OutputError naming the movie and how to install ffmpeg.
    FitPictureWriter(std::string dir, FitPictures pictures, int width, int height, double fps);
    /// Without finish(): stops drawing; an unfinished movie is removed.
    ~FitPictureWriter();
    /// One final frame. `background` is the frame as 8-bit RGB at the silhouette's size, or
    /// empty: then the overlay is drawn over the silhouette, dimmed. Throws the drawing
    /// thread's first error (OutputError from the movie or a PNG).
    void add(const FitFrame& frame, const Mask& silhouette, Image<uint8_t> background);
    /// Waits for the drawing and the PNGs, finishes the movie and writes params.png. Throws
    /// OutputError.
    void finish(const FitSequence& seq);
    /// Seconds spent on the pictures: drawing and feeding the movie (its thread), PNG writes
    /// summed over the threads that ran them, ffmpeg's encoding (known after finish).
    double drawSeconds() const;
    double pngSeconds() const;
    double encodeSeconds() const;

private:
    struct Outputs;
    void draw(const FitFrame& frame, const Mask& silhouette, const Image<uint8_t>& background);
    std::string dir_;
    FitPictures pictures_;
    int width_, height_;
    std::unique_ptr<Outputs> out_;
};

}  // namespace tornado
