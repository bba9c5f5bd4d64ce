#pragma once
/// \file segmenter.h
/// Funnel silhouettes from footage. The paper's global threshold, chosen from the histograms of
/// several frames (Otsu, or a manual value; dark or bright funnel), followed by what real clips
/// need: cloud-base and ground-line detection, keeping the funnel's connected region between
/// them (and following it up into the cloud where it stays darker than the cloud it enters),
/// morphological clean-up and frame-to-frame consistency.

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "tornado/core/option_table.h"
#include "tornado/core/image.h"
#include "tornado/segment/overlay.h"
#include "tornado/track/camera_track.h"

namespace tornado {

/// Which side of the threshold the funnel is on: dark (backlit), bright (front-lit), or chosen
/// per clip at calibration (Auto: the side whose silhouettes the sky bounds best).
enum class Polarity { Dark, Bright, Auto };

/// Which split of a luminance histogram is the funnel's threshold: Otsu's two-class one, or the
/// lower or upper of a three-class split (a funnel whose cloud and ground fall on either side of
/// the sky's level, or one seen through rain as light as the cloud it hangs from).
enum class ThresholdRule { Otsu, LowerOf3, UpperOf3 };

/// Segmentation settings; the optional hints help clips where automatic isolation fails.
struct SegmentOptions {
    std::optional<double> threshold;    ///< manual luminance threshold in [0,1]; else Otsu
    Polarity polarity = Polarity::Auto;
    int histogramFrames = 8;            ///< frames sampled (evenly) for the global histogram
    std::optional<std::array<int, 4>> roi;  ///< x0, y0, x1, y1 (working pixels): funnel lies inside
    std::optional<int> groundRow;       ///< hint: first image row of the ground
    std::optional<int> cloudBaseRow;    ///< hint: first image row below the cloud base
    std::optional<std::array<int, 2>> seed;  ///< hint: a pixel (x, y) inside the funnel
    int openRadius = 1;                 ///< morphological opening radius (pixels)
    int closeRadius = 2;                ///< morphological closing radius (pixels)
    bool temporal = true;               ///< use the previous frame's mask as a prior
    /// Where the funnel stays visibly darker than the cloud it enters, follow it up into the
    /// cloud band above the cloud-base row (row by row, while its contrast against the cloud
    /// beside it on that row stays significant), instead of stopping at the cloud base.
    bool followIntoCloud = true;
    /// segmentFootage holds decoded frames (their luminance, and 8-bit RGB when asked for)
    /// until its calibration frames have been decoded, within this many bytes (counting 7 bytes
    /// a pixel either way): a selection that does not fit is calibrated on frames spread over as
    /// many of its first frames as fit (443 at 480x270). Scene key segment.calibration_hold_bytes.
    size_t calibrationHoldBytes = size_t(384) << 20;
    OverlayOptions overlay;  ///< static overlays (scene keys segment.overlay.*)
};

/// Below this confidence a silhouette is not taken for a funnel: the frame counts as one without
/// (SegmentFrameInfo::noFunnel), and the fit holds it from its neighbours.
inline constexpr double kMinSegmentConfidence = 0.25;

/// What segmentation found in one frame.
struct SegmentFrameInfo {
    int frame = 0;
    double threshold = 0;       ///< threshold used for this frame
    double cloudBaseRow = -1;   ///< detected (or hinted) cloud-base row at the funnel, -1 if none
    double groundRow = -1;      ///< detected (or hinted) ground row at the funnel, -1 if none
    size_t area = 0;            ///< funnel pixels
    int inCloudRows = 0;        ///< rows the funnel was followed up into the cloud above the cloud base
    /// How sure the silhouette is a funnel, in [0, 1]: its contrast against the sky beside it
    /// times the share of its rows bounded by sky on both sides (0 with no funnel).
    double confidence = 0;
    bool noFunnel = false;      ///< nothing funnel-like found
    /// A silhouette was found but not trusted (the sky does not bound it, or could not be fitted
    /// around it, or too little contrast: confidence below kMinSegmentConfidence); noFunnel too.
    bool lowConfidence = false;
};

/// Global calibration and per-frame report.
struct SegmentReport {
    double threshold = 0;                 ///< global threshold (Otsu or manual)
    bool manualThreshold = false;
    Polarity polarity = Polarity::Dark;   ///< the side segmented (SegmentOptions::polarity, Auto resolved)
    ThresholdRule rule = ThresholdRule::Otsu;  ///< the split chosen at calibration (ignored with a manual threshold)
    /// Each side and split tried at calibration, with the mean confidence of the calibration
    /// frames segmented cold (empty when there was nothing to choose).
    struct Candidate {
        Polarity polarity;
        ThresholdRule rule;
        double threshold;
        double confidence;
    };
    std::vector<Candidate> candidates;
    std::vector<double> histogram;        ///< 256 bins of (3x3-smoothed) luminance over the sampled frames
    std::vector<int> histogramFrames;     ///< which frames were sampled
    std::vector<SegmentFrameInfo> frames;
    /// The static overlays found over the calibration's frames (segmentFootage; an empty mask
    /// when the frames were segmented one by one).
    OverlayResult overlay;
};

/// Otsu's threshold of a 256-bin histogram, returned in [0,1] (bin centre units).
double otsuThreshold(const std::vector<double>& histogram256);
/// The two thresholds (lower, upper) of Otsu's three-class split of a histogram, in [0,1].
std::pair<double, double> otsu3Thresholds(const std::vector<double>& histogram);

/// The rules' spellings in segment_report.json: otsu, otsu3_lower, otsu3_upper.
const EnumNames& thresholdRuleNames();
double thresholdOf(const std::vector<double>& histogram, ThresholdRule rule);

/// Stateful segmenter: calibrate once on sample frames, then segment frames in order.
class Segmenter {
public:
    explicit Segmenter(SegmentOptions options);
    /// What segmentation works on: the Rec. 709 luminance of an RGB frame, 3x3 box-blurred
    /// (pure, so frames can be prepared in parallel and ahead).
    static ImageF luminanceOf(const ImageF& rgb);
    /// Builds the global histogram from sample frames and picks the threshold.
    void calibrate(const std::vector<ImageF>& sampleFrames, const std::vector<int>& sampleNumbers);
    /// The same from the frames' luminanceOf.
    void calibrateLuminance(const std::vector<const ImageF*>& sampleLuminances, const std::vector<int>& sampleNumbers);
    /// Segments one frame (call in frame order; uses the previous frame's mask as a prior).
    Mask segment(const ImageF& frame, int frameNumber, SegmentFrameInfo* info = nullptr);
    /// The same from the frame's luminanceOf.
    Mask segmentLuminance(const ImageF& luminance, int frameNumber, SegmentFrameInfo* info = nullptr);
    /// Whether the last frame segmented used what came before it (the previous frame's mask as a
    /// prior, the filtered threshold): false for the first frame, or with `temporal` off.
    bool lastUsedHistory() const { return lastWarm_; }
    /// The last frame segmented (`frameNumber`, its luminance) again as if it were the first: no
    /// prior, the calibrated threshold. For a frame found to start a new shot (a cut): nothing of
    /// the shot before it reaches it. Its report entry is replaced.
    Mask segmentAgainCold(const ImageF& luminance, int frameNumber, SegmentFrameInfo* info = nullptr);
    const SegmentReport& report() const { return report_; }
    SegmentReport& report() { return report_; }
    /// Pixels never part of a silhouette (the static overlays, 255; the frame's size or empty).
    /// The luminance handed in should be filled across them (fillOverlay), so that no model
    /// sees them.
    void setOverlay(Mask overlay) { overlay_ = std::move(overlay); }
    const SegmentOptions& options() const { return options_; }
    /// Per-column cloud-base rows of the last segmented frame (pixels with y < row are cloud).
    const std::vector<double>& cloudBaseRows() const { return cloudRows_; }
    /// Per-column ground rows of the last segmented frame (pixels with y >= row are ground).
    const std::vector<double>& groundRows() const { return groundRows_; }

private:
    SegmentOptions options_;
    SegmentReport report_;
    Mask overlay_;                  ///< setOverlay's pixels, empty = none
    Mask previous_;                 ///< last frame's mask (temporal prior), empty at the start
    double currentThreshold_ = 0.5; ///< EMA-filtered per-frame threshold (luminance units)
    bool calibrated_ = false;
    bool lastWarm_ = false;         ///< the last frame used the prior or the filtered threshold
    Polarity polarity_ = Polarity::Dark;  ///< the side segmented (options_.polarity, Auto resolved at calibration)
    ThresholdRule rule_ = ThresholdRule::Otsu;  ///< the histogram split each frame's threshold follows
    /// The side (with Polarity::Auto) and the histogram split (without a manual threshold) whose
    /// silhouettes the sky bounds best: the mean confidence over the calibration frames, each
    /// segmented cold, of every candidate; one replaces the candidate before it only when it is
    /// clearly more confident.
    void chooseSideAndRule(const std::vector<const ImageF*>& lums, const std::vector<int>& numbers);
    std::vector<double> cloudRows_, groundRows_;
};

class Footage;

/// Silhouettes of every selected frame of a clip.
struct SegmentResult {
    std::vector<int> frames;   ///< 1-based source frame numbers
    std::vector<Mask> masks;   ///< one per frame, 255 = funnel
    SegmentReport report;
    SegmentOptions options;    ///< the settings used (written to the report)
};

/// One segmented frame, as segmentFootage hands it on (in frame order).
struct SegmentedFrame {
    int frame = 0;
    Mask mask;               ///< 255 = funnel
    SegmentFrameInfo info;
    Image<uint8_t> display;  ///< the frame as 8-bit RGB (when asked for), for pictures
    ImageF image;            ///< the working-size RGB frame as decoded, for the frames asked for
    ImageF luminance;        ///< what it was segmented from (Segmenter::luminanceOf), for the camera track
};

/// Where segmentFootage's time went: seconds of wall time of the calling thread, and of the
/// decoding stream's own threads (which run beside it).
struct SegmentTimes {
    double decode = 0;      ///< the stream's decoding thread (FrameStream::decodeSeconds)
    double resample = 0;    ///< the stream's resampling thread (FrameStream::resampleSeconds)
    double decodeWait = 0;  ///< waiting for frames not decoded yet
    double prepare = 0;     ///< luminance (and 8-bit RGB) of each frame
    double segment = 0;     ///< calibration and the segmentation of the frames
    double sink = 0;        ///< in the caller's sink
};

/// Decodes the selection once (Footage::stream), calibrates on `options.histogramFrames` frames
/// evenly spaced over it (over its first frames when it is longer than the hold allows, see
/// SegmentOptions::calibrationHoldBytes; the frames before the last calibration frame wait,
/// held), then segments every frame in order and calls `sink` with it, progress on stderr.
/// `keepDisplay` fills SegmentedFrame::display, `keepImages` (ascending source numbers; a few:
/// they are held at full precision until segmented) SegmentedFrame::image. Returns the report.
/// `startsShot` (when given) is asked of every frame as soon as it is segmented, in order,
/// whether it starts a new shot (the camera track: a cut, a whip pan); a frame that does and was
/// segmented with what came before it is segmented again cold (Segmenter::segmentAgainCold), so
/// the previous frame's prior never reaches across a cut, held frames included.
SegmentReport segmentFootage(Footage& footage, const SegmentOptions& options,
                             const std::function<void(SegmentedFrame&&)>& sink, bool keepDisplay,
                             SegmentTimes* times = nullptr, const std::vector<int>& keepImages = {},
                             const std::function<bool(const SegmentedFrame&)>& startsShot = {});
/// The same, collecting the masks (cut-aware: cameraCutTest).
SegmentResult segmentFootage(Footage& footage, const SegmentOptions& options);
/// A segmentFootage `startsShot` that tracks the camera (CameraTracker with `options`) to tell
/// where shots start, for segmentation without a fit (`segment`).
std::function<bool(const SegmentedFrame&)> cameraCutTest(const TrackOptions& options = {});

/// The frames whose silhouette was found but not trusted (confidence below
/// kMinSegmentConfidence: taken as no funnel), ascending.
std::vector<int> lowConfidenceFrames(const SegmentReport& report);
/// The warning that names them (as ranges) for `clip`, or "" when there are none.
std::string lowConfidenceWarning(const SegmentReport& report, const std::string& clip);

/// Writes DIR/silhouette.####.png, DIR/segment_report.json and DIR/histogram.png (atomically).
void writeSegmentOutputs(const std::string& dir, const SegmentResult& result);
/// Writes DIR/silhouette.####.png of one frame (atomically, fast PNG settings).
void writeSilhouette(const std::string& dir, int frame, const Mask& mask);
/// Writes DIR/segment_report.json and DIR/histogram.png (atomically).
void writeSegmentReport(const std::string& dir, const SegmentReport& report, const SegmentOptions& options);

/// The one spelling of each polarity: dark, bright, auto.
const EnumNames& polarityNames();
/// The `segment` section's keys, ranges and flags.
const OptionTable<SegmentOptions>& segmentTable();

}  // namespace tornado
