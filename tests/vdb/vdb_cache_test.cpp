// Tests of the VDB cache: files readable by OpenVDB with the conventions renderers expect,
// bounds, sparsity, swirl direction, the wind formula, determinism and bad inputs.
#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <unistd.h>

#include <openvdb/openvdb.h>
#include <openvdb/tools/Interpolation.h>
#include <nanovdb/util/IO.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>

#include <nlohmann/json.hpp>

#include "../common/run_tool.h"
#include "synthetic_fit.h"
#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/fields/colour_field.h"
#include "tornado/fields/dust_cloud.h"
#include "tornado/fields/funnel_density.h"
#include "tornado/fields/noise.h"
#include "tornado/fields/wind_model.h"
#include "tornado/vdb/vdb_cache.h"

namespace fs = std::filesystem;
using namespace tornado;

namespace {

constexpr double kPi = 3.14159265358979323846;

using test::contains;
using RunResult = test::ToolRun;

RunResult run(const std::string& args) { return test::runTool(args); }

class VdbCache : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        openvdb::initialize();
        dir_ = fs::temp_directory_path() / ("tornadovdb_vdb_" + std::to_string(getpid()));
        fs::remove_all(dir_);
        fs::create_directories(dir_);
        writeFitJson((dir_ / "fit.json").string(), test::syntheticSequence(6));
    }
    static void TearDownTestSuite() { fs::remove_all(dir_); }

    /// A strongly displaced wall and a dense sheath: the noise decides most of the voxels on a
    /// ring at the funnel's radius.
    static std::vector<DensityLayer> texturedLayers() {
        std::vector<DensityLayer> l = DensityParams::defaultLayers();
        l[0].displacementRadii = 0.12;
        l[1].offsetRadii = 0.15, l[1].displacementRadii = 0.2, l[1].density = 0.35;
        return l;
    }
    /// A funnel of the estimate tests: its height and voxel (m), textured layers, the deck.
    struct EstimateCase {
        double height, voxel;
        bool textured, deck;
    };
    static CacheOptions withCase(CacheOptions o, const EstimateCase& c) {
        o.shape.funnelHeightMeters = c.height;
        o.voxelSizeMeters = c.voxel;
        if (c.textured) o.density.layers = texturedLayers();
        deckParams(o.layers).enabled = c.deck;
        return o;
    }
    /// Small, fast options: 100 m funnel, 1 m voxels.
    static CacheOptions options(const std::string& out) {
        CacheOptions o;
        o.fitPath = (dir_ / "fit.json").string();
        o.outDir = (dir_ / out).string();
        o.shape.funnelHeightMeters = 100;
        o.voxelSizeMeters = 1;
        deckParams(o.layers).enabled = false;  // the funnel's tests; the layers' enable theirs
        dustCloudParams(o.layers).enabled = false;
        return o;
    }
    static FrameContext context(const CacheOptions& o, int frame) {
        const FitSequence seq = readFitJson(o.fitPath);
        return makeFrameContext(o, seq, seq.frames.at(size_t(frame - 1)));
    }
    static openvdb::GridPtrVecPtr readGrids(const std::string& path, openvdb::MetaMap::Ptr* meta = nullptr) {
        openvdb::io::File f(path);
        f.open();
        auto grids = f.getGrids();
        if (meta) *meta = f.getMetadata();
        f.close();
        return grids;
    }
    static fs::path dir_;
};
fs::path VdbCache::dir_;

template <class GridT>
typename GridT::Ptr gridNamed(const openvdb::GridPtrVecPtr& grids, const std::string& name) {
    for (const auto& g : *grids)
        if (g->getName() == name) return openvdb::gridPtrCast<GridT>(g);
    return nullptr;
}

/// Density sampled on a ring (angle theta = atan2(-z, x): counter-clockwise seen from +Y).
std::vector<double> ringProfile(const openvdb::FloatGrid& g, const Vec3& c, double r, double y, int n) {
    std::vector<double> prof(static_cast<size_t>(n));
    openvdb::tools::GridSampler<openvdb::FloatGrid, openvdb::tools::BoxSampler> s(g);
    for (int i = 0; i < n; ++i) {
        const double th = 2 * kPi * i / n;
        prof[size_t(i)] = s.wsSample(openvdb::Vec3d(c.x + r * std::cos(th), y, c.z - r * std::sin(th)));
    }
    return prof;
}

/// Angle (rad) by which b is a to the counter-clockwise side: argmax of the circular correlation.
double bestShift(const std::vector<double>& a, const std::vector<double>& b, int maxLag) {
    const int n = int(a.size());
    double best = -1e300;
    int arg = 0;
    for (int k = -maxLag; k <= maxLag; ++k) {
        double s = 0;
        for (int i = 0; i < n; ++i) s += a[size_t(i)] * b[size_t(((i + k) % n + n) % n)];
        if (s > best) { best = s; arg = k; }
    }
    return 2 * kPi * arg / n;
}

}  // namespace

TEST_F(VdbCache, GridsNamesClassesTypesAndMetadata) {
    CacheOptions o = options("basic");
    o.frames = "1-2";
    o.nanovdb = true;
    o.mesh = true;
    const auto stats = writeCache(o);
    ASSERT_EQ(stats.size(), 2u);
    const std::string path = (fs::path(o.outDir) / "tornado.0001.vdb").string();
    EXPECT_EQ(stats[0].path, path);
    openvdb::MetaMap::Ptr meta;
    const auto grids = readGrids(path, &meta);
    ASSERT_EQ(grids->size(), 2u);
    auto density = gridNamed<openvdb::FloatGrid>(grids, "density");
    auto vel = gridNamed<openvdb::Vec3SGrid>(grids, "vel");
    ASSERT_TRUE(density);
    ASSERT_TRUE(vel);
    EXPECT_EQ(density->getGridClass(), openvdb::GRID_FOG_VOLUME);
    EXPECT_EQ(vel->getGridClass(), openvdb::GRID_UNKNOWN);
    EXPECT_EQ(vel->getVectorType(), openvdb::VEC_CONTRAVARIANT_RELATIVE);
    EXPECT_TRUE(density->saveFloatAsHalf());
    EXPECT_EQ(density->background(), 0.f);
    EXPECT_GT(density->activeVoxelCount(), 10000u);
    EXPECT_GT(vel->activeVoxelCount(), 1000u);
    EXPECT_TRUE(density->hasUniformVoxels());
    EXPECT_NEAR(density->voxelSize()[0], 1.0, 1e-12);
    EXPECT_NEAR(vel->voxelSize()[0], 2.0, 1e-12);
    EXPECT_EQ(meta->metaValue<std::string>("creator"), std::string("tornadovdb ") + TORNADO_VERSION);
    EXPECT_EQ(meta->metaValue<int32_t>("frame"), 1);
    EXPECT_EQ(meta->metaValue<double>("fps"), 24.0);
    EXPECT_EQ(meta->metaValue<std::string>("units"), "meters");
    EXPECT_EQ(meta->metaValue<std::string>("velocity_units"), "m/s");
    EXPECT_EQ(meta->metaValue<std::string>("up_axis"), "y");
    EXPECT_EQ(meta->metaValue<int64_t>("seed"), 1);
    EXPECT_EQ(meta->metaValue<std::string>("source_clip"), "synthetic.mp4");
    EXPECT_EQ(meta->metaValue<double>("fit_height"), 200.0);
    EXPECT_GT(meta->metaValue<double>("density_scale_hint"), 0.0);
    EXPECT_TRUE(contains(meta->metaValue<std::string>("fit_params"), "\"left\""));
    // Extras and no temporaries left behind.
    EXPECT_TRUE(fs::exists(fs::path(o.outDir) / "tornado.0002.vdb"));
    auto nano = nanovdb::io::readGrids((fs::path(o.outDir) / "tornado.0001.nvdb").string());
    ASSERT_EQ(nano.size(), 2u);
    EXPECT_STREQ(nano[0].gridMetaData()->shortGridName(), "density");
    EXPECT_TRUE(fs::exists(fs::path(o.outDir) / "funnel.0001.obj"));
    for (const auto& e : fs::directory_iterator(o.outDir))
        EXPECT_NE(e.path().filename().string()[0], '.') << e.path();
}

