// The fitter on known models, synthetic clips, empty frames, fit.json and (if present) a real clip.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/image_io.h"
#include "tornado/fit/fit_io.h"
#include "tornado/fit/fitter.h"
#include "tornado/fit/sequence_fitter.h"
#include "tornado/fit/xor_cost.h"
#include "tornado/footage/footage.h"
#include "tornado/segment/segmenter.h"
#include "tornado/synth/synth_clip.h"

namespace fs = std::filesystem;

namespace tornado {
namespace {

// A cone widening upward with a bent spine, at 20 segments, for a 320x240 image.
FunnelParams coneParams(double sway = 0) {
    FunnelParams p;
    p.x = 150 + sway;
    p.y = 200.4;
    p.height = 150.7;
    for (int k = 0; k <= 20; ++k) {
        const double s = k / 20.0;
        const double centre = 12 * std::sin(3.14159 * s) - 20 * s - sway * s;
        const double r = 4 + 40 * s * s;
        p.left.push_back(centre - r);
        p.right.push_back(centre + r);
    }
    return p;
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

fs::path tempDir(const std::string& name) {
    const fs::path d = fs::temp_directory_path() / ("tornado_fit_test_" + name);
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}

TEST(Fitter, InitialisationReadsTheMask) {
    const FunnelParams truth = coneParams();
    const Mask m = rasterizeModel(truth, 320, 240);
    const FunnelParams p = initialFromMask(m, 5);
    EXPECT_EQ(p.segments(), 5);
    EXPECT_NEAR(p.y, truth.y, 1.0);
    EXPECT_NEAR(p.height, truth.height, 2.0);
    EXPECT_GT(modelIoU(p, m), 0.85);
}

TEST(Fitter, RecoversKnownParametersFromRasterizedModel) {
    const FunnelParams truth = coneParams();
    const Mask m = rasterizeModel(truth, 320, 240);
    FitOptions o;
    const FrameFitResult r = fitFrame(m, o);
    EXPECT_FALSE(r.warmStarted);
    EXPECT_GE(modelIoU(r.params, m), 0.99);
    EXPECT_NEAR(r.params.y, truth.y, 1.0);
    EXPECT_NEAR(r.params.height, truth.height, 2.0);
    EXPECT_NEAR(r.params.centreX(0), truth.centreX(0), 1.0);
    EXPECT_NEAR(r.params.width(20), truth.width(20), 2.0);
    // The hierarchy never loses what the initialisation had.
    EXPECT_LE(r.cost, XorCost(m)(initialFromMask(m, 20)));
}

TEST(Fitter, WarmStartFollowsAMovingFunnel) {
    for (WarmOptimizer method : {WarmOptimizer::Blockwise, WarmOptimizer::NelderMead}) {
        SCOPED_TRACE(method == WarmOptimizer::Blockwise ? "blockwise" : "nelder-mead");
        FitOptions o;
        o.warmOptimizer = method;
        const Mask m0 = rasterizeModel(coneParams(0), 320, 240);
        const Mask m1 = rasterizeModel(coneParams(3), 320, 240);
        const FrameFitResult cold = fitFrame(m0, o);
        const FrameFitResult warm = fitFrame(m1, o, &cold.params);
        EXPECT_TRUE(warm.warmStarted);
        EXPECT_GE(modelIoU(warm.params, m1), 0.99);
        EXPECT_LT(warm.evaluations, cold.evaluations);
        EXPECT_LE(warm.fullEvaluationEquivalents, warm.evaluations);
    }
}

// A funnel ending in a point at the ground: the fitted bottom level's edges meet there, and the
// optimiser, seeing left <= right only as a penalty, can leave them crossed by a hair (frame 19 of
// the default scene: left 10.096 px > right 10.089 px, a zero-radius mesh ring). The output holds
// the constraint strictly: every level of every frame at least kMinLevelWidthPixels wide.
TEST(Fitter, EveryLevelOfTheOutputHasAPositiveWidth) {
    std::vector<Mask> masks;
    std::vector<int> frames;
    for (int f = 0; f < 12; ++f) {
        FunnelParams p = coneParams(0.37 * f);
        for (int k = 0; k <= 20; ++k) {  // the cone narrowed linearly to a point at the bottom
            const double pinch = k / 20.0;
            const double c = 0.5 * (p.left[k] + p.right[k]), h = 0.5 * p.width(k) * pinch;
            p.left[k] = c - h;
            p.right[k] = c + h;
        }
        masks.push_back(rasterizeModel(p, 320, 240));
        frames.push_back(f + 1);
    }
    double narrowest = HUGE_VAL;
    for (WarmOptimizer method : {WarmOptimizer::Blockwise, WarmOptimizer::NelderMead}) {
        FitOptions o;
        o.warmOptimizer = method;
        const FitSequence seq = fitSequence(masks, frames, o);
        for (const FitFrame& f : seq.frames) {
            narrowest = std::min(narrowest, f.params.minimumWidth());
            EXPECT_GE(f.params.minimumWidth(), kMinLevelWidthPixels * (1 - 1e-12)) << "frame " << f.frame;
            EXPECT_GE(f.iou, 0.97) << "frame " << f.frame;
            EXPECT_NEAR(f.cost, XorCost(masks[size_t(f.frame - 1)])(f.params), 1e-9) << "frame " << f.frame;
        }
    }
    std::printf("narrowest level over the fits: %.4f px (without the projection: -0.0006)\n", narrowest);
    // The projection itself: crossed and touching levels widen about their centre, others stay.
    FunnelParams p = coneParams();
    p.left[0] = 10.096;
    p.right[0] = 10.089;
    p.left[3] = p.right[3] = -2;
    const FunnelParams q = p.withMinimumWidth();
    EXPECT_NEAR(q.width(0), kMinLevelWidthPixels, 1e-12);
    EXPECT_NEAR(q.centreX(0), p.centreX(0), 1e-12);
    EXPECT_NEAR(q.width(3), kMinLevelWidthPixels, 1e-12);
    EXPECT_EQ(q.left[5], p.left[5]);
    EXPECT_EQ(q.right[20], p.right[20]);
}

TEST(Fitter, ModelIoUEqualsRasterIoU) {
    const Mask m = rasterizeModel(coneParams(0), 320, 240);
    for (double sway : {-7.3, 0.0, 2.5, 40.0, 400.0}) {
        FunnelParams p = coneParams(sway);
        p.y += sway / 3;
        EXPECT_EQ(modelIoU(p, m), maskIoU(rasterizeModel(p, 320, 240), m)) << "sway " << sway;
    }
    EXPECT_EQ(modelIoU(coneParams(0), Mask(320, 240, 1, 0)), 0.0);
}

// The warm optimisers from the same starts on a synthetic clip: the blockwise one reaches a lower
// objective (XOR + penalties) on average for a fraction of the work.
TEST(Fitter, BlockwiseWarmFitBeatsNelderMeadFromTheSameStarts) {
    SynthOptions so;
    so.width = 320;
    so.height = 240;
    so.frames = 8;
    std::vector<Mask> masks;
    for (int f = 1; f <= so.frames; ++f) masks.push_back(renderSynthFrame(so, f).truth);
    FitOptions block, nm;
    nm.warmOptimizer = WarmOptimizer::NelderMead;
    nm.warmTolerancePixels = 0.5;  // the settings it used
    auto objective = [](const FunnelParams& p, const Mask& m, const FitOptions& o) {
        const XorCost cost(m);
        const FunnelConstraints c{m.width(), m.height(), o.maxWidthFraction, o.penaltyWeight, o.monotoneWeight};
        const std::vector<double> v = p.pack();
        return cost.evaluate(v.data(), p.segments()) + constraintPenalty(v.data(), p.segments(), c);
    };
    FunnelParams start = fitFrame(masks[0], block).params;
    double fBlock = 0, fNm = 0, workBlock = 0, workNm = 0;
    for (size_t i = 1; i < masks.size(); ++i) {
        const FrameFitResult b = fitFrame(masks[i], block, &start);
        const FrameFitResult n = fitFrame(masks[i], nm, &start);
        ASSERT_TRUE(b.warmStarted && n.warmStarted);
        fBlock += objective(b.params, masks[i], block);
        fNm += objective(n.params, masks[i], nm);
        workBlock += b.fullEvaluationEquivalents;
        workNm += n.fullEvaluationEquivalents;
        start = n.params;
    }
    std::printf("warm fits, mean objective blockwise %.2f, nelder-mead %.2f; work %.0f vs %.0f evaluations\n",
                fBlock / double(masks.size() - 1), fNm / double(masks.size() - 1), workBlock, workNm);
    EXPECT_LT(fBlock, fNm);
    EXPECT_LT(workBlock, 0.2 * workNm);
}

std::vector<double> truthIoUs(const FitSequence& seq, const std::vector<Mask>& truth) {
    std::vector<double> ious;
    for (size_t i = 0; i < seq.frames.size(); ++i) ious.push_back(modelIoU(seq.frames[i].params, truth[i]));
    return ious;
}

TEST(Fitter, SyntheticClipTruthMasks) {
    SynthOptions so;
    so.width = 320;
    so.height = 240;
    so.frames = 24;
    std::vector<Mask> masks;
    std::vector<int> frames;
    for (int f = 1; f <= so.frames; ++f) {
        masks.push_back(renderSynthFrame(so, f).truth);
        frames.push_back(f);
    }
    const FitSequence seq = fitSequence(masks, frames, FitOptions{});
    const std::vector<double> ious = truthIoUs(seq, masks);
    std::printf("synthetic truth masks: IoU median %.4f min %.4f\n", median(ious),
                *std::min_element(ious.begin(), ious.end()));
    EXPECT_GE(median(ious), 0.98);
    EXPECT_GE(*std::min_element(ious.begin(), ious.end()), 0.95);
    ASSERT_EQ(seq.frames.size(), masks.size());
    EXPECT_FALSE(seq.frames[0].warmStarted);
    int warmEvals = 0;
    for (size_t i = 1; i < seq.frames.size(); ++i) {
        EXPECT_TRUE(seq.frames[i].warmStarted) << "frame " << seq.frames[i].frame;
        warmEvals += seq.frames[i].evaluations;
    }
    EXPECT_LT(warmEvals / int(seq.frames.size() - 1), seq.frames[0].evaluations);
    for (size_t i = 0; i < seq.frames.size(); ++i) EXPECT_NEAR(seq.frames[i].iou, ious[i], 1e-12);
}

TEST(Fitter, SyntheticVideoSegmented) {
    const fs::path dir = tempDir("synth_video");
    SynthOptions so;
    so.width = 480;  // the synth default; at 320x240 the thin bottom is mostly boundary
    so.height = 360;
    so.frames = 12;
    SynthOutputs out;
    try {
        out = writeSynthClip(dir.string(), so);
    } catch (const OutputError& e) {
        GTEST_SKIP() << "cannot write the synthetic video (ffmpeg?): " << e.what();
    }
    FootageOptions fo;
    fo.workingWidth = 0;
    Footage footage(out.clip, fo);
    const SegmentResult seg = segmentFootage(footage, SegmentOptions{});
    ASSERT_EQ(seg.masks.size(), size_t(so.frames));
    const FitSequence seq = fitSequence(seg.masks, seg.frames, FitOptions{});
    std::vector<Mask> truth;
    for (int f : seg.frames) truth.push_back(renderSynthFrame(so, f).truth);
    const std::vector<double> ious = truthIoUs(seq, truth);
    std::string table;  // the segmentation's own IoU bounds what the fit can reach
    for (size_t i = 0; i < truth.size(); ++i)
        table += "frame " + std::to_string(seg.frames[i]) + " fit " + std::to_string(ious[i]) +
                 " fit vs silhouette " + std::to_string(seq.frames[i].iou) +
                 " segmentation " + std::to_string(maskIoU(seg.masks[i], truth[i])) + "\n";
    // The gates, against the TRUE silhouettes of the compressed clip with its cloud-base
    // and ground distractors: segmentation >= 0.95 on every frame, fit >= 0.98 median and >= 0.95
    // on the worst frame. The fit must also lose almost nothing on top of the segmentation.
    std::vector<double> fitVsSilhouette;
    for (size_t i = 0; i < truth.size(); ++i) {
        EXPECT_GE(maskIoU(seg.masks[i], truth[i]), 0.95) << table;
        EXPECT_GE(ious[i], maskIoU(seg.masks[i], truth[i]) - 0.02) << table;
        fitVsSilhouette.push_back(seq.frames[i].iou);
    }
    std::printf("%s", table.c_str());
    EXPECT_GE(median(fitVsSilhouette), 0.98) << table;
    EXPECT_GE(median(ious), 0.98) << table;
    EXPECT_GE(*std::min_element(ious.begin(), ious.end()), 0.95) << table;
    fs::remove_all(dir);
}

TEST(Fitter, EmptyFramesFlaggedAndHeld) {
    const Mask good0 = rasterizeModel(coneParams(0), 320, 240);
    const Mask good1 = rasterizeModel(coneParams(2), 320, 240);
    const Mask empty(320, 240, 1, 0);
    Mask speck(320, 240, 1, 0);
    speck.at(10, 10) = 255;  // below the minimum area: no funnel
    const std::vector<Mask> masks{empty, good0, speck, empty, good1};
    const FitSequence seq = fitSequence(masks, {3, 4, 5, 7, 8}, FitOptions{});
    ASSERT_EQ(seq.frames.size(), 5u);
    for (size_t i : {0, 2, 3}) {
        EXPECT_TRUE(seq.frames[i].noFunnel);
        EXPECT_TRUE(seq.frames[i].held);
        EXPECT_TRUE(seq.frames[i].params.valid());
    }
    EXPECT_FALSE(seq.frames[1].held);
    EXPECT_EQ(seq.frames[0].params.pack(), seq.frames[1].params.pack());  // only neighbour after
    EXPECT_EQ(seq.frames[2].params.pack(), seq.frames[1].params.pack());  // 5: nearer 4 than 8
    EXPECT_EQ(seq.frames[3].params.pack(), seq.frames[4].params.pack());  // 7: nearer 8
    EXPECT_TRUE(seq.frames[4].warmStarted);  // warm start skips the empty frames
    EXPECT_THROW(fitSequence({empty, empty}, {1, 2}, FitOptions{}), InputError);
}

TEST(Fitter, TemporalSmoothingReducesJitter) {
    std::vector<Mask> masks;
    std::vector<int> frames;
    for (int f = 0; f < 10; ++f) {
        masks.push_back(rasterizeModel(coneParams(f % 2 ? 2.0 : -2.0), 320, 240));
        frames.push_back(f + 1);
    }
    FitOptions o;
    const FitSequence raw = fitSequence(masks, frames, o);
    o.smoothSigma = 2;
    const FitSequence smooth = fitSequence(masks, frames, o);
    double tvRaw = 0, tvSmooth = 0;
    for (size_t i = 1; i < masks.size(); ++i) {
        tvRaw += std::abs(raw.frames[i].params.x - raw.frames[i - 1].params.x);
        tvSmooth += std::abs(smooth.frames[i].params.x - smooth.frames[i - 1].params.x);
    }
    EXPECT_LT(tvSmooth, 0.5 * tvRaw);
    EXPECT_EQ(smooth.options.at("smooth_sigma_frames"), 2.0);
}

// The sequence rules written out plainly, over the whole sequence at once: every frame fitted in
// order (warm-started from the last good fit), then each good frame smoothed over the good
// frames within 4 sigma, then each empty frame given its nearest good frame's (earlier on ties).
FitSequence batchReference(const std::vector<Mask>& masks, const std::vector<int>& frames, const FitOptions& o) {
    FitSequence seq;
    seq.frames.reserve(masks.size());  // `warm` points into it
    const FunnelParams* warm = nullptr;
    for (size_t i = 0; i < masks.size(); ++i) {
        FitFrame f;
        f.frame = frames[i];
        f.noFunnel = !hasFunnel(masks[i], o);
        if (!f.noFunnel) {
            const FrameFitResult r = fitFrame(masks[i], o, warm);
            f.params = r.params;
            f.cost = r.cost;
            f.iou = modelIoU(f.params, masks[i]);
        }
        seq.frames.push_back(f);
        if (!f.noFunnel) warm = &seq.frames.back().params;
    }
    std::vector<std::vector<double>> own;
    for (const FitFrame& f : seq.frames) own.push_back(f.params.pack());
    if (o.smoothSigma > 0)
        for (size_t i = 0; i < masks.size(); ++i) {
            if (seq.frames[i].noFunnel) continue;
            std::vector<double> sum(own[i].size(), 0.0);
            double wsum = 0;
            for (size_t j = 0; j < masks.size(); ++j) {
                const double d = frames[j] - frames[i];
                if (seq.frames[j].noFunnel || std::abs(d) > 4 * o.smoothSigma) continue;
                const double w = std::exp(-0.5 * d * d / (o.smoothSigma * o.smoothSigma));
                for (size_t k = 0; k < sum.size(); ++k) sum[k] += w * own[j][k];
                wsum += w;
            }
            for (double& v : sum) v /= wsum;
            seq.frames[i].params = FunnelParams::unpack(sum, o.segments);
            seq.frames[i].cost = XorCost(masks[i])(seq.frames[i].params);
            seq.frames[i].iou = modelIoU(seq.frames[i].params, masks[i]);
        }
    for (size_t i = 0; i < masks.size(); ++i) {
        FitFrame& f = seq.frames[i];
        if (!f.noFunnel) continue;
        size_t best = masks.size();
        for (size_t j = 0; j < masks.size(); ++j)
            if (!seq.frames[j].noFunnel && (best == masks.size() || std::abs(frames[j] - f.frame) < std::abs(frames[best] - f.frame)))
                best = j;
        f.params = seq.frames[best].params;
        f.held = true;
        f.cost = XorCost(masks[i])(f.params);
        f.iou = modelIoU(f.params, masks[i]);
    }
    return seq;
}

// A sequence with empty runs at the start, in the middle (equidistant ties included) and at the
// end, and a gap in the frame numbers.
void gappySequence(std::vector<Mask>& masks, std::vector<int>& frames) {
    const Mask empty(320, 240, 1, 0);
    const int numbers[] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 14, 15, 16, 17, 18};
    const bool funnel[] = {false, false, true, true, false, true, false, false, false, true, true, true, true, false, false};
    for (size_t i = 0; i < std::size(numbers); ++i) {
        frames.push_back(numbers[i]);
        masks.push_back(funnel[i] ? rasterizeModel(coneParams(1.5 * std::sin(0.9 * numbers[i])), 320, 240) : empty);
    }
}

TEST(SequenceFitter, EqualsTheRulesOverTheWholeSequence) {
    std::vector<Mask> masks;
    std::vector<int> frames;
    gappySequence(masks, frames);
    for (double sigma : {0.0, 1.5}) {
        FitOptions o;
        o.smoothSigma = sigma;
        const FitSequence ref = batchReference(masks, frames, o);
        std::vector<int> order;
        SequenceFitter fitter(o, [&](const FitFrame& f, const Mask& m) {
            order.push_back(f.frame);
            EXPECT_TRUE(m == masks[order.size() - 1]) << "frame " << f.frame << " handed on with another silhouette";
        });
        for (size_t i = 0; i < masks.size(); ++i) fitter.add(masks[i], frames[i]);
        const FitSequence seq = fitter.finish();
        EXPECT_EQ(order, frames) << "sigma " << sigma;
        ASSERT_EQ(seq.frames.size(), ref.frames.size());
        for (size_t i = 0; i < seq.frames.size(); ++i) {
            const FitFrame &a = seq.frames[i], &b = ref.frames[i];
            EXPECT_EQ(a.params.pack(), b.params.pack()) << "sigma " << sigma << " frame " << a.frame;
            EXPECT_EQ(a.cost, b.cost) << "sigma " << sigma << " frame " << a.frame;
            EXPECT_EQ(a.iou, b.iou) << "sigma " << sigma << " frame " << a.frame;
            EXPECT_EQ(a.noFunnel, b.noFunnel) << "frame " << a.frame;
            EXPECT_EQ(a.held, b.held) << "frame " << a.frame;
        }
        // fitSequence is the same fitter; smoothSequence applies the same smoothing afterwards.
        EXPECT_EQ(fitToJson(fitSequence(masks, frames, o))["frames"].size(), masks.size());
        FitOptions raw = o;
        raw.smoothSigma = 0;
        FitSequence later = fitSequence(masks, frames, raw);
        smoothSequence(later, masks, sigma);
        for (size_t i = 0; i < seq.frames.size(); ++i)
            EXPECT_EQ(later.frames[i].params.pack(), seq.frames[i].params.pack()) << "frame " << seq.frames[i].frame;
    }
}

TEST(SequenceFitter, HandsFramesOnAsSoonAsTheyAreFinal) {
    std::vector<Mask> masks;
    std::vector<int> frames;
    gappySequence(masks, frames);
    FitOptions o;
    std::vector<int> handedOn;
    SequenceFitter fitter(o, [&](const FitFrame& f, const Mask&) { handedOn.push_back(f.frame); });
    auto addUpTo = [&](int frame) {
        for (size_t i = 0; i < masks.size(); ++i)
            if (frames[i] == frame) fitter.add(masks[i], frames[i]);
    };
    // 1, 2 (empty) wait for 3, the first good frame; 3 and 4 are final at once.
    addUpTo(1);
    addUpTo(2);
    EXPECT_EQ(fitter.pending(), 2u);
    addUpTo(3);
    addUpTo(4);
    EXPECT_EQ(handedOn, (std::vector<int>{1, 2, 3, 4}));
    EXPECT_EQ(fitter.pending(), 0u);
    // 5 (empty) is one from 4 and no later frame can be nearer (a tie goes to the earlier): final
    // at once; so is 7 (one from 6).
    addUpTo(5);
    EXPECT_EQ(fitter.pending(), 0u);
    addUpTo(6);
    addUpTo(7);
    EXPECT_EQ(fitter.pending(), 0u);
    // 8 is two from 6, and a good 9 would be nearer: it waits until 9 (empty) makes 10 a tie.
    addUpTo(8);
    EXPECT_EQ(fitter.pending(), 1u);
    addUpTo(9);
    EXPECT_EQ(handedOn.back(), 8);
    EXPECT_EQ(fitter.pending(), 1u);  // 9: three from 6, maybe one from 10
    addUpTo(10);
    EXPECT_EQ(fitter.pending(), 0u);
    EXPECT_EQ(handedOn.back(), 10);
    for (int f : {14, 15, 16, 17, 18}) addUpTo(f);
    EXPECT_EQ(fitter.pending(), 1u);  // 18: two from 16 and maybe nearer a frame 19 or 20
    const FitSequence seq = fitter.finish();
    EXPECT_EQ(handedOn, frames);
    EXPECT_EQ(seq.frames[4].params.pack(), seq.frames[3].params.pack());  // 5 from 4
    EXPECT_EQ(seq.frames[7].params.pack(), seq.frames[5].params.pack());  // 8 from 6 (tie)
    EXPECT_EQ(seq.frames[8].params.pack(), seq.frames[9].params.pack());  // 9 from 10
    // With smoothing, a good frame waits for the frames within 4 sigma after it, no more.
    o.smoothSigma = 1;
    size_t mostPending = 0;
    SequenceFitter smooth(o, {});
    for (int f = 1; f <= 12; ++f) {
        smooth.add(rasterizeModel(coneParams(0.2 * f), 320, 240), f);
        mostPending = std::max(mostPending, smooth.pending());
    }
    EXPECT_EQ(mostPending, 4u);
    EXPECT_EQ(smooth.finish().frames.size(), 12u);
    SequenceFitter none(FitOptions{}, {});
    none.add(Mask(320, 240, 1, 0), 1);
    EXPECT_THROW(none.finish(), InputError);
}

TEST(Fitter, SameResultWhateverTheThreadCount) {
    SynthOptions so;
    so.width = 160;
    so.height = 120;
    std::vector<Mask> masks;
    for (int f = 1; f <= 4; ++f) masks.push_back(renderSynthFrame(so, f).truth);
    auto run = [&](int threads) {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
        nlohmann::json j = fitToJson(fitSequence(masks, {1, 2, 3, 4}, FitOptions{}));
        for (auto& f : j["frames"]) f.erase("seconds");  // wall time is the one varying field
        return j.dump();
    };
    EXPECT_EQ(run(1), run(2));
}

FitSequence smallSequence() {
    FitSequence seq;
    seq.imageWidth = 320;
    seq.imageHeight = 240;
    seq.fps = 24;
    seq.segments = 20;
    seq.sourceClip = "clip.mp4";
    seq.silhouetteDir = "out/silhouettes";
    seq.options = FitOptions{}.toJson();
    for (int f : {61, 62}) {
        FitFrame fr;
        fr.frame = f;
        fr.params = coneParams(f * 0.1);
        fr.cost = 120.25;
        fr.iou = 0.983;
        fr.seconds = 0.004;
        fr.evaluations = 1500;
        fr.warmStarted = f == 62;
        seq.frames.push_back(fr);
    }
    seq.frames[1].noFunnel = seq.frames[1].held = true;
    return seq;
}

TEST(FitJson, RoundTrip) {
    const fs::path dir = tempDir("json");
    const FitSequence seq = smallSequence();
    writeFitJson((dir / "fit.json").string(), seq);
    const FitSequence back = readFitJson((dir / "fit.json").string());
    EXPECT_EQ(back.imageWidth, 320);
    EXPECT_EQ(back.fps, 24);
    EXPECT_EQ(back.segments, 20);
    EXPECT_EQ(back.sourceClip, "clip.mp4");
    EXPECT_EQ(back.options, seq.options);
    ASSERT_EQ(back.frames.size(), 2u);
    for (size_t i = 0; i < 2; ++i) {
        EXPECT_EQ(back.frames[i].frame, seq.frames[i].frame);
        EXPECT_EQ(back.frames[i].params.pack(), seq.frames[i].params.pack());  // exact doubles
        EXPECT_EQ(back.frames[i].cost, seq.frames[i].cost);
        EXPECT_EQ(back.frames[i].iou, seq.frames[i].iou);
        EXPECT_EQ(back.frames[i].evaluations, seq.frames[i].evaluations);
        EXPECT_EQ(back.frames[i].noFunnel, seq.frames[i].noFunnel);
        EXPECT_EQ(back.frames[i].held, seq.frames[i].held);
        EXPECT_EQ(back.frames[i].warmStarted, seq.frames[i].warmStarted);
    }
    fs::remove_all(dir);
}

// Writes `j` to a file and expects readFitJson to throw an InputError mentioning every `needle`.
void expectBad(const fs::path& dir, const std::string& name, const std::string& text,
               const std::vector<std::string>& needles) {
    const std::string path = (dir / name).string();
    writeTextFileAtomic(path, text);
    try {
        readFitJson(path);
        ADD_FAILURE() << name << ": no error";
    } catch (const InputError& e) {
        const std::string what = e.what();
        EXPECT_NE(what.find(path), std::string::npos) << what;
        for (const std::string& n : needles) EXPECT_NE(what.find(n), std::string::npos) << name << ": " << what;
    }
}

TEST(FitJson, BadInputsNameFileKeyFoundAndExpected) {
    const fs::path dir = tempDir("bad_json");
    EXPECT_THROW(readFitJson((dir / "missing.json").string()), InputError);
    expectBad(dir, "text.json", "this is not json", {"not valid JSON"});
    const nlohmann::json good = fitToJson(smallSequence());
    auto variant = [&](const std::function<void(nlohmann::json&)>& edit) {
        nlohmann::json j = good;
        edit(j);
        return j.dump();
    };
    expectBad(dir, "format.json", variant([](auto& j) { j["format"] = "tornadovdb-synth-truth"; }),
              {"format", "tornadovdb-synth-truth", "expected \"tornadovdb-fit\""});
    expectBad(dir, "version.json", variant([](auto& j) { j["version"] = 2; }), {"version", "found 2", "expected 1"});
    expectBad(dir, "nofps.json", variant([](auto& j) { j.erase("fps"); }), {"fps", "missing"});
    expectBad(dir, "nan.json", variant([](auto& j) { j["frames"][1]["params"]["x"] = NAN; }),
              {"frame 62", "params.x", "null", "finite"});
    expectBad(dir, "negative.json", variant([](auto& j) { j["frames"][0]["params"]["height"] = -3.0; }),
              {"frame 61", "height", "-3", "> 0"});
    expectBad(dir, "cost.json", variant([](auto& j) { j["frames"][0]["cost"] = -1.0; }), {"cost", ">= 0"});
    expectBad(dir, "iou.json", variant([](auto& j) { j["frames"][0]["iou"] = 1.5; }), {"iou", "[0, 1]"});
    expectBad(dir, "levels.json", variant([](auto& j) { j["frames"][0]["params"]["left"].erase(0); }),
              {"left", "array of 20", "21"});
    expectBad(dir, "order.json", variant([](auto& j) { j["frames"][1]["frame"] = 61; }),
              {"frames[1]", "found 61", "ascending"});
    expectBad(dir, "width.json", variant([](auto& j) { j["image_width"] = -320; }), {"image_width", "-320"});
    expectBad(dir, "empty.json", variant([](auto& j) { j["frames"] = nlohmann::json::array(); }), {"frames"});
    fs::remove_all(dir);
}

int runTool(const std::string& args) {
    const std::string cmd = std::string(TORNADOVDB_EXE) + " -q " + args + " > /dev/null 2>&1";
    const int status = std::system(cmd.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(FitCommand, SilhouettesToFitJsonModelsAndOverlays) {
    const fs::path dir = tempDir("cli");
    const fs::path sil = dir / "sil", out = dir / "out";
    fs::create_directories(sil);
    SynthOptions so;
    so.width = 160;
    so.height = 120;
    for (int f : {3, 4, 6}) writeMask(framePath(sil.string(), "silhouette", f, "png"), renderSynthFrame(so, f).truth);
    writeMask(framePath(sil.string(), "silhouette", 5, "png"), Mask(160, 120, 1, 0));  // no funnel
    ASSERT_EQ(runTool("fit --silhouettes " + sil.string() + " --pngs --out " + out.string()), 0);
    const FitSequence seq = readFitJson((out / "fit.json").string());
    ASSERT_EQ(seq.frames.size(), 4u);
    EXPECT_EQ(seq.frames[0].frame, 3);
    EXPECT_EQ(seq.imageWidth, 160);
    EXPECT_EQ(seq.segments, 20);
    EXPECT_TRUE(seq.frames[2].noFunnel && seq.frames[2].held);
    for (const FitFrame& f : seq.frames) {
        EXPECT_TRUE(fs::exists(framePath(out.string(), "model", f.frame, "png")));
        EXPECT_TRUE(fs::exists(framePath(out.string(), "overlay", f.frame, "png")));
        if (!f.held) {
            EXPECT_GE(f.iou, 0.95);
        }
    }
    EXPECT_TRUE(fs::exists(out / "params.png"));
    EXPECT_TRUE(fs::exists(out / "overlay.mp4"));  // over the dimmed silhouettes, without a clip
    EXPECT_EQ(runTool("fit --silhouettes " + sil.string() + " --out " + out.string() + " --hierarchy 5,10"), 2);
    EXPECT_EQ(runTool("fit --silhouettes " + (dir / "missing").string() + " --out " + out.string()), 3);
    EXPECT_EQ(runTool("fit --silhouettes " + sil.string() + " --out " + out.string() + " --frames 1-9"), 3);
    fs::remove_all(dir);
}

TEST(Fitter, RealClipConeStatic) {
    const std::string clip = std::string(TORNADO_SHARED_DIR) + "/footage/cone_static_1080p.mp4";
    if (!fs::exists(clip)) GTEST_SKIP() << clip << " not present";
    FootageOptions fo;
    fo.frames = "1-121x24";  // 6 frames; decoding 1080p dominates the cost
    fo.workingWidth = 480;
    Footage footage(clip, fo);
    const SegmentResult seg = segmentFootage(footage, SegmentOptions{});
    const FitSequence seq = fitSequence(seg.masks, seg.frames, FitOptions{});
    ASSERT_EQ(seq.frames.size(), seg.masks.size());
    for (size_t i = 0; i < seq.frames.size(); ++i) {
        const FitFrame& f = seq.frames[i];
        SCOPED_TRACE("frame " + std::to_string(f.frame));
        ASSERT_FALSE(f.noFunnel);
        EXPECT_GE(f.iou, 0.9);
        const double ground = seg.report.frames[i].groundRow;
        std::printf("cone_static frame %d: iou %.3f, fit bottom %.1f, ground row %.1f\n", f.frame, f.iou,
                    f.params.y, ground);
        if (ground >= 0) {
            EXPECT_NEAR(f.params.y, ground, 4.0);
        }
    }
}

}  // namespace
}  // namespace tornado
