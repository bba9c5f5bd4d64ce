// `tornadovdb export`: the shot's camera for Nuke, Houdini and any tool. A handheld synthetic
// clip (a virtual camera that pans, zooms and rolls) is run through the matched view; the
// exported .chan (with its lens file) and shot.json, read here by projections written from the
// tools' own conventions, must put the funnel's foot where our render's camera (the EXR's
// worldToNDC) puts it, on every frame.
#include <gtest/gtest.h>
#include <unistd.h>

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "../common/run_tool.h"
#include "tornado/core/atomic_file.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr double kPi = 3.14159265358979323846;

struct Px {
    double x = 0, y = 0;
};

double gap(const Px& a, const Px& b) { return std::hypot(a.x - b.x, a.y - b.y); }

using M3 = std::array<std::array<double, 3>, 3>;

M3 mul(const M3& a, const M3& b) {
    M3 r{};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            for (int k = 0; k < 3; ++k) r[i][j] += a[i][k] * b[k][j];
    return r;
}

/// Nuke's camera rotation for rot_order ZXY (degrees): R = Ry Rx Rz, column vectors.
M3 nukeRotation(double rx, double ry, double rz) {
    const double a = rx * kPi / 180, b = ry * kPi / 180, c = rz * kPi / 180;
    const M3 Rx{{{1, 0, 0}, {0, std::cos(a), -std::sin(a)}, {0, std::sin(a), std::cos(a)}}};
    const M3 Ry{{{std::cos(b), 0, std::sin(b)}, {0, 1, 0}, {-std::sin(b), 0, std::cos(b)}}};
    const M3 Rz{{{std::cos(c), -std::sin(c), 0}, {std::sin(c), std::cos(c), 0}, {0, 0, 1}}};
    return mul(Ry, mul(Rx, Rz));
}

/// A world point in a camera at `t` turned by `r` (camera to world): the camera's own axes.
std::array<double, 3> inCamera(const M3& r, const double (&t)[3], const double (&p)[3]) {
    std::array<double, 3> c{};
    for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 3; ++i) c[j] += r[i][j] * (p[i] - t[i]);
    return c;
}

/// The handheld scene, written for the suite and run on first use (each test is its own process
/// under ctest; the tests that need no run do not pay for one); removed at the end unless a test
/// failed.
class Export : public ::testing::Test {
protected:
    static inline fs::path dir, scene, out;
    static void SetUpTestSuite() {
        dir = fs::temp_directory_path() / ("tornadovdb_export_" + std::to_string(getpid()));
        fs::remove_all(dir);
        fs::create_directories(dir);
        scene = dir / "scene.json";
        out = dir / "out";
        std::ofstream(scene) << R"({"version": 1, "name": "handheld",
            "footage": {"synthetic": {"width": 240, "height": 180, "frames": 12, "seed": 5,
                        "camera_pan_x": 2.0, "camera_pan_y": -0.5, "camera_zoom": 0.006, "camera_roll_degrees": 0.15}},
            "cache": {"voxel_size_m": 3, "mesh": true},
            "deck": {"voxel_size_m": 40},
            "camera": {"match_footage": true},
            "shape": {"perspective_outline": false},
            "render": {"samples": 1, "debris": {"count": 0}},
            "preview": {"enabled": false}, "compare": {"enabled": false}})";
    }
    /// The scene's fit, cache and render.
    static void ran() {
        static bool done = false;
        if (done) return;
        const tornado::test::ToolRun r =
            tornado::test::runTool("--quiet run " + scene.string() + " --out " + out.string());
        ASSERT_EQ(r.code, 0) << r.both;
        done = true;
    }
    static void TearDownTestSuite() {
        if (!::testing::UnitTest::GetInstance()->failed_test_count()) fs::remove_all(dir);
    }
    static std::string exportArgs(const std::string& flags) {
        return "export " + scene.string() + " --set output=" + out.string() + " " + flags;
    }
    /// Frame f's foot (the funnel's lowest level centre, world metres) and where the render's
    /// camera (its EXR's worldToNDC, row vectors) puts it.
    static void footOf(int f, const json& points, double (&p)[3], Px& rendered, int& w, int& h) {
        for (const json& cp : points.at("frames"))
            if (cp.at("frame").get<int>() == f)
                for (int i = 0; i < 3; ++i) p[i] = cp["levels"][0]["centre"][i].get<double>();
        std::unique_ptr<OIIO::ImageInput> in =
            OIIO::ImageInput::open(tornado::framePath((out / "render").string(), "tornado", f, "exr"));
        ASSERT_TRUE(in) << f;
        float m[16];
        ASSERT_TRUE(in->spec().getattribute("worldToNDC", OIIO::TypeMatrix44, m)) << f;
        w = in->spec().width;
        h = in->spec().height;
        double v[4] = {0, 0, 0, 0};
        for (int j = 0; j < 4; ++j) v[j] = p[0] * m[j] + p[1] * m[4 + j] + p[2] * m[8 + j] + m[12 + j];
        rendered = {v[0] / v[3] * w, v[1] / v[3] * h};
    }
};