/// Bakes and writes one frame into `out`, returns the path.
std::string bakeToFile(const CacheOptions& o, const FrameContext& ctx) {
    fs::create_directories(o.outDir);
    return writeFrameFiles(o, ctx, bakeFrame(o, ctx)).path;
}

TEST_F(VdbCache, BoundsMatchShapeAndDensityOnlyNearShell) {
    const CacheOptions o = options("bounds");
    const FrameContext ctx = context(o, 1);
    const BakedFrame baked = bakeFrame(o, ctx);
    const BBox3 got = baked.densityWorldBounds(), shape = ctx.shape.bounds();
    const FunnelDensity field(o.density, o.wind, ctx.shape, ctx.timeSeconds, o.voxelSizeMeters);
    const BBox3 support = field.bounds();  // shape + documented shell reach
    const double tol = 2 * o.voxelSizeMeters;
    for (int a = 0; a < 3; ++a) {
        EXPECT_GE(got.min[a], support.min[a] - tol) << a;
        EXPECT_LE(got.max[a], support.max[a] + tol) << a;
    }
    // Covers the funnel itself: ground to (almost) the top, and at least the shape's width.
    EXPECT_NEAR(got.min.y, 0, tol);
    EXPECT_GT(got.max.y, shape.max.y - 0.1 * (shape.max.y - shape.min.y));
    EXPECT_LE(got.min.x, shape.min.x + tol);
    EXPECT_GE(got.max.x, shape.max.x - tol);
    EXPECT_GT(baked.evaluatedVoxels(), baked.densityActiveVoxels());

    // Every active voxel lies in the shell band of its height: zero away from the shell.
    const auto grids = readGrids(bakeToFile(o, ctx));
    const auto density = gridNamed<openvdb::FloatGrid>(grids, "density");
    size_t n = 0;
    for (auto it = density->cbeginValueOn(); it; ++it, ++n) {
        const openvdb::Vec3d p = density->indexToWorld(it.getCoord());
        const Vec3 c = ctx.shape.centreAt(p.y());
        const RadialBand b = field.band(p.y(), ctx.shape.radiusAt(p.y()));
        const double r = std::hypot(p.x() - c.x, p.z() - c.z);
        ASSERT_FALSE(b.empty());
        ASSERT_GE(r, b.rMin - 1e-9);
        ASSERT_LE(r, b.rMax + 1e-9);
        ASSERT_GE(*it, float(o.density.cutoff) * 0.99f);
    }
    EXPECT_EQ(n, baked.densityActiveVoxels());
    // No stray voxels: the funnel axis and far away are empty and inactive.
    auto acc = density->getConstAccessor();
    const openvdb::Coord axis(int(std::lround(ctx.shape.centreAt(50).x)), 50, int(std::lround(ctx.shape.centreAt(50).z)));
    EXPECT_FALSE(acc.isValueOn(axis));
    EXPECT_FALSE(acc.isValueOn(openvdb::Coord(400, 50, 0)));
}

TEST_F(VdbCache, NoNoiseShellIsTightAroundTheShape) {
    CacheOptions o = options("tight");
    o.density.layers.resize(1);
    o.density.layers[0].displacementRadii = 0;
    o.density.skirt.enabled = false;
    const FrameContext ctx = context(o, 1);
    const BakedFrame baked = bakeFrame(o, ctx);
    const BBox3 got = baked.densityWorldBounds(), shape = ctx.shape.bounds();
    // Documented shell: the skin reaches max(edge * rf, 1 voxel) / 2 outside the wall.
    const double skin = 0.5 * std::max(o.density.edgeRadii * 40 * 0.5, o.voxelSizeMeters);
    for (int a : {0, 2}) {
        EXPECT_NEAR(got.min[a], shape.min[a] - skin, 2 * o.voxelSizeMeters) << a;
        EXPECT_NEAR(got.max[a], shape.max[a] + skin, 2 * o.voxelSizeMeters) << a;
    }
}

TEST_F(VdbCache, SwirlAdvancesCounterClockwiseSeenFromAbove) {
    for (const SwirlDirection dir : {SwirlDirection::CounterClockwise, SwirlDirection::Clockwise}) {
        CacheOptions o = options(dir == SwirlDirection::Clockwise ? "swirl_cw" : "swirl_ccw");
        o.wind.direction = dir;
        o.density.layers = texturedLayers();  // a wall whose texture reaches the ring measured
        // The surface texture's swirl; the 3-D detail's advection is fields_test's
        // Density.DetailIsAdvectedByTheVortexNotReseeded.
        o.density.detail.enabled = false;
        const FrameContext c1 = context(o, 3), c2 = context(o, 4);  // consecutive frames
        const auto g1 = gridNamed<openvdb::FloatGrid>(readGrids(bakeToFile(o, c1)), "density");
        const auto g2 = gridNamed<openvdb::FloatGrid>(readGrids(bakeToFile(o, c2)), "density");
        double measured = 0, expected = 0;
        const int heights = 5;
        for (int h = 0; h < heights; ++h) {
            const double y = 30 + 10 * h, rf = c1.shape.radiusAt(y);
            const Vec3 c = c1.shape.centreAt(y);
            const int n = 1440;
            measured += bestShift(ringProfile(*g1, c, rf, y, n), ringProfile(*g2, c, rf, y, n), 120) / heights;
            expected += angularSpeed(o.wind, rf, rf) * (c2.timeSeconds - c1.timeSeconds) / heights;
        }
        std::printf("swirl %s: measured %.4f rad/frame, expected %.4f\n",
                    dir == SwirlDirection::Clockwise ? "cw" : "ccw", measured, expected);
        const double sign = dir == SwirlDirection::CounterClockwise ? 1 : -1;
        EXPECT_GT(measured * sign, 0) << "measured " << measured;
        EXPECT_NEAR(measured, expected, 0.35 * std::abs(expected)) << "expected " << expected;
    }
}

