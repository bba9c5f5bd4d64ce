// Video textures over shape-parameter vectors (Schoedl, Szeliski, Salesin, Essa 2000), with an
// offset blend after each jump, so a jump does not snap the funnel's shape.
#include "tornado/motion/video_texture.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"

namespace tornado {

namespace {

using Vec = std::vector<double>;

double norm(const Vec& a) {
    double s = 0;
    for (double v : a) s += v * v;
    return std::sqrt(s);
}
double distance(const Vec& a, const Vec& b) {
    double s = 0;
    for (size_t i = 0; i < a.size(); ++i) s += (a[i] - b[i]) * (a[i] - b[i]);
    return std::sqrt(s);
}

// SplitMix64 finaliser: random numbers are a pure function of (seed, output frame).
double unitRandom(uint64_t seed, uint64_t index) {
    uint64_t z = seed * 0x9e3779b97f4a7c15ULL + index + 0x632be59bd9b4e019ULL;
    for (int i = 0; i < 2; ++i) {
        z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
        z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
        z ^= z >> 31;
    }
    return double(z >> 11) * (1.0 / 9007199254740992.0);
}

double smoothstep(double x) {
    x = std::clamp(x, 0.0, 1.0);
    return x * x * (3 - 2 * x);
}

struct Transition {
    int to = 0;
    double cost = 0;  // C_ij^p, then the future cost F_ij
    double p = 0;     // probability
};

// The analysed source: vectors, usable mask and the transition graph.
struct Graph {
    std::vector<Vec> f;
    std::vector<char> usable;
    std::vector<std::vector<Transition>> rows;  // rows[i]: allowed next frames after i
    double meanDistance = 0;                    // mean of the non-zero filtered distances D'
    int n() const { return int(f.size()); }
    bool continues(int i) const { return i + 1 < n() && usable[i + 1]; }
};

// D'_ij: the L2 distance matrix filtered along diagonals with the binomial [1,3,3,1]/8 (k = -2..1),
// renormalised where the window leaves the clip. The even, asymmetric kernel keeps a funnel
// swaying left from matching one swaying right.
std::vector<double> filteredDistances(const std::vector<Vec>& f) {
    const int n = int(f.size());
    std::vector<double> d(size_t(n) * n), out(size_t(n) * n);
    for (int i = 0; i < n; ++i)
        for (int j = i; j < n; ++j) d[size_t(i) * n + j] = d[size_t(j) * n + i] = distance(f[i], f[j]);
    const double w[4] = {1.0 / 8, 3.0 / 8, 3.0 / 8, 1.0 / 8};
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) {
            double sum = 0, wsum = 0;
            for (int k = -2; k <= 1; ++k) {
                const int a = i + k, b = j + k;
                if (a < 0 || b < 0 || a >= n || b >= n) continue;
                sum += w[k + 2] * d[size_t(a) * n + b];
                wsum += w[k + 2];
            }
            out[size_t(i) * n + j] = sum / wsum;
        }
    return out;
}

// Allowed transitions and their costs C_ij = D'_{i+1,j}^p ("show j instead of i+1"). Where i+1
// is missing or unusable, D'_{i,j-1} stands in ("j-1 looks like i").
void buildTransitions(Graph& g, const ExtendOptions& o) {
    const int n = g.n();
    const std::vector<double> dp = filteredDistances(g.f);
    auto D = [&](int a, int b) { return dp[size_t(a) * n + b]; };
    double sum = 0;
    size_t count = 0;
    for (int a = 0; a < n; ++a)
        for (int b = 0; b < n; ++b)
            if (g.usable[a] && g.usable[b] && D(a, b) > 0) {
                sum += D(a, b);
                ++count;
            }
    g.meanDistance = count ? sum / double(count) : 0;
    g.rows.assign(size_t(n), {});
    for (int i = 0; i < n; ++i) {
        if (!g.usable[i]) continue;
        for (int pass = 0; pass < 2 && g.rows[i].empty(); ++pass) {
            // Pass 1 (only for a row with no exit) drops the minimum jump length.
            const int minJump = pass == 0 ? o.minJumpFrames : 1;
            for (int j = 0; j < n; ++j) {
                if (!g.usable[j]) continue;
                if (j == i + 1) {
                    g.rows[i].push_back({j, 0, 0});
                    continue;
                }
                if (std::abs(j - (i + 1)) < minJump) continue;
                const double c = g.continues(i) ? D(i + 1, j) : D(i, std::max(j - 1, 0));
                g.rows[i].push_back({j, std::pow(c, o.exponent), 0});
            }
        }
    }
}

// Future cost (Q-learning form): F_ij = C_ij + alpha * min_k F_jk, by backward Gauss-Seidel
// sweeps on m_j = min_k F_jk until it stops changing. Replaces each cost by F_ij.
int futureCost(Graph& g, double alpha) {
    if (alpha <= 0) return 0;  // no future cost: F_ij = C_ij
    const int n = g.n();
    std::vector<double> m(size_t(n), 0.0);
    int sweep = 0;
    for (; sweep < 5000; ++sweep) {
        double change = 0, scale = 0;
        for (int i = n - 1; i >= 0; --i) {
            if (g.rows[i].empty()) continue;
            double best = HUGE_VAL;
            for (const Transition& t : g.rows[i]) best = std::min(best, t.cost + alpha * m[t.to]);
            change = std::max(change, std::fabs(best - m[i]));
            scale = std::max(scale, best);
            m[i] = best;
        }
        if (change <= 1e-10 * (1 + scale)) break;
    }
    for (auto& row : g.rows)
        for (Transition& t : row) t.cost += alpha * m[t.to];
    return sweep + 1;
}

// Keeps only jumps whose future cost is a local minimum of their row (within +-2 frames): the
// neighbours of a good transition are the same transition, slightly worse.
void pruneToLocalMinima(Graph& g) {
    for (int i = 0; i < g.n(); ++i) {
        auto& row = g.rows[i];
        std::vector<double> cost(size_t(g.n()), HUGE_VAL);
        for (const Transition& t : row) cost[t.to] = t.cost;
        std::vector<Transition> kept;
        for (const Transition& t : row) {
            bool minimum = true;
            for (int d = -2; d <= 2 && minimum && t.to != i + 1; ++d) {
                const int k = t.to + d;
                if (d == 0 || k < 0 || k >= g.n() || k == i + 1) continue;
                if (cost[k] < t.cost || (cost[k] == t.cost && k < t.to)) minimum = false;
            }
            if (minimum) kept.push_back(t);
        }
        if (!kept.empty()) row = std::move(kept);
    }
}

// Sets P_ij ~ exp(-(F_ij + c0 [j != i+1]) / sigma) and returns the mean jump probability over
// the rows that can continue. sigma (the paper's temperature) decides how much better transitions
// are preferred over worse ones; c0, a cost every jump pays on top of its own, only how often a
// jump happens (it scales the paper's odds of jumping by exp(-c0/sigma)).
double setProbabilities(Graph& g, double sigma, double jumpCost) {
    double jumpSum = 0;
    int rowsCounted = 0;
    for (int i = 0; i < g.n(); ++i) {
        auto& row = g.rows[i];
        if (row.empty()) continue;
        double lo = HUGE_VAL, total = 0, jump = 0;
        for (const Transition& t : row) lo = std::min(lo, t.cost + (t.to != i + 1 ? jumpCost : 0));
        for (Transition& t : row) {
            t.p = std::exp(-(t.cost + (t.to != i + 1 ? jumpCost : 0) - lo) / sigma);
            total += t.p;
        }
        for (Transition& t : row) {
            t.p /= total;
            if (t.to != i + 1) jump += t.p;
        }
        if (g.continues(i)) {
            jumpSum += jump;
            ++rowsCounted;
        }
    }
    return rowsCounted ? jumpSum / rowsCounted : 1;
}

// sigma = sigmaFactor * mean non-zero D' (the paper's rule: a small multiple of the average
// distance), so the choice among transitions never collapses onto one of them. The jump cost c0
// is bisected so that a frame jumps with probability 1/meanRunFrames on average over the frames
// (the mean jump probability falls monotonically with c0, from 1 to the forced jumps only). Then
// drops transitions below 1e-4 of their row's best and renormalises.
void calibrate(Graph& g, const ExtendOptions& o, ExtendStats& stats) {
    double lo = HUGE_VAL, hi = -HUGE_VAL;
    for (const auto& row : g.rows)
        for (const Transition& t : row) {
            lo = std::min(lo, t.cost);
            hi = std::max(hi, t.cost);
        }
    const double spread = hi > lo ? hi - lo : 0;
    const double sigma = std::max(o.sigmaFactor * g.meanDistance, 1e-9 * (1 + spread));
    // Beyond +-(spread + 50 sigma) every probability is already 0 or 1 to double precision.
    double c0lo = -(spread + 50 * sigma), c0hi = spread + 50 * sigma;
    const double target = 1.0 / o.meanRunFrames;
    for (int it = 0; it < 100; ++it) {
        const double mid = 0.5 * (c0lo + c0hi);
        (setProbabilities(g, sigma, mid) > target ? c0lo : c0hi) = mid;
    }
    stats.sigma = sigma;
    stats.jumpCost = 0.5 * (c0lo + c0hi);
    stats.rowJumpProbability = setProbabilities(g, sigma, stats.jumpCost);
    stats.transitions = 0;
    for (int i = 0; i < g.n(); ++i) {
        auto& row = g.rows[i];
        double best = 0, total = 0;
        for (const Transition& t : row) best = std::max(best, t.p);
        std::vector<Transition> keep;
        for (const Transition& t : row)
            if (t.p >= 1e-4 * best) keep.push_back(t);
        for (const Transition& t : keep) total += t.p;
        for (Transition& t : keep) {
            t.p /= total;
            stats.transitions += t.to != i + 1;
        }
        row = std::move(keep);
    }
}

// 90th percentile and maximum of the usable consecutive steps.
void stepStats(const Graph& g, double& p90, double& maxStep) {
    std::vector<double> steps;
    for (int i = 0; i + 1 < g.n(); ++i)
        if (g.usable[i] && g.usable[i + 1]) steps.push_back(distance(g.f[i], g.f[i + 1]));
    maxStep = steps.empty() ? 0 : *std::max_element(steps.begin(), steps.end());
    if (steps.empty()) {
        p90 = 0;
        return;
    }
    std::sort(steps.begin(), steps.end());
    p90 = steps[std::min(steps.size() - 1, size_t(0.9 * double(steps.size())))];
}

// State of random play with the offset blend.
struct Player {
    Player(const Graph& graph, const ExtendOptions& options, double speedPixels)
        : g(graph), o(options), speed(speedPixels) {}
    const Graph& g;
    const ExtendOptions& o;
    double speed;  // per-frame budget for removing the offset, pixels
    int s = 0;
    Vec delta, prev, prev2;
    double delta0 = 0;
    int tau = 0, k = 1;

