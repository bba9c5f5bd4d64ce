#pragma once
/// \file fitter.h
/// Fitting the segmented revolute model to silhouettes with Nelder-Mead on the continuous XOR
/// cost: the first frame hierarchically (Ns = 5 -> 10 -> 20, from an initialisation read off the
/// mask), later frames warm-started from the previous fit, empty frames held, optional temporal
/// smoothing. Sequential over frames, so results never depend on the thread count.

#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tornado/core/option_table.h"
#include "tornado/core/image.h"
#include "tornado/fit/fit_io.h"
#include "tornado/fit/revolute_model.h"

namespace tornado {

/// How warm-started frames are optimised.
enum class WarmOptimizer {
    /// Block coordinate descent: (y, height) together by a 2-D Nelder-Mead on full evaluations,
    /// then each left/right edge alone by a step search whose evaluations recompute only the
    /// rows of the edge's two segments (IncrementalObjective); sweeps until one gains less than
    /// restartGain (relative).
    Blockwise,
    /// Nelder-Mead over all 3 + 2(Ns+1) parameters with restarts (the method of the first frame).
    NelderMead,
};

/// The one spelling of each warm optimiser: blockwise, simplex (as --warm-optimizer and the
/// scene's fit.warm_optimizer spell them).
const EnumNames& warmOptimizerNames();

/// Fit settings (all lengths in pixels).
struct FitOptions {
    int segments = 20;                    ///< final Ns
    std::vector<int> hierarchy{5, 10, 20};  ///< first-frame levels, ascending, last == segments
    double maxWidthFraction = 0.6;        ///< constraint (c): width <= fraction * image width
    double penaltyWeight = 2.0;           ///< constraints (a)-(c), see FunnelConstraints::weight
    double monotoneWeight = 0.5;          ///< constraint (d), see FunnelConstraints::monotoneWeight
    double smoothSigma = 0;               ///< Gaussian temporal smoothing, frames (0 = off)
    int restarts = 3;                     ///< Nelder-Mead restarts per level (at most)
    /// Restart (Nelder-Mead) or sweep again (blockwise) only if the last gained this (relative).
    double restartGain = 1e-2;
    double tolerancePixels = 0.1;         ///< simplex-size stop test, cold (hierarchical) fits
    /// Stop test of warm-started fits: simplex size of the (y, height) block and smallest edge
    /// step (blockwise), or simplex size (Nelder-Mead; it used 0.5 as the default).
    double warmTolerancePixels = 0.1;
    WarmOptimizer warmOptimizer = WarmOptimizer::Blockwise;
    int maxEvaluations = 12000;           ///< cost evaluations per level
    double coarseBlurSigma = 1.0;         ///< mask blur at the levels before the finest (0 = off)
    double minFunnelArea = 20;            ///< smaller silhouettes count as "no funnel"
    /// A warm start whose IoU falls below this is redone from scratch (shot cut, occlusion).
    double refitBelowIoU = 0.9;

    /// Throws UsageError listing every value out of range (fitTable()) and a hierarchy that is not
    /// ascending or does not end at segments.
    void validate() const;
    nlohmann::json toJson() const;
};

/// Result of fitting one mask.
struct FrameFitResult {
    FunnelParams params;
    double cost = 0;      ///< XOR area in pixels (penalties excluded)
    int evaluations = 0;  ///< objective evaluations, full and incremental
    /// The evaluations' work in full evaluations: an incremental one counts by the share of
    /// the model's rows it recomputed.
    double fullEvaluationEquivalents = 0;
    bool warmStarted = false;
};

/// True when the mask holds a fittable silhouette (area >= minFunnelArea, at least 2 rows).
bool hasFunnel(const Mask& mask, const FitOptions& options);
/// Initial model at `segments` segments read off the mask: bottom/top silhouette rows and each
/// level's horizontal extent (averaged over the rows around the level). Requires hasFunnel.
FunnelParams initialFromMask(const Mask& mask, int segments);
/// Fits one mask; warm-starts from `warm` when given (resampled to options.segments, moved by
/// how the silhouette moved), falling back to a cold fit when the warm result's IoU is below
/// refitBelowIoU. A cold fit runs the hierarchy and a direct fit at the finest level from the
/// mask initialisation and keeps the lower objective.
FrameFitResult fitFrame(const Mask& mask, const FitOptions& options,
                        const FunnelParams* warm = nullptr);
/// IoU of the rasterised model against a mask.
double modelIoU(const FunnelParams& p, const Mask& mask);

/// Fits a sequence in frame order (frames are 1-based source numbers, ascending, one per mask).
/// Frames without a funnel get noFunnel + held with the nearest good frame's parameters
/// (earlier frame on ties); smoothing, when on, runs over the good frames. `onFrame` is called
/// after each frame's fit (before holding/smoothing). Throws InputError when no frame has a
/// funnel. SequenceFitter (sequence_fitter.h) does the same frame by frame.
FitSequence fitSequence(const std::vector<Mask>& masks, const std::vector<int>& frames,
                        const FitOptions& options,
                        const std::function<void(const FitFrame&)>& onFrame = {});

/// Gaussian smoothing over frame numbers (sigma in frames) of the non-held frames' parameters,
/// then holds and cost/IoU are recomputed against `masks` (one per frame of `seq`).
void smoothSequence(FitSequence& seq, const std::vector<Mask>& masks, double sigma);

/// The `fit` section's keys, ranges and flags.
const OptionTable<FitOptions>& fitTable();

}  // namespace tornado