TEST_F(VdbCache, VelMatchesBurgersRottAndZUpRotatesIt) {
    CacheOptions o = options("vel_y");
    o.precision = Precision::Float;
    const FrameContext ctx = context(o, 1);
    const auto vel = gridNamed<openvdb::Vec3SGrid>(readGrids(bakeToFile(o, ctx)), "vel");
    const double H = ctx.shape.topY(), V = o.wind.peakSpeed;
    const double W = o.wind.updraftSpeed / updraftShapeMax(o.wind.inflowDepthFraction), d = 0.05 * H;
    int checked = 0;
    for (auto it = vel->cbeginValueOn(); it; ++it) {
        if (++checked % 97) continue;  // a spread-out sample of voxels
        const openvdb::Vec3d p = vel->indexToWorld(it.getCoord());
        const Vec3 c = ctx.shape.centreAt(p.y());
        const double R = ctx.shape.radiusAt(p.y()), rc = R / 1.12091, gamma = 2 * kPi * rc * V / 0.63817;
        const double dx = p.x() - c.x, dz = p.z() - c.z, r = std::hypot(dx, dz), Rin = 3 * R;
        const double vt = gamma / (2 * kPi * r) * (1 - std::exp(-r * r / (rc * rc)));
        // The corner flow of wind_model.h: updraft W g(y) exp(-(r/Rin)^2), inflow from continuity.
        // Above the fitted top (the density's fade into the wall cloud) the swirl alone.
        const double y = p.y(), e = std::exp(-y / d), u = y / H, above = y > H ? 0.0 : 1.0;
        const double g = above * (1 - e) * (1 - u * u), dg = above * (e / d * (1 - u * u) - (1 - e) * 2 * u / H);
        const double vr = -W * dg * Rin * Rin / (2 * r) * (1 - std::exp(-(r / Rin) * (r / Rin)));
        const double vy = W * g * std::exp(-(r / Rin) * (r / Rin));
        // Tangential yhat x rhat = (dz, 0, -dx)/r: counter-clockwise seen from above.
        // On the axis itself the swirl and the inflow vanish (their limits; the formulas are 0/0).
        const openvdb::Vec3d want = r > 1e-9 ? openvdb::Vec3d(vr * dx / r + vt * dz / r, vy, vr * dz / r - vt * dx / r)
                                             : openvdb::Vec3d(0, W * g, 0);
        const openvdb::Vec3s got = *it;
        for (int a = 0; a < 3; ++a) ASSERT_NEAR(got[a], want[a], 1e-3 * (1 + std::abs(want[a]))) << p;
    }
    EXPECT_GT(checked, 1000);

    CacheOptions z = o;
    z.up = UpAxis::Z;
    z.outDir = (dir_ / "vel_z").string();
    const auto zgrids = readGrids(bakeToFile(z, ctx));
    const auto velZ = gridNamed<openvdb::Vec3SGrid>(zgrids, "vel");
    const auto denZ = gridNamed<openvdb::FloatGrid>(zgrids, "density");
    const openvdb::Vec3d up = denZ->indexToWorld(openvdb::Vec3d(0, 1, 0));
    EXPECT_NEAR(up.z(), 1.0, 1e-9);  // index +Y (baked up) is world +Z
    auto acc = velZ->getConstAccessor();
    const auto it = vel->cbeginValueOn();
    const openvdb::Vec3s a = *it, b = acc.getValue(it.getCoord());
    EXPECT_FLOAT_EQ(b[0], a[0]);
    EXPECT_FLOAT_EQ(b[1], -a[2]);
    EXPECT_FLOAT_EQ(b[2], a[1]);
}

TEST_F(VdbCache, IdenticalVoxelsAndMetadataForOneAndTwoThreads) {
    std::string paths[2];
    for (int t = 0; t < 2; ++t) {
        tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(t + 1));
        CacheOptions o = options(t == 0 ? "threads1" : "threads2");
        o.frames = "2";
        paths[t] = writeCache(o).at(0).path;
    }
    openvdb::MetaMap::Ptr m1, m2;
    const auto a = readGrids(paths[0], &m1), b = readGrids(paths[1], &m2);
    EXPECT_EQ(m1->str(), m2->str());
    for (const char* name : {"density", "vel"}) {
        const auto ga = (*a)[name == std::string("density") ? 0 : 1], gb = (*b)[name == std::string("density") ? 0 : 1];
        EXPECT_EQ(ga->getName(), name);
        EXPECT_EQ(ga->activeVoxelCount(), gb->activeVoxelCount());
        EXPECT_EQ(ga->evalActiveVoxelBoundingBox(), gb->evalActiveVoxelBoundingBox());
        EXPECT_EQ(ga->str(), gb->str());
    }
    const auto da = openvdb::gridPtrCast<openvdb::FloatGrid>((*a)[0]), db = openvdb::gridPtrCast<openvdb::FloatGrid>((*b)[0]);
    auto acc = db->getConstAccessor();
    for (auto it = da->cbeginValueOn(); it; ++it) {
        ASSERT_TRUE(acc.isValueOn(it.getCoord()));
        ASSERT_EQ(*it, acc.getValue(it.getCoord()));
    }
    const auto va = openvdb::gridPtrCast<openvdb::Vec3SGrid>((*a)[1]), vb = openvdb::gridPtrCast<openvdb::Vec3SGrid>((*b)[1]);
    auto vacc = vb->getConstAccessor();
    for (auto it = va->cbeginValueOn(); it; ++it) ASSERT_EQ(*it, vacc.getValue(it.getCoord()));
}

// The culled density evaluation (the default; AVX2 kernels or portable code) writes the same
// density voxels, bit for bit, as the baseline evaluation it replaced.
TEST_F(VdbCache, CulledBakeEqualsBaselineBake) {
    struct Variant {
        const char* name;
        int frame;
        CacheOptions o;
    };
    std::vector<Variant> variants;
    variants.push_back({"default", 2, options("eq_default")});
    Variant cw{"cw rankine 0.6 m", 5, options("eq_cw")};
    cw.o.wind.direction = SwirlDirection::Clockwise;
    cw.o.wind.type = VortexType::Rankine;
    cw.o.voxelSizeMeters = 0.6;
    variants.push_back(cw);
    Variant wild{"three layers, strong swirl, no skirt", 6, options("eq_wild")};
    wild.o.density.skirt.enabled = false;
    wild.o.density.layers.push_back(wild.o.density.layers[1]);
    wild.o.density.layers[2].offsetRadii = 0.4;
    wild.o.density.layers[2].displacementRadii = 0.6;
    wild.o.density.swirlScale = 6;
    wild.o.density.fbm.octaves = 5.5;
    variants.push_back(wild);
    for (Variant& v : variants) {
        v.o.precision = Precision::Float;
        const FrameContext ctx = context(v.o, v.frame);
        CacheOptions base = v.o;
        base.densityEval = DensityEval::Baseline;
        base.outDir += "_baseline";
        const auto want = gridNamed<openvdb::FloatGrid>(readGrids(bakeToFile(base, ctx)), "density");
        for (const bool avx2 : {true, false}) {
            setAvx2Kernels(avx2);
            CacheOptions o = v.o;
            o.outDir += avx2 ? "_avx2" : "_portable";
            const auto got = gridNamed<openvdb::FloatGrid>(readGrids(bakeToFile(o, ctx)), "density");
            ASSERT_GT(want->activeVoxelCount(), 1000u) << v.name;
            EXPECT_EQ(got->activeVoxelCount(), want->activeVoxelCount()) << v.name << " avx2 " << avx2;
            EXPECT_EQ(got->tree().leafCount(), want->tree().leafCount()) << v.name << " avx2 " << avx2;
            auto acc = got->getConstAccessor();
            for (auto it = want->cbeginValueOn(); it; ++it) {
                ASSERT_TRUE(acc.isValueOn(it.getCoord())) << v.name << " avx2 " << avx2 << " " << it.getCoord();
                ASSERT_EQ(acc.getValue(it.getCoord()), *it) << v.name << " avx2 " << avx2 << " " << it.getCoord();
            }
        }
        setAvx2Kernels(true);
    }
}

