#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "tornado/core/color.h"
#include "tornado/core/error.h"
#include "tornado/look/plate_analysis.h"
#include "test_frames.h"

using namespace tornado;
using namespace tornado::test;

namespace {

int countOf(const std::string& s, const std::string& what) {
    int n = 0;
    for (size_t p = s.find(what); p != std::string::npos; p = s.find(what, p + 1)) ++n;
    return n;
}

}  // namespace

// Every region's colour comes back from a frame drawn with known colours: the sky bands at the
// rows they report, the ground, the deck, the funnel's halves; the lit side is the left one.
TEST(PlateAnalysis, RecoversKnownRegionColoursAndTheLitSide) {
    std::vector<TestFrame> fs{makeFrame(1), makeFrame(2), makeFrame(3)};
    testing::internal::CaptureStderr();
    const PlateLook l = analysePlate(plate(fs, kCloud, kGround));
    const std::string err = testing::internal::GetCapturedStderr();
    EXPECT_EQ(err, "") << "a clip showing every region warns about none";
    EXPECT_EQ(l.width, kW);
    EXPECT_EQ(l.frames, (std::vector<int>{1, 2, 3}));
    ASSERT_TRUE(l.skyHorizon.estimated && l.skyZenith.estimated && l.ground.estimated && l.deck.estimated &&
                l.funnel.estimated);
    // Margin 2 rows, band 6 rows: horizon rows 82..87, zenith rows 32..37.
    EXPECT_DOUBLE_EQ(l.skyHorizon.row, 84.5);
    EXPECT_DOUBLE_EQ(l.skyZenith.row, 34.5);
    expectColour(l.skyHorizon.linear, skyAt(85), 0.004, "horizon sky");
    expectColour(l.skyZenith.linear, skyAt(35), 0.004, "zenith sky");
    EXPECT_GT(l.skyHorizon.linear.x, l.skyZenith.linear.x + 0.05) << "the sky brightens toward the horizon";
    expectColour(l.ground.linear, kGroundColour, 0.004, "ground");
    expectColour(l.deck.linear, kDeck, 0.004, "deck");
    ASSERT_EQ(l.funnelProfileLeft.size(), 16u);
    for (size_t b = 0; b < 16; ++b) {
        expectColour(l.funnelProfileLeft[b], kLeft, 0.01, "funnel left half");
        expectColour(l.funnelProfileRight[b], kRight, 0.01, "funnel right half");
    }
    EXPECT_EQ(l.sunSide, SunSide::Left);
    EXPECT_GT(l.leftRightLogRatio, std::log(2.0));
    EXPECT_GT(l.deckToSky, 0.0);
    EXPECT_LT(l.deckToSky, 0.3) << "the deck is much darker than the horizon sky";

    // Mirrored: the right half lit.
    for (TestFrame& t : fs)
        for (int y = 0; y < kH; ++y)
            for (int x = 0; x < kW / 2; ++x)
                for (int c = 0; c < 3; ++c) std::swap(t.image.at(x, y, c), t.image.at(kW - 1 - x, y, c));
    for (TestFrame& t : fs)
        for (int y = 0; y < kH; ++y)
            for (int x = 0; x < kW / 2; ++x) std::swap(t.mask.at(x, y), t.mask.at(kW - 1 - x, y));
    EXPECT_EQ(analysePlate(plate(fs, kCloud, kGround)).sunSide, SunSide::Right);
}

// A funnel brighter than the sky beside it is front-lit; a much darker one is back-lit.
TEST(PlateAnalysis, FunnelAgainstTheSkyTellsFrontFromBackLight) {
    std::vector<TestFrame> fs{makeFrame(1)};
    const auto paint = [&](float v) {
        for (int y = 0; y < kH; ++y)
            for (int x = 0; x < kW; ++x)
                if (fs[0].mask.at(x, y))
                    for (int c = 0; c < 3; ++c) fs[0].image.at(x, y, c) = v;
    };
    paint(0.95f);
    PlateLook l = analysePlate(plate(fs, kCloud, kGround));
    EXPECT_GT(l.funnelToSky, 1.0);
    EXPECT_EQ(l.sunFacing, SunFacing::Front);
    paint(0.2f);
    l = analysePlate(plate(fs, kCloud, kGround));
    EXPECT_LT(l.funnelToSky, 0.5);
    EXPECT_EQ(l.sunFacing, SunFacing::Back);
    EXPECT_EQ(l.sunSide, SunSide::Unknown) << "an evenly grey funnel shows no lit side";
}