std::vector<std::vector<double>> numberRows(const fs::path& file) {
    std::vector<std::vector<double>> rows;
    std::ifstream in(file);
    std::string line;
    while (std::getline(in, line)) {
        if (line.empty() || line[0] == '#') continue;
        std::istringstream ss(line);
        std::vector<double> row;
        double v;
        while (ss >> v) row.push_back(v);
        rows.push_back(row);
    }
    return rows;
}

}  // namespace

TEST_F(Export, TheChanAndTheJsonOfAHandheldClipPutTheFootWhereTheRenderDoes) {
    ASSERT_NO_FATAL_FAILURE(ran());
    const fs::path dest = dir / "export";
    const tornado::test::ToolRun r = tornado::test::runTool(exportArgs("--chan --json --out " + dest.string()));
    ASSERT_EQ(r.code, 0) << r.both;
    const json points = json::parse(std::ifstream(out / "cache" / "control_points.json"));
    const auto chan = numberRows(dest / "camera.chan");
    const auto lens = numberRows(dest / "camera.lens.txt");
    const json shot = json::parse(std::ifstream(dest / "shot.json"));
    ASSERT_EQ(chan.size(), 12u);
    ASSERT_EQ(lens.size(), 12u);
    EXPECT_EQ(shot["frame_range"], json::array({1, 12}));
    EXPECT_EQ(shot["units"], "metres");
    EXPECT_EQ(shot["up_axis"], "y");
    EXPECT_TRUE(shot["handheld"].get<bool>());
    for (const char* grid : {"density", "vel", "Cd"})  // read from the cache's files
        EXPECT_NE(std::find(shot["volumes"][0]["grids"].begin(), shot["volumes"][0]["grids"].end(), grid),
                  shot["volumes"][0]["grids"].end())
            << grid;
    ASSERT_EQ(shot["volumes"].size(), 3u) << "the funnel and each volume layer";
    EXPECT_EQ(shot["volumes"][1]["name"], "deck");
    EXPECT_EQ(shot["volumes"][2]["name"], "dust");
    double worstChan = 0, worstJson = 0, moved = 0;
    Px first;
    for (size_t k = 0; k < chan.size(); ++k) {
        const int f = int(chan[k][0]);
        ASSERT_EQ(chan[k].size(), 8u) << "frame tx ty tz rx ry rz vfov";
        ASSERT_EQ(lens[k].size(), 6u) << "frame focal haperture vaperture win_translate_x win_translate_y";
        ASSERT_EQ(int(lens[k][0]), f);
        double p[3];
        Px rendered;
        int w = 0, h = 0;
        footOf(f, points, p, rendered, w, h);
        ASSERT_EQ(shot["resolution"], json::array({w, h}));
        if (k == 0) first = rendered;
        moved = std::max(moved, gap(rendered, first));
        // Nuke: camera looks down -Z; screen x spans [-1, 1] over the aperture's width, y in the
        // same units, the window translate added.
        const double t[3] = {chan[k][1], chan[k][2], chan[k][3]};
        const auto c = inCamera(nukeRotation(chan[k][4], chan[k][5], chan[k][6]), t, p);
        const double focal = lens[k][1], hap = lens[k][2], vap = lens[k][3];
        EXPECT_NEAR(chan[k][7], 2 * std::atan(0.5 * vap / focal) * 180 / kPi, 1e-5) << "vfov, frame " << f;
        EXPECT_NEAR(vap / hap, double(h) / w, 1e-6);
        const double xs = 2 * focal / hap * c[0] / -c[2] + lens[k][4], ys = 2 * focal / hap * c[1] / -c[2] + lens[k][5];
        const Px nuke{0.5 * w * (1 + xs), 0.5 * h - 0.5 * w * ys};
        // Any tool from shot.json: camera_to_world, focal length and principal point in pixels.
        const json& cam = shot["cameras"][k];
        ASSERT_EQ(cam["frame"].get<int>(), f);
        M3 rj;
        double tj[3];
        for (int i = 0; i < 3; ++i) {
            for (int j = 0; j < 3; ++j) rj[i][j] = cam["camera_to_world"][i][j].get<double>();
            tj[i] = cam["camera_to_world"][i][3].get<double>();
        }
        const auto cj = inCamera(rj, tj, p);
        const double fpx = cam["focal_px"].get<double>();
        const Px fromJson{cam["principal_point_px"][0].get<double>() + fpx * cj[0] / -cj[2],
                          cam["principal_point_px"][1].get<double>() - fpx * cj[1] / -cj[2]};
        EXPECT_NEAR(cam["focal_mm"].get<double>(), focal, 1e-6);
        // The lens shift (Blender's shift_x / shift_y, in image widths) moves the frustum: the
        // principal point the other way.
        EXPECT_NEAR(cam["principal_point_px"][0].get<double>(), 0.5 * w - cam["shift"][0].get<double>() * w, 1e-6);
        EXPECT_NEAR(cam["principal_point_px"][1].get<double>(), 0.5 * h + cam["shift"][1].get<double>() * w, 1e-6);
        std::printf("frame %2d: render (%.2f, %.2f), chan %.3f px off, json %.3f px off\n", f, rendered.x, rendered.y,
                    gap(nuke, rendered), gap(fromJson, rendered));
        EXPECT_LT(gap(nuke, rendered), 1.0) << "frame " << f;
        EXPECT_LT(gap(fromJson, rendered), 1.0) << "frame " << f;
        worstChan = std::max(worstChan, gap(nuke, rendered));
        worstJson = std::max(worstJson, gap(fromJson, rendered));
    }
    std::printf("worst: chan %.3f px, json %.3f px; the camera moved the foot up to %.1f px\n", worstChan, worstJson,
                moved);
    EXPECT_GT(moved, 10.0) << "the clip's camera should move the foot across the frame";
}