TEST_F(VdbCache, BadInputsGiveClearMessagesAndExitCodes) {
    const std::string fit = (dir_ / "fit.json").string(), out = (dir_ / "bad").string();
    RunResult r = run("cache --fit " + (dir_ / "missing.json").string() + " --out " + out);
    EXPECT_EQ(r.code, 3) << r.both;
    EXPECT_TRUE(contains(r.both, "missing.json")) << r.both;
    {
        std::ofstream((dir_ / "notjson.json").string()) << "this is not json {";
    }
    r = run("cache --fit " + (dir_ / "notjson.json").string() + " --out " + out);
    EXPECT_EQ(r.code, 3) << r.both;
    {
        std::ofstream((dir_ / "v9.json").string()) << R"({"format": "tornadovdb-fit", "version": 9})";
    }
    r = run("cache --fit " + (dir_ / "v9.json").string() + " --out " + out);
    EXPECT_EQ(r.code, 3) << r.both;
    EXPECT_TRUE(contains(r.both, "version")) << r.both;
    // Output folder below a regular file: cannot be created.
    r = run("cache --fit " + fit + " --out " + fit + "/sub --frames 1 --funnel-height 100");
    EXPECT_EQ(r.code, 4) << r.both;
    EXPECT_TRUE(contains(r.both, "output folder")) << r.both;
    // Memory budget refused before allocating, with the estimate.
    r = run("cache --fit " + fit + " --out " + out + " --voxel-size 0.05 --memory-budget-gb 1");
    EXPECT_EQ(r.code, 5) << r.both;
    EXPECT_TRUE(contains(r.both, "over the 1.00 GB budget")) << r.both;  // the wording of every budget
    EXPECT_TRUE(contains(r.both, "--voxel-size")) << r.both;
    EXPECT_FALSE(fs::exists(out));  // refused before the folder was made
    // Bad values and enum names list what is expected.
    r = run("cache --fit " + fit + " --out " + out + " --swirl up");
    EXPECT_EQ(r.code, 2) << r.both;
    EXPECT_TRUE(contains(r.both, "ccw, cw")) << r.both;
    r = run("cache --fit " + fit + " --out " + out + " --voxel-size -1 --gain 2");
    EXPECT_EQ(r.code, 2) << r.both;
    EXPECT_TRUE(contains(r.both, "voxel_size")) << r.both;
    EXPECT_TRUE(contains(r.both, "gain")) << r.both;
    r = run("cache --fit " + fit + " --out " + out + " --frames 7-9");
    EXPECT_EQ(r.code, 3) << r.both;
}

TEST_F(VdbCache, CliWritesSequenceWithProgress) {
    const std::string out = (dir_ / "cli").string();
    const RunResult r = run("cache --fit " + (dir_ / "fit.json").string() + " --out " + out +
                            " --frames 1-5x2 --funnel-height 100 --voxel-size 1.5 --up z --compression zip");
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_TRUE(contains(r.both, "frame 3:")) << r.both;
    for (int f : {1, 3, 5}) {
        char name[32];
        std::snprintf(name, sizeof name, "tornado.%04d.vdb", f);
        EXPECT_TRUE(fs::exists(fs::path(out) / name)) << name;
    }
    EXPECT_FALSE(fs::exists(fs::path(out) / "tornado.0002.vdb"));
}

TEST_F(VdbCache, MeshChunksInTwoProcessesWriteTheControlPointsOfOneRun) {
    // A farm's --frames chunks (or a resumed run) bake the mesh folder in several processes; the
    // last one's control_points.json holds every frame, as one uninterrupted run writes it.
    const std::string fit = (dir_ / "fit.json").string();
    const std::string flags = " --funnel-height 100 --voxel-size 3 --mesh";
    const std::string chunks = (dir_ / "mesh_chunks").string(), whole = (dir_ / "mesh_whole").string();
    for (const char* range : {"1-3", "4-6"}) {
        const RunResult r = run("cache --fit " + fit + " --out " + chunks + " --frames " + range + flags);
        ASSERT_EQ(r.code, 0) << r.both;
    }
    const RunResult r = run("cache --fit " + fit + " --out " + whole + " --frames 1-6" + flags);
    ASSERT_EQ(r.code, 0) << r.both;
    const std::string cp = readTextFile(chunks + "/control_points.json");
    const nlohmann::json j = nlohmann::json::parse(cp);
    ASSERT_EQ(j["frames"].size(), 6u) << cp;
    for (int i = 0; i < 6; ++i) {
        EXPECT_EQ(j["frames"][size_t(i)]["frame"], i + 1);
        EXPECT_TRUE(fs::exists(fs::path(chunks) / j["frames"][size_t(i)]["mesh"].get<std::string>()));
    }
    EXPECT_TRUE(cp == readTextFile(whole + "/control_points.json")) << "differs from the file of one run over 1-6";
}

// ---- density sources (fields/density_source.h) ---------------------------------------------

TEST_F(VdbCache, FunnelSourceBakerFillsLeavesWithExactlyTheDensityAtVoxelCentres) {
    const CacheOptions o = options("source");
    const FrameContext ctx = context(o, 3);
    for (const DensityEval eval : {DensityEval::Culled, DensityEval::Baseline}) {
        SourceContext sc = frameSourceContext(o, ctx, true);
        sc.eval = eval;
        const auto sources = makeFrameSources(sc);
        ASSERT_EQ(sources.size(), 1u);
        EXPECT_EQ(sources[0]->name(), "funnel");
        const double vs = o.voxelSizeMeters;
        const auto baker = sources[0]->baker(vs, o.bandVoxels * vs);
        const std::vector<LeafOrigin> leaves = baker->candidateLeaves();
        ASSERT_GT(leaves.size(), 100u);
        size_t nonZero = 0;
        for (size_t i = 0; i < leaves.size(); i += 7) {  // every 7th leaf: all 512 voxels
            float values[kLeafVoxels] = {};
            baker->addLeaf(leaves[i], values);
            for (int x = 0; x < kLeafDim; ++x)
                for (int y = 0; y < kLeafDim; ++y)
                    for (int z = 0; z < kLeafDim; ++z) {
                        const Vec3 p{(leaves[i].x + x) * vs, (leaves[i].y + y) * vs, (leaves[i].z + z) * vs};
                        const float d = sources[0]->density(p);
                        ASSERT_EQ(values[leafOffset(x, y, z)], d) << "leaf " << i << " voxel " << x << "," << y << "," << z;
                        nonZero += d > 0;
                    }
        }
        EXPECT_GT(nonZero, 1000u);
        // Outside the candidate leaves there is no density: the shell's axis and beyond its band.
        const Vec3 c = ctx.shape.centreAt(40);
        EXPECT_EQ(sources[0]->density(c), 0.f);
        EXPECT_EQ(sources[0]->density(c + Vec3{300, 0, 0}), 0.f);
    }
}

