// The matched camera: a perspective camera that sees the fitted funnel where the footage has it.
#include <gtest/gtest.h>

#include <cmath>

#include "tornado/render/camera.h"
#include "tornado/shape/funnel_shape.h"

using namespace tornado;
using namespace tornado::render;

namespace {

struct Case {
    const char* what;
    FootageView view;
    double topColumn;  // the top's centre column
    MatchOptions match;
};

}  // namespace

TEST(MatchedCamera, ProjectsTheFunnelsFootAndTopOntoTheirFootagePixels) {
    // The real clip's first fit (480x270: foot at row 181, 90 px tall, horizon 179.3), a tall
    // narrow view, a low horizon with a long focal length, and a funnel off to the side.
    const Case cases[] = {
        {"cone_static", {480, 270, 179.3, 181.0, 90.7, 266.6, 400.0 / 90.3}, 259.0, {60, 2}},
        {"synthetic", {480, 360, 281.0, 281.0, 81.0, 229.4, 2.0}, 240.0, {60, 2}},
        {"zoomed", {960, 540, 400.0, 402.0, 150.0, 560.0, 1.5}, 550.0, {25, 1.6}},
        {"unknown horizon", {640, 480, -1, 440.0, 240.0, 300.0, 1.0}, 310.0, {70, 2}},
    };
    for (const Case& c : cases) {
        const MatchedCamera m = matchedCamera(c.view, c.match);
        const Camera cam(m.camera, c.view.imageWidth, c.view.imageHeight, BBox3{});
        const double mpp = c.view.metersPerPixel, W = c.view.imageWidth;
        const Vec3 foot{(c.view.baseColumn - 0.5 * W) * mpp, 0, 0};
        const Vec3 top{(c.topColumn - 0.5 * W) * mpp, (c.view.baseRow - c.view.topRow) * mpp, 0};
        float px, py;
        ASSERT_TRUE(cam.project(Vec3f(foot), px, py)) << c.what;
        EXPECT_NEAR(px, c.view.baseColumn, 0.05) << c.what;
        EXPECT_NEAR(py, c.view.baseRow, 0.05) << c.what;
        ASSERT_TRUE(cam.project(Vec3f(top), px, py)) << c.what;
        EXPECT_NEAR(py, c.view.topRow, 0.05) << c.what;
        // The linear metres-per-pixel funnel (no projection) is off by perspective only.
        EXPECT_NEAR(px, c.topColumn, 3.0) << c.what;
        EXPECT_NEAR(m.camera.position.y, c.match.cameraHeightMeters, 1e-9) << c.what;
        EXPECT_GT(m.distanceMeters, 10 * c.match.cameraHeightMeters) << c.what;
        if (c.view.horizonRow >= 0) EXPECT_NEAR(m.horizonRow, c.view.horizonRow, 3.0) << c.what;
        // The ground below the horizon is in view: a ray through the bottom row meets the ground.
        const Ray r = cam.generateRay(float(0.5 * W), float(c.view.imageHeight - 0.5));
        EXPECT_LT(r.dir.y, 0.f) << c.what;
    }
    // A funnel built through the matched projection reprojects onto the fit's pixels at every level.
    FunnelParams p;
    p.x = 300;
    p.y = 250;
    p.height = 200;
    p.left = {-8, -12, -20, -35, -60};
    p.right = {9, 14, 25, 30, 52};
    const FootageView view{640, 360, 245, p.y, p.y - p.height, p.centreX(0), 400.0 / 200};
    const MatchedCamera m = matchedCamera(view, MatchOptions{60, 2});
    ShapeOptions so;
    so.imageWidth = 640;
    so.imageHeight = 360;
    so.projection = m.projection;
    const FunnelShape shape = FunnelShape::fromFit(p, so, view.metersPerPixel);
    const Camera cam(m.camera, 640, 360, BBox3{});
    EXPECT_NEAR(shape.bottomY(), 0, 1e-9);
    for (int k = 0; k <= 4; ++k) {
        const CrossSection& c = shape.sections()[size_t(k)];
        for (const double side : {-1.0, 1.0}) {
            float px, py;
            ASSERT_TRUE(cam.project(Vec3f(c.centre + Vec3{side * c.radius, 0, 0}), px, py));
            EXPECT_NEAR(py, p.y - k * p.height / 4, 0.01) << "level " << k;
            EXPECT_NEAR(px, p.x + (side < 0 ? p.left : p.right)[size_t(k)], 0.01) << "level " << k;
        }
    }
    FootageView flat{480, 270, 100, 150, 150, 240, 1};
    EXPECT_THROW(matchedCamera(flat, MatchOptions{}), InputError);
}
