// Static overlays through the command: a synthetic clip with a logo and a frame counter burnt
// in (truth/overlay.png), segmented; the overlays found, kept out of every silhouette.
#include <gtest/gtest.h>

#include <cstdlib>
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

// Confidence through the fit: frames whose silhouette is found but not trusted (among frames
// 5-7, replaced by the storm cloud alone scaled to the frame) are held from their neighbours;
// fit.json carries every frame's confidence, the warning names them as one range, and their
// overlay pictures are drawn in orange, labelled "low confidence - held".
TEST(FitConfidence, LowConfidenceFramesAreHeldNamedAsARangeAndDrawnSo) {
    const tornado::test::ScratchDir dir("tornadovdb_fit_confidence");
    const fs::path d = dir.path();
    auto r = run("--quiet synth --out " + (d / "synth").string() + " --size 240 --height 180 --frames 12");
    ASSERT_EQ(r.code, 0) << r.both;
    fs::create_directories(d / "seq");
    const std::string clip = (d / "synth" / "clip.mp4").string();
    ASSERT_EQ(std::system(("ffmpeg -nostdin -loglevel error -y -i '" + clip + "' -start_number 1 '" +
                           (d / "seq" / "frame.%04d.png").string() + "'").c_str()), 0);
    ASSERT_EQ(std::system(("ffmpeg -nostdin -loglevel error -y -i '" + clip +
                           "' -vf crop=iw:ih*0.22:0:0,scale=240:180 -start_number 1 '" +
                           (d / "cloud.%04d.png").string() + "'").c_str()), 0);
    for (int f : {5, 6, 7})
        fs::copy_file(tornado::framePath(d.string(), "cloud", f, "png"), tornado::framePath((d / "seq").string(), "frame", f, "png"),
                      fs::copy_options::overwrite_existing);
    r = run("fit " + (d / "seq" / "frame.####.png").string() + " --pngs --out " + (d / "fit").string());
    ASSERT_EQ(r.code, 0) << r.both;
    const auto fit = nlohmann::json::parse(std::ifstream(d / "fit" / "fit.json"));
    ASSERT_EQ(fit["frames"].size(), 12u);
    // A cloud frame's silhouette is either found and not trusted (low confidence) or not found
    // at all: held both ways; every other frame is trusted.
    std::vector<int> low;
    for (const auto& f : fit["frames"]) {
        const int n = f["frame"].get<int>();
        const bool cloud = n >= 5 && n <= 7;
        SCOPED_TRACE(n);
        ASSERT_TRUE(f["confidence"].is_number()) << f.dump();
        EXPECT_EQ(f["held"].get<bool>(), cloud);
        if (f["low_confidence"].get<bool>()) low.push_back(n);
        if (cloud) EXPECT_LT(f["confidence"].get<double>(), 0.25);
        else EXPECT_GE(f["confidence"].get<double>(), 0.25);
    }
    ASSERT_GE(low.size(), 2u);
    ASSERT_EQ(low.back() - low.front() + 1, int(low.size()));
    EXPECT_GE(low.front(), 5);
    EXPECT_LE(low.back(), 7);
    const std::string range = "frames " + std::to_string(low.front()) + "-" + std::to_string(low.back()) + " of";
    EXPECT_TRUE(contains(r.err, range)) << range << "\n" << r.err;
    EXPECT_TRUE(contains(r.err, "taken as no funnel; fit holds them from their neighbours")) << r.err;
    // The held frame's picture has the orange frame round it, a good frame's has none.
    auto orangeBorder = [](const tornado::ImageF& img) {
        int n = 0;
        const int y = img.height() - 1;
        for (int x = 0; x < img.width(); ++x)
            n += img.at(x, y, 0) > 0.9f && img.at(x, y, 1) > 0.45f && img.at(x, y, 1) < 0.65f && img.at(x, y, 2) < 0.15f;
        return n > img.width() * 9 / 10;
    };
    EXPECT_TRUE(orangeBorder(tornado::readImageRGB(tornado::framePath((d / "fit").string(), "overlay", low.back(), "png"))));
    EXPECT_FALSE(orangeBorder(tornado::readImageRGB(tornado::framePath((d / "fit").string(), "overlay", 2, "png"))));
    // Fitted again from the silhouettes on disk, the confidence comes from their report.
    r = run("fit --silhouettes " + (d / "fit" / "silhouettes").string() + " --out " + (d / "refit").string());
    ASSERT_EQ(r.code, 0) << r.both;
    const auto refit = nlohmann::json::parse(std::ifstream(d / "refit" / "fit.json"));
    EXPECT_TRUE(refit["frames"][size_t(low.back() - 1)]["low_confidence"].get<bool>()) << refit["frames"].dump();
    EXPECT_FALSE(refit["frames"][1]["low_confidence"].get<bool>()) << refit["frames"][1].dump();
}

// A GIF read directly, 8-bit palette with Bayer dither (what web clips come as): the dither's
// pattern must not break the segmentation (every frame against the truth, IoU >= 0.95).
TEST(GifInput, ADitheredPaletteGifSegmentsAsTheClipDoes) {
    if (std::system("ffmpeg -nostdin -loglevel quiet -version > /dev/null 2>&1") != 0) GTEST_SKIP() << "no ffmpeg";
    const tornado::test::ScratchDir dir("tornadovdb_gif");
    const fs::path d = dir.path();
    auto r = run("--quiet synth --out " + (d / "synth").string() + " --size 240 --height 180 --frames 8");
    ASSERT_EQ(r.code, 0) << r.both;
    const std::string gif = (d / "clip.gif").string();
    ASSERT_EQ(std::system(("ffmpeg -nostdin -loglevel error -y -i '" + (d / "synth" / "clip.mp4").string() +
                           "' -vf 'split[a][b];[a]palettegen[p];[b][p]paletteuse=dither=bayer' '" + gif + "'").c_str()),
              0);
    r = run("segment " + gif + " --out " + (d / "seg").string());
    ASSERT_EQ(r.code, 0) << r.both;
    double worst = 1;
    for (int f = 1; f <= 8; ++f) {
        const tornado::Mask sil = tornado::readMask(tornado::framePath((d / "seg").string(), "silhouette", f, "png"));
        const tornado::Mask truth =
            tornado::readMask(tornado::framePath((d / "synth" / "truth").string(), "silhouette", f, "png"));
        worst = std::min(worst, tornado::maskIoU(sil, truth));
    }
    std::printf("dithered GIF: worst silhouette IoU against the truth %.4f\n", worst);
    EXPECT_GE(worst, 0.95);
}