TEST_F(VdbCache, FunnelSourceMaximumAndBoundsAreConservative) {
    CacheOptions o = options("sourcemax");
    o.density.layers = texturedLayers();  // the estimate's band is what the noise reaches
    const FrameContext ctx = context(o, 2);
    const auto sources = makeFrameSources(frameSourceContext(o, ctx, true));
    const DensitySource& s = *sources[0];
    const BBox3 b = s.bounds();
    EXPECT_EQ(frameBounds(sources).min, b.min);
    BBox3 far;
    far.expand(b.max + Vec3{10, 10, 10});
    far.expand(b.max + Vec3{20, 20, 20});
    EXPECT_EQ(s.maxDensity(far), 0.f) << "a box outside the bounds holds nothing";
    // Sampled densities never exceed the box's maximum, and none is non-zero outside the bounds.
    uint64_t h = 12345;
    auto uniform = [&] { return double((h = hashMix(h)) >> 11) * (1.0 / 9007199254740992.0); };
    float seen = 0;
    for (int i = 0; i < 20000; ++i) {
        const Vec3 p{b.min.x - 5 + uniform() * (b.max.x - b.min.x + 10), b.min.y + uniform() * (b.max.y - b.min.y + 5),
                     b.min.z - 5 + uniform() * (b.max.z - b.min.z + 10)};
        const float d = s.density(p);
        if (!b.contains(p)) {
            ASSERT_EQ(d, 0.f) << "density outside the bounds";
        }
        seen = std::max(seen, d);
    }
    EXPECT_GT(seen, 0.5f);
    EXPECT_GE(s.maxDensity(b), seen);
    // The memory estimate (what the budget check refuses with) is of the order of what the bake
    // allocates (this small funnel's tree nodes weigh more than its voxels).
    const BakedFrame baked = bakeFrame(o, ctx);
    EXPECT_GT(estimateFrameBytes(o, ctx), 0.25 * double(baked.memoryBytes()));
    EXPECT_LT(estimateFrameBytes(o, ctx), 4.0 * double(baked.memoryBytes()));
}

// The budget's estimate against what the bake allocates (BakedFrame::memoryBytes: every grid's
// leaves and tree nodes), over the funnel sizes and voxels the tests and the defaults use, with
// the current density defaults (a thin band, where a small funnel's tree nodes outweigh its
// voxels) and the textured layers, with and without the deck: within 2x either way.
TEST_F(VdbCache, MemoryEstimateIsWithinTwiceTheBakedGrids) {
    const EstimateCase cases[] = {{100, 1, false, false}, {100, 1, true, false}, {100, 0.5, false, false},
                          {200, 1, false, false}, {400, 1, false, false}, {400, 2, true, false},
                          {100, 1, false, true},  {400, 1, false, true}};
    for (const EstimateCase& c : cases) {
        const CacheOptions o = withCase(options("estimate"), c);
        const FrameContext ctx = context(o, 2);
        const BakedFrame baked = bakeFrame(o, ctx);
        const double estimate = estimateFrameBytes(o, ctx), measured = double(baked.memoryBytes());
        std::printf("height %g m, voxel %g m, %s layers%s: estimate %.2f MB, baked %.2f MB (%.2fx)\n", c.height,
                    c.voxel, c.textured ? "textured" : "default", c.deck ? ", deck" : "", estimate / 1e6, measured / 1e6,
                    estimate / measured);
        EXPECT_GT(estimate, 0.5 * measured) << c.height << " m at " << c.voxel << " m";
        EXPECT_LT(estimate, 2.0 * measured) << c.height << " m at " << c.voxel << " m";
    }
}

// The disk estimate's voxels, measured on a sample of the candidate leaves, against the bake's
// active voxels (density, vel and the deck's) over the same cases, and the sample of every leaf
// exact for the density.
TEST_F(VdbCache, SampledVoxelsAreNearTheBakedOnes) {
    const EstimateCase cases[] = {{100, 1, false, false}, {400, 1, false, false}, {400, 2, true, false}, {400, 1, false, true}};
    for (const EstimateCase& c : cases) {
        const CacheOptions o = withCase(options("sampled"), c);
        const FrameContext ctx = context(o, 2);
        const BakedFrame baked = bakeFrame(o, ctx);
        const FrameEstimate e = sampleFrameEstimate(o, ctx, 2000);
        const double density = double(baked.densityActiveVoxels()), vel = double(baked.velActiveVoxels());
        std::printf("height %g m, voxel %g m%s%s: density %.0f sampled / %.0f baked, vel %.0f / %.0f\n", c.height,
                    c.voxel, c.textured ? ", textured" : "", c.deck ? ", deck" : "", e.densityVoxels, density,
                    e.velVoxels, vel);
        EXPECT_NEAR(e.densityVoxels, density, 0.1 * density) << c.height << " m at " << c.voxel << " m";
        EXPECT_GT(e.velVoxels, 0.6 * vel);
        EXPECT_LT(e.velVoxels, 1.6 * vel);
        if (c.deck) {
            const double deck = double(baked.extraActiveVoxels("deck"));
            EXPECT_NEAR(e.extraVoxels, deck, 0.1 * deck);
        }
        EXPECT_EQ(sampleFrameEstimate(o, ctx, size_t(1) << 30).densityVoxels, density) << "every leaf sampled";
        EXPECT_GT(e.diskBytes, 0);
    }
}

TEST_F(VdbCache, FramesRecordTheSourcesBoundsForAutoFramedCameras) {
    CacheOptions o = options("framing");
    o.frames = "1";
    writeCache(o);
    openvdb::io::File file((fs::path(o.outDir) / "tornado.0001.vdb").string());
    file.open();
    const auto meta = file.getMetadata();
    const auto lo = meta->getMetadata<openvdb::Vec3DMetadata>("frame_bounds_min");
    const auto hi = meta->getMetadata<openvdb::Vec3DMetadata>("frame_bounds_max");
    ASSERT_TRUE(lo && hi);
    const FrameContext ctx = context(o, 1);  // the sources refer to its shape
    const auto sources = makeFrameSources(frameSourceContext(o, ctx, true));
    const BBox3 b = frameBounds(sources);
    for (int a = 0; a < 3; ++a) {
        EXPECT_NEAR(lo->value()[a], b.min[a], 1e-3) << a;
        EXPECT_NEAR(hi->value()[a], b.max[a], 1e-3) << a;
    }
    file.close();
}

