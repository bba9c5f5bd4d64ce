// Shots and camera motion through fitClip: a clip filmed by a moving virtual camera (synth's
// pan, zoom, roll, jitter and drifting cloud) against the same clip from a steady camera, a clip
// with cuts, and what the 3D stages get out of fit.json (selectShot).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "../common/scratch_dir.h"
#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/fit/fit_clip.h"
#include "tornado/fit/revolute_model.h"
#include "tornado/fit/sequence_fitter.h"
#include "tornado/footage/footage.h"
#include "tornado/synth/synth_clip.h"
#include "tornado/synth/virtual_camera.h"

using namespace tornado;
namespace fs = std::filesystem;

namespace {

SynthOptions clipOptions() {
    SynthOptions o;
    o.width = 480;
    o.height = 270;
    o.frames = 30;
    o.video = false;  // PNGs: the camera's effect alone, not the codec's
    return o;
}

SynthOptions moving(SynthOptions o) { return handheldCamera(o); }

/// Writes `o`'s clip under `dir/name` and fits it (no pictures).
FitSequence fitSynth(const std::string& dir, const std::string& name, const SynthOptions& o) {
    const fs::path out = fs::path(dir) / name;
    const SynthOutputs synth = writeSynthClip((out / "synth").string(), o);
    Footage footage(synth.clip);
    ClipFitJob job;
    job.footage = &footage;
    job.silhouetteDir = (out / "silhouettes").string();
    job.fitDir = (out / "fit").string();
    job.fps = footage.fps();
    job.sourceClip = synth.clip;
    job.pictures = FitPictures{false, false, false, false};
    fitClip(job);
    return readFitJson((out / "fit" / "fit.json").string());
}

double meanIoU(const FitSequence& s) {
    double sum = 0;
    for (const FitFrame& f : s.frames) sum += f.iou;
    return sum / double(s.frames.size());
}

Point2 basePoint(const FunnelParams& p) { return {p.centreX(0), p.levelY(0)}; }
Point2 topPoint(const FunnelParams& p) { return {p.centreX(p.segments()), p.levelY(p.segments())}; }

double rms(const std::vector<double>& d) {
    double s = 0;
    for (double v : d) s += v * v;
    return std::sqrt(s / double(d.size()));
}

}  // namespace

