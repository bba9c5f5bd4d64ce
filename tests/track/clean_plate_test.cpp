// The clean plate: the funnel removed from the median of the other frames and inpainted where it
// never leaves, on made-up frames, on the synthetic default scene against its truth without the
// funnel, and (when ../shared is there) on the real cone_static clip.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <cmath>
#include <filesystem>
#include <string>

#include "../common/run_tool.h"
#include "../common/scratch_dir.h"
#include "tornado/core/atomic_file.h"
#include "tornado/core/color.h"
#include "tornado/core/image_io.h"
#include "tornado/footage/footage.h"
#include "tornado/render/exr_output.h"
#include "tornado/scene/scene.h"
#include "tornado/segment/morphology.h"
#include "tornado/synth/synth_clip.h"
#include "tornado/track/clean_plate.h"

namespace fs = std::filesystem;

namespace tornado {
namespace {

/// A textured background (a smooth gradient with ripples), and a dark disc at (cx, cy).
ImageF frameWithDisc(int w, int h, double cx, double cy, double r, Mask& silhouette, double shiftX = 0) {
    ImageF img(w, h, 3);
    silhouette = Mask(w, h, 1);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            // The scene point this pixel sees (the camera moved right by shiftX: the scene moves left).
            const double sx = x + 0.5 + shiftX, sy = y + 0.5;
            const double v = 0.4 + 0.3 * sy / h + 0.05 * std::sin(sx / 7.0) * std::cos(sy / 5.0);
            const bool in = std::hypot(x + 0.5 - cx, y + 0.5 - cy) < r;
            for (int c = 0; c < 3; ++c) img.at(x, y, c) = float(in ? 0.1 : v + 0.02 * c);
            silhouette.at(x, y) = in ? 255 : 0;
        }
    return img;
}

double meanAbsDiff(const ImageF& a, const ImageF& b, const Mask& where) {
    double sum = 0;
    size_t n = 0;
    for (int y = 0; y < a.height(); ++y)
        for (int x = 0; x < a.width(); ++x)
            if (where.at(x, y))
                for (int c = 0; c < 3; ++c) sum += std::abs(a.at(x, y, c) - b.at(x, y, c)), ++n;
    return n ? sum / double(n) : 0;
}

TEST(CleanPlate, AMovingFunnelIsReplacedByTheOtherFramesThroughTheCameraTrack) {
    const int W = 160, H = 120;
    CleanPlateOptions o;
    o.dustWidths = 0;
    CleanPlateMaker maker(o);
    // The disc crosses the frame while the camera pans: frame k's pixels are the reference's
    // shifted by 2k (to_reference adds the pan back).
    for (int k = 0; k < 8; ++k) {
        Mask sil;
        const ImageF img = frameWithDisc(W, H, 20 + 17.0 * k, 60, 12, sil, 2.0 * k);
        maker.addSample(k + 1, img, sil, Affine2::similarity(1, 0, 2.0 * k, 0, 0, 0));
    }
    Mask sil, none;
    const ImageF target = frameWithDisc(W, H, 20 + 17.0 * 3, 60, 12, sil, 6);
    const ImageF truth = frameWithDisc(W, H, -100, -100, 1, none, 6);
    CleanPlateStats st;
    const ImageF clean = maker.make(4, target, sil, Affine2::similarity(1, 0, 6, 0, 0, 0), &st);
    const Mask removed = cleanPlateMask(sil, o);
    EXPECT_GT(st.removed, 400u);
    EXPECT_EQ(st.inpainted, 0u) << "every removed pixel is seen free in other frames";
    EXPECT_GT(meanAbsDiff(target, truth, removed), 0.2) << "the disc is there before";
    EXPECT_LT(meanAbsDiff(clean, truth, removed), 0.01) << "and gone after, the texture where it was";
    // Outside the removed pixels the frame is its own.
    Mask outside(W, H, 1);
    for (size_t i = 0; i < outside.data().size(); ++i) outside.data()[i] = removed.data()[i] ? 0 : 255;
    EXPECT_EQ(meanAbsDiff(clean, target, outside), 0.0);
}

TEST(CleanPlate, AFunnelThatNeverLeavesIsInpaintedFromAroundIt) {
    const int W = 160, H = 120;
    CleanPlateOptions o;
    CleanPlateMaker maker(o);
    Mask sil, none;
    for (int k = 0; k < 6; ++k) {
        const ImageF img = frameWithDisc(W, H, 80, 60, 10, sil);
        maker.addSample(k + 1, img, sil, {});
    }
    const ImageF target = frameWithDisc(W, H, 80, 60, 10, sil);
    const ImageF truth = frameWithDisc(W, H, -100, -100, 1, none);
    CleanPlateStats st;
    const ImageF clean = maker.make(7, target, sil, {}, &st);
    EXPECT_EQ(st.fromFrames, 0u);
    EXPECT_EQ(st.inpainted, st.removed);
    const Mask removed = cleanPlateMask(sil, o);
    EXPECT_GT(meanAbsDiff(target, truth, sil), 0.2) << "the disc is there before";
    // Interpolated, so the ripples (0.05 either way) are not there: the level is.
    EXPECT_LT(meanAbsDiff(clean, truth, sil), 0.06) << "and gone after";
    EXPECT_LT(meanAbsDiff(clean, truth, removed), 0.06);
}

TEST(CleanPlate, TheMaskGrowsTheSilhouetteAndTakesTheDustAtItsFoot) {
    Mask sil(200, 100, 1);
    for (int y = 20; y < 80; ++y)
        for (int x = 95; x < 105; ++x) sil.at(x, y) = 255;
    CleanPlateOptions o;
    o.marginFraction = 0.02;  // 4 px
    o.dustWidths = 4;         // 40 px across at the foot
    const Mask m = cleanPlateMask(sil, o);
    EXPECT_TRUE(m.at(91, 50) && !m.at(89, 50)) << "4 px of margin on the side";
    EXPECT_TRUE(m.at(82, 79)) << "the dust beside the foot, far wider than the margin";
    EXPECT_FALSE(m.at(82, 50));
    o.dustWidths = 0;
    EXPECT_FALSE(cleanPlateMask(sil, o).at(82, 79));
    EXPECT_EQ(cleanPlateSampleFrames({1, 2, 3, 4, 5, 6, 7, 8, 9}, 3), (std::vector<int>{1, 5, 9}));
    EXPECT_EQ(cleanPlateSampleFrames({4, 5}, 24), (std::vector<int>{4, 5}));
}

/// Mean L* of `img` (linear RGB) over `where`.
double meanL(const ImageF& linear, const Mask& where) {
    double sum = 0;
    size_t n = 0;
    for (int y = 0; y < linear.height(); ++y)
        for (int x = 0; x < linear.width(); ++x)
            if (where.at(x, y)) {
                sum += linearSrgbToLab(linear.at(x, y, 0), linear.at(x, y, 1), linear.at(x, y, 2)).L;
                ++n;
            }
    return n ? sum / double(n) : NAN;
}

ImageF decoded(const ImageF& display) {
    ImageF out = display;
    for (float& v : out.data()) v = srgbDecode(v);
    return out;
}

// The acceptance test of issue 26: inside the true silhouette grown by 3 px the clean plate of the
// synthetic default scene is within 3 L* of the truth rendered without the funnel, where the
// footage itself is far darker.
TEST(CleanPlateCli, TheDefaultScenesCleanPlateHoldsNoFunnel) {
    test::ScratchDir dir("tornadovdb_clean_default");
    const std::string scene = std::string(TORNADO_TEST_DATA_DIR) + "/../../scenes/default.json";
    const test::ToolRun r = test::runTool("--quiet plate " + scene + " --out " + dir.path() + " --frames 1,24,48");
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_NE(r.out.find("clean plate: "), std::string::npos) << r.out;
    const SynthOptions synth = *loadScene(scene).synthetic;
    for (int f : {1, 24, 48}) {
        const std::string path = framePath(dir.path() + "/plate", "clean", f, "exr");
        ASSERT_TRUE(fs::exists(path)) << path;
        const ImageF clean = render::readPlateExr(path);
        const SynthFrame truth = renderSynthFrame(synth, f, false);
        const Mask near = dilate(readMask(framePath(dir.path() + "/footage/truth", "silhouette", f, "png")), 3);
        ASSERT_EQ(clean.width(), truth.image.width());
        ASSERT_GT(maskArea(near), 500u);
        const double skyL = meanL(decoded(truth.image), near), cleanL = meanL(clean, near);
        const double withFunnelL = meanL(decoded(renderSynthFrame(synth, f).image), near);
        EXPECT_NEAR(cleanL, skyL, 3.0) << "frame " << f;
        EXPECT_GT(std::abs(withFunnelL - skyL), 10.0) << "frame " << f << ": the funnel is far from the sky";
    }
    // Nothing else in the folder but the stage's stamp: no temporaries left.
    for (const auto& e : fs::directory_iterator(dir.path() + "/plate")) {
        const std::string name = e.path().filename().string();
        EXPECT_TRUE(name == ".stage.json" || name.front() != '.') << e.path();
    }
}

/// The sky beside the funnel: on each of the silhouette's rows (its middle 80 %), a band
/// max(8, 6 % of the width) wide on either side, max(4, 3 % of the width) off its span, away from
/// the silhouette grown by that gap.
Mask besideTheFunnel(const Mask& sil) {
    const int W = sil.width(), H = sil.height();
    const int gap = std::max(4, int(std::lround(0.03 * W))), band = std::max(8, int(std::lround(0.06 * W)));
    int top = H, foot = -1;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x)
            if (sil.at(x, y)) top = std::min(top, y), foot = std::max(foot, y);
    Mask out(W, H, 1);
    if (foot < 0) return out;
    const Mask near = dilate(sil, gap);
    const int cut = (foot - top) / 10;
    for (int y = top + cut; y <= foot - cut; ++y) {
        int x0 = W, x1 = -1;
        for (int x = 0; x < W; ++x)
            if (sil.at(x, y)) x0 = std::min(x0, x), x1 = std::max(x1, x);
        if (x1 < 0) continue;
        for (int x = std::max(0, x0 - gap - band); x < x0 - gap; ++x)
            if (!near.at(x, y)) out.at(x, y) = 255;
        for (int x = x1 + gap + 1; x <= std::min(W - 1, x1 + gap + band); ++x)
            if (!near.at(x, y)) out.at(x, y) = 255;
    }
    return out;
}