// The profile follows the funnel's brightness along its height (foot = bin 0).
TEST(PlateAnalysis, ProfileFollowsTheFunnelBrightnessUpItsHeight) {
    std::vector<TestFrame> fs{makeFrame(1)};
    for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x)
            if (fs[0].mask.at(x, y))
                for (int c = 0; c < 3; ++c) fs[0].image.at(x, y, c) = float(0.2 + 0.6 * (kGround - 1 - y) / 59.0);
    PlateOptions o;
    o.profileBins = 6;
    const PlateLook l = analysePlate(plate(fs, kCloud, kGround), o);
    ASSERT_EQ(l.funnelProfile.size(), 6u);
    for (size_t b = 1; b < 6; ++b) EXPECT_GT(l.funnelProfile[b].y, l.funnelProfile[b - 1].y + 0.02) << "bin " << b;
    const double foot = srgbDecode(0.2f + 0.6f * 5.f / 59.f), top = srgbDecode(0.8f - 0.6f * 5.f / 59.f);
    EXPECT_NEAR(l.funnelProfile.front().y, foot, 0.02);
    EXPECT_NEAR(l.funnelProfile.back().y, top, 0.02);
}

// The funnel fills the frame between deck and ground: no sky, so the sky colours are the defaults
// and one warning names the frames; the other regions are still measured.
TEST(PlateAnalysis, NoSkyRegionGivesDefaultsAndOneWarningNamingTheFrames) {
    std::vector<TestFrame> fs{makeFrame(1, 0, kW), makeFrame(2, 0, kW), makeFrame(3, 0, kW)};
    PlateOptions o;
    o.what = "'wide.mp4'";
    testing::internal::CaptureStderr();
    const PlateLook l = analysePlate(plate(fs, kCloud, kGround), o);
    const std::string err = testing::internal::GetCapturedStderr();
    EXPECT_EQ(countOf(err, "warning: "), 1) << err;
    EXPECT_NE(err.find("'wide.mp4': no sky region"), std::string::npos) << err;
    EXPECT_NE(err.find("frames 1, 2, 3"), std::string::npos) << err;
    EXPECT_NE(err.find("using the default sky colour"), std::string::npos) << err;
    const PlateLook d = defaultPlateLook();
    EXPECT_FALSE(l.skyHorizon.estimated);
    EXPECT_FALSE(l.skyZenith.estimated);
    EXPECT_EQ(l.skyHorizon.frames, 0);
    EXPECT_EQ(l.skyHorizon.linear, d.skyHorizon.linear);
    EXPECT_EQ(l.skyZenith.linear, d.skyZenith.linear);
    EXPECT_TRUE(l.ground.estimated);
    expectColour(l.ground.linear, kGroundColour, 0.004, "ground");
    EXPECT_TRUE(l.deck.estimated);
}

// No ground row found in any frame: the default ground and one warning; a ground missing in only
// some frames is taken from the others, again with one warning naming the frames without it.
TEST(PlateAnalysis, NoGroundRegionGivesDefaultsAndOneWarning) {
    std::vector<TestFrame> fs{makeFrame(1), makeFrame(2)};
    testing::internal::CaptureStderr();
    PlateLook l = analysePlate(plate(fs, kCloud, -1));
    std::string err = testing::internal::GetCapturedStderr();
    EXPECT_EQ(countOf(err, "warning: "), 1) << err;
    EXPECT_NE(err.find("no ground region"), std::string::npos) << err;
    EXPECT_NE(err.find("frames 1, 2"), std::string::npos) << err;
    EXPECT_FALSE(l.ground.estimated);
    EXPECT_EQ(l.ground.linear, defaultPlateLook().ground.linear);
    EXPECT_TRUE(l.skyHorizon.estimated) << "without a ground row the sky runs to the bottom of the frame";

    std::vector<PlateFrame> p = plate(fs, kCloud, kGround);
    p[1].groundRow = -1;
    testing::internal::CaptureStderr();
    l = analysePlate(p);
    err = testing::internal::GetCapturedStderr();
    EXPECT_EQ(countOf(err, "warning: "), 1) << err;
    EXPECT_NE(err.find("no ground region"), std::string::npos) << err;
    EXPECT_NE(err.find("frame 2;"), std::string::npos) << err;
    EXPECT_NE(err.find("from the other 1 sampled frames"), std::string::npos) << err;
    EXPECT_TRUE(l.ground.estimated);
    EXPECT_EQ(l.ground.frames, 1);
    expectColour(l.ground.linear, kGroundColour, 0.004, "ground");
}

