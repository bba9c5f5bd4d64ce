// Nelder-Mead on classic test functions in 10-40 dimensions.
#include <gtest/gtest.h>

#include <cmath>

#include "tornado/fit/nelder_mead.h"

namespace tornado {
namespace {

TEST(NelderMead, GaoHanCoefficients) {
    const auto c = NelderMeadCoefficients::forDimension(43, true);
    EXPECT_DOUBLE_EQ(c.rho, 1.0);
    EXPECT_NEAR(c.chi, 1.0465, 1e-4);
    EXPECT_NEAR(c.gamma, 0.7384, 1e-4);
    EXPECT_NEAR(c.sigma, 0.9767, 1e-4);
    const auto classic = NelderMeadCoefficients::forDimension(2, true);
    EXPECT_DOUBLE_EQ(classic.chi, 2.0);
    EXPECT_DOUBLE_EQ(classic.sigma, 0.5);
}

TEST(NelderMead, QuadraticIn10To40Dimensions) {
    for (int n : {10, 20, 40}) {
        // Ill-conditioned diagonal quadratic with an off-centre minimum.
        const Objective f = [n](const double* x) {
            double s = 0;
            for (int i = 0; i < n; ++i) s += (1 + i % 5) * (x[i] - 0.1 * i) * (x[i] - 0.1 * i);
            return s;
        };
        NelderMeadOptions o;
        o.tolerance = 1e-7;
        o.maxEvaluations = 400000;
        o.maxRestarts = 10;
        const NelderMeadResult r =
            nelderMead(f, std::vector<double>(size_t(n), 1.0), std::vector<double>(size_t(n), 0.5), o);
        EXPECT_LT(r.f, 1e-8) << "n = " << n;
        for (int i = 0; i < n; ++i) EXPECT_NEAR(r.x[size_t(i)], 0.1 * i, 1e-4) << "n = " << n;
        EXPECT_TRUE(r.converged);
    }
}

TEST(NelderMead, Rosenbrock10Dimensions) {
    const int n = 10;
    const Objective f = [](const double* x) {
        double s = 0;
        for (int i = 0; i + 1 < n; ++i)
            s += 100 * std::pow(x[i + 1] - x[i] * x[i], 2) + std::pow(1 - x[i], 2);
        return s;
    };
    NelderMeadOptions o;
    o.tolerance = 1e-9;
    o.maxEvaluations = 500000;
    o.maxRestarts = 50;
    const NelderMeadResult r =
        nelderMead(f, std::vector<double>(size_t(n), -1.0), std::vector<double>(size_t(n), 0.5), o);
    EXPECT_LT(r.f, 1e-8) << r.evaluations << " evaluations, " << r.restarts << " restarts";
    for (double xi : r.x) EXPECT_NEAR(xi, 1.0, 1e-3);
    EXPECT_GT(r.evaluations, 1000);
}

TEST(NelderMead, RespectsEvaluationBudgetAndIsDeterministic) {
    const Objective f = [](const double* x) {
        double s = 0;
        for (int i = 0; i < 30; ++i) s += std::abs(x[i] - 3);
        return s;
    };
    NelderMeadOptions o;
    o.maxEvaluations = 500;
    const auto a = nelderMead(f, std::vector<double>(30, 0.0), std::vector<double>(30, 1.0), o);
    const auto b = nelderMead(f, std::vector<double>(30, 0.0), std::vector<double>(30, 1.0), o);
    EXPECT_LE(a.evaluations, 500 + 31);  // a shrink may finish after the budget check
    EXPECT_FALSE(a.converged);
    EXPECT_EQ(a.x, b.x);
    EXPECT_EQ(a.f, b.f);
}

}  // namespace
}  // namespace tornado