/// The silhouette's pixels on the rows besideTheFunnel measures (its middle 80 %).
Mask insideOnTheSameRows(const Mask& sil) {
    const Mask beside = besideTheFunnel(sil);
    Mask out(sil.width(), sil.height(), 1);
    for (int y = 0; y < sil.height(); ++y) {
        bool row = false;
        for (int x = 0; x < sil.width() && !row; ++x) row = beside.at(x, y) != 0;
        for (int x = 0; x < sil.width() && row; ++x) out.at(x, y) = sil.at(x, y);
    }
    return out;
}

/// Mean CIE76 distance of two linear images over `where`.
double meanDeltaE(const ImageF& a, const ImageF& b, const Mask& where) {
    double sum = 0;
    size_t n = 0;
    for (int y = 0; y < a.height(); ++y)
        for (int x = 0; x < a.width(); ++x)
            if (where.at(x, y)) {
                const auto lab = [&](const ImageF& im) {
                    return linearSrgbToLab(std::clamp(im.at(x, y, 0), 0.f, 1.f), std::clamp(im.at(x, y, 1), 0.f, 1.f),
                                           std::clamp(im.at(x, y, 2), 0.f, 1.f));
                };
                sum += deltaE(lab(a), lab(b));
                ++n;
            }
    return n ? sum / double(n) : NAN;
}

