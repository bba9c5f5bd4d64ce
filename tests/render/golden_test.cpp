// Small golden EXRs compared with idiff-style thresholds: a channel value fails above 0.004
// (relative to max(1, |expected|)); the image fails when more than 0.02% of values fail or any
// exceeds 0.012. On failure actual/expected/diff EXRs are written and their paths printed.
// TORNADO_UPDATE_GOLDENS=1 rewrites the goldens instead (tools/render/update_goldens.sh).
#include <gtest/gtest.h>
#include <OpenImageIO/imageio.h>

#include <cmath>
#include <cstdlib>

#include "render_test_util.h"
#include "tornado/render/render_sequence.h"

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

void compareWithGolden(const std::string& name, const std::string& actualPath) {
    const std::string golden = kGoldenDir + "/" + name + ".exr";
    if (std::getenv("TORNADO_UPDATE_GOLDENS")) {
        fs::create_directories(kGoldenDir);
        fs::copy_file(actualPath, golden, fs::copy_options::overwrite_existing);
        std::printf("updated golden %s\n", golden.c_str());
        return;
    }
    const Pixels e = readExr(golden), a = readExr(actualPath);
    ASSERT_FALSE(e.v.empty()) << "missing golden " << golden << " (run tools/render/update_goldens.sh)";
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
    job.options.camera.autoFrame = false;
    job.options.camera.position = {0, 25, 60};
    job.options.camera.lookAt = {0, 5, 0};
    renderSequence(job);
    compareWithGolden("debris", job.out);
}

}  // namespace
