// Sequences: frames fitted in order (warm starts), frames without a funnel held from their
// nearest good frame, optional Gaussian smoothing over frame numbers. SequenceFitter does it
// frame by frame; fitSequence and smoothSequence are the same rules over a whole sequence.
#include "tornado/fit/sequence_fitter.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>

#include "tornado/core/error.h"
#include "tornado/fit/xor_cost.h"

namespace tornado {
namespace {

/// The frame of `good` (indices into seq.frames, ascending) nearest to frame `i` by frame number,
/// the earlier one on ties, among the good frames of i's own shot (a held frame never copies a
/// funnel from across a cut), or among all of them when its shot has none. `good` is not empty.
size_t nearestGoodIndex(const FitSequence& seq, const std::vector<size_t>& good, size_t i) {
    const int f = seq.frames[i].frame, shot = seq.frames[i].shot;
    for (const bool own : {true, false}) {
        std::optional<size_t> best;
        for (const size_t g : good) {
            if (own && seq.frames[g].shot != shot) continue;
            if (!best || std::abs(seq.frames[g].frame - f) < std::abs(seq.frames[*best].frame - f)) best = g;
        }
        if (best) return *best;
    }
    return good.front();
}

/// The smoothed parameters of good frame `good[gi]`: the Gaussian-weighted mean (weights by
/// frame-number distance, so gaps in the selection stay honest) of the own fits `packed` of the
/// good frames of its shot within 4 sigma, summed in frame order (a cut is not smoothed over).
std::vector<double> smoothedAt(const FitSequence& seq, const std::vector<size_t>& good,
                               const std::vector<std::vector<double>>& packed, size_t gi, double sigma) {
    const int centre = seq.frames[good[gi]].frame, shot = seq.frames[good[gi]].shot;
    std::vector<double> sum(packed[gi].size(), 0.0);
    double wsum = 0;
    // The window's first frame: frame numbers ascend with gj.
    size_t gj = gi;
    while (gj > 0 && std::abs(double(seq.frames[good[gj - 1]].frame - centre)) <= 4 * sigma) --gj;
    for (; gj < good.size(); ++gj) {
        const double d = seq.frames[good[gj]].frame - centre;
        if (std::abs(d) > 4 * sigma) break;
        if (seq.frames[good[gj]].shot != shot) continue;
        const double w = std::exp(-0.5 * d * d / (sigma * sigma));
        for (size_t k = 0; k < sum.size(); ++k) sum[k] += w * packed[gj][k];
        wsum += w;
    }
    for (double& v : sum) v /= wsum;
    return sum;
}

/// A frame's final parameters, and its cost and IoU against its silhouette.
void setFinal(FitFrame& f, const FunnelParams& params, const Mask& mask) {
    f.params = params;
    f.cost = XorCost(mask)(params);
    f.iou = modelIoU(params, mask);
}

[[noreturn]] void throwNoFunnel(size_t frames) {
    throw InputError("no frame has a funnel silhouette (all " + std::to_string(frames) +
                     " frames empty or below the minimum area)");
}

}  // namespace

SequenceFitter::SequenceFitter(FitOptions options, FinalSink onFinal, std::function<void(const FitFrame&)> onFit)
    : options_(std::move(options)), onFinal_(std::move(onFinal)), onFit_(std::move(onFit)) {
    options_.validate();
    seq_.segments = options_.segments;
    seq_.options = options_.toJson();
}

void SequenceFitter::add(Mask mask, int frame, const FrameCamera* camera) {
    TORNADO_CHECK(!finished_);
    if (seq_.frames.empty()) {
        seq_.imageWidth = mask.width();
        seq_.imageHeight = mask.height();
    } else {
        TORNADO_CHECK_LT(seq_.frames.back().frame, frame);
    }
    if (mask.width() != seq_.imageWidth || mask.height() != seq_.imageHeight)
        throw InputError("silhouette of frame " + std::to_string(frame) + " is " + std::to_string(mask.width()) + "x" +
                         std::to_string(mask.height()) + ", expected " + std::to_string(seq_.imageWidth) + "x" +
                         std::to_string(seq_.imageHeight) + " like the first frame");
    FitFrame f;
    f.frame = frame;
    if (camera) {
        if (camera->shotStart) previous_.reset();  // a new shot: fitted cold
        f.toReference = camera->toReference;
        f.correlationPrevious = camera->correlationPrevious;
        f.correlationReference = camera->correlationReference;
        f.shot = camera->shot;
    }
    const auto t0 = std::chrono::steady_clock::now();
    if (hasFunnel(mask, options_)) {
        FrameFitResult r = fitFrame(mask, options_, previous_ ? &*previous_ : nullptr);
        f.params = std::move(r.params);
        f.cost = r.cost;
        f.evaluations = r.evaluations;
        f.warmStarted = r.warmStarted;
        f.iou = modelIoU(f.params, mask);
    } else {
        f.noFunnel = true;
    }
    f.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!f.noFunnel) {
        previous_ = f.params;
        good_.push_back(seq_.frames.size());
        packed_.push_back(f.params.pack());
    }
    if (onFit_) onFit_(f);
    seq_.frames.push_back(std::move(f));
    masks_.push_back(std::move(mask));
    emitReady();
}

