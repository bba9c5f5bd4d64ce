// Static overlays through the command: a synthetic clip with a logo and a frame counter burnt
// in (truth/overlay.png), segmented; the overlays found, kept out of every silhouette.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "../common/run_tool.h"
#include "../common/scratch_dir.h"
#include "tornado/core/atomic_file.h"
#include "tornado/core/image_io.h"
#include "tornado/segment/morphology.h"

namespace fs = std::filesystem;

namespace {

using tornado::test::contains;

tornado::test::ToolRun run(const std::string& args) { return tornado::test::runTool(args); }

/// IoU of a and b over the pixels `unjudged` leaves (what an overlay hides is nobody's funnel).
double iouOutside(const tornado::Mask& a, const tornado::Mask& b, const tornado::Mask& unjudged) {
    size_t both = 0, either = 0;
    for (size_t i = 0; i < a.data().size(); ++i) {
        if (unjudged.data()[i]) continue;
        both += a.data()[i] && b.data()[i];
        either += a.data()[i] || b.data()[i];
    }
    return either ? double(both) / double(either) : 1.0;
}

size_t overlapOf(const tornado::Mask& a, const tornado::Mask& b) {
    size_t n = 0;
    for (size_t i = 0; i < a.data().size(); ++i) n += a.data()[i] && b.data()[i];
    return n;
}

}  // namespace

// The logo sits across the funnel, the counter in the storm base: both are found (the mask
// covers what they cover and not much more), no silhouette holds a pixel of either, and the
// silhouettes still match the truth (judged outside the overlay). Without the detection
// (--no-overlay) the logo cuts the funnel and its foot is lost.
TEST(Overlay, SegmentKeepsABurntInLogoAndCounterOutOfEverySilhouette) {
    const tornado::test::ScratchDir dir("tornadovdb_overlay");
    const fs::path d = dir.path();
    auto r = run("--quiet synth --out " + (d / "synth").string() +
                 " --frames 16 --overlay-logo --overlay-counter --overlay-logo-x 0.5 --overlay-logo-y 0.55");
    ASSERT_EQ(r.code, 0) << r.both;
    const tornado::Mask truthOverlay = tornado::readMask((d / "synth" / "truth" / "overlay.png").string());
    const std::string clip = (d / "synth" / "clip.mp4").string();
    r = run("segment " + clip + " --out " + (d / "seg").string());
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_TRUE(contains(r.err, "static overlay")) << r.err;
    const tornado::Mask found = tornado::readMask((d / "seg" / "overlay_mask.png").string());
    const size_t truthArea = tornado::maskArea(truthOverlay);
    ASSERT_GT(truthArea, 0u);
    const size_t covered = overlapOf(found, truthOverlay);
    const size_t astray = tornado::maskArea(found) - overlapOf(found, tornado::dilate(truthOverlay, 4));
    std::printf("overlay: %zu of %zu true pixels found, %zu found more than 4 px from them\n", covered, truthArea, astray);
    EXPECT_GE(double(covered), 0.98 * double(truthArea));
    EXPECT_LE(double(astray), 0.25 * double(truthArea));
    const auto report = nlohmann::json::parse(std::ifstream(d / "seg" / "segment_report.json"));
    EXPECT_EQ(report["overlay"]["pixels"].get<size_t>(), tornado::maskArea(found));
    EXPECT_EQ(report["overlay"]["mask"], "overlay_mask.png");
    EXPECT_GE(report["overlay"]["boxes"].size(), 2u) << report["overlay"].dump();
    double worst = 1;
    for (int f = 1; f <= 16; ++f) {
        const tornado::Mask sil = tornado::readMask(tornado::framePath((d / "seg").string(), "silhouette", f, "png"));
        const tornado::Mask truth =
            tornado::readMask(tornado::framePath((d / "synth" / "truth").string(), "silhouette", f, "png"));
        EXPECT_EQ(overlapOf(sil, truthOverlay), 0u) << "frame " << f;
        EXPECT_EQ(overlapOf(sil, found), 0u) << "frame " << f;
        worst = std::min(worst, iouOutside(sil, truth, found));
    }
    // Without the detection the logo cuts the funnel in two and the part below it is lost.
    r = run("segment " + clip + " --no-overlay --out " + (d / "plain").string());
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_FALSE(contains(r.err, "static overlay")) << r.err;
    double worstPlain = 1;
    for (int f = 1; f <= 16; ++f) {
        const tornado::Mask sil = tornado::readMask(tornado::framePath((d / "plain").string(), "silhouette", f, "png"));
        const tornado::Mask truth =
            tornado::readMask(tornado::framePath((d / "synth" / "truth").string(), "silhouette", f, "png"));
        worstPlain = std::min(worstPlain, iouOutside(sil, truth, found));
    }
    std::printf("overlay clip: worst silhouette IoU against the truth (outside the overlay) %.4f, without the "
                "detection %.4f\n", worst, worstPlain);
    EXPECT_GE(worst, 0.95);
    EXPECT_LT(worstPlain, 0.9);
}

// A forced box is overlay whatever is found (and with the detection off), named in the report;
// a box turned inside out, or outside the frame, is refused naming the flag.
TEST(Overlay, AForcedBoxIsKeptOutAndABadOneIsRefused) {
    const tornado::test::ScratchDir dir("tornadovdb_overlay_box");
    const fs::path d = dir.path();
    auto r = run("--quiet synth --out " + (d / "synth").string() + " --size 240 --height 180 --frames 4");
    ASSERT_EQ(r.code, 0) << r.both;
    const std::string clip = (d / "synth" / "clip.mp4").string();
    r = run("segment " + clip + " --no-overlay --overlay-box 100,60,139,99 --out " + (d / "seg").string());
    ASSERT_EQ(r.code, 0) << r.both;
    const tornado::Mask found = tornado::readMask((d / "seg" / "overlay_mask.png").string());
    EXPECT_EQ(tornado::maskArea(found), 40u * 40u);
    const auto report = nlohmann::json::parse(std::ifstream(d / "seg" / "segment_report.json"));
    ASSERT_EQ(report["overlay"]["boxes"].size(), 1u);
    EXPECT_EQ(report["overlay"]["boxes"][0]["kind"], "forced");
    for (int f = 1; f <= 4; ++f)
        EXPECT_EQ(overlapOf(tornado::readMask(tornado::framePath((d / "seg").string(), "silhouette", f, "png")), found), 0u);

    r = run("segment " + clip + " --overlay-box 100,60,90,99 --out " + (d / "bad").string());
    EXPECT_EQ(r.code, 2) << r.both;
    EXPECT_TRUE(contains(r.err, "boxes box 1 (100,60,90,99): expected x0 <= x1 and y0 <= y1")) << r.err;
    r = run("segment " + clip + " --overlay-box 100,60,300,99 --out " + (d / "bad").string());
    EXPECT_EQ(r.code, 2) << r.both;
    EXPECT_TRUE(contains(r.err, "--overlay-box 100,60,300,99 must lie inside the frame")) << r.err;
    EXPECT_FALSE(fs::exists(d / "bad" / "segment_report.json"));
}