// The storm base: its own VDB (deck.####.vdb, a `density` fog volume at its own voxel size) that
// covers the sky above the funnel's top wherever a camera looks up past it, with the wall cloud
// lowered into the funnel's top fade.
TEST_F(VdbCache, DeckIsItsOwnVolumeCoveringTheSkyAboveTheFunnel) {
    CacheOptions o = options("deck");
    o.frames = "1";
    deckParams(o.layers).enabled = true;
    deckParams(o.layers).widthMeters = deckParams(o.layers).depthMeters = 1500;
    deckParams(o.layers).behindMeters = 0.5 * deckParams(o.layers).depthMeters;  // centred on the funnel
    deckParams(o.layers).voxelSizeMeters = 6;
    const std::vector<CacheFrameStats> st = writeCache(o);
    ASSERT_EQ(st.size(), 1u);
    ASSERT_EQ(st[0].extraFiles.size(), 1u);
    EXPECT_EQ(fs::path(st[0].extraFiles[0].path).filename(), "deck.0001.vdb");
    EXPECT_GT(st[0].extraFiles[0].voxels, 1000u);
    openvdb::MetaMap::Ptr meta;
    const auto grids = readGrids(st[0].extraFiles[0].path, &meta);
    ASSERT_EQ(grids->size(), 1u);
    const auto deck = openvdb::gridPtrCast<openvdb::FloatGrid>((*grids)[0]);
    ASSERT_TRUE(deck);
    EXPECT_EQ(deck->getName(), "density");
    EXPECT_EQ(deck->getGridClass(), openvdb::GRID_FOG_VOLUME);
    EXPECT_NEAR(deck->voxelSize().x(), 6.0, 1e-9);
    EXPECT_EQ(meta->metaValue<std::string>("volume"), "deck");
    // Every column over the middle 80% of its extent holds deck density above the funnel's top.
    const FrameContext ctx = context(o, 1);
    const double H = ctx.shape.topY();
    const Vec3 c = ctx.shape.centreAt(H);
    auto acc = deck->getConstAccessor();
    int covered = 0, columns = 0;
    for (double x = -600; x <= 600; x += 60)
        for (double z = -600; z <= 600; z += 60) {
            ++columns;
            float maxD = 0;
            for (double y = H; y < H + 400; y += 6) {
                const openvdb::Vec3d ijk = deck->worldToIndex(openvdb::Vec3d(c.x + x, y, c.z + z));
                maxD = std::max(maxD, acc.getValue(openvdb::Coord::round(ijk)));
            }
            covered += maxD > 0.5f * float(deckParams(o.layers).density);
        }
    EXPECT_EQ(covered, columns) << "the deck leaves holes over the funnel";
    // The funnel's file is unchanged by the deck: the same density as without one.
    CacheOptions plain = options("deck_plain");
    plain.frames = "1";
    writeCache(plain);
    const auto a = openvdb::gridPtrCast<openvdb::FloatGrid>(readGrids((fs::path(o.outDir) / "tornado.0001.vdb").string())->at(0));
    const auto b = openvdb::gridPtrCast<openvdb::FloatGrid>(readGrids((fs::path(plain.outDir) / "tornado.0001.vdb").string())->at(0));
    EXPECT_EQ(a->activeVoxelCount(), b->activeVoxelCount());
}

// The deck's file, written as the cache writes it (Blosc asked: the deck's file keeps the active
// mask's compression alone, see volumeCompression), holds at every voxel exactly the deck's
// density at its centre, and every voxel where that reaches the cutoff is active: its bake (column
// by column, one value for a column's solid part) and its file lose nothing.
TEST_F(VdbCache, DeckFileHoldsExactlyTheDecksDensityAtEveryVoxel) {
    CacheOptions o = options("deck_exact");
    o.frames = "1";
    deckParams(o.layers).enabled = true;
    deckParams(o.layers).widthMeters = deckParams(o.layers).depthMeters = 900;
    deckParams(o.layers).behindMeters = 0.5 * deckParams(o.layers).depthMeters;
    deckParams(o.layers).voxelSizeMeters = 6;
    o.precision = Precision::Float;
    ASSERT_EQ(o.compression, Compression::Blosc);
    const std::vector<CacheFrameStats> st = writeCache(o);
    ASSERT_EQ(st.at(0).extraFiles.size(), 1u);
    const auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(readGrids(st[0].extraFiles[0].path)->at(0));
    ASSERT_TRUE(grid);
    const FrameContext ctx = context(o, 1);
    const auto sources = makeFrameSources(frameSourceContext(o, ctx, true));
    ASSERT_EQ(sources.size(), 2u);
    const DensitySource& deck = *sources[1];
    const double vs = deckParams(o.layers).voxelSizeMeters;
    size_t checked = 0, solid = 0;
    for (auto it = grid->cbeginValueOn(); it; ++it) {
        const openvdb::Coord c = it.getCoord();
        const float d = deck.density(Vec3{c.x() * vs, c.y() * vs, c.z() * vs});
        ASSERT_EQ(*it, d) << "voxel " << c;
        ++checked;
        solid += *it == float(deckParams(o.layers).density);
    }
    EXPECT_EQ(checked, st[0].extraFiles[0].voxels);
    EXPECT_GT(solid, 0u) << "no voxel past both edges without detail: the solid shortcut is not tested";
    // Nothing dense is left out: a grid of columns through the deck's middle.
    auto acc = grid->getConstAccessor();
    const BBox3 b = deck.bounds();
    size_t dense = 0;
    for (int i = int(std::ceil(b.min.x / vs)); i * vs <= b.max.x; i += 7)
        for (int k = int(std::ceil(b.min.z / vs)); k * vs <= b.max.z; k += 7)
            for (int j = int(std::ceil(b.min.y / vs)); j * vs <= b.max.y; ++j) {
                const float d = deck.density(Vec3{i * vs, j * vs, k * vs});
                if (d < float(o.density.cutoff)) continue;
                ++dense;
                ASSERT_TRUE(acc.isValueOn(openvdb::Coord(i, j, k))) << "voxel " << i << " " << j << " " << k;
            }
    EXPECT_GT(dense, 1000u);
}

// The dust cloud's file (a volume layer of its own, dust.####.vdb, at its own voxel) holds its
// density at every active voxel's centre, with its own cutoff (far thinner than the funnel), and
// stands on the ground round the funnel's foot.
TEST_F(VdbCache, DustFileHoldsTheDustCloudRoundTheFoot) {
    CacheOptions o = options("dust");
    o.frames = "1";
    dustCloudParams(o.layers).enabled = true;
    dustCloudParams(o.layers).voxelSizeMeters = 0.5;  // the test's funnel is 100 m tall
    o.precision = Precision::Float;
    const std::vector<CacheFrameStats> st = writeCache(o);
    ASSERT_EQ(st.at(0).extraFiles.size(), 1u);
    EXPECT_EQ(st[0].extraFiles[0].volume, "dust");
    EXPECT_EQ(fs::path(st[0].extraFiles[0].path).filename().string(), "dust.0001.vdb");
    const auto grid = openvdb::gridPtrCast<openvdb::FloatGrid>(readGrids(st[0].extraFiles[0].path)->at(0));
    ASSERT_TRUE(grid);
    const FrameContext ctx = context(o, 1);
    const auto sources = makeFrameSources(frameSourceContext(o, ctx, true));
    ASSERT_EQ(sources.size(), 2u);
    const DensitySource& dust = *sources[1];
    const double vs = dustCloudParams(o.layers).voxelSizeMeters;
    EXPECT_NEAR(grid->voxelSize()[0], vs, 1e-9);
    const Vec3 foot = ctx.shape.centreAt(ctx.shape.bottomY());
    size_t checked = 0, nearFoot = 0;
    for (auto it = grid->cbeginValueOn(); it; ++it) {
        const openvdb::Coord c = it.getCoord();
        const Vec3 p{c.x() * vs, c.y() * vs, c.z() * vs};
        ASSERT_EQ(*it, dust.density(p)) << "voxel " << c;
        ASSERT_GE(p.y, ctx.shape.bottomY()) << "above the ground";
        ++checked;
        const double r = std::hypot(p.x - foot.x, p.z - foot.z);
        nearFoot += r < 3 * ctx.shape.radiusAt(ctx.shape.bottomY() + 5) + 10 && p.y < ctx.shape.bottomY() + 15;
    }
    EXPECT_GT(checked, 500u);
    EXPECT_GT(nearFoot, checked / 4) << "round the foot, near the ground";
    float least = 1e30f;
    for (auto it = grid->cbeginValueOn(); it; ++it) least = std::min(least, *it);
    EXPECT_LT(least, float(o.density.cutoff)) << "its own cutoff keeps voxels thinner than the funnel's";
}

