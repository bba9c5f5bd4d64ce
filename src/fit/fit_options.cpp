// The `fit` section's option table and FitOptions' validation (core/option_table.h).
#include "tornado/fit/fitter.h"

namespace tornado {

const EnumNames& warmOptimizerNames() {
    static const EnumNames n("warm optimizer", {"blockwise", "simplex"});
    return n;
}

const OptionTable<FitOptions>& fitTable() {
    static const OptionTable<FitOptions> t = [] {
        using F = FitOptions;
        OptionTable<F> t("fit");
        t.value("segments", &F::segments, "segments Ns of the fitted model", {1, 200}, "--segments");
        t.value("hierarchy", &F::hierarchy, "first-frame levels, ascending, ending at segments", {1, 200},
                "--hierarchy");
        t.value("max_width_fraction", &F::maxWidthFraction,
                "constraint (c): funnel width at most this fraction of the image width", {0.01, 1},
                "--max-width-fraction");
        t.value("penalty_weight", &F::penaltyWeight,
                "constraint weight, XOR pixels per pixel of violation and row of a segment", {0, 1e6},
                "--penalty-weight");
        t.value("monotone_weight", &F::monotoneWeight, "constraint (d) weight (widths non-decreasing upward)", {0, 1e6},
                "--monotone-weight");
        t.value("restart_gain", &F::restartGain, "restart or sweep again only if the last gained this (relative)",
                {0, 1});
        t.value("smooth", &F::smoothSigma, "Gaussian temporal smoothing sigma in frames (0 = off)", {0, 1000},
                "--smooth");
        t.value("restarts", &F::restarts, "Nelder-Mead restarts from the best vertex, at most", {0, 100}, "--restarts");
        t.value("tolerance_px", &F::tolerancePixels, "simplex-size stop test in pixels (first frame)", {1e-6, 100},
                "--tolerance");
        t.value("warm_tolerance_px", &F::warmTolerancePixels, "stop test in pixels (warm-started frames)", {1e-6, 100},
                "--warm-tolerance");
        t.choice("warm_optimizer", &F::warmOptimizer, warmOptimizerNames(),
                 "warm-started frames: blockwise ((y, height) by a 2-D simplex, then each edge alone) or simplex "
                 "(Nelder-Mead over all parameters, as the first frame)",
                 "--warm-optimizer");
        t.value("max_evaluations", &F::maxEvaluations, "cost evaluations per level and frame, at most", {10, 1e8},
                "--max-evaluations");
        t.value("coarse_blur_px", &F::coarseBlurSigma, "mask blur at the levels before the finest (pixels)", {0, 100});
        t.value("min_funnel_area", &F::minFunnelArea, "smaller silhouettes count as no funnel (pixels)", {0, 1e9});
        t.value("refit_below_iou", &F::refitBelowIoU, "a warm start below this IoU is refitted from scratch", {0, 1});
        t.check([](const F& o, const std::string& path, std::vector<std::string>& e) {
            const std::string h = OptionTable<F>::join(path, "hierarchy") + " (--hierarchy)";
            if (o.hierarchy.empty() || o.hierarchy.back() != o.segments)
                e.push_back(
                    h + ": found " +
                    (o.hierarchy.empty() ? std::string("nothing") : std::to_string(o.hierarchy.back()) + " last") +
                    ", expected ascending levels ending at segments " + std::to_string(o.segments));
            for (size_t i = 1; i < o.hierarchy.size(); ++i)
                if (o.hierarchy[i] <= o.hierarchy[i - 1]) {
                    e.push_back(h + ": found " + std::to_string(o.hierarchy[i]) + " after " +
                                std::to_string(o.hierarchy[i - 1]) + ", expected ascending levels");
                    break;
                }
        });
        return t;
    }();
    return t;
}

void FitOptions::validate() const {
    const std::vector<std::string> e = fitTable().validate(*this);
    if (e.empty()) return;
    std::string msg = "invalid fit options:";
    for (const std::string& m : e) msg += "\n  " + m;
    throw UsageError(msg);
}

}  // namespace tornado
