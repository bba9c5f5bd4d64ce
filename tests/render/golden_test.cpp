// Small golden EXRs compared with idiff-style thresholds: a channel value fails above 0.004
// (relative to max(1, |expected|)); the image fails when more than 0.02% of values fail or any
// exceeds 0.012. On failure actual/expected/diff EXRs are written and their paths printed.
// TORNADO_UPDATE_GOLDENS=1 rewrites the goldens instead (tools/render/update_goldens.sh).
#include <gtest/gtest.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "tornado/core/error.h"

#include "render_test_util.h"
#include "tornado/render/camera.h"
#include "tornado/render/render_sequence.h"
#include "tornado/render/volume_grid.h"

using namespace rtest;

namespace {

const std::string kGoldenDir = std::string(TORNADO_TEST_DATA_DIR) + "/golden";

struct Pixels {
    int w = 0, h = 0, c = 0;
    std::vector<std::string> names;
    std::vector<float> v;
};

Pixels readExr(const std::string& path) {
    Pixels p;
    auto in = OIIO::ImageInput::open(path);
    if (!in) return p;
    p.w = in->spec().width;
    p.h = in->spec().height;
    p.c = in->spec().nchannels;
    p.names = in->spec().channelnames;
    p.v.resize(size_t(p.w) * p.h * p.c);
    in->read_image(0, 0, 0, p.c, OIIO::TypeDesc::FLOAT, p.v.data());
    return p;
}

void writeDiff(const std::string& path, const Pixels& a, const std::vector<float>& diff) {
    auto out = OIIO::ImageOutput::create(path);
    OIIO::ImageSpec spec(a.w, a.h, a.c, OIIO::TypeDesc::FLOAT);
    spec.channelnames = a.names;
    if (out && out->open(path, spec)) {
        out->write_image(OIIO::TypeDesc::FLOAT, diff.data());
        out->close();
    }
}

void compareImages(const std::string& name, const std::string& actualPath, const std::string& golden) {
    const Pixels e = readExr(golden), a = readExr(actualPath);
    ASSERT_FALSE(e.v.empty()) << "missing reference " << golden << " (goldens: run tools/render/update_goldens.sh)";
    ASSERT_EQ(e.names, a.names);
    ASSERT_EQ(e.v.size(), a.v.size());
    std::vector<float> diff(a.v.size());
    size_t fails = 0;
    float worst = 0;
    for (size_t i = 0; i < a.v.size(); ++i) {
        const float x = a.v[i], y = e.v[i];
        const float d = (x == y) ? 0.f : std::fabs(x - y) / std::fmax(1.f, std::fabs(y));
        diff[i] = std::isnan(d) ? 1e9f : d;
        if (diff[i] > 0.004f) ++fails;
        worst = std::fmax(worst, diff[i]);
    }
    const bool ok = double(fails) <= 0.0002 * double(a.v.size()) && worst <= 0.012f;
    if (!ok) {
        const fs::path dir = fs::temp_directory_path() / "tornado_golden_failures";
        fs::create_directories(dir);
        const std::string act = (dir / (name + ".actual.exr")).string(), exp = (dir / (name + ".expected.exr")).string(),
                          dif = (dir / (name + ".diff.exr")).string();
        fs::copy_file(actualPath, act, fs::copy_options::overwrite_existing);
        fs::copy_file(golden, exp, fs::copy_options::overwrite_existing);
        writeDiff(dif, a, diff);
        std::printf("golden %s failed:\n  actual   %s\n  expected %s\n  diff     %s\n", name.c_str(), act.c_str(),
                    exp.c_str(), dif.c_str());
    }
    EXPECT_TRUE(ok) << name << ": " << fails << " of " << a.v.size() << " values over 0.004, worst " << worst;
}

void compareWithGolden(const std::string& name, const std::string& actualPath) {
    const std::string golden = kGoldenDir + "/" + name + ".exr";
    if (std::getenv("TORNADO_UPDATE_GOLDENS")) {
        fs::create_directories(kGoldenDir);
        fs::copy_file(actualPath, golden, fs::copy_options::overwrite_existing);
        std::printf("updated golden %s\n", golden.c_str());
        return;
    }
    compareImages(name, actualPath, golden);
}

RenderJob goldenJob(const std::string& dir, const std::string& name) {
    RenderJob job;
    job.vdb = dir + "/" + name + ".vdb";
    job.frame = 1;
    job.out = dir + "/" + name + ".exr";
    job.options.width = 64;
    job.options.height = 48;
    job.options.samples = 4;
    return job;
}

TEST(Golden, SphereOnGround) {
    const std::string dir = tempDir("golden_sphere");
    writeGrids(dir + "/sphere.vdb", {fogSphere(4.f, {0, 6, 0}, 0.25f)});
    RenderJob job = goldenJob(dir, "sphere");
    job.options.camera.autoFrame = false;
    job.options.camera.position = {0, 12, 30};
    job.options.camera.lookAt = {0, 4, 0};
    job.options.sun.direction = {0.5, 0.8, 0.3};
    job.options.ground.texture = GroundTexture::Checker;
    job.options.ground.tileMeters = 4;
    renderSequence(job);
    compareWithGolden("sphere_ground", job.out);
}

TEST(Golden, ReferenceModeNoGround) {
    const std::string dir = tempDir("golden_reference");
    writeGrids(dir + "/box.vdb", {fogBox({-12, -8, -12}, {11, 7, 11}, 0.6f, 0.25f)});
    RenderJob job = goldenJob(dir, "box");
    job.options.medium.mode = VolumeMode::Reference;
    job.options.samples = 16;
    job.options.ground.enabled = false;
    job.options.sky.visible = false;
    renderSequence(job);
    compareWithGolden("box_reference", job.out);
}

TEST(Golden, DebrisAroundFunnel) {
    const std::string dir = tempDir("golden_debris");
    writeGrids(dir + "/funnel.vdb", {fogSphere(3.f, {0, 8, 0}, 0.5f), vortexVel(40.f, 50.f, 1.f)});
    RenderJob job = goldenJob(dir, "funnel");
    job.options.debris.count = 40;
    job.options.debris.sizeMeters = 2;
    job.options.debris.minPixels = 0;  // the pieces as simulated (Debris.PiecesFarFromTheCamera... scales them)
    job.options.camera.autoFrame = false;
    job.options.camera.position = {0, 25, 60};
    job.options.camera.lookAt = {0, 5, 0};
    renderSequence(job);
    compareWithGolden("debris", job.out);
}

// Our own caches in every form the cache stage writes: `cache --up z` (a +90 degree turn about X in
// the transform, Z-up velocities) and `--nvdb` render the image of the Y-up .vdb, debris (the vel
// grid) included: the Z-up file (a rotated transform) and the .nvdb are not refused. A .nvdb has no
// file metadata: its up axis is given, and it records no framing box. A .vdb records its sources'
// bounds (frame_bounds_min/max, in the file's axes), which an auto-framed camera frames, so the
// Z-up .vdb auto-frames as the Y-up one does; a .nvdb auto-frames its occupied bricks instead. So
// every form is also rendered through the camera the Y-up .vdb's auto-framing places.
TEST(Golden, ZUpAndNanoVdbCachesRenderTheYUpVdbsImage) {
    const std::string dir = tempDir("golden_up");
    const std::string fit = std::string(TORNADO_TEST_DATA_DIR) + "/default_fit.json";
    for (const std::string up : {"y", "z"}) {
        const std::string cmd = std::string(TORNADOVDB_EXE) + " -q cache --fit " + fit + " --frames 1-2 --voxel-size 4 --nvdb --up " +
                                up + " --out " + dir + "/" + up + " >/dev/null";
        ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    }
    const int width = 96, height = 72;
    // Renders frame 2 (the debris's second frame: one step in frame 1's wind) of `file` through
    // `camera`; returns the EXR.
    const auto render = [&](const std::string& file, VolumeUp up, const CameraOptions& camera, const std::string& tag) {
        RenderJob job;
        job.vdb = dir + "/" + file;
        job.frames = "2";
        std::string name = file.substr(0, file.find('.'));
        std::replace(name.begin(), name.end(), '/', '_');
        job.out = dir + "/" + name + (file.find("nvdb") != std::string::npos ? "_nvdb_" : "_vdb_") + tag + ".####.exr";
        job.options.width = width;
        job.options.height = height;
        job.options.samples = 2;
        job.options.debris.count = 60;
        job.options.medium.up = up;
        job.options.camera = camera;
        EXPECT_NO_THROW(renderSequence(job)) << file;
        return job.out.substr(0, job.out.size() - 8) + "0002.exr";
    };
    const CameraOptions autoFramed;
    ASSERT_TRUE(autoFramed.autoFrame);
    const std::string reference = render("y/tornado.####.vdb", VolumeUp::Auto, autoFramed, "auto");
    compareImages("z_vdb_auto_framed", render("z/tornado.####.vdb", VolumeUp::Auto, autoFramed, "auto"), reference);

    // A sequence's auto-framed camera frames its first frame on disk (frame 1).
    const Camera framed(autoFramed, width, height, loadVdbFrame(dir + "/y/tornado.0001.vdb", "", "").framing);
    CameraOptions placed = autoFramed;
    placed.autoFrame = false;
    placed.position = {framed.eye().x, framed.eye().y, framed.eye().z};
    const Vec3f target = framed.eye() + framed.forward() * 100.f;
    placed.lookAt = {target.x, target.y, target.z};
    placed.up = {0, 1, 0};
    const std::string placedReference = render("y/tornado.####.vdb", VolumeUp::Auto, placed, "placed");
    compareImages("y_vdb_placed_as_auto_framed", placedReference, reference);
    struct Case {
        std::string file;
        VolumeUp up;
    };
    const Case cases[] = {{"z/tornado.####.vdb", VolumeUp::Auto},
                          {"y/tornado.####.nvdb", VolumeUp::Auto},
                          {"z/tornado.####.nvdb", VolumeUp::Z}};
    for (const Case& c : cases) {
        std::string name = c.file;
        std::replace(name.begin(), name.end(), '/', '_');
        compareImages(name + "_placed", render(c.file, c.up, placed, "placed"), placedReference);
    }
}

// Foreign grids with rotated voxel axes render by taking rays into index space: an axis
// permutation of a box renders like the box stored unpermuted, and a sphere in any rotated frame
// like the axis-aligned sphere (same world shape; the voxel lattice differs, hence the looser
// test). Shear is still refused.
TEST(Golden, RotatedVoxelAxesRenderTheSameWorldShape) {
    const std::string dir = tempDir("golden_rotated");
    const auto render = [&](const std::string& name, const openvdb::GridBase::Ptr& grid) {
        writeGrids(dir + "/" + name + ".vdb", {grid});
        RenderJob job = goldenJob(dir, name);
        job.options.camera.autoFrame = false;
        job.options.camera.position = {5, 14, 30};
        job.options.camera.lookAt = {0, 4, 0};
        job.options.sun.direction = {0.5, 0.8, 0.3};
        renderSequence(job);
        return job.out;
    };
    // Index (i, j, k) -> world (k, i, j) * 0.25: a box over index [0,31] x [0,15] x [0,23] is the
    // world box over [0,23] x [0,31] x [0,15] voxels of the plain grid.
    auto permuted = fogBox({0, 0, 0}, {31, 15, 23}, 0.5f, 0.25f);
    openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
    m.setRow(0, openvdb::Vec4d(0, 0.25, 0, 0));
    m.setRow(1, openvdb::Vec4d(0, 0, 0.25, 0));
    m.setRow(2, openvdb::Vec4d(0.25, 0, 0, 0));
    permuted->setTransform(openvdb::math::Transform::createLinearTransform(m));
    const std::string plainBox = render("box_plain", fogBox({0, 0, 0}, {23, 31, 15}, 0.5f, 0.25f));
    compareImages("box_permuted", render("box_permuted", permuted), plainBox);

    const std::string plainSphere = render("sphere_plain", fogSphere(3.f, {0, 4, 0}, 0.25f));
    auto turned = fogSphere(3.f, {0, 0, 0}, 0.25f);  // centred on index 0, then turned and moved
    turned->transform().postRotate(0.6, openvdb::math::Y_AXIS);
    turned->transform().postRotate(-0.4, openvdb::math::X_AXIS);
    turned->transform().postTranslate(openvdb::Vec3d(0, 4, 0));
    const std::string rotated = render("sphere_rotated", turned);
    const Pixels a = readExr(plainSphere), b = readExr(rotated);
    ASSERT_EQ(a.v.size(), b.v.size());
    const size_t volumeAlpha = size_t(std::find(a.names.begin(), a.names.end(), "volume.A") - a.names.begin());
    ASSERT_LT(volumeAlpha, a.names.size());
    double sum = 0, alphaA = 0, alphaB = 0;
    for (size_t i = 0; i < a.v.size(); ++i) {
        sum += std::fabs(a.v[i] - b.v[i]) / std::fmax(1.f, std::fabs(a.v[i]));
        if (i % size_t(a.c) == volumeAlpha) {
            alphaA += a.v[i];
            alphaB += b.v[i];
        }
    }
    EXPECT_LT(sum / double(a.v.size()), 2e-3) << "mean relative difference";
    EXPECT_GT(alphaA, 100);  // the sphere covers a good part of the frame
    EXPECT_NEAR(alphaB, alphaA, 0.01 * alphaA) << "the sphere's coverage";

    auto sheared = fogBox({0, 0, 0}, {7, 7, 7}, 1.f, 0.25f);
    openvdb::math::Mat4d shear = openvdb::math::Mat4d::identity();
    shear.setRow(1, openvdb::Vec4d(0.5, 1, 0, 0));
    sheared->setTransform(openvdb::math::Transform::createLinearTransform(shear));
    writeGrids(dir + "/sheared.vdb", {sheared});
    try {
        loadVdbFrame(dir + "/sheared.vdb", "", "");
        ADD_FAILURE() << "a sheared grid loaded";
    } catch (const tornado::InputError& e) {
        EXPECT_NE(std::string(e.what()).find("sheared"), std::string::npos) << e.what();
    }
}

}  // namespace