// Issue 26 on the real clip: through the matched view on cone_static's frames 1, 121 and 241 the
// render's sky beside the funnel is within 5 Lab of the footage's (it was one flat procedural grey,
// 11-12 away), and the clean plate inside the funnel is within 5 L* of the sky beside it (the raw
// footage is about 20 L* darker there), both on the funnel's middle rows. Frame 1's funnel is the
// hand mask; 121 and 241 have none, so theirs are the segmentation's (checked by eye).
TEST(CleanPlateFootage, ConeStaticsMatchedSkyAndCleanPlateStandBesideTheFootage) {
    const fs::path clip = fs::path(TORNADO_SHARED_DIR) / "footage" / "cone_static_1080p.mp4";
    if (!fs::exists(clip)) GTEST_SKIP() << clip << " is not here (the real clips live in ../shared)";
    test::ScratchDir dir("tornadovdb_clean_cone");
    const std::string scene = std::string(TORNADO_TEST_DATA_DIR) + "/../../scenes/cone_static.json";
    const test::ToolRun r = test::runTool("-q run " + scene + " --out " + dir.path() + " --frames 1,121,241 --only render" +
                                          " --set footage.path=" + clip.string());
    ASSERT_EQ(r.code, 0) << r.both;
    FootageOptions fo;
    fo.workingWidth = 480;
    Footage footage(clip.string(), fo);
    for (int f : {1, 121, 241}) {
        SCOPED_TRACE("frame " + std::to_string(f));
        const Mask sil = f == 1 ? readMask(std::string(TORNADO_TEST_DATA_DIR) + "/masks/cone_static_1080p/mask.0001.png")
                                : readMask(framePath(dir.path() + "/segment", "silhouette", f, "png"));
        const ImageF plate = decoded(footage.read(f));
        const ImageF render = render::readPlateExr(framePath(dir.path() + "/render", "tornado", f, "exr"));
        const ImageF clean = render::readPlateExr(framePath(dir.path() + "/plate", "clean", f, "exr"));
        ASSERT_EQ(render.width(), plate.width());
        ASSERT_EQ(sil.width(), plate.width());
        const Mask beside = besideTheFunnel(sil);
        ASSERT_GT(maskArea(beside), 300u);
        const double skyLab = meanDeltaE(render, plate, beside);
        // Inside on the rows of the sky beside it: the mask's top reaches into the cloud base,
        // which the clean plate (rightly) continues there.
        const Mask inside = insideOnTheSameRows(sil);
        ASSERT_GT(maskArea(inside), 200u);
        const double besideL = meanL(plate, beside), cleanL = meanL(clean, inside), rawL = meanL(plate, inside);
        std::printf("frame %d: sky beside the funnel %.2f Lab from the footage; inside the funnel the clean plate "
                    "%.1f L*, the footage %.1f, the sky beside it %.1f\n",
                    f, skyLab, cleanL, rawL, besideL);
        EXPECT_LT(skyLab, 5.0);
        EXPECT_NEAR(cleanL, besideL, 5.0);
        EXPECT_GT(std::abs(rawL - besideL), 10.0) << "the footage's funnel is far from its sky";
    }
}

}  // namespace
}  // namespace tornado