TEST(Shots, AMovingCameraIsStabilisedAsWellAsByTheTrueMotionAndFitsAsWellAsASteadyOne) {
    test::ScratchDir dir("tornadovdb_shots_camera");
    const SynthOptions steadyOptions = clipOptions(), movingOptions = moving(clipOptions());
    const FitSequence steady = fitSynth(dir.path(), "steady", steadyOptions);
    const FitSequence seq = fitSynth(dir.path(), "moving", movingOptions);
    ASSERT_EQ(seq.shots.size(), 1u) << describeShots(seq.shots);
    ASSERT_EQ(seq.frames.size(), steady.frames.size());

    // Fit quality does not suffer from the camera.
    const double iouSteady = meanIoU(steady), iouMoving = meanIoU(seq);
    std::printf("mean fit IoU: steady camera %.4f, moving camera %.4f (difference %+.4f)\n", iouSteady, iouMoving,
                iouMoving - iouSteady);
    EXPECT_NEAR(iouMoving, iouSteady, 0.01);

    // The funnel's base and top mapped into the reference frame by the estimated camera and by the
    // true one, and how far each is from the steady camera's fit (the scene's own motion).
    const Affine2 sceneFromReference = synthSceneFromFrame(movingOptions, seq.shots[0].reference);
    std::vector<double> baseGap, topGap, baseEst, baseTrue, topEst, topTrue;
    for (size_t i = 0; i < seq.frames.size(); ++i) {
        const FitFrame& f = seq.frames[i];
        const Affine2 truth = sceneFromReference.inverse() * synthSceneFromFrame(movingOptions, f.frame);
        const FunnelParams& p = f.params;
        const Point2 be = f.toReference(basePoint(p)), bt = truth(basePoint(p));
        const Point2 te = f.toReference(topPoint(p)), tt = truth(topPoint(p));
        baseGap.push_back(std::hypot(be.x - bt.x, be.y - bt.y));
        topGap.push_back(std::hypot(te.x - tt.x, te.y - tt.y));
        // The steady clip's funnel, in the scene's pixels = the reference's up to sceneFromReference.
        const Affine2 refFromScene = sceneFromReference.inverse();
        const Point2 bs = refFromScene(basePoint(steady.frames[i].params)), ts = refFromScene(topPoint(steady.frames[i].params));
        baseEst.push_back(std::hypot(be.x - bs.x, be.y - bs.y));
        baseTrue.push_back(std::hypot(bt.x - bs.x, bt.y - bs.y));
        topEst.push_back(std::hypot(te.x - ts.x, te.y - ts.y));
        topTrue.push_back(std::hypot(tt.x - ts.x, tt.y - ts.y));
    }
    std::printf("stabilised trajectories, estimated vs true camera: base %.3f px RMS, top %.3f px RMS; against the "
                "steady clip's fit: base %.3f (true camera %.3f), top %.3f (true camera %.3f) px RMS\n",
                rms(baseGap), rms(topGap), rms(baseEst), rms(baseTrue), rms(topEst), rms(topTrue));
    EXPECT_LE(rms(baseGap), 1.0);
    EXPECT_LE(rms(topGap), 1.0);
    EXPECT_LE(rms(baseEst), rms(baseTrue) + 1.0);
    EXPECT_LE(rms(topEst), rms(topTrue) + 1.0);

    // selectShot hands the 3D stages those stabilised parameters, at the identity camera.
    const FitSequence stable = selectShot(seq, "longest", "fit.json");
    ASSERT_EQ(stable.frames.size(), seq.frames.size());
    const FitFrame& last = seq.frames.back();
    const Point2 b = basePoint(stable.frames.back().params), want = last.toReference(basePoint(last.params));
    EXPECT_NEAR(b.x, want.x, 0.05);
    EXPECT_NEAR(b.y, want.y, 0.05);
    EXPECT_TRUE(stable.frames.back().toReference.isIdentity());
}

TEST(Shots, CutsStartShotsWithinAFrameAndEachShotIsFittedColdAndSelectable) {
    test::ScratchDir dir("tornadovdb_shots_cuts");
    SynthOptions o = moving(clipOptions());
    o.cutEvery = 8;  // cuts before frames 9, 17, 25
    const FitSequence seq = fitSynth(dir.path(), "cuts", o);
    ASSERT_EQ(seq.shots.size(), 4u) << describeShots(seq.shots);
    for (size_t i = 0; i < seq.shots.size(); ++i) {
        EXPECT_NEAR(seq.shots[i].first, 1 + 8 * int(i), 1) << describeShots(seq.shots);
        EXPECT_EQ(seq.shots[i].reference, seq.shots[i].first);
    }
    std::printf("cuts before frames 9, 17, 25 found as: %s\n", describeShots(seq.shots).c_str());
    for (const FitFrame& f : seq.frames) {
        const bool first = std::any_of(seq.shots.begin(), seq.shots.end(), [&](const Shot& s) { return s.first == f.frame; });
        EXPECT_EQ(f.warmStarted, !first) << "frame " << f.frame;  // cold at every shot's first frame only
        EXPECT_GT(f.iou, 0.95) << "frame " << f.frame;
    }
    // The 3D stages take one shot: the longest (the first of equals), or the one asked for.
    EXPECT_EQ(selectShot(seq, "longest", "fit.json").frames.front().frame, seq.shots[0].first);
    const FitSequence third = selectShot(seq, "3", "fit.json");
    EXPECT_EQ(third.frames.front().frame, seq.shots[2].first);
    EXPECT_EQ(third.frames.back().frame, seq.shots[2].last);
    try {
        selectShot(seq, "7", "cuts/fit.json");
        FAIL() << "no error";
    } catch (const UsageError& e) {
        const std::string m = e.what();
        EXPECT_NE(m.find("cuts/fit.json: --shot 7: there is no such shot"), std::string::npos) << m;
        EXPECT_NE(m.find("shot 4: frames"), std::string::npos) << m;
    }
}

