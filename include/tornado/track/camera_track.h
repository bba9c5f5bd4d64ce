#pragma once
/// \file camera_track.h
/// The camera's 2D motion and the clip's shots, from the background of each frame: every frame
/// is registered to the one before it (coarse-to-fine, a similarity: pan, roll, zoom, with a
/// gain and an offset for exposure) and then, from that chained estimate, to its shot's
/// reference frame, on gradient-rich pixels outside the dilated funnel silhouette, with Huber
/// weights so drifting cloud and the moving funnel count little. A frame that does not register
/// to the one before it (a hard cut, a whip pan or a fade too fast to follow), or whose
/// luminance histogram jumps, starts a new shot whose reference is its first frame.
/// Single-threaded and sequential, so the result never depends on the thread count.

#include <memory>
#include <string>
#include <vector>

#include "tornado/core/affine2.h"
#include "tornado/core/image.h"

namespace tornado {

/// Tracking settings.
struct TrackOptions {
    /// Funnel pixels grown by this many pixels (at 480 px wide; scaled with the width) are left
    /// out of the registration.
    int funnelMarginPixels = 8;
    /// A registration holds when the normalised cross-correlation of the matched background
    /// points is at least this...
    double minCorrelation = 0.2;
    /// ...and at least this fraction of the reference's points land inside the frame.
    double minOverlap = 0.25;
    /// Total-variation distance of consecutive frames' 64-bin luminance histograms above which
    /// a new shot starts whatever the registration says (a cut to a similar-looking view).
    double cutHistogramDistance = 0.5;
    /// The largest motion between consecutive frames searched for, as a fraction of the width.
    double maxStepFraction = 0.15;
};

/// One frame's camera.
struct FrameCamera {
    int frame = 0;
    int shot = 0;            ///< index into the tracker's shots
    bool shotStart = false;  ///< first frame of its shot (fitted cold)
    /// This frame's working pixels -> its shot's reference frame's working pixels.
    Affine2 toReference;
    /// Normalised cross-correlation of the background with the previous frame (1 at a shot's
    /// first frame when there is no previous frame; the failed value at a cut).
    double correlationPrevious = 1;
    /// The same against the reference after the refinement (1 for the reference itself).
    double correlationReference = 1;
    double histogramDistance = 0;  ///< to the previous frame, in [0, 1]
    /// Why this frame starts a shot: "" (it does not, or it is the clip's first frame), "cut"
    /// (the histogram jumped), "lost" (registration to the previous frame failed).
    std::string cut;
};

/// A run of frames seen by one continuous camera.
struct Shot {
    int first = 0, last = 0;  ///< source frame numbers, inclusive
    int reference = 0;        ///< the frame whose pixels the shot's frames are mapped to
    int frames() const { return last - first + 1; }
};

/// Registration of one frame (luminance) to a template, for benchmarks and tests.
struct RegistrationResult {
    Affine2 fromTemplate;  ///< template pixels -> frame pixels
    double correlation = 0;
    double overlap = 0;  ///< fraction of the template's points inside the frame
    bool ok = false;
    int iterations = 0;
};

/// Frames added in order; keeps the previous frame's and the reference's pyramids only.
class CameraTracker {
public:
    explicit CameraTracker(TrackOptions options = {});
    ~CameraTracker();
    CameraTracker(CameraTracker&&) noexcept;
    CameraTracker& operator=(CameraTracker&&) noexcept;
    /// Adds frame `frame` (ascending): its working-size luminance (Segmenter::luminanceOf) and
    /// its funnel silhouette (255 = funnel; empty = none), both of the first frame's size.
    /// Returns its camera. Throws InputError for a frame of another size.
    FrameCamera add(int frame, const ImageF& luminance, const Mask& funnel);
    /// The shots so far (the last one still open).
    const std::vector<Shot>& shots() const;

private:
    struct State;
    std::unique_ptr<State> state_;
};

/// Registers `frame` to `templ` (both luminance of one size, with their funnel silhouettes),
/// starting from `guess` (template pixels -> frame pixels) and searching shifts of up to
/// `searchPixels` around it first (0: no search).
RegistrationResult registerFrames(const ImageF& templ, const Mask& templFunnel, const ImageF& frame,
                                  const Mask& frameFunnel, const Affine2& guess = {}, double searchPixels = 0,
                                  const TrackOptions& options = {});

/// The shot `choice` names ("longest", or a 1-based shot number as text) among `shots`: its
/// index. The longest is the first of the longest. Throws UsageError naming the choice and
/// listing the shots ("shot 1: frames 1-12 (reference 1), ...") when there is no such shot;
/// `what` names the file in the message.
size_t chooseShot(const std::vector<Shot>& shots, const std::string& choice, const std::string& what);
/// "shot 1: frames 1-12 (reference 1); shot 2: ..." for messages.
std::string describeShots(const std::vector<Shot>& shots);

}  // namespace tornado
