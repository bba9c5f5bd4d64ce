// Nelder-Mead fitting of the revolute model: hierarchy, warm starts, holds and smoothing.
#include "tornado/fit/fitter.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <optional>

#include "tornado/core/error.h"
#include "tornado/fit/nelder_mead.h"
#include "tornado/fit/xor_cost.h"

namespace tornado {

nlohmann::json FitOptions::toJson() const {
    return {{"segments", segments},
            {"hierarchy", hierarchy},
            {"max_width_fraction", maxWidthFraction},
            {"penalty_weight", penaltyWeight},
            {"monotone_weight", monotoneWeight},
            {"smooth_sigma_frames", smoothSigma},
            {"restarts", restarts},
            {"restart_gain", restartGain},
            {"tolerance_pixels", tolerancePixels},
            {"warm_tolerance_pixels", warmTolerancePixels},
            {"warm_optimizer", warmOptimizerNames()(warmOptimizer)},
            {"max_evaluations", maxEvaluations},
            {"coarse_blur_sigma_pixels", coarseBlurSigma},
            {"min_funnel_area_pixels", minFunnelArea},
            {"refit_below_iou", refitBelowIoU},
            {"optimizer", "nelder-mead (Gao-Han adaptive coefficients, restarts)"}};
}

namespace {

struct RowStats {
    int count = 0, first = 0, last = 0;  // inside pixels, first and last inside column
};

// Index of the first non-zero byte in [begin, end), or end; eight bytes at a time.
int firstNonZero(const uint8_t* r, int begin, int end) {
    int x = begin;
    for (uint64_t word = 0; x + 8 <= end; x += 8) {
        std::memcpy(&word, r + x, 8);
        if (word) break;
    }
    while (x < end && !r[x]) ++x;
    return x;
}

// Index of the last non-zero byte in [begin, end) that has one (the caller knows it does).
int lastNonZero(const uint8_t* r, int begin, int end) {
    int x = end;
    for (uint64_t word = 0; x - 8 >= begin; x -= 8) {
        std::memcpy(&word, r + x - 8, 8);
        if (word) break;
    }
    do --x;
    while (!r[x]);
    return x;
}

std::vector<RowStats> rowStats(const Mask& mask) {
    const int w = mask.width();
    std::vector<RowStats> rows(static_cast<size_t>(mask.height()));
    for (int y = 0; y < mask.height(); ++y) {
        const uint8_t* r = mask.row(y);
        const int first = firstNonZero(r, 0, w);
        if (first == w) continue;
        const int last = lastNonZero(r, first, w);
        int count = 0;
        for (int x = first; x <= last; ++x) count += r[x] != 0;
        rows[size_t(y)] = {count, first, last};
    }
    return rows;
}

// rowStats(rasterizeModel(p, width, height)) without the raster.
std::vector<RowStats> modelRowStats(const FunnelParams& p, int width, int height) {
    std::vector<RowStats> rows(static_cast<size_t>(height));
    if (p.segments() < 1 || !(p.height > 0)) return rows;
    for (int y = 0; y < height; ++y) {
        int i0 = 0, i1 = 0;
        if (rasterSpan(p, y, width, i0, i1) && i1 > i0) rows[size_t(y)] = {i1 - i0, i0, i1 - 1};
    }
    return rows;
}

bool hasFunnel(const std::vector<RowStats>& rows, const FitOptions& options) {
    double area = 0;
    int nonEmpty = 0;
    for (const RowStats& s : rows) {
        area += s.count;
        nonEmpty += s.count > 0;
    }
    return area >= options.minFunnelArea && nonEmpty >= 2;
}

// One Nelder-Mead run at the params' segment count, on XOR + constraint penalties.
int minimise(FunnelParams& p, const XorCost& cost, const FitOptions& o, double step,
             double tolerance) {
    const int ns = p.segments();
    const FunnelConstraints cons{cost.width(), cost.height(), o.maxWidthFraction, o.penaltyWeight, o.monotoneWeight};
    const Objective f = [&](const double* v) {
        return cost.evaluate(v, ns) + constraintPenalty(v, ns, cons);
    };
    std::vector<double> steps(size_t(p.dimension()), step);
    steps[2] = std::max(step, 0.03 * p.height);  // height: relative step
    NelderMeadOptions nm;
    nm.tolerance = tolerance;
    nm.maxEvaluations = o.maxEvaluations;
    nm.maxRestarts = o.restarts;
    nm.improvement = o.restartGain;
    const NelderMeadResult r = nelderMead(f, p.pack(), steps, nm);
    p = FunnelParams::unpack(r.x, ns);
    return r.evaluations;
}

// Minimises the objective along the direction (dl, dr) of level k's (left, right) offsets: a
// step both ways, doubling while it gains, halving when neither side gains, until the step is
// below `tolerance`.
void searchLevel(IncrementalObjective& obj, int k, double dl, double dr, double step, double tolerance,
                 int& evals, int maxEvals) {
    const double l0 = obj.left(k), r0 = obj.right(k);
    double t = 0, f = obj.value();
    int dir = 0;  // +1 / -1 while moving one way, 0: try both sides
    while (step >= tolerance && evals < maxEvals) {
        if (dir >= 0) {
            const double fu = obj.tryLevel(k, l0 + (t + step) * dl, r0 + (t + step) * dr);
            ++evals;
            if (fu < f) {
                t += step, f = fu, dir = 1, step *= 2;
                continue;
            }
        }
        if (dir <= 0) {
            const double fu = obj.tryLevel(k, l0 + (t - step) * dl, r0 + (t - step) * dr);
            ++evals;
            if (fu < f) {
                t -= step, f = fu, dir = -1, step *= 2;
                continue;
            }
        }
        step *= 0.5;
        dir = 0;
    }
    if (t != 0) obj.setLevel(k, l0 + t * dl, r0 + t * dr);
}

// Warm-started refinement by blocks (WarmOptimizer::Blockwise). Per sweep: (y, height) by a 2-D
// Nelder-Mead on full evaluations - moving the bottom alone means moving both, which is why
// single-coordinate steps stall there - then every edge alone, each evaluation recomputing the
// rows of the edge's two segments only. x is left alone: shifting it equals shifting every edge.
// Returns the evaluations; `work` gets their cost in full evaluations.
int refineBlockwise(FunnelParams& p, const XorCost& cost, const FitOptions& o, double& work) {
    const int ns = p.segments();
    const FunnelConstraints cons{cost.width(), cost.height(), o.maxWidthFraction, o.penaltyWeight, o.monotoneWeight};
    IncrementalObjective obj(cost, cons, ns);
    obj.reset(p.pack().data());
    int evals = 1;
    double fullEvals = 1, localRows = 0;  // work: full evaluations, rows of incremental ones
    const double step = 0.5, tolerance = o.warmTolerancePixels;
    std::vector<double> trial;
    const Objective verticalBlock = [&](const double* u) {
        trial[1] = u[0];
        trial[2] = u[1];
        return cost.evaluate(trial.data(), ns) + constraintPenalty(trial.data(), ns, cons);
    };
    while (evals < o.maxEvaluations) {
        const double before = obj.value();
        trial = obj.point();
        const double y0 = trial[1], h0 = trial[2];
        NelderMeadOptions nm;
        nm.tolerance = tolerance;
        nm.maxEvaluations = o.maxEvaluations - evals;
        nm.maxRestarts = 0;
        const NelderMeadResult r = nelderMead(verticalBlock, {y0, h0}, {step, step}, nm);
        evals += r.evaluations;
        fullEvals += r.evaluations;
        if (r.x[0] != y0 || r.x[1] != h0) {  // moved only when it lowered the objective
            trial[1] = r.x[0];
            trial[2] = r.x[1];
            obj.reset(trial.data());
            fullEvals += 1;  // the reset re-evaluates every row (of a point already evaluated)
        }
        const long long rows0 = obj.rowsEvaluated();
        for (int k = 0; k <= ns; ++k) searchLevel(obj, k, 1, 0, step, tolerance, evals, o.maxEvaluations);
        for (int k = 0; k <= ns; ++k) searchLevel(obj, k, 0, 1, step, tolerance, evals, o.maxEvaluations);
        localRows += double(obj.rowsEvaluated() - rows0) / std::max(1, obj.coveredRows());
        if (before - obj.value() <= o.restartGain * std::max(1.0, std::abs(obj.value()))) break;
    }
    p = FunnelParams::unpack(obj.point(), ns);
    work = fullEvals + localRows;
    return evals;
}

// Objective value (XOR + penalties) of `p`.
double objective(const FunnelParams& p, const XorCost& cost, const FitOptions& o) {
    const FunnelConstraints cons{cost.width(), cost.height(), o.maxWidthFraction, o.penaltyWeight, o.monotoneWeight};
    const std::vector<double> v = p.pack();
    return cost.evaluate(v.data(), p.segments()) + constraintPenalty(v.data(), p.segments(), cons);
}

// Hierarchical fit from the mask's initialisation: each level starts from the previous one
// refined (midpoints inserted, same coverage), steps halve, coarse levels see a blurred mask.
// A direct fit at the finest level from the same initialisation runs too and the better one is
// kept: coarse levels cannot follow a silhouette that narrows at the top (an oblique cloud-base
// cut) and can lead the finer ones into a worse local minimum.
FrameFitResult coldFit(const Mask& mask, const FitOptions& o, const XorCost& exact) {
    FrameFitResult r;
    FunnelParams p = initialFromMask(mask, o.hierarchy.front());
    const bool blur = o.coarseBlurSigma > 0 && o.hierarchy.size() > 1;
    const XorCost blurred = blur ? XorCost(mask, o.coarseBlurSigma) : XorCost(Mask(1, 1, 1));
    double step = 3.0;
    for (size_t level = 0; level < o.hierarchy.size(); ++level) {
        const int ns = o.hierarchy[level];
        if (level > 0) p = ns == 2 * p.segments() ? p.refined() : p.resampled(ns);
        const bool last = level + 1 == o.hierarchy.size();
        r.evaluations += minimise(p, last || !blur ? exact : blurred, o, step,
                                  last ? o.tolerancePixels : 2 * o.tolerancePixels);
        step = std::max(0.5, step * 0.5);
    }
    if (o.hierarchy.size() > 1) {
        FunnelParams direct = initialFromMask(mask, o.segments);
        r.evaluations += minimise(direct, exact, o, 1.0, o.tolerancePixels);
        if (objective(direct, exact, o) < objective(p, exact, o)) p = std::move(direct);
    }
    r.params = std::move(p);
    r.cost = exact(r.params);
    r.fullEvaluationEquivalents = r.evaluations;
    return r;
}

}  // namespace

bool hasFunnel(const Mask& mask, const FitOptions& options) {
    return hasFunnel(rowStats(mask), options);
}

namespace {

FunnelParams initialFromRows(const std::vector<RowStats>& rows, int segments) {
    TORNADO_CHECK_GE(segments, 1);
    int top = -1, bottom = -1;
    for (int y = 0; y < int(rows.size()); ++y)
        if (rows[size_t(y)].count > 0) {
            if (top < 0) top = y;
            bottom = y + 1;
        }
    TORNADO_CHECK_GE(top, 0);
    FunnelParams p;
    p.y = bottom;
    p.height = std::max(1, bottom - top);
    p.left.resize(size_t(segments + 1));
    p.right.resize(size_t(segments + 1));
    std::vector<double> a(size_t(segments + 1)), b(size_t(segments + 1));
    const double band = std::max(1.0, 0.5 * p.height / segments);
    double lastA = 0, lastB = 0;
    for (int k = 0; k <= segments; ++k) {
        // Mean extent of the rows whose centres lie within half a segment of the level.
        const double ly = p.levelY(k);
        double sa = 0, sb = 0;
        int n = 0;
        for (int y = std::max(top, int(std::floor(ly - band))); y < std::min(bottom, int(std::ceil(ly + band))); ++y) {
            const RowStats& s = rows[size_t(y)];
            if (s.count == 0 || std::abs(y + 0.5 - ly) > band) continue;
            sa += s.first;
            sb += s.last + 1;
            ++n;
        }
        if (n > 0) {
            lastA = sa / n;
            lastB = sb / n;
        } else if (k == 0) {
            const RowStats& s = rows[size_t(bottom - 1)];
            lastA = s.first;
            lastB = s.last + 1;
        }
        a[size_t(k)] = lastA;
        b[size_t(k)] = lastB;
    }
    p.x = 0.5 * (a[0] + b[0]);
    for (int k = 0; k <= segments; ++k) {
        p.left[size_t(k)] = a[size_t(k)] - p.x;
        p.right[size_t(k)] = b[size_t(k)] - p.x;
    }
    return p;
}

}  // namespace

FunnelParams initialFromMask(const Mask& mask, int segments) {
    return initialFromRows(rowStats(mask), segments);
}

double modelIoU(const FunnelParams& p, const Mask& mask) {
    // maskIoU(rasterizeModel(p, ...), mask) by rows: the same integer counts without the raster.
    size_t inter = 0, modelArea = 0;
    if (p.segments() >= 1 && p.height > 0)
        for (int y = 0; y < mask.height(); ++y) {
            int i0 = 0, i1 = 0;
            if (!rasterSpan(p, y, mask.width(), i0, i1) || i1 <= i0) continue;
            const uint8_t* r = mask.row(y);
            int n = 0;
            for (int x = i0; x < i1; ++x) n += r[x] != 0;
            inter += size_t(n);
            modelArea += size_t(i1 - i0);
        }
    const size_t uni = modelArea + maskArea(mask) - inter;
    return uni == 0 ? 1.0 : double(inter) / double(uni);
}

namespace {

// Moves the previous fit by how the silhouette moved: the mask initialisation of the new mask
// (from its row statistics `rows`) minus that of the previous model's own raster (the
// estimator's bias cancels). Kept only when it lowers the objective.
FunnelParams predictWarmStart(const FunnelParams& prev, const std::vector<RowStats>& rows, const XorCost& exact,
                              const FitOptions& o) {
    const int ns = prev.segments();
    const std::vector<RowStats> prevRows = modelRowStats(prev, exact.width(), exact.height());
    if (!hasFunnel(prevRows, o)) return prev;
    const std::vector<double> now = initialFromRows(rows, ns).pack();
    const std::vector<double> before = initialFromRows(prevRows, ns).pack();
    std::vector<double> v = prev.pack();
    for (size_t i = 0; i < v.size(); ++i) v[i] += now[i] - before[i];
    FunnelParams moved = FunnelParams::unpack(v, ns);
    return objective(moved, exact, o) < objective(prev, exact, o) ? moved : prev;
}

}  // namespace

namespace {

FrameFitResult fitFrameUnconstrained(const Mask& mask, const FitOptions& o, const FunnelParams* warm,
                                     const XorCost& exact) {
    const std::vector<RowStats> rows = rowStats(mask);
    TORNADO_CHECK(hasFunnel(rows, o));
    if (warm && warm->valid()) {
        FrameFitResult r;
        r.params = predictWarmStart(warm->segments() == o.segments ? *warm : warm->resampled(o.segments),
                                    rows, exact, o);
        r.warmStarted = true;
        if (o.warmOptimizer == WarmOptimizer::Blockwise) {
            r.evaluations = refineBlockwise(r.params, exact, o, r.fullEvaluationEquivalents);
        } else {
            r.evaluations = minimise(r.params, exact, o, 1.0, o.warmTolerancePixels);
            r.fullEvaluationEquivalents = r.evaluations;
        }
        r.cost = exact(r.params);
        if (exact.modelIoU(r.params) >= o.refitBelowIoU) return r;
        // The warm start landed badly (a jump in the footage): keep the better of both.
        FrameFitResult cold = coldFit(mask, o, exact);
        cold.evaluations += r.evaluations;
        cold.fullEvaluationEquivalents += r.fullEvaluationEquivalents;
        return cold.cost <= r.cost ? cold : r;
    }
    return coldFit(mask, o, exact);
}

}  // namespace

FrameFitResult fitFrame(const Mask& mask, const FitOptions& o, const FunnelParams* warm) {
    const XorCost exact(mask);
    FrameFitResult r = fitFrameUnconstrained(mask, o, warm, exact);
    // The optimiser sees left <= right only as a penalty, which a level can violate by a hair
    // where the silhouette ends in a point (frame 19 of the default scene: left 10.096 px >
    // right 10.089 px, a zero radius in the lofted mesh). The output is projected onto the
    // constraint, strictly: every level at least kMinLevelWidthPixels wide.
    if (r.params.minimumWidth() < kMinLevelWidthPixels) {
        r.params = r.params.withMinimumWidth();
        r.cost = exact(r.params);
    }
    return r;
}

}  // namespace tornado
