// 3D shape: sections from the fit, the Catmull-Rom loft, signed distance, bounds, mesh files and
// the animator export.
#include "tornado/shape/funnel_shape.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <cstdio>
#include <thread>

#include "synthetic_fit.h"
#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/shape/shape_export.h"

namespace fs = std::filesystem;

namespace tornado {
namespace {

constexpr double kPi = 3.14159265358979323846;

ShapeOptions imageOptions(const FitSequence& seq) {
    ShapeOptions o;
    o.imageWidth = seq.imageWidth;
    o.imageHeight = seq.imageHeight;
    return o;
}

fs::path tempDir(const std::string& name) {
    const fs::path d = fs::temp_directory_path() / ("tornadovdb_shape_" + name + "_" + std::to_string(getpid()));
    fs::remove_all(d);
    return d;
}

TEST(FunnelShape, SectionsMatchTheFitInMetres) {
    const FitSequence seq = testing::syntheticFit(5);
    const FunnelParams& p = seq.frames[2].params;
    const double mpp = 1.7;
    const FunnelShape s = FunnelShape::fromFit(p, imageOptions(seq), mpp, 3);
    ASSERT_EQ(int(s.sections().size()), p.segments() + 1);
    for (int k = 0; k <= p.segments(); ++k) {
        const CrossSection& c = s.sections()[k];
        EXPECT_NEAR(c.centre.x, (p.centreX(k) - seq.imageWidth / 2.0) * mpp, 1e-9) << "level " << k;
        EXPECT_NEAR(c.radius, 0.5 * p.width(k) * mpp, 1e-9) << "level " << k;
        EXPECT_NEAR(c.centre.y, k * p.height / p.segments() * mpp, 1e-9) << "level " << k;
        EXPECT_EQ(c.centre.z, 0) << "no depth variation requested";
    }
    EXPECT_EQ(s.bottomY(), 0);
    EXPECT_NEAR(s.topY(), p.height * mpp, 1e-9);
}

TEST(FunnelShape, SceneScaleFromTheFirstFrameIsKeptForTheSequence) {
    const FitSequence seq = testing::syntheticFit(10);
    ShapeOptions o = imageOptions(seq);
    o.funnelHeightMeters = 400;
    const double mpp = metersPerPixelFor(seq, o);
    EXPECT_NEAR(mpp, 400 / seq.frames[0].params.height, 1e-12);
    EXPECT_NEAR(shapeForFrame(seq, o, 1).topY(), 400, 1e-9);
    // Frame 8 is a different height in pixels, so it must not be 400 m tall: breathing persists.
    const double top8 = shapeForFrame(seq, o, 8).topY();
    EXPECT_NEAR(top8, seq.frames[7].params.height * mpp, 1e-9);
    EXPECT_GT(std::fabs(top8 - 400), 0.5);
    EXPECT_THROW(shapeForFrame(seq, o, 99), InputError);
}

TEST(FunnelShape, LoftPassesThroughTheSectionsAndIsSmooth) {
    const FitSequence seq = testing::syntheticFit(3);
    ShapeOptions o = imageOptions(seq);
    o.depthVariation = 0.5;
    const FunnelShape s = FunnelShape::fromFit(seq.frames[1].params, o, 2.0);
    const auto& secs = s.sections();
    for (size_t k = 0; k < secs.size(); ++k) {
        const Vec3 c = s.centreAt(secs[k].centre.y);
        EXPECT_NEAR(c.x, secs[k].centre.x, 1e-9);
        EXPECT_NEAR(c.z, secs[k].centre.z, 1e-9);
        EXPECT_NEAR(s.radiusAt(secs[k].centre.y), secs[k].radius, 1e-9);
    }
    // C1 across interior knots: one-sided finite differences agree.
    const double h = 1e-5;
    for (size_t k = 1; k + 1 < secs.size(); ++k) {
        const double y = secs[k].centre.y;
        const double below = (s.radiusAt(y) - s.radiusAt(y - h)) / h, above = (s.radiusAt(y + h) - s.radiusAt(y)) / h;
        EXPECT_NEAR(below, above, 1e-3) << "radius kink at level " << k;
        const double bx = (s.centreAt(y).x - s.centreAt(y - h).x) / h, ax = (s.centreAt(y + h).x - s.centreAt(y).x) / h;
        EXPECT_NEAR(bx, ax, 1e-3) << "spine kink at level " << k;
    }
    // Between two levels the loft is not just the chord (it is a cubic, not linear).
    const double mid = 0.5 * (secs[4].centre.y + secs[5].centre.y);
    EXPECT_GT(std::fabs(s.radiusAt(mid) - 0.5 * (secs[4].radius + secs[5].radius)), 1e-6);
}

TEST(FunnelShape, SignedDistanceIsZeroOnNegativeInsidePositiveOutside) {
    const FitSequence seq = testing::syntheticFit(3);
    ShapeOptions o = imageOptions(seq);
    o.depthVariation = 0.3;
    const FunnelShape s = FunnelShape::fromFit(seq.frames[0].params, o, 1.8);
    int checked = 0;
    for (int i = 1; i < 40; ++i) {
        const double y = s.bottomY() + (s.topY() - s.bottomY()) * i / 40.0;
        const Vec3 c = s.centreAt(y);
        const double r = s.radiusAt(y);
        for (int j = 0; j < 12; ++j) {
            const double a = 2 * kPi * j / 12, ca = std::cos(a), sa = std::sin(a);
            EXPECT_NEAR(s.signedDistance({c.x + r * ca, y, c.z + r * sa}), 0, 1e-6 * r);
            EXPECT_LT(s.signedDistance({c.x + 0.5 * r * ca, y, c.z + 0.5 * r * sa}), 0);
            EXPECT_GT(s.signedDistance({c.x + (1.5 * r + 1) * ca, y, c.z + (1.5 * r + 1) * sa}), 0);
            ++checked;
        }
    }
    EXPECT_EQ(checked, 39 * 12);
    const Vec3 axisTop = s.centreAt(s.topY());
    EXPECT_GT(s.signedDistance(axisTop + Vec3{0, 10, 0}), 9.9);
    EXPECT_NEAR(s.signedDistance(s.centreAt(0) - Vec3{0, 5, 0}), 5, 1e-9);
}

TEST(FunnelShape, SignedDistanceOfACylinderIsExact) {
    const FunnelShape s = FunnelShape::fromSections({{{0, 0, 0}, 10}, {{0, 50, 0}, 10}, {{0, 100, 0}, 10}});
    EXPECT_NEAR(s.signedDistance({25, 40, 0}), 15, 1e-12);
    EXPECT_NEAR(s.signedDistance({0, 40, 4}), -6, 1e-12);
    EXPECT_NEAR(s.signedDistance({13, 104, 0}), 5, 1e-12);  // corner: hypot(3, 4)
    EXPECT_THROW(FunnelShape::fromSections({{{0, 0, 0}, 1}, {{0, 0, 0}, 1}}), InputError);
    EXPECT_THROW(FunnelShape::fromSections({{{0, 0, 0}, 1}}), InputError);
}

TEST(FunnelShape, BoundsContainTheMeshAndAreTight) {
    const FitSequence seq = testing::syntheticFit(3);
    ShapeOptions o = imageOptions(seq);
    o.depthVariation = 0.4;
    const FunnelShape s = FunnelShape::fromFit(seq.frames[2].params, o, 1.5);
    const BBox3 b = s.bounds();
    const TriangleMesh m = loftMesh(s, 200, 256);
    BBox3 meshBox;
    for (const Vec3& v : m.vertices) {
        BBox3 padded = b;
        padded.pad(1e-9);
        EXPECT_TRUE(padded.contains(v)) << v.x << " " << v.y << " " << v.z;
        meshBox.expand(v);
    }
    // A fine mesh reaches the analytic bounds to within its sampling error.
    for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(meshBox.min[a], b.min[a], 0.05) << "axis " << a;
        EXPECT_NEAR(meshBox.max[a], b.max[a], 0.05) << "axis " << a;
    }
}

TEST(FunnelShape, DepthVariationIsDeterministicCentredAndOptional) {
    const FitSequence seq = testing::syntheticFit(12);
    ShapeOptions o = imageOptions(seq);
    o.depthVariation = 0.3;
    const FunnelShape a = FunnelShape::fromFit(seq.frames[9].params, o, 1.0);
    const FunnelShape b = FunnelShape::fromFit(seq.frames[9].params, o, 1.0);
    double meanZ = 0, maxZ = 0;
    for (size_t k = 0; k < a.sections().size(); ++k) {
        EXPECT_EQ(a.sections()[k].centre.z, b.sections()[k].centre.z);
        meanZ += a.sections()[k].centre.z / double(a.sections().size());
        maxZ = std::max(maxZ, std::fabs(a.sections()[k].centre.z));
    }
    EXPECT_NEAR(meanZ, 0, 1e-9);
    EXPECT_GT(maxZ, 0.5) << "the swaying spine must bend in depth";
    // Z is not a scaled copy of the X sway (that would just be a rotated plane).
    const auto& secs = a.sections();
    bool planar = true;
    const double ratio = secs.back().centre.z / (secs.back().centre.x - secs.front().centre.x + 1e-12);
    for (size_t k = 1; k < secs.size(); ++k)
        planar &= std::fabs(secs[k].centre.z - ratio * (secs[k].centre.x - secs[0].centre.x)) < 1e-6;
    EXPECT_FALSE(planar);
}

TEST(FunnelShape, MeshIsClosedAndFacesOutwards) {
    const FunnelShape s = FunnelShape::fromSections({{{0, 0, 0}, 10}, {{0, 100, 0}, 10}});
    const TriangleMesh m = loftMesh(s, 8, 64);
    EXPECT_EQ(m.vertices.size(), size_t(8 * 64 + 2));
    EXPECT_EQ(m.triangles.size(), size_t(2 * 8 * 64));
    double volume = 0;  // divergence theorem: positive only when every face points outwards
    for (const auto& t : m.triangles)
        volume += dot(m.vertices[t[0]], cross(m.vertices[t[1]], m.vertices[t[2]])) / 6;
    const double polygonArea = 0.5 * 64 * 100 * std::sin(2 * kPi / 64);
    EXPECT_NEAR(volume, polygonArea * 100, 1e-6 * volume);
    EXPECT_THROW(loftMesh(s, 1, 64), InputError);
}

TEST(MeshIo, ObjAndPlyAreWrittenAtomicallyAndParseBack) {
    const fs::path dir = tempDir("mesh");
    fs::create_directories(dir);
    const FunnelShape s = FunnelShape::fromSections({{{1, 0, 2}, 10}, {{3, 50, 1}, 20}, {{0, 100, 0}, 40}});
    const TriangleMesh m = loftMesh(s, 10, 16);
    for (const std::string ext : {"obj", "ply"}) {
        const std::string path = (dir / ("funnel." + ext)).string();
        writeMesh(path, m, "test provenance");
        const TriangleMesh back = readMesh(path);
        EXPECT_EQ(back.vertices.size(), m.vertices.size()) << ext;
        EXPECT_EQ(back.triangles.size(), m.triangles.size()) << ext;
        EXPECT_NEAR(back.vertices[5].x, m.vertices[5].x, 1e-6) << ext;
        EXPECT_EQ(back.triangles.back(), m.triangles.back()) << ext;
        EXPECT_NE(readTextFile(path).find("test provenance"), std::string::npos) << ext;
    }
    for (const auto& e : fs::directory_iterator(dir))
        EXPECT_NE(e.path().filename().string()[0], '.') << "temporary left behind: " << e.path();
    EXPECT_THROW(writeMesh((dir / "funnel.stl").string(), m), OutputError);
    EXPECT_THROW(writeMesh("/proc/no/such/dir/funnel.obj", m), OutputError);
    writeTextFileAtomic((dir / "bad.obj").string(), "v 1 2 3\nf 1 2 3\n");
    EXPECT_THROW(readMesh((dir / "bad.obj").string()), InputError);
    fs::remove_all(dir);
}

TEST(ShapeExport, WritesAMeshPerFrameAndControlPointsForAllFrames) {
    const fs::path dir = tempDir("export");
    FitSequence seq = testing::syntheticFit(6);
    seq.frames[3].noFunnel = seq.frames[3].held = true;
    ShapeOptions o;
    o.depthVariation = 0.3;
    ShapeExportOptions e;
    e.format = "ply";
    e.rings = 12;
    e.segments = 10;
    const ShapeExportResult r = writeShapeExports(dir.string(), seq, o, {}, e);
    ASSERT_EQ(r.meshes.size(), size_t(6));
    EXPECT_EQ(fs::path(r.meshes[0]).filename(), "funnel.0001.ply");
    EXPECT_EQ(readMesh(r.meshes[5]).vertices.size(), size_t(12 * 10 + 2));
    const nlohmann::json cp = nlohmann::json::parse(readTextFile(r.controlPoints));
    EXPECT_EQ(cp["format"], "tornadovdb-control-points");
    ASSERT_EQ(cp["frames"].size(), size_t(6));
    const FunnelShape s5 = shapeForFrame(seq, o, 5);
    for (size_t i = 0; i < 6; ++i) {
        EXPECT_EQ(cp["frames"][i]["frame"], int(i) + 1);
        EXPECT_EQ(cp["frames"][i]["levels"].size(), size_t(seq.segments + 1));
    }
    EXPECT_NEAR(cp["frames"][4]["levels"][7]["radius"].get<double>(), s5.sections()[7].radius, 1e-9);
    EXPECT_NEAR(cp["frames"][4]["levels"][7]["centre"][2].get<double>(), s5.sections()[7].centre.z, 1e-9);
    EXPECT_EQ(cp["frames"][3]["no_funnel"], true);
    EXPECT_NEAR(cp["frames"][0]["levels"][seq.segments]["centre"][1].get<double>(), 400, 1e-9);

    // A frame subset with a transform; a missing frame fails before anything is written.
    const fs::path dir2 = tempDir("export2");
    e.format = "obj";
    e.transform = [](const FunnelShape& s, int) {
        std::vector<CrossSection> c = s.sections();
        for (CrossSection& x : c) x.centre.x += 1000;
        return FunnelShape::fromSections(c);
    };
    const ShapeExportResult r2 = writeShapeExports(dir2.string(), seq, o, {2, 4}, e);
    ASSERT_EQ(r2.meshes.size(), size_t(2));
    EXPECT_EQ(fs::path(r2.meshes[1]).filename(), "funnel.0004.obj");
    EXPECT_GT(readMesh(r2.meshes[0]).vertices[0].x, 500);
    EXPECT_THROW(writeShapeExports(tempDir("export3").string(), seq, o, {2, 40}, e), InputError);
    EXPECT_FALSE(fs::exists(tempDir("export3")));
    fs::remove_all(dir);
    fs::remove_all(dir2);
}

TEST(ShapeExport, ControlPointsHoldEveryMeshOnDiskAfterChunksAndConcurrentWriters) {
    const FitSequence seq = testing::syntheticFit(12);
    ShapeOptions o;
    o.depthVariation = 0.3;
    ShapeExportOptions e;
    e.rings = 8;
    e.segments = 6;
    const auto framesOf = [](const fs::path& dir) {
        const nlohmann::json cp = nlohmann::json::parse(readTextFile((dir / "control_points.json").string()));
        std::vector<int> frames;
        for (const auto& f : cp["frames"]) frames.push_back(f["frame"].get<int>());
        return frames;
    };
    const fs::path whole = tempDir("cp_whole");
    writeShapeExports(whole.string(), seq, o, {1, 2, 3, 4, 5, 6}, e);

    // Two chunks one after the other (a resumed run, a farm's --frames chunks): the file of the
    // second holds both, byte for byte the file of one call over all six frames.
    const fs::path chunks = tempDir("cp_chunks");
    writeShapeExports(chunks.string(), seq, o, {1, 2, 3}, e);
    const ShapeExportResult r = writeShapeExports(chunks.string(), seq, o, {4, 5, 6}, e);
    EXPECT_EQ(r.meshes.size(), size_t(3));
    EXPECT_EQ(framesOf(chunks), (std::vector<int>{1, 2, 3, 4, 5, 6}));
    EXPECT_TRUE(readTextFile(r.controlPoints) == readTextFile((whole / "control_points.json").string()))
        << "differs from the file of one call over frames 1-6";
    // A mesh removed from the folder leaves the file with the next write.
    fs::remove(chunks / "funnel.0002.obj");
    writeShapeExports(chunks.string(), seq, o, {6}, e);
    EXPECT_EQ(framesOf(chunks), (std::vector<int>{1, 3, 4, 5, 6}));

    // Writers running at once on one folder (farm tasks finishing together) lose no frame.
    const fs::path all = tempDir("cp_all"), concurrent = tempDir("cp_concurrent");
    writeShapeExports(all.string(), seq, o, {}, e);
    std::atomic<int> ready{0}, failed{0};
    std::vector<std::thread> writers;
    for (int f = 1; f <= 12; ++f)
        writers.emplace_back([&, f] {
            ++ready;
            while (ready < 12) std::this_thread::yield();
            try {
                writeShapeExports(concurrent.string(), seq, o, {f}, e);
            } catch (const std::exception&) {
                ++failed;
            }
        });
    for (std::thread& t : writers) t.join();
    EXPECT_EQ(failed, 0);
    EXPECT_EQ(framesOf(concurrent).size(), size_t(12));
    EXPECT_TRUE(readTextFile((concurrent / "control_points.json").string()) ==
                readTextFile((all / "control_points.json").string()))
        << "differs from the file of one call over all frames";
    for (const auto& entry : fs::directory_iterator(concurrent))
        EXPECT_NE(entry.path().filename().string()[0], '.') << "temporary left behind: " << entry.path();
    // Only meshes and control points: the writers' lock file is gone too.
    for (const fs::path& d : {whole, chunks, all, concurrent})
        for (const auto& entry : fs::directory_iterator(d)) {
            const std::string name = entry.path().filename().string();
            EXPECT_TRUE(name == "control_points.json" || name.rfind("funnel.", 0) == 0) << "left behind: " << entry.path();
        }
    for (const fs::path& d : {whole, chunks, all, concurrent}) fs::remove_all(d);
}

double triangleArea(const TriangleMesh& m, const std::array<int, 3>& t) {
    return 0.5 * length(cross(m.vertices[size_t(t[1])] - m.vertices[size_t(t[0])],
                              m.vertices[size_t(t[2])] - m.vertices[size_t(t[0])]));
}

// The default scene's fit (tests/data/default_fit.json) has a level whose edges cross (frame 19,
// bottom: left 10.096 px > right 10.089 px): its control point had radius 0 and its mesh 96
// zero-area faces (the bottom cap and the first band, 2 x 48 segments).
TEST(ShapeExport, NoZeroAreaFaceInAnyFrameOfTheDefaultScenesFit) {
    const FitSequence seq = readFitJson(std::string(TORNADO_TEST_DATA_DIR) + "/default_fit.json");
    ASSERT_LT(seq.frames[18].params.minimumWidth(), 0) << "the test data lost its crossing level";
    const fs::path dir = tempDir("degenerate");
    ShapeOptions o;
    o.depthVariation = 0.3;
    const ShapeExportResult r = writeShapeExports(dir.string(), seq, o, {}, ShapeExportOptions{});
    ASSERT_EQ(r.meshes.size(), seq.frames.size());
    double smallest = HUGE_VAL;
    for (size_t i = 0; i < r.meshes.size(); ++i) {
        const TriangleMesh m = readMesh(r.meshes[i]);  // as written: micrometre coordinates
        int degenerate = 0;
        for (const auto& t : m.triangles) {
            const double a = triangleArea(m, t);
            smallest = std::min(smallest, a);
            degenerate += a < 1e-6;  // square millimetres
        }
        EXPECT_EQ(degenerate, 0) << r.meshes[i];
    }
    std::printf("smallest face over %zu meshes: %.4g m^2\n", r.meshes.size(), smallest);
    const nlohmann::json cp = nlohmann::json::parse(readTextFile(r.controlPoints));
    for (const auto& f : cp["frames"])
        for (const auto& level : f["levels"]) EXPECT_GT(level["radius"].get<double>(), 0) << "frame " << f["frame"];
    fs::remove_all(dir);
}

TEST(FunnelShape, RingsKeepARadiusWhereTheLoftDipsToZero) {
    // Catmull-Rom between a wide and a zero-radius section dips below 0 (radiusAt clamps it):
    // the rings there still have a radius, so no face of the mesh is degenerate.
    const FunnelShape s = FunnelShape::fromSections({{{0, 0, 0}, 0}, {{0, 10, 0}, 0}, {{0, 100, 0}, 50}});
    const TriangleMesh m = loftMesh(s, 64, 48);
    for (const auto& t : m.triangles) ASSERT_GT(triangleArea(m, t), 1e-9);
    const FunnelShape zero = FunnelShape::fromSections({{{0, 0, 0}, 0}, {{0, 100, 0}, 0}});
    for (const auto& t : loftMesh(zero, 4, 8).triangles) ASSERT_GT(triangleArea(loftMesh(zero, 4, 8), t), 0);
}

}  // namespace
}  // namespace tornado
