// The matched camera: a perspective camera that sees the fitted funnel where the footage has it.
#include <gtest/gtest.h>

#include <cmath>

#include "tornado/core/image.h"
#include "tornado/fit/revolute_model.h"
#include "tornado/render/camera.h"
#include "tornado/shape/funnel_shape.h"

using namespace tornado;
using namespace tornado::render;

namespace {

/// The shape stage's options for the matched camera `m` at a W x H fit.
ShapeOptions matchedShapeOptions(const MatchedCamera& m, int W, int H) {
    ShapeOptions so;
    so.imageWidth = W;
    so.imageHeight = H;
    so.projection = m.projection;
    return so;
}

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
        if (c.view.horizonRow >= 0) {
            EXPECT_NEAR(m.horizonRow, c.view.horizonRow, 3.0) << c.what;
        }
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
    ShapeOptions so = matchedShapeOptions(m, 640, 360);
    so.perspectiveOutline = false;  // the fit's own edges (the outline test is below)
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

namespace {

/// The revolved funnel's outline as the camera sees it: every horizontal circle of the loft (one
/// per 0.1 px of height) projected as a polygon and filled at pixel centres.
Mask projectedFunnel(const FunnelShape& shape, const Camera& cam, int width, int height) {
    Mask m(width, height, 1, 0);
    const int steps = 4000, around = 96;
    for (int i = 0; i <= steps; ++i) {
        const double y = shape.bottomY() + (shape.topY() - shape.bottomY()) * i / steps;
        const Vec3 c = shape.centreAt(y);
        const double r = shape.radiusAt(y);
        std::vector<float> xs, ys;
        float x0 = 1e9f, x1 = -1e9f, y0 = 1e9f, y1 = -1e9f;
        for (int j = 0; j < around; ++j) {
            const double a = 6.283185307179586 * j / around;
            float px, py;
            if (!cam.project(Vec3f(c + Vec3{r * std::cos(a), 0, r * std::sin(a)}), px, py)) return m;
            xs.push_back(px);
            ys.push_back(py);
            x0 = std::min(x0, px), x1 = std::max(x1, px), y0 = std::min(y0, py), y1 = std::max(y1, py);
        }
        for (int py = std::max(0, int(y0)); py <= std::min(height - 1, int(y1)); ++py)
            for (int px = std::max(0, int(x0)); px <= std::min(width - 1, int(x1)); ++px) {
                const float qx = px + 0.5f, qy = py + 0.5f;
                bool in = false;  // even-odd rule
                for (int j = 0, k = around - 1; j < around; k = j++)
                    if ((ys[j] > qy) != (ys[k] > qy) && qx < (xs[k] - xs[j]) * (qy - ys[j]) / (ys[k] - ys[j]) + xs[j])
                        in = !in;
                if (in) m.at(px, py) = 255;
            }
    }
    return m;
}

/// The fit's funnel revolved through the matched camera of `view` (60 degrees, 2 m up) and
/// projected back, without and with ShapeOptions::perspectiveOutline ([0], [1]): its IoU against
/// the fit's own 2D model and its top row.
struct OutlineSeen {
    double iou[2], topRow[2];
};
OutlineSeen outlineSeen(const FunnelParams& p, const FootageView& view) {
    const int W = view.imageWidth, H = view.imageHeight;
    const MatchedCamera m = matchedCamera(view, MatchOptions{60, 2});
    const Camera cam(m.camera, W, H, BBox3{});
    const Mask model = rasterizeModel(p, W, H);
    ShapeOptions so;
    so.imageWidth = W;
    so.imageHeight = H;
    so.projection = m.projection;
    OutlineSeen out{};
    for (const bool perspective : {false, true}) {
        so.perspectiveOutline = perspective;
        const Mask seen = projectedFunnel(FunnelShape::fromFit(p, so, view.metersPerPixel), cam, W, H);
        out.iou[perspective] = maskIoU(seen, model);
        out.topRow[perspective] = 1e9;
        for (int y = 0; y < H && out.topRow[perspective] > 1e8; ++y)
            for (int x = 0; x < W; ++x)
                if (seen.at(x, y)) {
                    out.topRow[perspective] = y;
                    break;
                }
    }
    std::printf("projected loft vs the fit's model: IoU %.4f -> %.4f, top row %.0f -> %.0f (fit's top %.0f)\n",
                out.iou[0], out.iou[1], out.topRow[0], out.topRow[1], p.y - p.height);
    return out;
}

/// A funnel like the synthetic default's: a cone that widens as s^2 from 14 px at the foot to
/// 116 px at the cloud base, 200 px tall at 480x360.
FunnelParams cloudBaseCone() {
    FunnelParams p;
    p.x = 240;
    p.y = 280;
    p.height = 200;
    for (int k = 0; k <= 20; ++k) {
        const double s = k / 20.0, half = 7 + 51 * s * s;
        p.left.push_back(-half);
        p.right.push_back(half);
    }
    return p;
}

}  // namespace

TEST(MatchedCamera, ThePerspectiveOutlineOfAFlaredFunnelIsTheFits) {
    // The real clip's frame 121 in shape: a narrow rope under a wide flare that leans left, 90 px
    // tall at 480x270, seen from 2 m up some 1.8 km away (the camera 12 degrees below the top).
    // Each cross-section seen from below is an ellipse: the flare's underside and its top poke out
    // of the fit's outline unless the levels' edges are moved in (ShapeOptions::perspectiveOutline).
    FunnelParams p;
    p.x = 259;
    p.y = 181;
    p.height = 90;
    p.left = {-12, -5, -3, -4, -6, -9, -14, -24, -36, -46, -44};
    p.right = {14, 6, 5, 7, 10, 14, 19, 25, 28, 22, 12};
    const OutlineSeen o = outlineSeen(p, {480, 270, 179.3, p.y, p.y - p.height, p.centreX(0), 400.0 / 90});
    const double* iou = o.iou;
    const double* topRow = o.topRow;
    // The flare's underside and its slanted top come in, and its top circle's near rim stops on
    // the fit's top row: the loft's outline comes closer to the fit's model.
    EXPECT_GT(iou[true], iou[false] + 0.02) << iou[false] << " -> " << iou[true];
    EXPECT_GT(iou[true], 0.9);
    EXPECT_GE(topRow[true], topRow[false]);
    EXPECT_GE(topRow[true], p.y - p.height - 1) << "the top circle's near rim on the fit's top row";
}

TEST(MatchedCamera, ACloudBaseTopWiderThanTheFootStopsUnderTheFitsTopRow) {
    // A funnel like the synthetic default's: a cone that widens as s^2 from 14 px at the foot to
    // 116 px at the cloud base, 200 px tall at 480x360 over a horizon at its foot, seen from 2 m up
    // (its top 26 degrees up). Its top circle revolved on the fit's top row pokes a dome of its
    // near rim well above it; the top stops where that rim is on the row (visibleTopLevel, the
    // top's corners left out).
    const FunnelParams p = cloudBaseCone();
    const OutlineSeen o = outlineSeen(p, {480, 360, 279.0, p.y, p.y - p.height, p.centreX(0), 400.0 / 200});
    const double* iou = o.iou;
    const double* topRow = o.topRow;
    EXPECT_LT(topRow[false], p.y - p.height - 8) << "the dome the correction is for";
    EXPECT_GE(topRow[true], p.y - p.height - 1) << "the top circle's near rim on the fit's top row";
    EXPECT_GT(iou[true], iou[false] + 0.1);
    EXPECT_GT(iou[true], 0.9);
}

TEST(MatchedCamera, KeepingTheFitsTopLeavesTheTopCircleOnTheTopRowWithTheEyeForTheDeck) {
    // The same cloud-base cone: with a deck in front of its top (ShapeOptions::keepFitTop) the top
    // level stays on the fit's top row at the fit's width, and the shape carries the eye the
    // deck's lowering is shaped on; without one the top sinks under the row and carries none.
    const FunnelParams p = cloudBaseCone();
    const FootageView view{480, 360, 279.0, p.y, p.y - p.height, p.centreX(0), 400.0 / 200};
    const MatchedCamera m = matchedCamera(view, MatchOptions{60, 2});
    ShapeOptions so = matchedShapeOptions(m, 480, 360);
    const FunnelShape dropped = FunnelShape::fromFit(p, so, view.metersPerPixel);
    so.keepFitTop = true;
    const FunnelShape kept = FunnelShape::fromFit(p, so, view.metersPerPixel);
    EXPECT_FALSE(dropped.viewEye().has_value());
    ASSERT_TRUE(kept.viewEye().has_value());
    const Camera cam(m.camera, 480, 360, BBox3{});
    const auto rowOf = [&](const FunnelShape& f) {
        float px, py;
        EXPECT_TRUE(cam.project(Vec3f(f.sections().back().centre), px, py));
        return double(py);
    };
    // The top level's edges still come in a little along the flare (outlineEdges); the dropped
    // top stands well under the row.
    EXPECT_NEAR(rowOf(kept), p.y - p.height, 4.0) << "the top circle's centre near the fit's top row";
    EXPECT_GT(rowOf(dropped), rowOf(kept) + 5) << "the top sunk under the row (visibleTopLevel)";
    float px, py;  // the point the deck's lowering is hung from: on the top row itself
    ASSERT_TRUE(cam.project(Vec3f(kept.topRowPoint()), px, py));
    EXPECT_NEAR(py, p.y - p.height, 0.5);
    EXPECT_NEAR(kept.topRowPoint().x, kept.sections().back().centre.x, 1e-9);
    // The eye is the camera's, in the shape's frame (the foot on the ground).
    const Vec3 shift = m.projection.eye - *kept.viewEye();
    EXPECT_NEAR(shift.x, 0, 1e-9);
    EXPECT_NEAR(shift.z, 0, 1e-9);
    EXPECT_NEAR(shift.y, m.projection.onPlane(p.centreX(0), p.y).y, 1e-6);
}

// The matched view following a handheld clip: a camera with an image motion (a similarity of the
// image, from the reference frame's pixels to this frame's, given at the fit's working width and
// used at another render width) projects every point where the motion takes the still camera's
// projection, its rays go back through the points they came from, and the EXR matrices
// (worldToNDC, and worldToCamera turned by the roll) put the points where project() does.
TEST(MatchedCamera, AnImageMotionIsExactNewIntrinsicsForRaysProjectionAndTheExrMatrices) {
    const FootageView view{480, 270, 179.3, 181.0, 90.7, 266.6, 400.0 / 90.3};
    const MatchedCamera m = matchedCamera(view, {60, 2});
    // Pan, zoom and roll about an off-centre point, at 480 px; rendered at 960 x 540.
    const Affine2 motion = Affine2::similarity(1.07, 0.05, 12.5, -7.25, 300, 100);
    CameraOptions moved = m.camera;
    moved.imageMotion = motion;
    moved.imageMotionWidth = 480;
    const int W = 960, H = 540;
    const Camera still(m.camera, W, H, BBox3{}), cam(moved, W, H, BBox3{});
    const auto ndc = cam.worldToNDC(), toCam = cam.worldToCamera();
    // worldToCamera stays a rotation (orthonormal rows) with the same view axis, turned by the roll.
    for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) {
            double d = 0;
            for (int k = 0; k < 3; ++k) d += toCam[k][a] * toCam[k][b];
            EXPECT_NEAR(d, a == b ? 1.0 : 0.0, 1e-5) << a << "," << b;
        }
    const auto stillCam = still.worldToCamera();
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(toCam[k][2], stillCam[k][2], 1e-6);  // the view axis
    EXPECT_NEAR(std::atan2(toCam[0][0] * stillCam[0][1] + toCam[1][0] * stillCam[1][1] + toCam[2][0] * stillCam[2][1],
                           toCam[0][0] * stillCam[0][0] + toCam[1][0] * stillCam[1][0] + toCam[2][0] * stillCam[2][0]),
                0.05, 1e-5);  // the right axis turned toward up by the roll
    const Vec3 points[] = {{0, 0, 0}, {40, 120, -30}, {-150, 300, 80}, {90, 20, 400}, {-30, 600, -200}};
    for (const Vec3& p : points) {
        float sx, sy, px, py;
        ASSERT_TRUE(still.project(Vec3f(p), sx, sy));
        ASSERT_TRUE(cam.project(Vec3f(p), px, py));
        const Point2 want = motion.rescaled(2.0)({sx, sy});
        EXPECT_NEAR(px, want.x, 2e-3);
        EXPECT_NEAR(py, want.y, 2e-3);
        // The ray through that pixel passes through p.
        const Ray r = cam.generateRay(px, py);
        const Vec3f d = Vec3f(p) - r.origin;
        const Vec3f off = d - r.dir * dot(d, r.dir);
        EXPECT_LT(std::sqrt(dot(off, off)), 1e-4 * std::sqrt(dot(d, d)));
        // worldToNDC (row vectors, homogeneous) lands on the same pixel.
        double h[4] = {0, 0, 0, 0};
        const double v[4] = {p.x, p.y, p.z, 1};
        for (int j = 0; j < 4; ++j)
            for (int i = 0; i < 4; ++i) h[j] += v[i] * ndc[i][j];
        EXPECT_NEAR(h[0] / h[3] * W, px, 2e-2);
        EXPECT_NEAR(h[1] / h[3] * H, py, 2e-2);
    }
    // No motion: the camera as it was.
    float ax, ay, bx, by;
    CameraOptions none = m.camera;
    none.imageMotionWidth = 480;
    ASSERT_TRUE(Camera(none, W, H, BBox3{}).project(Vec3f(points[1]), ax, ay));
    ASSERT_TRUE(still.project(Vec3f(points[1]), bx, by));
    EXPECT_EQ(ax, bx);
    EXPECT_EQ(ay, by);
}
