// The camera track and the shots on synthetic clips whose virtual camera is known.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "tornado/core/error.h"
#include "tornado/segment/segmenter.h"
#include "tornado/synth/synth_clip.h"
#include "tornado/track/camera_track.h"

namespace tornado {
namespace {

/// Mean distance (pixels) of a 9x5 grid of points over a w x h frame mapped by `a` and by `b`.
double gridError(const Affine2& a, const Affine2& b, int w, int h) {
    double sum = 0;
    for (int j = 0; j < 5; ++j)
        for (int i = 0; i < 9; ++i) {
            const Point2 p{(i + 0.5) * w / 9.0, (j + 0.5) * h / 5.0};
            const Point2 qa = a(p), qb = b(p);
            sum += std::hypot(qa.x - qb.x, qa.y - qb.y);
        }
    return sum / 45;
}

struct Tracked {
    std::vector<FrameCamera> cameras;
    std::vector<Shot> shots;
    std::vector<double> errors;  // grid error against the truth, per frame
};

/// Renders, segments and tracks `o`'s frames; the truth's reference is each shot's first frame.
Tracked track(const SynthOptions& o) {
    Segmenter seg(SegmentOptions{});
    std::vector<ImageF> samples;
    std::vector<int> numbers;
    for (int f = 1; f <= o.frames; f += std::max(1, o.frames / 4)) {
        samples.push_back(renderSynthFrame(o, f).image);
        numbers.push_back(f);
    }
    seg.calibrate(samples, numbers);
    CameraTracker tracker;
    Tracked t;
    Affine2 sceneFromReference;
    for (int f = 1; f <= o.frames; ++f) {
        const SynthFrame fr = renderSynthFrame(o, f);
        const Mask mask = seg.segment(fr.image, f);
        const FrameCamera cam = tracker.add(f, Segmenter::luminanceOf(fr.image), mask);
        if (cam.shotStart) sceneFromReference = fr.info.sceneFromFrame;
        const Affine2 truth = sceneFromReference.inverse() * fr.info.sceneFromFrame;
        t.errors.push_back(gridError(cam.toReference, truth, o.width, o.height));
        t.cameras.push_back(cam);
        if (std::getenv("TRACK_DEBUG"))
            std::printf("frame %d shot %d corr prev %.3f ref %.3f hist %.3f err %.3f\n", f, cam.shot, cam.correlationPrevious,
                        cam.correlationReference, cam.histogramDistance, t.errors.back());
    }
    t.shots = tracker.shots();
    return t;
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
}

SynthOptions movingCamera(int frames) {
    SynthOptions o;
    o.width = 480;
    o.height = 270;
    o.frames = frames;
    o.cameraPanX = 1.5;
    o.cameraPanY = -0.4;
    o.cameraZoom = 0.004;
    o.cameraRollDegrees = 0.08;
    o.cameraJitter = 1.5;
    o.cloudDrift = std::getenv("NODRIFT") ? 0.0 : 0.6;
    return o;
}

TEST(CameraTrack, FollowsPanZoomRollAndJitterWithinTheIssuesBounds) {
    const SynthOptions o = movingCamera(40);
    const Tracked t = track(o);
    ASSERT_EQ(t.shots.size(), 1u) << describeShots(t.shots);
    const double med = median(t.errors), worst = *std::max_element(t.errors.begin(), t.errors.end());
    std::printf("camera-track error over %d frames at %dx%d (pan 1.5,-0.4 px/frame, zoom 0.4 %%/frame, roll 0.08 "
                "deg/frame, jitter 1.5 px, cloud drift 0.6 px/frame): median %.3f px, max %.3f px\n",
                o.frames, o.width, o.height, med, worst);
    EXPECT_LE(med, 0.75);
    EXPECT_LE(worst, 3.0);
    // The last frame has moved well away from the reference: the track is not the identity.
    EXPECT_GT(gridError(t.cameras.back().toReference, Affine2(), o.width, o.height), 40);
}

TEST(CameraTrack, ASteadyClipIsOneShotAtTheIdentity) {
    SynthOptions o;
    o.width = 480;
    o.height = 270;
    o.frames = 12;
    const Tracked t = track(o);
    ASSERT_EQ(t.shots.size(), 1u) << describeShots(t.shots);
    EXPECT_LE(*std::max_element(t.errors.begin(), t.errors.end()), 0.25);
}

TEST(CameraTrack, FindsEveryHardCutWithinAFrame) {
    SynthOptions o = movingCamera(40);
    o.cutEvery = 10;
    const Tracked t = track(o);
    ASSERT_EQ(t.shots.size(), 4u) << describeShots(t.shots);
    for (size_t i = 0; i < t.shots.size(); ++i) {
        EXPECT_NEAR(t.shots[i].first, 1 + 10 * int(i), 1) << describeShots(t.shots);
        EXPECT_EQ(t.shots[i].reference, t.shots[i].first);
    }
    std::printf("cuts at 11, 21, 31 found as: %s\n", describeShots(t.shots).c_str());
    // Each shot's own track holds too.
    EXPECT_LE(median(t.errors), 0.75);
}

TEST(CameraTrack, AWhipPanRegistersNothing) {
    SynthOptions o;
    o.width = 240;
    o.height = 136;
    o.frames = 6;
    o.cameraPanX = 150;
    o.motionBlur = 8;
    const Tracked t = track(o);
    EXPECT_EQ(t.shots.size(), size_t(o.frames)) << describeShots(t.shots);
}

TEST(CameraTrack, ChoosesShotsByNumberOrLongestAndListsThemOtherwise) {
    const std::vector<Shot> shots{{1, 10, 1}, {11, 30, 11}, {31, 35, 31}};
    EXPECT_EQ(chooseShot(shots, "longest", "fit.json"), 1u);
    EXPECT_EQ(chooseShot(shots, "", "fit.json"), 1u);
    EXPECT_EQ(chooseShot(shots, "3", "fit.json"), 2u);
    try {
        chooseShot(shots, "7", "out/fit.json");
        FAIL() << "no error";
    } catch (const UsageError& e) {
        const std::string m = e.what();
        EXPECT_NE(m.find("out/fit.json"), std::string::npos) << m;
        EXPECT_NE(m.find("--shot 7"), std::string::npos) << m;
        EXPECT_NE(m.find("shot 1: frames 1-10"), std::string::npos) << m;
        EXPECT_NE(m.find("shot 3: frames 31-35"), std::string::npos) << m;
    }
    EXPECT_THROW(chooseShot(shots, "two", "fit.json"), UsageError);
    EXPECT_THROW(chooseShot(shots, "0", "fit.json"), UsageError);
}

TEST(CameraTrack, RegistrationRecoversAKnownSimilarity) {
    SynthOptions o;
    o.width = 480;
    o.height = 270;
    o.frames = 2;
    const SynthFrame a = renderSynthFrame(o, 1);
    SynthOptions m = o;
    m.cameraPanX = 6;
    m.cameraPanY = 3;
    m.cameraZoom = 0.02;
    m.cameraRollDegrees = 1;
    const SynthFrame b = renderSynthFrame(m, 2);
    // Frame 2 of `m` is one frame into its camera path; frame 1's scene is the same apart from the funnel.
    const RegistrationResult r = registerFrames(Segmenter::luminanceOf(a.image), a.truth, Segmenter::luminanceOf(b.image),
                                                b.truth, Affine2(), 30);
    ASSERT_TRUE(r.ok) << r.correlation << " " << r.overlap;
    const Affine2 truth = b.info.sceneFromFrame.inverse();  // frame 1 (scene) pixels -> frame 2's
    EXPECT_LE(gridError(r.fromTemplate, truth, o.width, o.height), 0.5);
}

}  // namespace
}  // namespace tornado