// Where the funnel enters the wall cloud the summed density has no step: going up the funnel's
// axis and its wall through the join, funnel + deck changes by a bounded amount per metre.
TEST_F(VdbCache, FunnelAndWallCloudJoinWithoutADensityStep) {
    CacheOptions o = options("join");
    deckParams(o.layers).enabled = true;
    const FrameContext ctx = context(o, 1);
    const auto sources = makeFrameSources(frameSourceContext(o, ctx, true));
    ASSERT_EQ(sources.size(), 2u);
    const DensitySource& funnel = *sources[0];
    const DensitySource& deck = *sources[1];
    EXPECT_EQ(deck.volume(), "deck");
    const double H = ctx.shape.topY(), rt = ctx.shape.radiusAt(H);
    const Vec3 c = ctx.shape.centreAt(H);
    // The join: from two top fades below the top to one above. The deck alone is continuous there
    // (its largest change shrinks with the sampling step), so funnel + deck changes by no more than
    // the funnel alone does (its own pruning cutoff) plus the deck's smooth change.
    const double overlap = o.density.topFadeFraction * H;
    const auto largestChange = [&](double frac, double y0, double y1, double dy, int which) {
        double prev = -1, maxJump = 0;
        for (double y = y0; y <= y1; y += dy) {
            const Vec3 p{c.x + frac * rt, y, c.z};
            const double d = (which & 1 ? funnel.density(p) : 0.0) + (which & 2 ? deck.density(p) : 0.0);
            if (prev >= 0) maxJump = std::max(maxJump, std::abs(d - prev));
            prev = d;
        }
        return maxJump;
    };
    for (double frac : {0.9, 1.0, 1.1}) {
        const double j0 = H - 2 * overlap, j1 = H + overlap;
        EXPECT_GT(deck.density(Vec3{c.x + frac * rt, H, c.z}), 0.0) << "the wall cloud reaches past the funnel's top";
        const double coarse = largestChange(frac, j0, j1, 0.2, 2), fine = largestChange(frac, j0, j1, 0.05, 2);
        EXPECT_LT(fine, 0.5 * coarse + 1e-9) << "the deck steps at r = " << frac << " rt";
        const double funnelOwn = largestChange(frac, j0, j1, 0.05, 1);
        const double join = largestChange(frac, j0, j1, 0.05, 3);
        EXPECT_LE(join, funnelOwn + fine + 1e-6) << "funnel + deck step at the join, r = " << frac << " rt: " << join
                                                 << " vs the funnel's own " << funnelOwn << " and the deck's " << fine;
    }
}

// The funnel the segmentation followed up into the cloud band (segment's in_cloud_rows, the
// cache's inCloudFraction) is funnel the footage shows: its top fades out below the fitted top and
// the deck's wall cloud does not hang down over that fade (without it the funnel fades above its
// fitted top, inside the wall cloud that hangs over it), and the deck still starts at the top.
TEST_F(VdbCache, TheWallCloudDoesNotHangOverTheFunnelFollowedIntoTheCloud) {
    CacheOptions o = options("in_cloud");
    deckParams(o.layers).enabled = true;
    o.inCloudFraction[1] = 0.1;
    CacheOptions p = o;
    p.inCloudFraction.clear();
    const FrameContext plain = context(p, 1), followed = context(o, 1);
    ASSERT_EQ(followed.inCloudFraction, 0.1);
    const auto before = makeFrameSources(frameSourceContext(p, plain, true));
    const auto after = makeFrameSources(frameSourceContext(o, followed, true));
    ASSERT_EQ(before.size(), 2u);
    ASSERT_EQ(after.size(), 2u);
    // The fitted top H: hanging over it, the funnel fades above H inside the wall cloud;
    // followed into the cloud, it fades below H and the cloud starts at H.
    const double H = plain.shape.topY(), rt = plain.shape.radiusAt(H);
    const Vec3 c = plain.shape.centreAt(H);
    const double fade = o.density.topFadeFraction * H;
    double coveredBefore = 0, coveredAfter = 0, funnelAbove = 0, funnelBelow = 0;
    for (double s = 0.05; s < 1; s += 0.05)
        for (double frac : {0.0, 0.5, 0.9}) {
            coveredBefore += before[1]->density(Vec3{c.x + frac * rt, H + s * fade, c.z});
            coveredAfter += after[1]->density(Vec3{c.x + frac * rt, H - s * fade, c.z});
            funnelAbove += before[0]->density(Vec3{c.x + frac * rt, H + s * fade, c.z});
            funnelBelow += after[0]->density(Vec3{c.x + frac * rt, H + s * fade, c.z});
        }
    std::printf("wall cloud density summed over the funnel's top fade: %.3f hanging over it, %.3f followed into the "
                "cloud\n", coveredBefore, coveredAfter);
    EXPECT_GT(coveredBefore, 1.0);
    EXPECT_EQ(coveredAfter, 0.0);
    EXPECT_GT(funnelAbove, 0.0) << "hanging over it, the funnel fades above its fitted top, inside the wall cloud";
    EXPECT_EQ(funnelBelow, 0.0) << "followed into the cloud, the funnel has faded at its fitted top";
    EXPECT_GT(after[1]->density(Vec3{c.x, H + 0.5 * fade, c.z}), 0.0) << "the wall cloud starts at the funnel's top";
}

namespace {
/// Red left of the plane x = splitX, blue right of it (a two-coloured funnel seen from the front).
class TwoColours : public ColourField {
public:
    explicit TwoColours(double splitX) : split_(splitX) {}
    Vec3 colour(const Vec3& p) const override { return p.x < split_ ? Vec3{0.8, 0.1, 0.1} : Vec3{0.1, 0.2, 0.9}; }

private:
    double split_;
};
}  // namespace

