#pragma once
/// \file plate_analysis.h
/// The look of a clip measured from its plate (the footage frames): sky colours near the horizon
/// and higher up, the ground's colour, the storm base (deck) colour, the funnel's colour and its
/// brightness profile along its height, and the sun's rough side — all in linear RGB (the frames
/// are sRGB-decoded first), as medians over a sample of frames, so one odd frame does not move
/// them. The regions come from the segmentation: the silhouette and each frame's cloud-base and
/// ground rows (SegmentFrameInfo). Written as `look.json`; a scene may override each colour.
///
/// Regions of one frame of height H (rows grow downwards; c = cloud-base row, g = ground row,
/// margin mv = max(2, round(0.02 H)) rows, the silhouette dilated by max(2, round(0.01 W)) px
/// is "near the funnel" and left out of every region but the funnel's):
/// - sky: rows [c + mv, g - mv) outside the funnel (from row 0 when no cloud base was found,
///   to the last row when no ground was found);
/// - horizon sky: the lowest `band` = max(3, round(0.05 H)) rows of the sky; zenith sky: its
///   highest `band` rows. In most tornado shots the storm base covers the top of the frame, so
///   the highest sky visible is the strip just under the base: the "zenith" colour is the sky's
///   colour there, at `skyZenith.row` (the median over frames of the band's centre row), and the
///   renderer extrapolates above it if it needs to;
/// - ground: rows [g + mv, H) outside the funnel;
/// - deck (storm base): rows [0, c - mv) outside the funnel;
/// - funnel: the silhouette's pixels.
/// A region with fewer than max(50, 0.2 % of the frame) pixels is missing in that frame; a
/// region missing in every sampled frame takes its default colour, with one warning naming the
/// frames.

#include <algorithm>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tornado/core/color.h"
#include "tornado/core/image.h"
#include "tornado/core/vec.h"
#include "tornado/segment/segmenter.h"