    int choose(int t) const {
        const auto& row = g.rows[s];
        const bool blending = norm(delta) > 0.25 * speed;
        if (g.continues(s) && blending) return s + 1;  // let a blend finish before the next jump
        double u = unitRandom(o.seed, uint64_t(t)), acc = 0;
        for (const Transition& tr : row) {
            acc += tr.p;
            if (u < acc) return tr.to;
        }
        return row.back().to;
    }

    // Advances one output frame; returns the output vector and fills provenance.
    Vec step(int t, ExtendProvenance& pv) {
        const int j = choose(t);
        const size_t dim = prev.size();
        Vec natural(dim);  // the output if nothing changed: continue, or extrapolate at an end
        if (j == s + 1) {
            for (size_t d = 0; d < dim; ++d) natural[d] = g.f[j][d] + delta[d];
        } else {
            pv.jump = true;
            pv.jumpFrom = s;
            for (size_t d = 0; d < dim; ++d)
                natural[d] = g.continues(s) ? g.f[s + 1][d] + delta[d] : 2 * prev[d] - prev2[d];
            for (size_t d = 0; d < dim; ++d) delta[d] = natural[d] - g.f[j][d];
            delta0 = norm(delta);
            tau = 0;
            k = std::max(o.blendFrames, int(std::ceil(2 * delta0 / std::max(speed, 1e-12))));
        }
        s = j;
        ++tau;
        reduceOffset(natural);
        Vec out(dim);
        for (size_t d = 0; d < dim; ++d) out[d] = g.f[s][d] + delta[d];
        prev2 = prev;
        prev = out;
        pv.blendWeight = delta0 > 0 ? norm(delta) / delta0 : 0;
        pv.offsetPixels = norm(delta);
        return out;
    }