// Given a colour field (the pipeline's is the footage projected around the spine), every volume
// gets `Cd`: a vec3s grid whose values are the field's, on the matching sides of the funnel; the
// field is asked once per frame and volume; no colour field, no Cd.
TEST_F(VdbCache, CdFollowsTheColourFieldOnEveryVolume) {
    CacheOptions o = options("cd");
    o.frames = "1";
    deckParams(o.layers).enabled = true;
    deckParams(o.layers).widthMeters = deckParams(o.layers).depthMeters = 1000;
    deckParams(o.layers).behindMeters = 0.5 * deckParams(o.layers).depthMeters;  // centred on the funnel
    deckParams(o.layers).voxelSizeMeters = 6;
    const FrameContext ctx = context(o, 1);
    const double splitX = ctx.shape.centreAt(0.5 * ctx.shape.topY()).x;
    std::vector<std::string> asked;
    o.colourOf = [&](const FrameContext& c, const std::string& volume) -> std::unique_ptr<ColourField> {
        EXPECT_EQ(c.frame, 1);
        asked.push_back(volume);
        return std::make_unique<TwoColours>(splitX);
    };
    writeCache(o);
    EXPECT_EQ(asked, (std::vector<std::string>{"tornado", "deck"}));
    for (const char* file : {"tornado.0001.vdb", "deck.0001.vdb"}) {
        SCOPED_TRACE(file);
        const auto grids = readGrids((fs::path(o.outDir) / file).string());
        openvdb::Vec3SGrid::Ptr cd;
        openvdb::FloatGrid::Ptr density;
        for (const auto& g : *grids) {
            if (g->getName() == "Cd") cd = openvdb::gridPtrCast<openvdb::Vec3SGrid>(g);
            if (g->getName() == "density") density = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
        }
        ASSERT_TRUE(cd) << "no vec3s Cd grid";
        ASSERT_TRUE(density);
        EXPECT_GT(cd->activeVoxelCount(), 100u);
        // Cd covers the density: every active density voxel has a colour where it is.
        const openvdb::tools::GridSampler<openvdb::Vec3SGrid, openvdb::tools::PointSampler> at(*cd);
        size_t left = 0, right = 0, wrong = 0, uncovered = 0;
        for (auto it = density->cbeginValueOn(); it; ++it) {
            if (*it < 0.05f) continue;
            const openvdb::Vec3d w = density->indexToWorld(it.getCoord());
            const openvdb::Vec3s c = at.wsSample(w);
            if (c.length() == 0.f) {
                ++uncovered;
                continue;
            }
            // Cd's voxels are coarser: only voxels clearly on one side are checked.
            const double side = w.x() - splitX, margin = 2 * cd->voxelSize().x();
            if (side < -margin) (c.x() > c.z() ? ++left : ++wrong);
            if (side > margin) (c.z() > c.x() ? ++right : ++wrong);
        }
        EXPECT_GT(left, 50u);
        EXPECT_GT(right, 50u);
        EXPECT_EQ(wrong, 0u);
        EXPECT_EQ(uncovered, 0u);
    }
    // Without a colour field: no Cd.
    CacheOptions plain = options("cd_none");
    plain.frames = "1";
    writeCache(plain);
    const auto plainGrids = readGrids((fs::path(plain.outDir) / "tornado.0001.vdb").string());
    for (const auto& g : *plainGrids) EXPECT_NE(g->getName(), "Cd");
}

// A deck too fine for the memory budget is refused before any file is written, with the estimate.
TEST_F(VdbCache, DeckOverTheBudgetIsRefusedWithTheEstimate) {
    CacheOptions o = options("deck_budget");
    deckParams(o.layers).enabled = true;
    deckParams(o.layers).voxelSizeMeters = 1;
    deckParams(o.layers).widthMeters = deckParams(o.layers).depthMeters = 50000;
    o.memoryBudgetGB = 2;
    try {
        writeCache(o);
        FAIL() << "an over-budget deck was baked";
    } catch (const ResourceError& e) {
        EXPECT_NE(std::string(e.what()).find("GB"), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(fs::path(o.outDir) / "deck.0001.vdb"));
    EXPECT_FALSE(fs::exists(fs::path(o.outDir) / "tornado.0001.vdb"));
}

namespace {
/// A test source: a soft ball (1 inside r0, falling to 0 at r1), with an exact box maximum.
class BallSource : public DensitySource {
public:
    BallSource(Vec3 c, double r0, double r1) : c_(c), r0_(r0), r1_(r1) {}
    std::string name() const override { return "ball"; }
    BBox3 bounds() const override {
        BBox3 b;
        b.expand(c_ - Vec3{r1_, r1_, r1_});
        b.expand(c_ + Vec3{r1_, r1_, r1_});
        return b;
    }
    float density(const Vec3& p) const override {
        const double r = length(p - c_);
        return r <= r0_ ? 1.f : r >= r1_ ? 0.f : float((r1_ - r) / (r1_ - r0_));
    }
    float maxDensity(const BBox3& box) const override {
        const Vec3 q{std::clamp(c_.x, box.min.x, box.max.x), std::clamp(c_.y, box.min.y, box.max.y),
                     std::clamp(c_.z, box.min.z, box.max.z)};
        return density(q);  // the nearest point of the box is the densest
    }
    double estimateGridBytes(double vs, double) const override { return 4 * std::pow(2 * r1_ / vs, 3); }
    std::unique_ptr<SourceBaker> baker(double vs, double pad) const override {
        return std::make_unique<BoundsBaker>(*this, vs, pad);
    }

private:
    Vec3 c_;
    double r0_, r1_;
};
}  // namespace

TEST_F(VdbCache, BoundsBakerCoversEveryNonZeroVoxelWithItsExactDensity) {
    const BallSource ball({3.3, 40.2, -7.9}, 10, 14);
    const double vs = 0.75;
    const auto baker = ball.baker(vs, 0);
    const std::vector<LeafOrigin> leaves = baker->candidateLeaves();
    ASSERT_FALSE(leaves.empty());
    // Every voxel centre with density inside the ball's box lies in a candidate leaf.
    std::set<std::array<int, 3>> listed;
    for (const LeafOrigin& l : leaves) {
        EXPECT_EQ(l.x % 8, 0);
        listed.insert({l.x, l.y, l.z});
    }
    const BBox3 b = ball.bounds();
    size_t inside = 0;
    for (int i = int(std::floor(b.min.x / vs)); i <= int(std::ceil(b.max.x / vs)); ++i)
        for (int j = int(std::floor(b.min.y / vs)); j <= int(std::ceil(b.max.y / vs)); ++j)
            for (int k = int(std::floor(b.min.z / vs)); k <= int(std::ceil(b.max.z / vs)); ++k) {
                if (ball.density({i * vs, j * vs, k * vs}) <= 0) continue;
                ++inside;
                const auto floor8 = [](int v) { return v >= 0 ? v / 8 * 8 : -((-v + 7) / 8) * 8; };
                ASSERT_TRUE(listed.count({floor8(i), floor8(j), floor8(k)})) << i << "," << j << "," << k;
            }
    EXPECT_GT(inside, 10000u);
    // Leaves far from the ball are not listed (the box maximum culls them).
    EXPECT_LT(leaves.size() * 512, 4 * inside);
    float values[kLeafVoxels] = {};
    baker->addLeaf(leaves[leaves.size() / 2], values);
    const LeafOrigin& l = leaves[leaves.size() / 2];
    EXPECT_EQ(values[leafOffset(3, 4, 5)], ball.density({(l.x + 3) * vs, (l.y + 4) * vs, (l.z + 5) * vs}));
}