TEST(Shots, FitJsonKeepsShotsAndCamerasAndRefusesSingleFrameShotsFor3D) {
    test::ScratchDir dir("tornadovdb_shots_json");
    FitSequence seq;
    seq.imageWidth = 480;
    seq.imageHeight = 270;
    seq.fps = 24;
    seq.segments = 2;
    for (int f = 1; f <= 4; ++f) {
        FitFrame fr;
        fr.frame = f;
        fr.params = FunnelParams::unpack({240, 200, 120, -5, -10, -20, 5, 10, 20}, 2);
        fr.toReference = Affine2::similarity(1.01, 0.01 * f, f, -f, 240, 135);
        seq.frames.push_back(fr);
    }
    seq.shots = {{1, 1, 1}, {2, 2, 2}, {3, 3, 3}, {4, 4, 4}};  // a whip pan: nothing registered
    const std::string path = (fs::path(dir.path()) / "fit.json").string();
    writeFitJson(path, seq);
    const FitSequence back = readFitJson(path);
    ASSERT_EQ(back.shots.size(), 4u);
    EXPECT_EQ(back.frames[2].shot, 2);
    EXPECT_EQ(back.frames[2].toReference.m, seq.frames[2].toReference.m);
    try {
        readFitShot(path, "longest");
        FAIL() << "no error";
    } catch (const InputError& e) {
        const std::string m = e.what();
        EXPECT_NE(m.find(path), std::string::npos) << m;
        EXPECT_NE(m.find("single frame"), std::string::npos) << m;
        EXPECT_NE(m.find("frames 1, 2, 3, 4"), std::string::npos) << m;
    }
    // A fit of one frame is a still funnel.
    FitSequence one = seq;
    one.frames.resize(1);
    one.shots = {{1, 1, 1}};
    EXPECT_EQ(selectShot(one, "longest", "one.json").frames.size(), 1u);
    // Shots must cover the frames, in order; cameras must be invertible 2x3 matrices.
    nlohmann::json j = fitToJson(seq);
    j["shots"] = {{{"first", 1}, {"last", 2}, {"reference", 1}}};
    EXPECT_THROW(fitFromJson(j, "f.json"), InputError);
    j = fitToJson(seq);
    j["shots"][1]["reference"] = 7;
    try {
        fitFromJson(j, "f.json");
        FAIL() << "no error";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("shots[1].reference: found 7"), std::string::npos) << e.what();
    }
    j = fitToJson(seq);
    j["frames"][1]["camera"]["to_reference"] = {{0, 0, 1}, {0, 0, 2}};
    try {
        fitFromJson(j, "f.json");
        FAIL() << "no error";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("frames[1] (frame 2).camera.to_reference"), std::string::npos) << e.what();
    }
    // A fit.json without "shots": one shot, no camera motion.
    j = fitToJson(seq);
    j.erase("shots");
    for (auto& f : j["frames"]) f.erase("camera");
    const FitSequence old = fitFromJson(j, "old.json");
    EXPECT_TRUE(old.shots.empty());
    EXPECT_EQ(selectShot(old, "longest", "old.json").frames.size(), 4u);
}

TEST(Shots, StabilisedParamsMapTheBaseTopAndWidthsBySimilarity) {
    const FunnelParams p = FunnelParams::unpack({200, 220, 100, -4, -8, -16, 6, 10, 18}, 2);
    const Affine2 a = Affine2::similarity(1.25, 0, 10, -5, 240, 135);  // zoom and shift, no roll
    const FunnelParams q = stabilisedParams(p, a);
    const Point2 base = a({p.x, p.y});
    EXPECT_NEAR(q.x, base.x, 1e-9);
    EXPECT_NEAR(q.y, base.y, 1e-9);
    EXPECT_NEAR(q.height, 1.25 * p.height, 1e-9);
    for (int k = 0; k <= 2; ++k) {
        EXPECT_NEAR(q.width(k), 1.25 * p.width(k), 1e-9);
        EXPECT_NEAR(q.centreX(k), a({p.centreX(k), p.levelY(k)}).x, 1e-9);
    }
    EXPECT_EQ(stabilisedParams(p, Affine2()).pack(), p.pack());
}