    // Removes part of the offset along -delta: as much as a smoothstep over k frames asks, but
    // never so much that this frame's step |a - s*u| exceeds max(speed, |a|), where a is the
    // step the source itself would make.
    void reduceOffset(const Vec& natural) {
        const double len = norm(delta);
        if (len <= 0) return;
        const size_t dim = delta.size();
        double au = 0, aa = 0;
        for (size_t d = 0; d < dim; ++d) {
            const double a = natural[d] - prev[d];
            au += a * delta[d] / len;
            aa += a * a;
        }
        const double limit = std::max(speed, std::sqrt(aa));
        const double sMax = au + std::sqrt(std::max(0.0, au * au - aa + limit * limit));
        const double e0 = smoothstep(double(tau - 1) / k), e1 = smoothstep(double(tau) / k);
        const double wanted = e0 < 1 ? len * (e1 - e0) / (1 - e0) : len;
        const double remove = std::clamp(std::min(wanted, sMax), 0.0, len);
        for (double& v : delta) v *= (len - remove) / len;
    }
};

void checkOptions(int frames, const ExtendOptions& o) {
    if (frames < 1) throw UsageError("--frames: found " + std::to_string(frames) + ", expected >= 1");
    if (!(o.alpha >= 0 && o.alpha < 1))
        throw UsageError("alpha: found " + std::to_string(o.alpha) + ", expected a value in [0, 1) (0 = no future cost)");
    if (!(o.sigmaFactor > 0 && o.sigmaFactor <= 100))
        throw UsageError("sigma factor: found " + std::to_string(o.sigmaFactor) + ", expected a value in (0, 100]");
    if (!(o.exponent > 0)) throw UsageError("exponent p: found " + std::to_string(o.exponent) + ", expected > 0");
    if (!(o.meanRunFrames > 1))
        throw UsageError("mean run: found " + std::to_string(o.meanRunFrames) + " frames, expected > 1");
    if (o.minJumpFrames < 1 || o.blendFrames < 1)
        throw UsageError("min jump / blend frames: found " + std::to_string(o.minJumpFrames) + " / " +
                         std::to_string(o.blendFrames) + ", expected >= 1");
    if (!(o.speedFraction > 0 && o.speedFraction <= 1))
        throw UsageError("speed fraction: found " + std::to_string(o.speedFraction) + ", expected (0, 1]");
}

}  // namespace

