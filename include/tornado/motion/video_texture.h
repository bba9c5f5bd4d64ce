#pragma once
/// \file video_texture.h
/// Extending a fitted sequence to any length with video textures (Schoedl et al. 2000) in
/// shape-parameter space: a distance matrix over the frames' parameter vectors, filtered along
/// diagonals to preserve dynamics, a future cost against dead ends, random play with seeded
/// transitions, and an offset blend after each jump that never moves the funnel faster than the
/// source footage did.

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tornado/core/option_table.h"
#include "tornado/fit/fit_io.h"

namespace tornado {

/// Settings of extendSequence. Distances are L2 norms of FunnelParams::pack() in pixels.
/// Transition i -> j has probability P_ij ~ exp(-(F_ij + c0 [j != i+1]) / sigma), with F the
/// (future) cost, sigma = sigmaFactor * the mean non-zero distance (the paper's rule) and c0 a
/// cost every jump pays, set so that a frame jumps with probability 1/meanRunFrames on average.
struct ExtendOptions {
    uint64_t seed = 1;
    double alpha = 0.995;             ///< future-cost discount, in [0, 1) (0 = no future cost)
    double exponent = 1;              ///< p: transition cost is D'^p
    double sigmaFactor = 0.1;         ///< sigma / mean non-zero D' (larger = more varied jumps)
    double meanRunFrames = 30;        ///< target mean frames between jumps (sets the jump cost)
    int minJumpFrames = 4;            ///< a jump i -> j needs |j - (i+1)| >= this (no stutters)
    int blendFrames = 8;              ///< frames over which a jump's offset eases out (at least)
    double speedFraction = 0.9;       ///< blend may move at most this fraction of the source's
                                      ///< 90th-percentile frame-to-frame change per frame
};

/// Where one output frame came from.
struct ExtendProvenance {
    int sourceIndex = 0;     ///< index into the source's frames
    int sourceFrame = 0;     ///< the source's frame number
    bool jump = false;       ///< a transition happened at this output frame
    int jumpFrom = 0;        ///< source frame number jumped from (when jump)
    double blendWeight = 0;  ///< remaining fraction of the last jump's offset, in [0, 1]
    double offsetPixels = 0; ///< L2 norm of that offset, pixels
};

/// Analysis of the source, for reports and tests.
struct ExtendStats {
    double sigma = 0;              ///< transition temperature, pixels (sigmaFactor * mean D')
    double jumpCost = 0;           ///< c0 found for meanRunFrames, pixels
    double rowJumpProbability = 0; ///< mean over the frames of P(jump), ~1/meanRunFrames
    int transitions = 0;           ///< jump candidates kept after pruning
    int jumps = 0;                 ///< jumps taken in the output
    int distinctSources = 0;       ///< distinct source frames used
    int usableSources = 0;         ///< source frames with a funnel (not noFunnel/held)
    double sourceMaxStep = 0;      ///< max L2 change between consecutive usable source frames, px
    double outputMaxStep = 0;      ///< max L2 change between consecutive output frames, px
    int sweeps = 0;                ///< future-cost iterations until convergence
};

/// An extended sequence: a FitSequence with frames 1..N plus provenance per frame.
struct ExtendResult {
    FitSequence sequence;
    std::vector<ExtendProvenance> provenance;  ///< one per output frame
    ExtendStats stats;
    ExtendOptions options;
};

/// Bytes that extending to `frames` frames of `segments` segments needs at its peak: the
/// sequence, its JSON document and the text written (an upper estimate of the measured peak).
double extendEstimateBytes(int frames, int segments);
/// Throws ResourceError naming the estimate when extendEstimateBytes() exceeds `budgetBytes`.
void checkExtendBudget(int frames, int segments, double budgetBytes = 8.0e9);

/// Extends `source` to `frames` (>= 1) frames. Frames with noFunnel or held are never played
/// (neither jumped to nor continued into). A pure function of (source, frames, options).
/// Throws InputError when fewer than 2 usable frames exist, UsageError for bad options,
/// ResourceError when the result would exceed the memory budget (checkExtendBudget).
ExtendResult extendSequence(const FitSequence& source, int frames, const ExtendOptions& options);

/// fit.json text of the result: fitToJson(sequence) plus, ignored by readFitJson, a top-level
/// "extend" section (settings and stats) and an "extend" object in every frame (provenance).
nlohmann::json extendToJson(const ExtendResult& result, const std::string& sourcePath);
/// Writes extendToJson atomically. Throws OutputError.
void writeExtendJson(const std::string& path, const ExtendResult& result, const std::string& sourcePath);

/// Largest L2 change of FunnelParams::pack() between consecutive frames (skipping pairs that
/// involve a noFunnel or held frame), pixels.
double maxParameterStep(const FitSequence& seq);

/// The `extend` section's keys and ranges (the output length is the scene's `extend.frames`).
const OptionTable<ExtendOptions>& extendTable();

}  // namespace tornado