// Temporal smoothing and held frames stay inside their shot: the frames either side of a cut are
// smoothed over their own shot's frames only (a wide funnel before the cut, a thin one after it:
// neither takes anything of the other), and a frame without a funnel right after the cut holds
// its own shot's funnel, not the nearer one of the shot before. Frame by frame (SequenceFitter)
// as over the whole sequence (smoothSequence).
TEST(Shots, SmoothingAndHeldFramesDoNotReachAcrossACut) {
    const int W = 160, H = 120;
    const FunnelParams wide = FunnelParams::unpack({80, 110, 90, -6, -15, -30, 6, 15, 30}, 2);
    const FunnelParams thin = FunnelParams::unpack({60, 110, 90, -3, -4, -6, 3, 4, 6}, 2);
    FitOptions o;
    o.segments = 2;
    o.hierarchy = {2};
    // Shot 1: frames 1-5 wide; shot 2: frame 6 empty, frames 7-10 thin.
    const auto fitAll = [&](double sigma, std::vector<FitFrame>* streamed, std::vector<Mask>* masks) {
        FitOptions oo = o;
        oo.smoothSigma = sigma;
        SequenceFitter fitter(oo, [&](const FitFrame& f, const Mask&) {
            if (streamed) streamed->push_back(f);
        });
        for (int f = 1; f <= 10; ++f) {
            FrameCamera cam;
            cam.frame = f;
            cam.shot = f <= 5 ? 0 : 1;
            cam.shotStart = f == 1 || f == 6;
            const Mask m = f == 6 ? Mask(W, H, 1, 0) : rasterizeModel(f <= 5 ? wide : thin, W, H);
            if (masks) masks->push_back(m);
            fitter.add(m, f, &cam);
        }
        return fitter.finish();
    };
    std::vector<FitFrame> streamed;
    std::vector<Mask> masks;
    const FitSequence own = fitAll(0, nullptr, nullptr);
    const FitSequence seq = fitAll(1.5, &streamed, &masks);
    ASSERT_EQ(streamed.size(), 10u);
    FitSequence whole = own;
    smoothSequence(whole, masks, 1.5);
    // Each shot is one funnel throughout, so smoothed within its shot a frame keeps its own fit;
    // smoothed across the cut, frames 4, 5, 7 and 8 would take tens of per cent of the other.
    const auto expectOwnShot = [&](const FitSequence& s, const char* what) {
        for (size_t i = 0; i < s.frames.size(); ++i) {
            const FitFrame& f = s.frames[i];
            const FitFrame& g = own.frames[f.frame == 6 ? 6 : i];  // frame 6 holds its shot's funnel
            EXPECT_NEAR(f.params.width(0), g.params.width(0), 0.3) << what << " frame " << f.frame;
            EXPECT_NEAR(f.params.width(2), g.params.width(2), 0.3) << what << " frame " << f.frame;
            EXPECT_NEAR(f.params.x, g.params.x, 0.3) << what << " frame " << f.frame;
        }
    };
    expectOwnShot(seq, "frame by frame");
    expectOwnShot(whole, "whole sequence");
    EXPECT_NEAR(own.frames[9].params.width(2), thin.width(2), 1.5);
    EXPECT_NEAR(own.frames[0].params.width(2), wide.width(2), 1.5);
    EXPECT_TRUE(seq.frames[5].held);
    EXPECT_TRUE(own.frames[5].held);
    EXPECT_NEAR(own.frames[5].params.width(2), own.frames[6].params.width(2), 1e-9);  // not frame 5's
}
