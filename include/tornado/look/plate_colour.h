#pragma once
/// \file plate_colour.h
/// The footage-projected colour of one frame (what the cache bakes into `Cd`): a world point is
/// projected through the frame's matched camera (FootageProjection, moved by the frame's camera
/// motion: PlateColourOptions::toFrame) onto the plate, and
/// - on a row the silhouette crosses, inside the silhouette or within the edge width of it (the
///   volume is wider than the silhouette at its soft edges), it takes the plate at the nearest
///   silhouette pixel on that row: projected around the spine, a voxel left of the spine takes
///   the left side's colour, one right of it the right side's;
/// - above the cloud-base row (the storm base), the plate there, or the clip's deck colour when
///   it projects outside the frame; for the deck, a pixel of the silhouette there (the funnel
///   followed up into the cloud) is funnel, not cloud: the deck takes the cloud beside it on
///   its row; and the deck's rows within the plate analysis's margin above the base take the
///   row at that margin (inside the cloud wherever its edge is not straight);
/// - below the ground row (dust, debris), the clip's ground colour;
/// - anywhere else (the wall cloud beside the funnel, points behind the camera), the clip's deck
///   colour.
/// The plate is box-filtered (3x3, each side of the silhouette's edge apart) once so single noisy
/// pixels do not print into the volume;
/// per-row silhouette spans are precomputed, so one lookup is a projection and a few compares.

#include <map>
#include <string>
#include <vector>

#include "tornado/core/affine2.h"
#include "tornado/core/image.h"
#include "tornado/fields/colour_field.h"
#include "tornado/look/plate_analysis.h"
#include "tornado/shape/funnel_shape.h"

namespace tornado {

/// A frame's cloud-base and ground rows as the segmentation found them (-1 = none).
struct PlateRows {
    double cloudBase = -1, ground = -1;
};
/// Every frame's rows from the segmentation's report (segment_report.json: frames[].frame,
/// cloud_base_row, ground_row). Throws InputError naming the file when it cannot be read.
std::map<int, PlateRows> readPlateRows(const std::string& reportPath);

/// Settings of PlateColour.
struct PlateColourOptions {
    /// How far (pixels) outside the silhouette on its row a point still takes the silhouette's
    /// colour; 0 = max(3, half the row's silhouette width).
    double edgePixels = 0;
    /// Rows above or below the silhouette's first/last row that still use that row's spans.
    int edgeRows = 2;
    /// The funnel's volume: points seen on the silhouette's rows take the silhouette's colour.
    /// False for the storm's deck: its wall cloud in front of or behind the funnel is cloud, so it
    /// takes the plate above the cloud base and the deck's colour elsewhere.
    bool funnel = true;
    /// The projection's pixels (the shot's reference frame's, where the stabilised 3D funnel is)
    /// -> this frame's pixels: the inverse of the frame's to_reference on a handheld clip.
    Affine2 toFrame;
};

/// Footage-projected colour of one frame. Thread-safe (const after construction).
class PlateColour : public ColourField {
public:
    /// `linearImage`: the frame as linear RGB (decodeSrgbImage of what Footage reads), `silhouette`
    /// of the same size, the frame's projection, the clip's look (fallback colours) and the frame's
    /// cloud-base and ground rows (-1 = none). Throws InputError naming `frame` when the image and
    /// silhouette sizes differ or the image has fewer than 3 channels.
    PlateColour(const ImageF& linearImage, const Mask& silhouette, const FootageProjection& projection,
                const PlateLook& look, double cloudBaseRow, double groundRow, int frame = 0,
                const PlateColourOptions& options = {});

    Vec3 colour(const Vec3& p) const override;

    /// The colour at a pixel (col, row) as the field sees it (what colour() returns for any point
    /// projecting there).
    Vec3 colourAtPixel(double col, double row) const;

private:
    struct Span {
        int x0, x1;  ///< inclusive columns
    };
    Vec3 plate(int x, int y) const;

    int width_ = 0, height_ = 0;
    std::vector<float> rgb_;                 ///< box-filtered linear RGB, row-major
    std::vector<Span> spans_;                ///< every row's spans, row after row
    std::vector<int> rowFirst_, rowCount_;   ///< per row: which spans it uses (a nearby row's at the ends)
    std::vector<double> rowEdge_;            ///< per row: the edge width in pixels
    std::vector<char> rowOwn_;               ///< per row: its spans are its own (not a nearby row's)
    FootageProjection projection_;
    Vec3 deck_, ground_;
    double cloudBaseRow_ = -1, groundRow_ = -1;
    /// The deck's lowest plate row (funnel_ false): the cloud-base row less the plate analysis's
    /// margin. The segmentation's base is one row for the frame, and where the cloud's real edge
    /// lies higher the rows just above it are sky or the cloud's lit rim, not the storm base.
    int deckLowestRow_ = 0;
    bool funnel_ = true;
    Affine2 toFrame_;
};

}  // namespace tornado
