#pragma once
/// \file sequence_fitter.h
/// fitSequence one frame at a time, for silhouettes that arrive in frame order (from the
/// segmenter, or read one by one): each frame is fitted when it is added, and handed on, in
/// order, as soon as its final parameters are known. A caller therefore holds only the frames
/// still waiting: a good frame waits for nothing unless smoothing is on (then for the frames
/// within 4 sigma after it), a frame without a funnel until its nearest good frame is known.
/// The results are fitSequence's, value for value (fitSequence is this class).

#include <cstddef>
#include <deque>
#include <functional>
#include <optional>
#include <vector>

#include "tornado/core/image.h"
#include "tornado/fit/fit_io.h"
#include "tornado/fit/fitter.h"
#include "tornado/track/camera_track.h"

namespace tornado {

class SequenceFitter {
public:
    /// Called once per frame, in frame order, with its final fit and its silhouette.
    using FinalSink = std::function<void(const FitFrame& frame, const Mask& silhouette)>;
    /// `onFit` (optional) is called after each frame's own fit, before holding and smoothing (as
    /// fitSequence's onFrame). Throws UsageError for invalid options.
    SequenceFitter(FitOptions options, FinalSink onFinal, std::function<void(const FitFrame&)> onFit = {});

    /// Fits the silhouette of `frame` (ascending source numbers, every mask the size of the
    /// first) and hands on the frames that became final. With `camera` (the frame's camera
    /// track), the frame keeps its camera, and a frame that starts a shot is fitted cold
    /// (hierarchically), never warm-started from another shot. Throws InputError for a mask of
    /// another size.
    void add(Mask silhouette, int frame, const FrameCamera* camera = nullptr);
    /// Hands on the frames still waiting and returns the whole sequence (fps and provenance
    /// left for the caller). Throws InputError when no frame has a funnel.
    FitSequence finish();
    /// Frames added but not handed on yet.
    size_t pending() const { return masks_.size(); }

private:
    bool finalise(size_t index);  // sets the final values of frame `index` when they are known
    void emitReady();
    std::optional<size_t> nearestGood(size_t index) const;  // for a frame without a funnel
    FitOptions options_;
    FinalSink onFinal_;
    std::function<void(const FitFrame&)> onFit_;
    FitSequence seq_;
    std::deque<Mask> masks_;                  // of frames emitted_ .. end
    size_t emitted_ = 0;                      // frames handed on
    std::vector<size_t> good_;                // indices of the frames with a funnel
    std::vector<std::vector<double>> packed_;  // their own fits' parameters (before smoothing)
    std::optional<FunnelParams> previous_;    // last good fit, the next frame's warm start
    bool finished_ = false;
};

}  // namespace tornado
