#include <gtest/gtest.h>

#include <cmath>

#include "tornado/core/color.h"
#include "tornado/core/error.h"
#include "tornado/look/plate_colour.h"
#include "test_frames.h"

using namespace tornado;
using namespace tornado::test;

namespace {

// A warm left half and a cool right half: far apart in Lab.
const Display kWarm{0.78, 0.50, 0.30}, kCool{0.30, 0.48, 0.78};

/// A level camera 1 km in front of the plane Z = 0, 60 degrees wide, 2 m up.
FootageProjection camera() {
    FootageProjection p;
    p.eye = {0, 2, 1000};
    p.focalPixels = (kW / 2.0) / std::tan(30.0 * 3.14159265358979 / 180.0);
    p.cx = kW / 2.0;
    p.cy = kH / 2.0;
    return p;
}

Lab labOf(const Vec3& linear) { return linearSrgbToLab(linear.x, linear.y, linear.z); }
Lab labOf(const Display& d) { return labOf(linear(d)); }

struct Fixture {
    TestFrame frame = makeFrame(1, 70, 90, kWarm, kCool);
    ImageF lin = decodeSrgbImage(frame.image);
    PlateLook look = analysePlate({PlateFrame{1, &frame.image, &frame.mask, double(kCloud), double(kGround)}});
    FootageProjection proj = camera();
    PlateColour field{lin, frame.mask, proj, look, double(kCloud), double(kGround), 1};
    /// The world point on Z = z seen at pixel centre (col, row).
    Vec3 at(double col, double row, double z = 0) const {
        const Vec3 d = proj.forward + (proj.right * (col - proj.cx) - proj.up * (row - proj.cy)) * (1.0 / proj.focalPixels);
        return proj.eye + d * ((z - proj.eye.z) / d.z);
    }
};

}  // namespace

// The must-show: a funnel whose left half is one colour and right half another gives a
// two-coloured field on the matching sides, over a voxel grid wider and deeper than the
// silhouette (the soft edges), at every depth in front of and behind the spine.
TEST(PlateColour, TwoColouredFunnelGivesTwoColouredFieldOnTheMatchingSides) {
    Fixture fx;
    const Lab warm = labOf(kWarm), cool = labOf(kCool);
    ASSERT_GT(deltaE(warm, cool), 40);
    // The silhouette spans columns 70..89 (144 m on the plane Z = 0): a grid 1.25 times as wide,
    // as deep as wide, over rows 35..85.
    const double halfWidth = 1.25 * 10 * 1000 / fx.proj.focalPixels;
    const Vec3 top = fx.at(80, 35), foot = fx.at(80, 85);
    int left = 0, right = 0, worst = 0;
    double worstDe = 0;
    Vec3 meanLeft, meanRight;
    for (int j = 0; j <= 20; ++j)
        for (int i = -12; i <= 12; ++i)
            for (int k = -12; k <= 12; ++k) {
                const double x = halfWidth * i / 12.0;
                if (std::fabs(x) < 16) continue;  // the 3x3 filter mixes the two columns at the spine
                const Vec3 p{x, foot.y + (top.y - foot.y) * j / 20.0, halfWidth * k / 12.0};
                const Vec3 c = fx.field.colour(p);
                const double de = deltaE(labOf(c), x < 0 ? warm : cool);
                if (de > worstDe) worstDe = de, worst = i;
                (x < 0 ? meanLeft : meanRight) += c;
                ++(x < 0 ? left : right);
            }
    EXPECT_LT(worstDe, 2.5) << "worst voxel at grid column " << worst;
    EXPECT_GT(deltaE(labOf(meanLeft / left), labOf(meanRight / right)), 40);
    EXPECT_LT(deltaE(labOf(meanLeft / left), warm), 1.5);
    EXPECT_LT(deltaE(labOf(meanRight / right), cool), 1.5);
}

// Off the funnel: the storm base takes the plate above the cloud-base row, the deck colour where
// it projects outside the frame or beside the funnel below the base; dust below the ground row
// takes the ground colour; a point behind the camera the deck colour.
TEST(PlateColour, OffTheFunnelTheBaseTheDeckAndTheGround) {
    Fixture fx;
    // Above the base, far left of the funnel: the plate's deck pixels.
    EXPECT_LT(deltaE(labOf(fx.field.colour(fx.at(20.5, 10.5, -300))), labOf(kDeck)), 2.0);
    // Above the base but outside the frame: the clip's deck colour.
    EXPECT_EQ(fx.field.colour(fx.at(-40.5, 10.5)), fx.look.deck.linear);
    // Between base and ground, far from the funnel (the wall cloud beside it): the deck colour,
    // not the sky behind it.
    EXPECT_EQ(fx.field.colour(fx.at(20.5, 60.5)), fx.look.deck.linear);
    // Below the ground row: the ground colour.
    EXPECT_EQ(fx.field.colour(fx.at(30.5, 100.5)), fx.look.ground.linear);
    // Behind the camera.
    EXPECT_EQ(fx.field.colour({0, 0, 2000}), fx.look.deck.linear);
    // Just outside the silhouette (within the edge width) on each side: that side's colour.
    EXPECT_LT(deltaE(labOf(fx.field.colourAtPixel(66.5, 60.5)), labOf(kWarm)), 2.0);
    EXPECT_LT(deltaE(labOf(fx.field.colourAtPixel(93.5, 60.5)), labOf(kCool)), 2.0);
    // Past the edge width (max(3, 10) px): no longer the funnel.
    EXPECT_EQ(fx.field.colourAtPixel(58.5, 60.5), fx.look.deck.linear);
}

// Image and silhouette of different sizes are refused, naming the frame.
TEST(PlateColour, SilhouetteOfAnotherSizeIsRefused) {
    Fixture fx;
    const Mask small(kW / 2, kH, 1, 0);
    try {
        PlateColour bad(fx.lin, small, fx.proj, fx.look, kCloud, kGround, 12);
        FAIL() << "accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("frame 12: the plate is 160x120 but its silhouette is 80x120"),
                  std::string::npos)
            << e.what();
    }
}