double maxParameterStep(const FitSequence& seq) {
    double best = 0;
    for (size_t i = 0; i + 1 < seq.frames.size(); ++i) {
        const FitFrame &a = seq.frames[i], &b = seq.frames[i + 1];
        if (a.noFunnel || a.held || b.noFunnel || b.held) continue;
        best = std::max(best, distance(a.params.pack(), b.params.pack()));
    }
    return best;
}

double extendEstimateBytes(int frames, int segments) {
    // Per number (2 (Ns + 1) shape values and 5 others): the FitFrame's double, the JSON value
    // and ~40 characters of indented text; per frame ~1.5 KB of keys and provenance.
    const double numbers = 2.0 * (std::max(segments, 1) + 1) + 5;
    return double(std::max(frames, 0)) * (numbers * 200.0 + 1500.0);
}

void checkExtendBudget(int frames, int segments, double budgetBytes) {
    const double bytes = extendEstimateBytes(frames, segments);
    if (bytes <= budgetBytes) return;
    throw ResourceError(overBudgetMessage("extending to " + std::to_string(frames) + " frames (" +
                                              std::to_string(segments) + " segments)",
                                          bytes, budgetBytes, " for the sequence and its JSON", "; extend to fewer frames"));
}

ExtendResult extendSequence(const FitSequence& source, int frames, const ExtendOptions& options) {
    checkOptions(frames, options);
    checkExtendBudget(frames, source.segments);
    Graph g;
    int usableCount = 0;
    for (const FitFrame& f : source.frames) {
        g.f.push_back(f.params.pack());
        g.usable.push_back(!f.noFunnel && !f.held);
        usableCount += g.usable.back();
    }
    if (usableCount < 2)
        throw InputError("fit: found " + std::to_string(usableCount) +
                         " frames with a funnel, expected at least 2 to extend");
    ExtendResult r;
    r.options = options;
    r.stats.usableSources = usableCount;
    buildTransitions(g, options);
    r.stats.sweeps = futureCost(g, options.alpha);
    pruneToLocalMinima(g);
    calibrate(g, options, r.stats);
    double p90 = 0;
    stepStats(g, p90, r.stats.sourceMaxStep);

    Player pl(g, options, options.speedFraction * p90);
    pl.s = int(std::find(g.usable.begin(), g.usable.end(), 1) - g.usable.begin());
    pl.delta.assign(g.f[0].size(), 0.0);
    pl.prev = pl.prev2 = g.f[pl.s];
    r.sequence = source;
    r.sequence.frames.clear();
    r.sequence.shots.clear();  // one shot of new frames, without camera motion
    std::vector<char> used(size_t(g.n()), 0);
    for (int t = 0; t < frames; ++t) {
        ExtendProvenance pv;
        const Vec v = t == 0 ? g.f[pl.s] : pl.step(t, pv);
        if (pv.jump) {
            pv.jumpFrom = source.frames[pv.jumpFrom].frame;
            ++r.stats.jumps;
        }
        const FitFrame& src = source.frames[pl.s];
        pv.sourceIndex = pl.s;
        pv.sourceFrame = src.frame;
        used[pl.s] = 1;
        FitFrame out;
        out.frame = t + 1;
        // A blend between two frames can narrow a level below what either had: keep the fit's
        // strict left < right (FunnelParams::withMinimumWidth).
        out.params = FunnelParams::unpack(v, source.segments).withMinimumWidth();
        out.params.height = std::max(out.params.height, 1e-3);
        out.cost = src.cost;
        out.iou = src.iou;
        r.sequence.frames.push_back(std::move(out));
        r.provenance.push_back(pv);
    }
    r.stats.distinctSources = int(std::count(used.begin(), used.end(), 1));
    r.stats.outputMaxStep = maxParameterStep(r.sequence);
    return r;
}

