// The matched view on a handheld clip, end to end (`run` on synthetic footage filmed by a moving
// virtual camera): the render's camera follows the footage's camera frame by frame, so the 3D
// funnel lands on each frame's own pixels and the render lays over the footage as well as on a
// steady clip; the plate's colour (Cd) is read through each frame's camera, so a two-coloured
// funnel keeps its colours on the matching sides.
#include <gtest/gtest.h>
#include <unistd.h>

#include <OpenImageIO/imageio.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>
#include <openvdb/openvdb.h>

#include "../common/run_tool.h"
#include "../common/scratch_dir.h"
#include "tornado/core/affine2.h"
#include "tornado/core/atomic_file.h"

namespace fs = std::filesystem;
using nlohmann::json;
using tornado::Affine2;
using tornado::Point2;

namespace {

/// Runs a synthetic scene (240 x 180, 12 frames, the matched view, a two-coloured funnel) with
/// the given virtual camera under `dir`; returns the output folder. The levels' centres sit on
/// the fit's pixels (shape.perspective_outline off: it lowers the top section so its near rim is
/// on the fit's top row), so the foot and top seen through each frame's camera are the fit's.
fs::path runSynthetic(const fs::path& dir, const std::string& camera) {
    fs::create_directories(dir);
    const std::string scene = (dir / "scene.json").string();
    std::ofstream(scene) << R"({"version": 1, "name": "handheld",
        "footage": {"synthetic": {"width": 240, "height": 180, "frames": 12, "seed": 5, "two_colour_funnel": true)"
                         << camera << R"(}},
        "cache": {"voxel_size_m": 3, "mesh": true},
        "camera": {"match_footage": true},
        "shape": {"perspective_outline": false},
        "render": {"samples": 2, "debris": {"count": 0}},
        "compare": {"frames": "1,6,12"}})";
    const fs::path out = dir / "out";
    const tornado::test::ToolRun r = tornado::test::runTool("--quiet run " + scene + " --out " + out.string());
    EXPECT_EQ(r.code, 0) << r.both;
    return out;
}

Affine2 matrixOf(const json& m) {
    Affine2 a;
    for (int r = 0; r < 2; ++r)
        for (int c = 0; c < 3; ++c) a.m[size_t(r * 3 + c)] = m[r][c].get<double>();
    return a;
}

/// The EXR's worldToNDC (row vectors) applied to world point p, in pixels of a w x h frame.
Point2 projectNdc(const float (&m)[16], const double (&p)[3], int w, int h) {
    double v[4] = {0, 0, 0, 0};
    for (int j = 0; j < 4; ++j) v[j] = p[0] * m[j] + p[1] * m[4 + j] + p[2] * m[8 + j] + m[12 + j];
    return {v[0] / v[3] * w, v[1] / v[3] * h};
}

double renderSilhouetteIoU(const fs::path& out) {
    const json s = json::parse(std::ifstream(out / "compare" / "summary.json"));
    double sum = 0;
    int n = 0;
    for (const json& f : s.at("frames"))
        if (f.contains("render_silhouette_iou") && f["render_silhouette_iou"].is_number()) {
            sum += f["render_silhouette_iou"].get<double>();
            ++n;
        }
    EXPECT_GT(n, 0);
    return n ? sum / n : 0;
}

}  // namespace

