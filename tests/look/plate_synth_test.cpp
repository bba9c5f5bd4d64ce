// The plate analysis on the synthetic default clip, through H.264 as `tornadovdb synth` and
// `run scenes/default.json` make it: the estimated colours against the ones it was drawn with.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "tornado/core/atomic_file.h"
#include "tornado/core/color.h"
#include "tornado/core/image_io.h"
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

// The synthetic funnel is shaded like a real one (SynthOptions::funnelShade): lighter toward its
// foot, darker under the cloud base, about its pixels' mean height, so its mean colour is the one
// truth.json gives; 0 paints it flat.
TEST(PlateSynth, TheFunnelIsLighterAtItsFootAboutItsMeanColour) {
    const fs::path dir = fs::temp_directory_path() / ("tornadovdb_look_shade_" + std::to_string(getpid()));
    fs::remove_all(dir);
    struct Profile {
        double lower = 0, upper = 0, mean = 0;
    };
    const auto profile = [&](double shade) {
        SynthOptions so;
        so.frames = 1;
        so.video = false;  // PNG: no codec between the drawing and the measure
        so.noiseSigma = 0;
        so.funnelShade = shade;
        const fs::path d = dir / std::to_string(shade);
        writeSynthClip(d.string(), so);
        const ImageF img = readImageRGB((d / "frames" / "frame.0001.png").string());
        const Mask sil = readMask((d / "truth" / "silhouette.0001.png").string());
        int top = sil.height(), bottom = -1;
        for (int y = 0; y < sil.height(); ++y)
            for (int x = 0; x < sil.width(); ++x)
                if (sil.at(x, y)) top = std::min(top, y), bottom = std::max(bottom, y);
        Profile p;
        double n[3] = {0, 0, 0};
        for (int y = top; y <= bottom; ++y)
            for (int x = 1; x + 1 < sil.width(); ++x) {
                if (!sil.at(x, y) || !sil.at(x - 1, y) || !sil.at(x + 1, y)) continue;  // inside, off its edges
                const float* c = &img.data()[(size_t(y) * img.width() + x) * 3];
                const double v = (c[0] + c[1] + c[2]) / 3;  // display sRGB
                const double t = double(y - top) / std::max(1, bottom - top);
                p.mean += v, ++n[0];
                if (t > 2.0 / 3) p.lower += v, ++n[1];
                if (t < 1.0 / 3) p.upper += v, ++n[2];
            }
        EXPECT_GT(n[1], 100);
        EXPECT_GT(n[2], 100);
        p.mean /= n[0], p.lower /= n[1], p.upper /= n[2];
        std::printf("funnel shade %.2f: lower third %.4f, upper third %.4f, mean %.4f\n", shade, p.lower, p.upper, p.mean);
        return p;
    };
    const Profile flat = profile(0), shaded = profile(0.2);
    EXPECT_NEAR(flat.lower, flat.upper, 0.02) << "flat";
    EXPECT_GT(shaded.lower - shaded.upper, 0.08) << "lighter at the foot";
    EXPECT_NEAR(shaded.mean, flat.mean, 0.01) << "about its mean colour";
    fs::remove_all(dir);
}
