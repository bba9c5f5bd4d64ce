// The camera track and the shots on synthetic clips whose virtual camera is known.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>

#include "tornado/core/error.h"
#include "tornado/footage/footage.h"
#include "tornado/segment/segmenter.h"
#include "tornado/synth/synth_clip.h"
#include "tornado/synth/virtual_camera.h"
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
    o.cloudDrift = 0.6;
    return handheldCamera(o);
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

/// `src` seen by a virtual camera: out(p) = src(sourceFromFrame(p)), bilinear (the map must
/// stay inside `src`).
ImageF warp(const ImageF& src, const Affine2& sourceFromFrame) {
    ImageF out(src.width(), src.height(), src.channels());
    for (int y = 0; y < src.height(); ++y)
        for (int x = 0; x < src.width(); ++x) {
            const Point2 q = sourceFromFrame({x + 0.5, y + 0.5});
            const double u = std::clamp(q.x - 0.5, 0.0, src.width() - 1.001), v = std::clamp(q.y - 0.5, 0.0, src.height() - 1.001);
            const int x0 = int(u), y0 = int(v);
            const float fx = float(u - x0), fy = float(v - y0);
            for (int c = 0; c < src.channels(); ++c) {
                const float a = src.at(x0, y0, c) + fx * (src.at(x0 + 1, y0, c) - src.at(x0, y0, c));
                const float b = src.at(x0, y0 + 1, c) + fx * (src.at(x0 + 1, y0 + 1, c) - src.at(x0, y0 + 1, c));
                out.at(x, y, c) = a + fy * (b - a);
            }
        }
    return out;
}

// The real clip's frames filmed again by a virtual camera (zoomed in 1.18x so the view stays
// inside the frame, then panning, zooming, rolling and shaking): the track of the moved clip
// is the virtual camera composed with the track of the clip as it is (which holds the real
// camera's own small motion).
TEST(CameraTrack, RealFootageUnderAKnownVirtualCameraTracksWithinTheIssuesBounds) {
    const std::string clip = TORNADO_SHARED_DIR "/footage/cone_static_1080p.mp4";
    if (!std::filesystem::exists(clip)) GTEST_SKIP() << "real footage not available: " << clip;
    FootageOptions fo;
    fo.frames = "1-30";
    Footage footage(clip, fo);
    ASSERT_EQ(footage.width(), 480);
    std::vector<ImageF> frames;
    {
        std::unique_ptr<FrameStream> stream = footage.stream();
        int f = 0;
        ImageF img;
        while (stream->next(f, img)) frames.push_back(std::move(img));
    }
    const int w = footage.width(), h = footage.height();
    const auto sourceFromFrame = [&](int i) {  // i = 0-based frame
        const double jx = 0.9 * std::sin(2.3 * i), jy = 0.7 * std::cos(1.7 * i);
        return Affine2::similarity(0.85 / std::pow(1.003, i), 0.0009 * i, 0.8 * i + jx, -0.3 * i + jy, 0.5 * w, 0.5 * h);
    };
    auto run = [&](bool moved) {
        std::vector<ImageF> shown;
        for (size_t i = 0; i < frames.size(); ++i) shown.push_back(moved ? warp(frames[i], sourceFromFrame(int(i))) : frames[i]);
        Segmenter seg(SegmentOptions{});
        seg.calibrate({shown[0], shown[10], shown[20]}, {1, 11, 21});
        CameraTracker tracker;
        std::vector<Affine2> cams;
        for (size_t i = 0; i < shown.size(); ++i) {
            const Mask m = seg.segment(shown[i], int(i) + 1);
            cams.push_back(tracker.add(int(i) + 1, Segmenter::luminanceOf(shown[i]), m).toReference);
        }
        EXPECT_EQ(tracker.shots().size(), 1u) << describeShots(tracker.shots());
        return cams;
    };
    const std::vector<Affine2> still = run(false), moved = run(true);
    std::vector<double> errors;
    for (size_t i = 0; i < moved.size(); ++i) {
        const Affine2 truth = sourceFromFrame(0).inverse() * still[i] * sourceFromFrame(int(i));
        errors.push_back(gridError(moved[i], truth, w, h));
    }
    const double med = median(errors), worst = *std::max_element(errors.begin(), errors.end());
    std::printf("real clip frames 1-30 under a virtual camera (pan 0.8,-0.3 px/frame, zoom 0.3 %%/frame, roll 0.05 "
                "deg/frame, shake ~1 px): camera-track error median %.3f px, max %.3f px\n", med, worst);
    EXPECT_LE(med, 0.75);
    EXPECT_LE(worst, 3.0);
}

}  // namespace
}  // namespace tornado