TEST(CameraMotion, TheMatchedViewFollowsTheFootagesCameraAndTheColoursKeepTheirSides) {
    tornado::test::ScratchDir dir("tornadovdb_camera_motion");
    const fs::path steady = runSynthetic(fs::path(dir.path()) / "steady", "");
    const fs::path moving = runSynthetic(fs::path(dir.path()) / "moving",
                                         R"(, "camera_pan_x": 2.0, "camera_pan_y": -0.5, "camera_zoom": 0.006,
                                              "camera_roll_degrees": 0.15)");
    ASSERT_FALSE(HasFailure());
    const json truth = json::parse(std::ifstream(moving / "footage" / "truth.json"));
    const json points = json::parse(std::ifstream(moving / "cache" / "control_points.json"));
    // Frame f's camera (the render EXR's worldToNDC) puts the 3D funnel's foot and top where
    // frame f shows them: where the fit found them in the frame's own pixels (fit.json, before
    // stabilising), and the truth's (mapped from the scene into the frame's pixels) as near as the
    // fit is to it.
    const json fit = json::parse(std::ifstream(moving / "fit" / "fit.json"));
    const auto footAndTop = [](const json& p, const Affine2& to) {
        const size_t ns = p["left"].size() - 1;
        const double x0 = p["x"].get<double>(), y0 = p["y"].get<double>(), hh = p["height"].get<double>();
        return std::array<Point2, 2>{
            to({x0 + 0.5 * (p["left"][0].get<double>() + p["right"][0].get<double>()), y0}),
            to({x0 + 0.5 * (p["left"][ns].get<double>() + p["right"][ns].get<double>()), y0 - hh})};
    };
    double worst = 0, worstTruth = 0;
    for (const json& cp : points.at("frames")) {
        const int f = cp.at("frame").get<int>();
        std::unique_ptr<OIIO::ImageInput> in =
            OIIO::ImageInput::open(tornado::framePath((moving / "render").string(), "tornado", f, "exr"));
        ASSERT_TRUE(in) << f;
        float ndc[16];
        ASSERT_TRUE(in->spec().getattribute("worldToNDC", OIIO::TypeMatrix44, ndc)) << f;
        const int w = in->spec().width, h = in->spec().height;
        const json& tf = truth["frames"][f - 1];
        const auto truthPts = footAndTop(tf["params"], matrixOf(tf["camera"]["scene_from_frame"]).inverse());
        const auto fitPts = footAndTop(fit["frames"][f - 1]["params"], Affine2());
        const auto stillPts = footAndTop(tf["params"], Affine2());  // where a steady camera saw it
        const json& levels = cp.at("levels");
        const auto project = [&](const json& l) {
            const double p[3] = {l["centre"][0].get<double>(), l["centre"][1].get<double>(), l["centre"][2].get<double>()};
            return projectNdc(ndc, p, w, h);
        };
        const Point2 foot = project(levels.front()), top = project(levels.back());
        const auto gap = [](const Point2& a, const Point2& b) { return std::hypot(a.x - b.x, a.y - b.y); };
        std::printf("frame %2d: foot %.2f px, top %.2f px from the fit's (from the truth's %.2f, %.2f; the camera "
                    "moved the foot %.1f px)\n",
                    f, gap(foot, fitPts[0]), gap(top, fitPts[1]), gap(foot, truthPts[0]), gap(top, truthPts[1]),
                    gap(truthPts[0], stillPts[0]));
        EXPECT_LT(gap(foot, fitPts[0]), 1.5) << "frame " << f;
        EXPECT_LT(gap(top, fitPts[1]), 1.5) << "frame " << f;
        EXPECT_LT(gap(foot, truthPts[0]), 1.5) << "frame " << f;
        EXPECT_LT(gap(top, truthPts[1]), 3.0) << "frame " << f;  // the fit's own top is 1.5-2 px off it
        worst = std::max({worst, gap(foot, fitPts[0]), gap(top, fitPts[1])});
        worstTruth = std::max({worstTruth, gap(foot, truthPts[0]), gap(top, truthPts[1])});
    }
    std::printf("worst foot/top distance %.2f px from the fit's, %.2f px from the truth's\n", worst, worstTruth);

    // The render lays over the moving footage as it does over the steady one.
    const double iouSteady = renderSilhouetteIoU(steady), iouMoving = renderSilhouetteIoU(moving);
    std::printf("render alpha vs silhouette IoU: steady %.4f, moving %.4f\n", iouSteady, iouMoving);
    EXPECT_GT(iouMoving, iouSteady - 0.03);

    // Cd of the last frame (the camera has moved farthest): the funnel's voxels left of its spine
    // take the footage's left colour, those right of it the right colour.
    openvdb::initialize();
    const json colours = truth["colours"];
    const auto linear = [&](const char* k) {
        return openvdb::Vec3d(colours[k]["linear"][0].get<double>(), colours[k]["linear"][1].get<double>(),
                              colours[k]["linear"][2].get<double>());
    };
    const openvdb::Vec3d warm = linear("funnel_left"), cool = linear("funnel_right");
    const json& lastLevels = points["frames"].back()["levels"];
    const int last = points["frames"].back()["frame"].get<int>();
    openvdb::io::File file(tornado::framePath((moving / "cache").string(), "tornado", last, "vdb"));
    file.open();
    const auto density = openvdb::gridPtrCast<openvdb::FloatGrid>(file.readGrid("density"));
    const auto cd = openvdb::gridPtrCast<openvdb::Vec3SGrid>(file.readGrid("Cd"));
    file.close();
    ASSERT_TRUE(density && cd);
    const auto acc = cd->getConstAccessor();
    int right = 0, n = 0;
    for (auto it = density->cbeginValueOn(); it; ++it) {
        if (*it < 0.5f) continue;
        const openvdb::Vec3d wp = density->indexToWorld(it.getCoord());
        // The spine's X at this height (the levels' centres, linearly between them), and its radius.
        double spine = 0, radius = 0;
        for (size_t k = 0; k + 1 < lastLevels.size(); ++k) {
            const double ya = lastLevels[k]["centre"][1].get<double>(), yb = lastLevels[k + 1]["centre"][1].get<double>();
            if (wp.y() < ya || wp.y() > yb) continue;
            const double t = (wp.y() - ya) / std::max(yb - ya, 1e-9);
            spine = lastLevels[k]["centre"][0].get<double>() * (1 - t) + lastLevels[k + 1]["centre"][0].get<double>() * t;
            radius = lastLevels[k]["radius"].get<double>() * (1 - t) + lastLevels[k + 1]["radius"].get<double>() * t;
        }
        if (!(radius > 0) || std::abs(wp.x() - spine) < 0.3 * radius) continue;  // the split's own blur
        const openvdb::Vec3s c = acc.getValue(openvdb::Coord::round(cd->worldToIndex(wp)));
        const openvdb::Vec3d cc(c[0], c[1], c[2]);
        const bool nearerWarm = (cc - warm).lengthSqr() < (cc - cool).lengthSqr();
        right += nearerWarm == (wp.x() < spine);
        ++n;
    }
    ASSERT_GT(n, 100);
    std::printf("frame %d: %d of %d funnel voxels take their own side's colour (%.1f %%)\n", last, right, n,
                100.0 * right / n);
    EXPECT_GT(double(right) / n, 0.95);
}
