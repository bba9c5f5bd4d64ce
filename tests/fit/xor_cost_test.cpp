// The fast O(rows) XOR cost against its per-pixel reference and the plain binary XOR.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "tornado/fit/revolute_model.h"
#include "tornado/fit/xor_cost.h"

namespace tornado {
namespace {

// A blobby random silhouette: a few random rectangles and noise pixels.
Mask randomMask(std::mt19937_64& rng, int w, int h) {
    Mask m(w, h, 1, 0);
    std::uniform_int_distribution<int> X(0, w - 1), Y(0, h - 1);
    for (int r = 0; r < 6; ++r) {
        int x0 = X(rng), x1 = X(rng), y0 = Y(rng), y1 = Y(rng);
        if (x0 > x1) std::swap(x0, x1);
        if (y0 > y1) std::swap(y0, y1);
        for (int y = y0; y <= y1; ++y)
            for (int x = x0; x <= x1; ++x) m.at(x, y) = 255;
    }
    for (int n = 0; n < w * h / 20; ++n) m.at(X(rng), Y(rng)) ^= 255;
    return m;
}

FunnelParams randomParams(std::mt19937_64& rng, int w, int h, int ns) {
    std::uniform_real_distribution<double> U(0, 1);
    FunnelParams p;
    p.x = U(rng) * w;
    p.y = h * (0.3 + 0.9 * U(rng));  // sometimes below the image
    p.height = h * (0.1 + 0.9 * U(rng));
    for (int k = 0; k <= ns; ++k) {
        p.left.push_back(-U(rng) * 0.4 * w);
        p.right.push_back(U(rng) * 0.4 * w - 0.05 * w);  // sometimes crossing left
    }
    return p;
}

TEST(XorCost, FastEqualsPerPixelReferenceOnRandomParameters) {
    std::mt19937_64 rng(7);
    for (int trial = 0; trial < 200; ++trial) {
        const int w = 20 + int(rng() % 60), h = 20 + int(rng() % 60);
        const Mask m = randomMask(rng, w, h);
        const XorCost cost(m);
        const int ns = 1 + int(rng() % 20);
        const FunnelParams p = randomParams(rng, w, h, ns);
        const double ref = xorCostReference(m, p);
        const double fast = cost(p);
        EXPECT_NEAR(fast, ref, 1e-9 * std::max(1.0, ref)) << "trial " << trial;
    }
}

TEST(XorCost, ExactlyBinaryXorForWholePixelEnds) {
    std::mt19937_64 rng(11);
    for (int trial = 0; trial < 100; ++trial) {
        const int w = 64, h = 48;
        const Mask m = randomMask(rng, w, h);
        const XorCost cost(m);
        // Vertical segments (equal knots) with integer offsets and integer top/bottom rows:
        // every row centre sees integer interval ends, every row is fully in or out.
        const int ns = 1 + int(rng() % 8);
        FunnelParams p;
        p.x = double(rng() % 40) + 10;
        p.y = double(20 + rng() % 40);  // may extend below the image
        p.height = double(1 + rng() % 30);
        const double l = -double(rng() % 12), r = double(rng() % 12) - 2;
        p.left.assign(size_t(ns + 1), l);
        p.right.assign(size_t(ns + 1), r);
        const Mask model = rasterizeModel(p, w, h);
        EXPECT_EQ(cost(p), double(binaryXor(model, m))) << "trial " << trial;
        EXPECT_EQ(xorCostReference(m, p), double(binaryXor(model, m))) << "trial " << trial;
    }
}

TEST(XorCost, ExactForStaircaseWithIntegerEndsAtRowCentres) {
    // One segment per row: knot k at row y - k, so each row centre sits half-way between two
    // knots; knots step by 2 pixels so the midpoints are integers.
    const int w = 40, h = 30;
    std::mt19937_64 rng(3);
    const Mask m = randomMask(rng, w, h);
    FunnelParams p;
    p.x = 20;
    p.y = 25;
    p.height = 10;
    for (int k = 0; k <= 10; ++k) {
        p.left.push_back(-3.0 - 2 * k);
        p.right.push_back(2.0 + 2 * k);
    }
    EXPECT_EQ(XorCost(m)(p), double(binaryXor(rasterizeModel(p, w, h), m)));
}

TEST(XorCost, ContinuousInEveryParameter) {
    std::mt19937_64 rng(5);
    const Mask m = randomMask(rng, 60, 50);
    const XorCost cost(m);
    FunnelParams p = randomParams(rng, 60, 50, 6);
    p.y = 45;
    p.height = 30;
    std::vector<double> v = p.pack();
    const double c0 = cost.evaluate(v.data(), 6);
    for (size_t i = 0; i < v.size(); ++i) {
        std::vector<double> q = v;
        q[i] += 1e-6;
        // Piecewise linear: the change is bounded by (rows or columns) * delta.
        EXPECT_NEAR(cost.evaluate(q.data(), 6), c0, 1e-6 * 60 * 50) << "parameter " << i;
    }
}

TEST(XorCost, RefinementKeepsCoverageAndCost) {
    std::mt19937_64 rng(9);
    for (int trial = 0; trial < 20; ++trial) {
        const Mask m = randomMask(rng, 50, 50);
        const FunnelParams p = randomParams(rng, 50, 50, 5);
        const FunnelParams r = p.refined();
        EXPECT_EQ(r.segments(), 10);
        EXPECT_EQ(rasterizeModel(p, 50, 50), rasterizeModel(r, 50, 50));
        EXPECT_NEAR(XorCost(m)(r), XorCost(m)(p), 1e-9 * XorCost(m)(p));
        const FunnelParams back = FunnelParams::unpack(r.pack(), 10);
        EXPECT_EQ(back.left, r.left);
    }
}

TEST(XorCost, PerfectModelCostsZero) {
    FunnelParams p;
    p.x = 30;
    p.y = 40;
    p.height = 30;
    p.left = {-3, -3, -3, -3};  // whole-pixel ends: the rasterised model is exact
    p.right = {4, 4, 4, 4};
    const Mask m = rasterizeModel(p, 64, 48);
    EXPECT_EQ(XorCost(m)(p), 0.0);
    EXPECT_EQ(binaryXor(m, m), 0u);
}

TEST(XorCost, PenaltyZeroInsideAndPositiveOutside) {
    FunnelConstraints c{100, 80, 0.5, 2.0};
    FunnelParams p;
    p.x = 50;
    p.y = 70;
    p.height = 50;
    p.left = {-2, -5, -10};
    p.right = {2, 5, 10};
    std::vector<double> v = p.pack();
    EXPECT_EQ(constraintPenalty(v.data(), 2, c), 0.0);
    FunnelParams wide = p;
    wide.right[2] = 60;  // (a) outside and (c) too wide
    v = wide.pack();
    EXPECT_GT(constraintPenalty(v.data(), 2, c), 0.0);
    FunnelParams shrinking = p;
    shrinking.left[2] = -1;  // (d) width decreasing upward
    shrinking.right[2] = 3;
    v = shrinking.pack();
    EXPECT_GT(constraintPenalty(v.data(), 2, c), 0.0);
    FunnelParams tall = p;
    tall.height = 75;  // (b) top above the image
    v = tall.pack();
    EXPECT_GT(constraintPenalty(v.data(), 2, c), 0.0);
}

TEST(IncrementalObjective, MatchesFullEvaluationAsLevelsMove) {
    std::mt19937_64 rng(13);
    std::uniform_real_distribution<double> U(-1, 1);
    for (int trial = 0; trial < 50; ++trial) {
        const int w = 20 + int(rng() % 60), h = 20 + int(rng() % 60);
        const Mask m = randomMask(rng, w, h);
        const XorCost cost(m);
        const int ns = 1 + int(rng() % 20);
        const FunnelConstraints c{w, h, 0.3 + 0.5 * (U(rng) + 1) / 2, 2.0, 0.5};
        std::vector<double> v = randomParams(rng, w, h, ns).pack();
        auto full = [&](const std::vector<double>& q) {
            return cost.evaluate(q.data(), ns) + constraintPenalty(q.data(), ns, c);
        };
        IncrementalObjective obj(cost, c, ns);
        obj.reset(v.data());
        ASSERT_NEAR(obj.value(), full(v), 1e-9 * std::max(1.0, full(v))) << "trial " << trial;
        for (int move = 0; move < 40; ++move) {
            const int k = int(rng() % size_t(ns + 1));
            const double l = obj.left(k) + 4 * U(rng), r = obj.right(k) + (rng() % 2 ? 4 * U(rng) : 0.0);
            std::vector<double> q = obj.point();
            q[size_t(3 + k)] = l;
            q[size_t(3 + ns + 1 + k)] = r;
            EXPECT_NEAR(obj.tryLevel(k, l, r), full(q), 1e-9 * std::max(1.0, full(q)))
                << "trial " << trial << " move " << move;
            EXPECT_EQ(obj.point(), v);  // trying leaves the point alone
            if (rng() % 2) {
                obj.setLevel(k, l, r);
                v = q;
                EXPECT_EQ(obj.point(), v);
                EXPECT_NEAR(obj.value(), full(v), 1e-9 * std::max(1.0, full(v)));
            }
        }
        // The work counter: a reset computes the covered rows, tries add their two segments'.
        const long long before = obj.rowsEvaluated();
        obj.reset(v.data());
        EXPECT_EQ(obj.rowsEvaluated() - before, obj.coveredRows());
        EXPECT_LE(obj.coveredRows(), h);
    }
}

TEST(XorCost, ModelIoUFromPrefixSumsIsExact) {
    std::mt19937_64 rng(17);
    for (int trial = 0; trial < 100; ++trial) {
        const int w = 20 + int(rng() % 60), h = 20 + int(rng() % 60);
        const Mask m = trial % 10 == 0 ? Mask(w, h, 1, 0) : randomMask(rng, w, h);
        const FunnelParams p = randomParams(rng, w, h, 1 + int(rng() % 20));
        const double raster = maskIoU(rasterizeModel(p, w, h), m);
        EXPECT_EQ(XorCost(m).modelIoU(p), raster) << "trial " << trial;
    }
}

}  // namespace
}  // namespace tornado