std::optional<size_t> SequenceFitter::nearestGood(size_t i) const {
    if (good_.empty()) return std::nullopt;
    if (finished_) return nearestGoodIndex(seq_, good_, i);
    // Known once a good frame after it has been fitted, or once every frame still to come is
    // farther than the good frame before it (a tie goes to the earlier frame).
    // Shots are runs of frames: once a later shot has begun, i's shot is all there.
    const int shot = seq_.frames[i].shot;
    if (seq_.frames.back().shot != shot || good_.back() > i) return nearestGoodIndex(seq_, good_, i);
    // Its shot's good frame before it, if any (else one may still come in the shot).
    if (seq_.frames[good_.back()].shot != shot) return std::nullopt;
    const int f = seq_.frames[i].frame;
    const int before = seq_.frames[good_.back()].frame;
    if (seq_.frames.back().frame + 1 - f >= f - before) return good_.back();
    return std::nullopt;
}

bool SequenceFitter::finalise(size_t i) {
    FitFrame& f = seq_.frames[i];
    const Mask& mask = masks_[i - emitted_];
    const double sigma = options_.smoothSigma;
    if (!f.noFunnel) {
        if (!(sigma > 0)) return true;
        // Final once no frame still to come can be within 4 sigma of it.
        if (!finished_ && !(seq_.frames.back().frame + 1 - f.frame > 4 * sigma)) return false;
        const size_t gi = size_t(std::lower_bound(good_.begin(), good_.end(), i) - good_.begin());
        setFinal(f, FunnelParams::unpack(smoothedAt(seq_, good_, packed_, gi, sigma), seq_.segments), mask);
        return true;
    }
    const std::optional<size_t> source = nearestGood(i);
    if (!source) return false;
    // The good frame it copies must be final itself (smoothed): it comes after i only when i
    // waits for it, so finalising it first keeps the order.
    if (*source > i) {
        const FitFrame& g = seq_.frames[*source];
        if (sigma > 0 && !finished_ && !(seq_.frames.back().frame + 1 - g.frame > 4 * sigma)) return false;
        if (sigma > 0) {
            const size_t gi = size_t(std::lower_bound(good_.begin(), good_.end(), *source) - good_.begin());
            // Computed here from the own fits, so finalising g again later gives the same values.
            const FunnelParams p = FunnelParams::unpack(smoothedAt(seq_, good_, packed_, gi, sigma), seq_.segments);
            setFinal(f, p, mask);
        } else {
            setFinal(f, g.params, mask);
        }
    } else {
        // Before i: already handed on with its final parameters.
        setFinal(f, seq_.frames[*source].params, mask);
    }
    f.held = true;
    return true;
}

void SequenceFitter::emitReady() {
    while (!masks_.empty() && finalise(emitted_)) {
        if (onFinal_) onFinal_(seq_.frames[emitted_], masks_.front());
        masks_.pop_front();
        ++emitted_;
    }
}

FitSequence SequenceFitter::finish() {
    TORNADO_CHECK(!seq_.frames.empty());
    finished_ = true;
    if (good_.empty()) throwNoFunnel(seq_.frames.size());
    emitReady();
    TORNADO_CHECK(masks_.empty());
    return std::move(seq_);
}

FitSequence fitSequence(const std::vector<Mask>& masks, const std::vector<int>& frames, const FitOptions& options,
                        const std::function<void(const FitFrame&)>& onFrame) {
    TORNADO_CHECK_EQ(masks.size(), frames.size());
    TORNADO_CHECK(!masks.empty());
    SequenceFitter fitter(options, {}, onFrame);
    for (size_t i = 0; i < masks.size(); ++i) fitter.add(masks[i], frames[i]);
    return fitter.finish();
}

void smoothSequence(FitSequence& seq, const std::vector<Mask>& masks, double sigma) {
    TORNADO_CHECK_EQ(masks.size(), seq.frames.size());
    if (!(sigma > 0)) return;
    std::vector<size_t> good;
    std::vector<std::vector<double>> packed;
    for (size_t i = 0; i < seq.frames.size(); ++i)
        if (!seq.frames[i].noFunnel) {
            good.push_back(i);
            packed.push_back(seq.frames[i].params.pack());
        }
    if (good.empty()) throwNoFunnel(seq.frames.size());
    for (size_t gi = 0; gi < good.size(); ++gi)
        setFinal(seq.frames[good[gi]], FunnelParams::unpack(smoothedAt(seq, good, packed, gi, sigma), seq.segments),
                 masks[good[gi]]);
    // Held frames follow their smoothed neighbours.
    for (size_t i = 0; i < seq.frames.size(); ++i)
        if (seq.frames[i].noFunnel) {
            setFinal(seq.frames[i], seq.frames[nearestGoodIndex(seq, good, i)].params, masks[i]);
            seq.frames[i].held = true;
        }
}

}  // namespace tornado
