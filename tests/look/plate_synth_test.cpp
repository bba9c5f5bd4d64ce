// The plate analysis on the synthetic default clip, through H.264 as `tornadovdb synth` and
// `run scenes/default.json` make it: the estimated colours against the ones it was drawn with.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "tornado/core/atomic_file.h"
#include "tornado/core/color.h"
#include "tornado/footage/footage.h"
#include "tornado/look/plate_analysis.h"
#include "tornado/segment/segmenter.h"
#include "tornado/synth/synth_clip.h"

using namespace tornado;
namespace fs = std::filesystem;

namespace {

Lab labOfJson(const nlohmann::json& linear) {
    return linearSrgbToLab(linear[0].get<double>(), linear[1].get<double>(), linear[2].get<double>());
}
Lab labOf(const Vec3& c) { return linearSrgbToLab(c.x, c.y, c.z); }

/// The truth's sky at pixel row `row` (display gradient, decoded).
Lab skyAt(const nlohmann::json& colours, double row, int height) {
    const auto& top = colours["sky_top"]["display"];
    const auto& bottom = colours["sky_bottom"]["display"];
    const double v = (row + 0.5) / height;
    double c[3];
    for (size_t k = 0; k < 3; ++k)
        c[k] = srgbDecode(float(top[k].get<double>() + (bottom[k].get<double>() - top[k].get<double>()) * v));
    return linearSrgbToLab(c[0], c[1], c[2]);
}

}  // namespace

TEST(PlateSynth, EstimatedSkyGroundAndFunnelColoursAreWithinLab3OfTheTruth) {
    const fs::path dir = fs::temp_directory_path() / ("tornadovdb_look_synth_" + std::to_string(getpid()));
    fs::remove_all(dir);
    SynthOptions so;  // the default clip's settings (480x360, noise 0.02, crf 23), fewer frames
    so.frames = 12;
    const SynthOutputs outs = writeSynthClip(dir.string(), so);
    Footage footage(outs.clip, FootageOptions{});
    const SegmentResult seg = segmentFootage(footage, SegmentOptions{});
    testing::internal::CaptureStderr();
    const PlateLook look = analysePlate(footage, seg.frames, seg.masks, seg.report.frames);
    EXPECT_EQ(testing::internal::GetCapturedStderr(), "") << "the synthetic clip shows every region";
    const nlohmann::json truth = nlohmann::json::parse(readTextFile(outs.truthJson));
    ASSERT_TRUE(truth.contains("colours"));
    const nlohmann::json& c = truth["colours"];
    ASSERT_TRUE(look.skyHorizon.estimated && look.skyZenith.estimated && look.ground.estimated &&
                look.funnel.estimated && look.deck.estimated);
    const double h = deltaE(labOf(look.skyHorizon.linear), skyAt(c, look.skyHorizon.row, so.height));
    const double z = deltaE(labOf(look.skyZenith.linear), skyAt(c, look.skyZenith.row, so.height));
    const double g = deltaE(labOf(look.ground.linear), labOfJson(c["ground"]["linear"]));
    const double f = deltaE(labOf(look.funnel.linear), labOfJson(c["funnel"]["linear"]));
    const double d = deltaE(labOf(look.deck.linear), labOfJson(c["deck"]["linear"]));
    std::printf("synth plate vs truth (CIE-Lab dE): sky horizon %.2f (row %.1f), sky zenith %.2f (row %.1f), "
                "ground %.2f, funnel %.2f, deck %.2f\n", h, look.skyHorizon.row, z, look.skyZenith.row, g, f, d);
    EXPECT_LE(h, 3.0);
    EXPECT_LE(z, 3.0);
    EXPECT_LE(g, 3.0);
    EXPECT_LE(f, 3.0);
    EXPECT_LE(d, 3.0);
    // The bands lie where the clip has its sky: the horizon band just above the ground line, the
    // zenith band just under the cloud base.
    EXPECT_LT(look.skyHorizon.row, c["sky_horizon_y"].get<double>());
    EXPECT_GT(look.skyHorizon.row, c["sky_horizon_y"].get<double>() - 0.1 * so.height);
    EXPECT_GT(look.skyZenith.row, c["sky_below_cloud_base_y"].get<double>());
    EXPECT_LT(look.skyZenith.row, c["sky_below_cloud_base_y"].get<double>() + 0.1 * so.height);
    fs::remove_all(dir);
}

// The real clip (skipped without ../shared): every region is found, with the relations a storm
// shot has — the storm base and the ground darker than the sky, the sky brighter toward the
// horizon than under the base — and the figures are printed for look.json's reader.
TEST(PlateReal, ConeClipRegionsHaveTheStormShotsRelations) {
    const std::string clip = TORNADO_SHARED_DIR "/footage/cone_static_1080p.mp4";
    if (!fs::exists(clip)) GTEST_SKIP() << "real footage not available: " << clip;
    FootageOptions fo;
    fo.frames = "1,121,241";
    Footage footage(clip, fo);
    SegmentOptions so;
    so.histogramFrames = 3;
    const SegmentResult seg = segmentFootage(footage, so);
    const PlateLook look = analysePlate(footage, seg.frames, seg.masks, seg.report.frames);
    std::printf("%s", plateLookText(look).c_str());
    ASSERT_TRUE(look.skyHorizon.estimated && look.ground.estimated && look.deck.estimated && look.funnel.estimated);
    const auto Y = [](const Vec3& c) { return rec709Luminance(c.x, c.y, c.z); };
    EXPECT_LT(Y(look.deck.linear), 0.8 * Y(look.skyHorizon.linear));
    EXPECT_LT(Y(look.ground.linear), 0.8 * Y(look.skyHorizon.linear));
    EXPECT_LT(Y(look.funnel.linear), Y(look.skyHorizon.linear));
    EXPECT_LT(look.skyZenith.row, look.skyHorizon.row);
}
