#pragma once
/// \file nelder_mead.h
/// Downhill simplex (Nelder & Mead 1965) as the paper uses it, with the adaptive coefficients
/// of Gao & Han (2012) for high dimension, a simplex-size stop test and restarts from the best
/// vertex with a fresh simplex until a restart no longer improves.

#include <functional>
#include <vector>

namespace tornado {

/// Objective over a vector of `n` doubles (pointer to n values).
using Objective = std::function<double(const double*)>;

/// Nelder-Mead settings.
struct NelderMeadOptions {
    /// Stop when every vertex lies within this distance (max-norm, parameter units; pixels for
    /// the funnel) of the best vertex.
    double tolerance = 1e-6;
    int maxEvaluations = 20000;  ///< total budget, restarts included
    int maxRestarts = 3;         ///< fresh simplices after the first convergence
    /// A restart counts as an improvement when it lowers f by more than
    /// improvement * max(1, |f|) (relative, absolute below 1); otherwise restarts stop.
    double improvement = 1e-9;
    bool adaptive = true;  ///< Gao-Han coefficients; false: classical 1, 2, 0.5, 0.5
};

/// Outcome of a minimisation.
struct NelderMeadResult {
    std::vector<double> x;  ///< best point
    double f = 0;           ///< objective at x
    int evaluations = 0;
    int restarts = 0;        ///< fresh simplices started after the first
    bool converged = false;  ///< stopped on the size test, not the budget
};

/// Reflection, expansion, contraction and shrink coefficients.
struct NelderMeadCoefficients {
    double rho = 1, chi = 2, gamma = 0.5, sigma = 0.5;
    /// Gao-Han: rho 1, chi 1 + 2/n, gamma 0.75 - 1/(2n), sigma 1 - 1/n (classical for n <= 2).
    static NelderMeadCoefficients forDimension(int n, bool adaptive);
};

/// Minimises `f` from `x0`; the initial simplex is x0 + steps[i] e_i (steps in parameter units,
/// non-zero). Deterministic: no randomness, no threads.
NelderMeadResult nelderMead(const Objective& f, const std::vector<double>& x0,
                            const std::vector<double>& steps, const NelderMeadOptions& options = {});

}  // namespace tornado