namespace tornado {

class Footage;

/// The margin mv between regions of a frame `height` rows tall: max(2, round(0.02 height)) rows
/// from the cloud-base and ground rows (what separates the sky from the storm base and ground).
inline int plateRegionMarginRows(int height) { return std::max(2, int(std::lround(0.02 * height))); }

/// One region's colour over the sampled frames.
struct RegionColour {
    Vec3 linear;             ///< median linear RGB (each channel the median of the per-frame medians)
    bool estimated = false;  ///< false: no sampled frame showed the region, `linear` is the default
    double row = -1;         ///< the band's centre row (working pixels; sky bands only, else -1)
    int frames = 0;          ///< sampled frames the region was measured in
};

/// Which side of the funnel is brighter (where the sun roughly is, seen from the camera).
enum class SunSide { Unknown, Left, Right };
/// Whether the funnel is lit from the camera's side (brighter than the sky beside it) or back-lit.
enum class SunFacing { Unknown, Front, Back };

/// What the plate says about the clip's look.
struct PlateLook {
    int width = 0, height = 0;       ///< working size the rows refer to
    std::vector<int> frames;         ///< the sampled frames (1-based source numbers)
    RegionColour skyHorizon, skyZenith, ground, deck, funnel;
    /// Median over sampled frames and funnel rows of ln(mean luminance of the row's left half /
    /// right half); > ln 1.1 = left lit, < -ln 1.1 = right lit, else Unknown.
    double leftRightLogRatio = 0;
    SunSide sunSide = SunSide::Unknown;
    /// Median funnel luminance over the median sky luminance on the same rows beside it;
    /// >= 1 front-lit (Front), <= 0.5 back-lit (Back), else Unknown.
    double funnelToSky = 0;
    SunFacing sunFacing = SunFacing::Unknown;
    double deckToSky = 0;            ///< deck luminance / horizon sky luminance (0 without either)
    /// The funnel's median linear RGB per height fraction (bin k covers [k/n, (k+1)/n) of the
    /// visible funnel, 0 = its foot); bins no frame filled are the funnel's colour.
    std::vector<Vec3> funnelProfile;
    std::vector<Vec3> funnelProfileLeft, funnelProfileRight;  ///< the same per half (left/right of the span's centre)
};

/// One sampled frame: its decoded image (display sRGB in [0,1], as Footage reads it), silhouette
/// and segmentation report (cloudBaseRow / groundRow, -1 = none).
struct PlateFrame {
    int frame = 0;
    const ImageF* image = nullptr;
    const Mask* silhouette = nullptr;
    double cloudBaseRow = -1, groundRow = -1;
    const Mask* overlay = nullptr;  ///< static overlays (255) left out of every region, or null
};

/// Settings of the analysis.
struct PlateOptions {
    int sampleFrames = 12;   ///< at most this many frames, evenly spaced over the clip's selection
    int profileBins = 16;    ///< height fractions of funnelProfile
    std::string what = "the footage";  ///< names the clip in warnings
};

/// Linear RGB (3 channels) of a display sRGB image as Footage reads it (first three channels; a
/// single channel is grey).
ImageF decodeSrgbImage(const ImageF& display);

/// The default colours (linear RGB) for regions a clip does not show: an overcast sky, a
/// green-brown field, a dark grey-blue storm base, a grey funnel.
inline PlateLook defaultPlateLook() {  // inline: option structs default to it (scene parsing links no plate code)
    PlateLook l;
    // An overcast sky (display ~ 0.75/0.78/0.82 at the horizon, darker above), a green-brown
    // field, a dark grey-blue storm base and a mid-grey funnel, as linear RGB.
    l.skyHorizon.linear = {srgbDecode(0.75f), srgbDecode(0.78f), srgbDecode(0.82f)};
    l.skyZenith.linear = {srgbDecode(0.62f), srgbDecode(0.66f), srgbDecode(0.72f)};
    l.ground.linear = {srgbDecode(0.30f), srgbDecode(0.32f), srgbDecode(0.20f)};
    l.deck.linear = {srgbDecode(0.28f), srgbDecode(0.30f), srgbDecode(0.34f)};
    l.funnel.linear = {srgbDecode(0.45f), srgbDecode(0.46f), srgbDecode(0.48f)};
    return l;
}

/// Analyses the given frames (all of one working size; silhouettes of that size).
/// Throws InputError naming the frame for an image and silhouette of different sizes.
PlateLook analysePlate(const std::vector<PlateFrame>& frames, const PlateOptions& options = {});

/// The indices analysePlate samples out of `count` frames: min(count, sampleFrames) evenly
/// spaced, first and last included, ascending (a sampleFrames below 1 counts as 1 here;
/// analysePlate refuses it).
std::vector<size_t> plateSampleIndices(size_t count, int sampleFrames);

/// Reads up to `options.sampleFrames` evenly spaced frames of `frames` from `footage` and
/// analyses them; `silhouettes` and `infos` are parallel to `frames` (a SegmentResult's).
PlateLook analysePlate(Footage& footage, const std::vector<int>& frames, const std::vector<Mask>& silhouettes,
                       const std::vector<SegmentFrameInfo>& infos, const PlateOptions& options = {});

/// look.json: {"format": "tornadovdb-look", "version": 1, ...}; colours as linear RGB and as
/// sRGB 8-bit codes (what a viewer sees).
nlohmann::json plateLookToJson(const PlateLook& look);
/// plateLookToJson as the text of look.json: indented, one colour per line, numbers to 5 decimals.
std::string plateLookText(const PlateLook& look);
/// Reads what plateLookToJson wrote; throws InputError naming `what` and the key when a key is
/// missing or of the wrong type.
PlateLook plateLookFromJson(const nlohmann::json& j, const std::string& what = "look.json");

/// The sun's direction (toward it, unit) from the plate's lit side for a camera on +Z looking
/// down -Z (the matched view): left/right of the image is -X/+X, in front of the funnel +Z,
/// behind it -Z, at `elevationDegrees` above the horizon; a side or facing that is unknown keeps
/// `sceneDirection`'s horizontal component along that axis. Nothing when both are unknown.
std::optional<Vec3> sunFromPlate(const PlateLook& look, const Vec3& sceneDirection, double elevationDegrees);

/// The one spelling of each sun side and facing: unknown, left, right / unknown, front, back.
const char* sunSideName(SunSide s);
const char* sunFacingName(SunFacing s);

}  // namespace tornado