TEST_F(Export, AMissingCacheFrameIsNamedAndNothingIsWritten) {
    ASSERT_NO_FATAL_FAILURE(ran());
    const fs::path vdb = out / "cache" / "tornado.0007.vdb", kept = dir / "kept.vdb";
    fs::rename(vdb, kept);
    const fs::path dest = dir / "export_missing";
    const tornado::test::ToolRun r = tornado::test::runTool(exportArgs("--chan --json --out " + dest.string()));
    fs::rename(kept, vdb);
    EXPECT_EQ(r.code, 3) << r.both;
    EXPECT_NE(r.err.find(vdb.string() + " does not exist"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("frame 7"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dest / "camera.chan"));
    EXPECT_FALSE(fs::exists(dest / "shot.json"));
}

TEST_F(Export, ASceneWithoutAFootageCameraSaysSoAndWritesAPlainCamera) {
    ASSERT_NO_FATAL_FAILURE(ran());
    const fs::path dest = dir / "export_plain";
    const tornado::test::ToolRun r =
        tornado::test::runTool(exportArgs("--set camera.match_footage=false --chan --json --out " + dest.string()));
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_NE(r.err.find("warning: export"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("no footage camera"), std::string::npos) << r.err;
    const auto chan = numberRows(dest / "camera.chan");
    ASSERT_EQ(chan.size(), 12u);
    for (const auto& row : chan)
        for (size_t i = 1; i < row.size(); ++i) EXPECT_DOUBLE_EQ(row[i], chan[0][i]) << "a fixed camera";
    const json shot = json::parse(std::ifstream(dest / "shot.json"));
    EXPECT_FALSE(shot["footage_camera"].get<bool>());
    EXPECT_FALSE(shot["handheld"].get<bool>());
}

TEST_F(Export, NothingAskedForIsAUsageError) {
    const tornado::test::ToolRun r = tornado::test::runTool(exportArgs(""));
    EXPECT_EQ(r.code, 2) << r.both;
    EXPECT_NE(r.err.find("--blender, --chan and/or --json"), std::string::npos) << r.err;
}

TEST_F(Export, ABlenderThatFailsLeavesNoBlendAndExits4) {
    ASSERT_NO_FATAL_FAILURE(ran());
    const fs::path dest = dir / "export_blender_fails";
    setenv("TORNADO_BLENDER", "false", 1);  // a Blender that exits 1 at once
    const tornado::test::ToolRun r = tornado::test::runTool(exportArgs("--blender --out " + dest.string()));
    unsetenv("TORNADO_BLENDER");
    EXPECT_EQ(r.code, 4) << r.both;
    EXPECT_NE(r.err.find(dest.string() + "/shot.blend: blender failed"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dest / "shot.blend"));
    EXPECT_TRUE(fs::exists(dest / "shot_blender.py")) << "the script is whole, and says how the scene is built";
    for (const auto& e : fs::directory_iterator(dest)) EXPECT_NE(e.path().filename().string()[0], '.') << e.path();
}

TEST_F(Export, ASceneThatHasNotRunNamesItsFitJson) {
    const fs::path empty = dir / "never_ran";
    fs::create_directories(empty);
    const tornado::test::ToolRun r = tornado::test::runTool("export " + scene.string() + " --set output=" +
                                                            empty.string() + " --json --out " + (dir / "x").string());
    EXPECT_EQ(r.code, 3) << r.both;
    EXPECT_NE(r.err.find((empty / "fit" / "fit.json").string() + " does not exist"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir / "x" / "shot.json"));
}

TEST_F(Export, AZUpCacheGetsItsCameraInItsFilesAxes) {
    ASSERT_NO_FATAL_FAILURE(ran());
    const fs::path outZ = dir / "out_z", destY = dir / "export_y", destZ = dir / "export_z";
    tornado::test::ToolRun r = tornado::test::runTool("--quiet run " + scene.string() + " --out " + outZ.string() +
                                                      " --set cache.up=z --only cache");
    ASSERT_EQ(r.code, 0) << r.both;
    r = tornado::test::runTool(exportArgs("--json --out " + destY.string()));
    ASSERT_EQ(r.code, 0) << r.both;
    r = tornado::test::runTool("export " + scene.string() + " --set output=" + outZ.string() + " --json --out " +
                               destZ.string());
    ASSERT_EQ(r.code, 0) << r.both;
    const json y = json::parse(std::ifstream(destY / "shot.json")), z = json::parse(std::ifstream(destZ / "shot.json"));
    EXPECT_EQ(y["up_axis"], "y");
    EXPECT_EQ(z["up_axis"], "z") << "from the files' up_axis";
    ASSERT_EQ(y["cameras"].size(), z["cameras"].size());
    // The Z-up files hold (x, y, z) at (x, -z, y): the camera is turned the same way.
    for (size_t k = 0; k < y["cameras"].size(); ++k) {
        const json &cy = y["cameras"][k]["camera_to_world"], &cz = z["cameras"][k]["camera_to_world"];
        for (int c = 0; c < 4; ++c) {
            EXPECT_NEAR(cz[0][c].get<double>(), cy[0][c].get<double>(), 1e-9);
            EXPECT_NEAR(cz[1][c].get<double>(), -cy[2][c].get<double>(), 1e-9);
            EXPECT_NEAR(cz[2][c].get<double>(), cy[1][c].get<double>(), 1e-9);
        }
        EXPECT_EQ(z["cameras"][k]["focal_mm"], y["cameras"][k]["focal_mm"]);
        EXPECT_EQ(z["cameras"][k]["shift"], y["cameras"][k]["shift"]);
    }
}