// look.json round trip, and its errors name the key.
TEST(PlateAnalysis, JsonRoundTripAndErrorsNameTheKey) {
    std::vector<TestFrame> fs{makeFrame(1)};
    const PlateLook l = analysePlate(plate(fs, kCloud, kGround));
    const nlohmann::json j = plateLookToJson(l);
    EXPECT_EQ(j["format"], "tornadovdb-look");
    EXPECT_EQ(j["sun"]["side"], "left");
    EXPECT_EQ(j["ground"]["srgb8"][0].get<int>(), int(std::lround(kGroundColour.r * 255)));
    const PlateLook r = plateLookFromJson(nlohmann::json::parse(plateLookText(l)));
    EXPECT_EQ(plateLookToJson(r), j);
    EXPECT_NE(plateLookText(l).find("\"linear\": [0."), std::string::npos) << "one colour per line";
    nlohmann::json bad = j;
    bad["deck"].erase("linear");
    try {
        plateLookFromJson(bad, "out/look.json");
        FAIL() << "a look without deck.linear was accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("out/look.json 'deck': missing key 'linear'"), std::string::npos) << e.what();
    }
    bad = j;
    bad["sun"]["side"] = "up";
    EXPECT_THROW(plateLookFromJson(bad), InputError);
}

// A silhouette of another size than its frame is refused, naming the frame.
TEST(PlateAnalysis, SilhouetteOfAnotherSizeIsRefused) {
    TestFrame t = makeFrame(1);
    const Mask small(kW / 2, kH / 2, 1, 0);
    try {
        analysePlate({PlateFrame{7, &t.image, &small, kCloud, kGround}});
        FAIL() << "accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("frame 7 is 160x120 but its silhouette is 80x60"), std::string::npos)
            << e.what();
    }
}

// sun.from_plate: the lit side and facing put the sun left/right (-X/+X) and in front of or
// behind the funnel (+Z/-Z, the matched camera on +Z) at the elevation asked for; what the plate
// does not tell keeps the scene's direction along that axis; nothing known, nothing changes.
TEST(PlateAnalysis, SunDirectionFromTheLitSideAndFacing) {
    PlateLook look;
    look.sunSide = SunSide::Left;
    look.sunFacing = SunFacing::Back;
    const Vec3 scene{0.3, 0.3, 0};
    const auto d = sunFromPlate(look, scene, 17);
    ASSERT_TRUE(d);
    EXPECT_LT(d->x, 0);
    EXPECT_LT(d->z, 0);
    EXPECT_NEAR(d->x, d->z, 1e-12);
    EXPECT_NEAR(std::asin(d->y) * 180 / 3.14159265358979323846, 17, 1e-9);
    EXPECT_NEAR(d->x * d->x + d->y * d->y + d->z * d->z, 1, 1e-12);
    look.sunSide = SunSide::Right;
    look.sunFacing = SunFacing::Unknown;  // the scene's direction has no Z: the sun on the right
    const auto r = sunFromPlate(look, scene, 30);
    ASSERT_TRUE(r);
    EXPECT_NEAR(r->x, std::cos(30 * 3.14159265358979323846 / 180), 1e-12);
    EXPECT_NEAR(r->z, 0, 1e-12);
    look.sunSide = SunSide::Unknown;
    look.sunFacing = SunFacing::Front;
    const auto f = sunFromPlate(look, Vec3{-1, 1, 0}, 17);
    ASSERT_TRUE(f);
    EXPECT_LT(f->x, 0) << "the scene's side kept";
    EXPECT_GT(f->z, 0) << "in front: toward the camera";
    look.sunFacing = SunFacing::Unknown;
    EXPECT_FALSE(sunFromPlate(look, scene, 17));
}
