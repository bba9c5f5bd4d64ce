#pragma once
/// \file clean_plate.h
/// The clean plate of a frame: the shot without its funnel and the dust at its foot. The pixels
/// to remove (the silhouette grown by a margin, and an ellipse of dust around the foot) take the
/// per-channel median of the shot's other frames seen through the camera track (each frame's
/// to_reference: the reference frame's pixels are where the frames meet), over the frames whose
/// own funnel and dust do not cover that point, each scaled to this frame's light on a ring
/// around the hole; where too few frames see it free (a funnel that
/// never leaves), it is inpainted from the plate around it: across each row from the plate left
/// and right of the hole (the sky, the cloud base and the horizon lie in rows), or by Telea's
/// fast-marching method. The fill fades into the frame's own pixels over the outer half of the
/// margin; every other pixel is the frame's own. Deterministic and independent of the thread
/// count.

#include <memory>
#include <vector>

#include "tornado/core/affine2.h"
#include "tornado/core/image.h"
#include "tornado/core/option_table.h"

namespace tornado {

/// How the pixels no other frame sees free are filled.
enum class PlateInpaint {
    Rows,  ///< across each row between the plate either side of the hole (Telea where one side is the frame's edge)
    Telea  ///< Telea's fast-marching method (OpenCV's cv::inpaint) everywhere
};
const EnumNames& plateInpaintNames();  ///< rows, telea

/// The plate section's settings (scene keys plate.*).
struct CleanPlateOptions {
    bool enabled = true;              ///< make the clean plate (run: when a stage uses it)
    /// The silhouette is grown by this fraction of the width: its soft edge, its motion blur and
    /// the halo a compressed clip leaves around a dark funnel go with it.
    double marginFraction = 0.02;
    /// The dust at the foot: an ellipse around the foot this many times the foot's width across
    /// (0 = none) and half as tall as wide, at least dustMinFraction of the width across.
    double dustWidths = 2.5;
    double dustMinFraction = 0.05;
    int samples = 24;                 ///< frames of the shot the median is taken over (spread evenly)
    /// A pixel takes the median when at least this many frames see it free; else it is inpainted.
    int minFrames = 3;
    PlateInpaint inpaint = PlateInpaint::Rows;
    double inpaintRadius = 5;         ///< Telea's neighbourhood (pixels)
};

/// The plate section's keys, ranges and docs.
const OptionTable<CleanPlateOptions>& cleanPlateTable();

/// The pixels the clean plate replaces for a frame with `silhouette` (255 = funnel).
Mask cleanPlateMask(const Mask& silhouette, const CleanPlateOptions& options);

/// Up to `n` frames of `shotFrames` (ascending), spread evenly, first and last included.
std::vector<int> cleanPlateSampleFrames(const std::vector<int>& shotFrames, int n);

/// An 8-bit sRGB picture (toBytes of what Footage reads) as linear RGB, exactly srgbDecode(k / 255).
ImageF linearFromSrgbBytes(const Image<uint8_t>& rgb);

/// What one clean plate took from where.
struct CleanPlateStats {
    size_t removed = 0;    ///< pixels replaced
    size_t fromFrames = 0; ///< ... by the median of other frames
    size_t inpainted = 0;  ///< ... by inpainting
};

/// Clean plates of one shot: the sample frames are added once, then any frame of the shot made.
class CleanPlateMaker {
public:
    explicit CleanPlateMaker(const CleanPlateOptions& options);
    ~CleanPlateMaker();
    CleanPlateMaker(CleanPlateMaker&&) noexcept;
    CleanPlateMaker& operator=(CleanPlateMaker&&) noexcept;
    /// A sample frame: its picture (linear RGB), its silhouette (same size) and its
    /// working pixels -> the shot's reference frame's (fit.json's to_reference). Throws
    /// InputError naming the frame when the sizes differ from the first sample's.
    void addSample(int frame, const ImageF& image, const Mask& silhouette, const Affine2& toReference);
    /// Static overlays burnt into the clip (255; segment/overlay_mask.png), set before the
    /// samples: removed from every plate as the funnel is (the median of the frames that see
    /// the point free, where the camera moves, else inpainted), without fading into the frame
    /// at their edge (nothing of a logo is the plate's). Another size than the frames' is none.
    void setOverlay(Mask overlay);
    /// The clean plate of `frame` (linear RGB). A sample of the same frame number is not used for
    /// its own plate. Thread-safe (const).
    ImageF make(int frame, const ImageF& image, const Mask& silhouette, const Affine2& toReference,
                CleanPlateStats* stats = nullptr) const;

private:
    struct State;
    std::unique_ptr<State> state_;
};

}  // namespace tornado
