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

// The funnel followed up into the cloud (its silhouette above the cloud-base row): the funnel's
// Cd there is the silhouette's colour, and the deck's is the cloud beside it on that row, never the
// funnel's; a frame's camera motion (toFrame) is undone before the plate is read.
TEST(PlateColour, TheFunnelFollowedIntoTheCloudIsFunnelAndTheCameraMotionIsUndone) {
    Fixture fx;
    // The same frame with the silhouette going on 8 rows above the cloud base (rows 22..29).
    Mask followed = fx.frame.mask;
    for (int y = kCloud - 8; y < kCloud; ++y)
        for (int x = 70; x < 90; ++x) followed.at(x, y) = 255;
    ImageF img = fx.frame.image;
    for (int y = kCloud - 8; y < kCloud; ++y)
        for (int x = 70; x < 90; ++x)
            for (int c = 0; c < 3; ++c) img.at(x, y, c) = float(c == 0 ? (x < 80 ? kWarm.r : kCool.r) : c == 1 ? (x < 80 ? kWarm.g : kCool.g) : (x < 80 ? kWarm.b : kCool.b));
    const ImageF lin = decodeSrgbImage(img);
    PlateColourOptions deckOptions;
    deckOptions.funnel = false;
    const PlateColour funnel(lin, followed, fx.proj, fx.look, kCloud, kGround, 1);
    const PlateColour deck(lin, followed, fx.proj, fx.look, kCloud, kGround, 1, deckOptions);
    EXPECT_LT(deltaE(labOf(funnel.colourAtPixel(74.5, 25.5)), labOf(kWarm)), 2.0);
    EXPECT_LT(deltaE(labOf(funnel.colourAtPixel(85.5, 25.5)), labOf(kCool)), 2.0);
    // The deck there: the storm base beside the funnel (kDeck), on the nearer side.
    EXPECT_LT(deltaE(labOf(deck.colourAtPixel(72.5, 25.5)), labOf(kDeck)), 2.5);
    EXPECT_LT(deltaE(labOf(deck.colourAtPixel(87.5, 25.5)), labOf(kDeck)), 2.5);
    EXPECT_GT(deltaE(labOf(deck.colourAtPixel(74.5, 25.5)), labOf(kWarm)), 20.0);
    // A frame whose camera panned 12 px right and zoomed 5 % (the funnel drawn 12 px further
    // left in it): the same world point reads the same side once toFrame is given.
    const Affine2 toFrame = Affine2::similarity(1.05, 0.0, -12, 0, kW / 2.0, kH / 2.0);
    TestFrame moved = makeFrame(1, 0, 0, kWarm, kCool);  // sky, deck, ground: no funnel yet
    Mask movedMask(kW, kH, 1, 0);
    const Affine2 back = toFrame.inverse();
    for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x) {
            const Point2 q = back({x + 0.5, y + 0.5});  // this frame's pixel in the reference's
            if (q.x >= 70 && q.x < 90 && q.y >= kCloud && q.y < kGround) {
                const Display& d = q.x < 80 ? kWarm : kCool;
                moved.image.at(x, y, 0) = float(d.r);
                moved.image.at(x, y, 1) = float(d.g);
                moved.image.at(x, y, 2) = float(d.b);
                movedMask.at(x, y) = 255;
            }
        }
    const ImageF movedLin = decodeSrgbImage(moved.image);
    PlateColourOptions follow;
    follow.toFrame = toFrame;
    const PlateColour still(movedLin, movedMask, fx.proj, fx.look, kCloud, kGround, 1);
    const PlateColour following(movedLin, movedMask, fx.proj, fx.look, kCloud, kGround, 1, follow);
    int rightStill = 0, rightFollowing = 0, n = 0;
    for (int row = 40; row <= 80; row += 4)
        for (const double col : {72.5, 76.5, 83.5, 87.5}) {
            const Vec3 p = fx.at(col, row + 0.5);
            const Lab want = labOf(col < 80 ? kWarm : kCool);
            rightStill += deltaE(labOf(still.colour(p)), want) < 3;
            rightFollowing += deltaE(labOf(following.colour(p)), want) < 3;
            ++n;
        }
    std::printf("points on their own side's colour: %d of %d without the camera motion, %d with it\n", rightStill, n,
                rightFollowing);
    EXPECT_EQ(rightFollowing, n);
    EXPECT_LT(rightStill, n * 3 / 4);
}

// The segmentation's cloud base is one row for the frame; where the cloud's own edge lies higher
// (its right part here: sky on the row above the base row), the deck's colour near the base is the
// cloud's, taken at the plate analysis's margin above the base, never the sky's. The funnel's
// volume keeps the plate of its own row.
TEST(PlateColour, TheDeckNearTheBaseTakesTheCloudAboveTheMarginNotTheSkyUnderARaggedEdge) {
    TestFrame frame = makeFrame(1);
    const Display sky = skyAt(kCloud + 0.5);
    for (int x = kW / 2; x < kW; ++x) {
        frame.image.at(x, kCloud - 1, 0) = float(sky.r);
        frame.image.at(x, kCloud - 1, 1) = float(sky.g);
        frame.image.at(x, kCloud - 1, 2) = float(sky.b);
    }
    const ImageF lin = decodeSrgbImage(frame.image);
    const PlateLook look = analysePlate({PlateFrame{1, &frame.image, &frame.mask, double(kCloud), double(kGround)}});
    PlateColourOptions deckOptions;
    deckOptions.funnel = false;
    const PlateColour deck(lin, frame.mask, camera(), look, double(kCloud), double(kGround), 1, deckOptions);
    const PlateColour funnel(lin, frame.mask, camera(), look, double(kCloud), double(kGround), 1);
    const double lowest = kCloud - plateRegionMarginRows(kH) + 0.5;
    ASSERT_LT(lowest, kCloud - 1);
    const Vec3 d = deck.colourAtPixel(130.5, kCloud - 0.5), f = funnel.colourAtPixel(130.5, kCloud - 0.5);
    EXPECT_EQ(d, deck.colourAtPixel(130.5, lowest)) << "the deck's rows under the margin take its lowest row";
    EXPECT_LT(deltaE(labOf(d), labOf(kDeck)), deltaE(labOf(d), labOf(sky))) << "the deck is cloud there";
    EXPECT_LT(deltaE(labOf(f), labOf(sky)), deltaE(labOf(f), labOf(kDeck))) << "the funnel's plate is its row's";
    // Higher up the deck's plate is its own row's, as before.
    EXPECT_FALSE(deck.colourAtPixel(130.5, 5.5) == deck.colourAtPixel(130.5, 15.5));
}
