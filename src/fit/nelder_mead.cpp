// Downhill simplex with Gao-Han coefficients and restarts.
#include "tornado/fit/nelder_mead.h"

#include <algorithm>
#include <cmath>

#include "tornado/core/error.h"

namespace tornado {

NelderMeadCoefficients NelderMeadCoefficients::forDimension(int n, bool adaptive) {
    NelderMeadCoefficients c;
    if (adaptive && n > 2) {
        c.chi = 1 + 2.0 / n;
        c.gamma = 0.75 - 1.0 / (2.0 * n);
        c.sigma = 1 - 1.0 / n;
    }
    return c;
}

namespace {

// One simplex run: n+1 vertices stored row-major, values alongside.
class Simplex {
public:
    Simplex(const Objective& f, int n, const NelderMeadCoefficients& c, int& evals, int maxEvals)
        : f_(f), n_(n), c_(c), evals_(evals), maxEvals_(maxEvals),
          v_(size_t(n + 1) * size_t(n)), fv_(size_t(n + 1)), sum_(size_t(n)), centroid_(size_t(n)),
          trial_(size_t(n)), trial2_(size_t(n)) {}

    void init(const std::vector<double>& x0, const std::vector<double>& steps, double f0) {
        for (int i = 0; i <= n_; ++i) {
            double* xi = vertex(i);
            std::copy(x0.begin(), x0.end(), xi);
            if (i > 0) xi[i - 1] += steps[size_t(i - 1)];
            fv_[size_t(i)] = i == 0 ? f0 : eval(xi);
        }
        resum();
    }

    // Runs until the size test or the budget; returns true when converged.
    bool run(double tolerance) {
        const int checkEvery = std::max(1, n_ / 4);
        for (int iter = 0;; ++iter) {
            order();
            if (iter % checkEvery == 0 && size() <= tolerance) return true;
            if (evals_ >= maxEvals_) return false;
            step();
        }
    }

    const double* best() const { return vertex(best_); }
    double bestValue() const { return fv_[size_t(best_)]; }

private:
    double* vertex(int i) { return v_.data() + size_t(i) * size_t(n_); }
    const double* vertex(int i) const { return v_.data() + size_t(i) * size_t(n_); }
    double eval(const double* x) {
        ++evals_;
        const double y = f_(x);
        return std::isnan(y) ? HUGE_VAL : y;
    }

    // Best, worst and second-worst by one scan; ties broken by index (deterministic).
    void order() {
        best_ = worst_ = 0;
        for (int i = 1; i <= n_; ++i) {
            if (fv_[size_t(i)] < fv_[size_t(best_)]) best_ = i;
            if (fv_[size_t(i)] >= fv_[size_t(worst_)]) worst_ = i;
        }
        second_ = worst_ == 0 ? 1 : 0;
        for (int i = 0; i <= n_; ++i)
            if (i != worst_ && fv_[size_t(i)] > fv_[size_t(second_)]) second_ = i;
    }

    // Max-norm distance of the vertices from the best one.
    double size() const {
        double s = 0;
        const double* b = vertex(best_);
        for (int i = 0; i <= n_; ++i) {
            const double* xi = vertex(i);
            for (int j = 0; j < n_; ++j) s = std::max(s, std::abs(xi[j] - b[j]));
        }
        return s;
    }

    // trial = centroid + t * (centroid - worst)
    void along(double t, std::vector<double>& out) const {
        const double* w = vertex(worst_);
        for (int j = 0; j < n_; ++j) out[size_t(j)] = centroid_[size_t(j)] + t * (centroid_[size_t(j)] - w[j]);
    }
    void replaceWorst(const std::vector<double>& x, double fx) {
        double* w = vertex(worst_);
        for (int j = 0; j < n_; ++j) sum_[size_t(j)] += x[size_t(j)] - w[j];
        std::copy(x.begin(), x.end(), w);
        fv_[size_t(worst_)] = fx;
    }
    // Exact vertex sum; between shrinks it is updated incrementally (O(n) per step, not O(n^2)).
    void resum() {
        std::fill(sum_.begin(), sum_.end(), 0.0);
        for (int i = 0; i <= n_; ++i) {
            const double* xi = vertex(i);
            for (int j = 0; j < n_; ++j) sum_[size_t(j)] += xi[j];
        }
    }

    void step() {
        // Centroid of all vertices but the worst.
        const double* w = vertex(worst_);
        for (int j = 0; j < n_; ++j) centroid_[size_t(j)] = (sum_[size_t(j)] - w[j]) / n_;

        along(c_.rho, trial_);  // reflection
        const double fr = eval(trial_.data());
        if (fr < fv_[size_t(best_)]) {
            along(c_.rho * c_.chi, trial2_);  // expansion
            const double fe = eval(trial2_.data());
            if (fe < fr) replaceWorst(trial2_, fe);
            else replaceWorst(trial_, fr);
        } else if (fr < fv_[size_t(second_)]) {
            replaceWorst(trial_, fr);
        } else if (fr < fv_[size_t(worst_)]) {
            along(c_.rho * c_.gamma, trial2_);  // outside contraction
            const double fc = eval(trial2_.data());
            if (fc <= fr) replaceWorst(trial2_, fc);
            else shrink();
        } else {
            along(-c_.gamma, trial2_);  // inside contraction
            const double fc = eval(trial2_.data());
            if (fc < fv_[size_t(worst_)]) replaceWorst(trial2_, fc);
            else shrink();
        }
    }

    void shrink() {
        const std::vector<double> b(vertex(best_), vertex(best_) + n_);
        for (int i = 0; i <= n_; ++i) {
            if (i == best_) continue;
            double* xi = vertex(i);
            for (int j = 0; j < n_; ++j) xi[j] = b[size_t(j)] + c_.sigma * (xi[j] - b[size_t(j)]);
            fv_[size_t(i)] = eval(xi);
        }
        resum();
    }

    const Objective& f_;
    int n_;
    NelderMeadCoefficients c_;
    int& evals_;
    int maxEvals_;
    std::vector<double> v_, fv_, sum_, centroid_, trial_, trial2_;
    int best_ = 0, worst_ = 0, second_ = 0;
};

}  // namespace

NelderMeadResult nelderMead(const Objective& f, const std::vector<double>& x0,
                            const std::vector<double>& steps, const NelderMeadOptions& options) {
    const int n = int(x0.size());
    TORNADO_CHECK_GE(n, 1);
    TORNADO_CHECK_EQ(steps.size(), x0.size());
    const NelderMeadCoefficients c = NelderMeadCoefficients::forDimension(n, options.adaptive);
    NelderMeadResult r;
    r.x = x0;
    r.f = f(x0.data());
    r.evaluations = 1;
    Simplex simplex(f, n, c, r.evaluations, options.maxEvaluations);
    for (int attempt = 0; attempt <= options.maxRestarts; ++attempt) {
        simplex.init(r.x, steps, r.f);
        const bool converged = simplex.run(options.tolerance);
        const double gain = r.f - simplex.bestValue();
        if (simplex.bestValue() < r.f) {
            r.x.assign(simplex.best(), simplex.best() + n);
            r.f = simplex.bestValue();
        }
        r.converged = converged;
        r.restarts = attempt;
        // Restart only while the last run found something and budget remains.
        if (!converged || r.evaluations >= options.maxEvaluations) break;
        if (attempt > 0 && gain <= options.improvement * std::max(1.0, std::abs(r.f))) break;
    }
    return r;
}

}  // namespace tornado