nlohmann::json extendToJson(const ExtendResult& r, const std::string& sourcePath) {
    nlohmann::json j = fitToJson(r.sequence);
    const ExtendOptions& o = r.options;
    const ExtendStats& s = r.stats;
    j["extend"] = {{"method", "video textures on FunnelParams::pack() (L2, pixels)"},
                   {"source", sourcePath},
                   {"seed", o.seed},
                   {"alpha", o.alpha},
                   {"exponent", o.exponent},
                   {"mean_run_frames", o.meanRunFrames},
                   {"min_jump_frames", o.minJumpFrames},
                   {"blend_frames", o.blendFrames},
                   {"speed_fraction", o.speedFraction},
                   {"sigma_factor", o.sigmaFactor},
                   {"sigma", s.sigma},
                   {"jump_cost", s.jumpCost},
                   {"transitions", s.transitions},
                   {"jumps", s.jumps},
                   {"distinct_sources", s.distinctSources},
                   {"usable_sources", s.usableSources},
                   {"source_max_step_px", s.sourceMaxStep},
                   {"output_max_step_px", s.outputMaxStep}};
    for (size_t i = 0; i < r.provenance.size(); ++i) {
        const ExtendProvenance& p = r.provenance[i];
        nlohmann::json e = {{"source_frame", p.sourceFrame},
                            {"blend_weight", p.blendWeight},
                            {"offset_px", p.offsetPixels}};
        if (p.jump) e["jump_from"] = p.jumpFrom;
        j["frames"][i]["extend"] = e;
    }
    return j;
}

void writeExtendJson(const std::string& path, const ExtendResult& result, const std::string& sourcePath) {
    writeTextFileAtomic(path, extendToJson(result, sourcePath).dump(2) + "\n");
}

}  // namespace tornado
