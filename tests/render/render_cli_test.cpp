// `tornadovdb render` end to end: good renders, and bad input refused with clear messages, a
// non-zero exit and no half-written EXR.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <fstream>
#include <sstream>

#include <OpenImageIO/imageio.h>
#include <nlohmann/json.hpp>

#include "../common/movie_probe.h"
#include "render_test_util.h"
#include "tornado/core/color.h"

using namespace rtest;

namespace {

struct CliRun {
    int code;
    std::string err;
};

CliRun runRender(const std::string& args, const std::string& dir) {
    const std::string errPath = dir + "/stderr.txt";
    const std::string cmd = std::string(TORNADOVDB_EXE) + " -q render " + args + " >" + dir + "/stdout.txt 2>" + errPath;
    const int status = std::system(cmd.c_str());
    std::ifstream in(errPath);
    std::stringstream ss;
    ss << in.rdbuf();
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, ss.str()};
}

bool onlyFinishedFiles(const std::string& dir) {
    for (const auto& e : fs::recursive_directory_iterator(dir))
        if (e.path().filename().string().find(".tmp") != std::string::npos) return false;
    return true;
}

TEST(RenderCli, RendersAnyFogVolumeWithDefaultCamera) {
    const std::string dir = tempDir("cli_ok");
    writeGrids(dir + "/s.vdb", {fogSphere(2.f, {1, 2, 3}, 0.2f)});
    const CliRun r = runRender("--vdb " + dir + "/s.vdb --out " + dir + "/s.exr --res 48x32 --spp 1 --png", dir);
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_TRUE(fs::exists(dir + "/s.exr"));
    EXPECT_TRUE(fs::exists(dir + "/s.png"));
}

// --debris-obj alone would render no debris and say nothing (the count defaults to 0): refused.
TEST(RenderCli, DebrisMeshWithoutACountIsRefusedAndWithOneIsDrawn) {
    const std::string dir = tempDir("cli_debris_obj");
    writeGrids(dir + "/s.vdb", {fogSphere(3.f, {0, 6, 0}, 0.5f), vortexVel(30.f, 30.f, 1.f)});
    std::ofstream(dir + "/cube.obj") << "v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv -1 -1 1\nv 1 -1 1\nv 1 1 1\nv -1 1 1\n"
                                        "f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\n"
                                        "f 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n";
    const std::string common = "--vdb " + dir + "/s.vdb --res 64x48 --spp 1 --position 0,20,60 --look-at 0,4,0 --debris-obj " +
                               dir + "/cube.obj --debris-size 3 ";
    CliRun r = runRender(common + "--out " + dir + "/none.exr", dir);
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find("tornadovdb render: error:"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("--debris N"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir + "/none.exr"));
    r = runRender(common + "--debris 40 --out " + dir + "/some.exr", dir);
    ASSERT_EQ(r.code, 0) << r.err;
    auto in = OIIO::ImageInput::open(dir + "/some.exr");
    ASSERT_TRUE(in);
    const int c = in->spec().channelindex("debris.R");
    ASSERT_GE(c, 0);
    std::vector<float> v(size_t(64 * 48));
    in->read_image(0, 0, c, c + 1, OIIO::TypeDesc::FLOAT, v.data());
    EXPECT_GT(std::count_if(v.begin(), v.end(), [](float x) { return x > 0; }), 0) << "no debris drawn";
}

TEST(RenderCli, RefusesAVdbWithoutAFloatGrid) {
    const std::string dir = tempDir("cli_nofloat");
    writeGrids(dir + "/v.vdb", {vortexVel(4.f, 4.f, 1.f)});
    const CliRun r = runRender("--vdb " + dir + "/v.vdb --out " + dir + "/v.exr --res 32x32", dir);
    EXPECT_EQ(r.code, 3);
    EXPECT_NE(r.err.find("no float grid"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("v.vdb"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir + "/v.exr"));
}

TEST(RenderCli, RefusesNonUniformVoxels) {
    const std::string dir = tempDir("cli_nonuniform");
    auto g = fogBox({0, 0, 0}, {7, 7, 7}, 1.f, 1.f);
    openvdb::math::Mat4d m = openvdb::math::Mat4d::identity();
    m.preScale(openvdb::Vec3d(1, 2, 1));
    g->setTransform(openvdb::math::Transform::createLinearTransform(m));
    writeGrids(dir + "/n.vdb", {g});
    const CliRun r = runRender("--vdb " + dir + "/n.vdb --out " + dir + "/n.exr --res 32x32", dir);
    EXPECT_EQ(r.code, 3);
    EXPECT_NE(r.err.find("not uniform"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("density"), std::string::npos) << r.err;
}

TEST(RenderCli, NamesAMissingGrid) {
    const std::string dir = tempDir("cli_grid");
    writeGrids(dir + "/s.vdb", {fogSphere(2.f, {0, 0, 0}, 0.5f)});
    const CliRun r = runRender("--vdb " + dir + "/s.vdb --grid smoke --out " + dir + "/s.exr --res 32x32", dir);
    EXPECT_EQ(r.code, 3);
    EXPECT_NE(r.err.find("'smoke'"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("density (float)"), std::string::npos) << r.err;
}

TEST(RenderCli, RefusesAbsurdResolutionsAndSampleCounts) {
    const std::string dir = tempDir("cli_absurd");
    writeGrids(dir + "/s.vdb", {fogSphere(2.f, {0, 0, 0}, 0.5f)});
    const std::string base = "--vdb " + dir + "/s.vdb --out " + dir + "/s.exr ";
    CliRun r = runRender(base + "--res 16000x16000", dir);
    EXPECT_EQ(r.code, 5) << r.err;
    EXPECT_NE(r.err.find("GB"), std::string::npos) << r.err;
    r = runRender(base + "--res 100000x10", dir);
    EXPECT_EQ(r.code, 2) << r.err;
    r = runRender(base + "--res 32x32 --spp 10000000", dir);
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find("samples"), std::string::npos) << r.err;
    r = runRender(base + "--res 32x32 --seed 3000000000", dir);  // beyond the header's int
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_NE(r.err.find("seed 3000000000 is outside [0, 2147483647]"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir + "/s.exr"));
}

TEST(RenderCli, AMissingFrameIsNamedAndNothingIsWritten) {
    const std::string dir = tempDir("cli_missing");
    writeGrids(dir + "/t.0001.vdb", {fogSphere(2.f, {0, 0, 0}, 0.5f)});
    writeGrids(dir + "/t.0003.vdb", {fogSphere(2.f, {0, 0, 0}, 0.5f)});
    const CliRun r = runRender("--vdb '" + dir + "/t.####.vdb' --frames 1-3 --out '" + dir + "/out/t.####.exr' --res 32x32", dir);
    EXPECT_EQ(r.code, 3);
    EXPECT_NE(r.err.find("frame 2"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("t.0002.vdb"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir + "/out/t.0001.exr"));
    EXPECT_TRUE(onlyFinishedFiles(dir));
}

TEST(RenderCli, SequenceWritesEveryFrameWithMetadata) {
    const std::string dir = tempDir("cli_seq");
    for (int f = 1; f <= 2; ++f) writeGrids(dir + "/t.000" + std::to_string(f) + ".vdb", {fogSphere(2.f, {0, 2, 0}, 0.5f)});
    const CliRun r = runRender("--vdb '" + dir + "/t.####.vdb' --frames 1-2 --out '" + dir + "/out/t.####.exr' --res 32x24 --debris 5 --seed 17", dir);
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_TRUE(fs::exists(dir + "/out/t.0001.exr"));
    EXPECT_TRUE(fs::exists(dir + "/out/t.0002.exr"));
    EXPECT_TRUE(onlyFinishedFiles(dir));
    // The header says what made the frame: frame, samples, source cache, sampler, mode, cameras.
    const auto header = [](const std::string& path) {
        auto in = OIIO::ImageInput::open(path);
        EXPECT_TRUE(in) << path;
        return in ? in->spec() : OIIO::ImageSpec();
    };
    const OIIO::ImageSpec spec = header(dir + "/out/t.0002.exr");
    EXPECT_EQ(spec.get_int_attribute("tornado:frame"), 2);
    EXPECT_EQ(spec.get_int_attribute("tornado:samples"), 4);  // the default
    // The seed is an int like the samples, not a string.
    ASSERT_NE(spec.find_attribute("tornado:seed"), nullptr);
    EXPECT_EQ(spec.find_attribute("tornado:seed")->type(), OIIO::TypeDesc::INT);
    EXPECT_EQ(spec.get_int_attribute("tornado:seed"), 17);
    EXPECT_NE(spec.get_string_attribute("tornado:sourceCache").find("t.0002.vdb"), std::string::npos);
    EXPECT_EQ(spec.get_string_attribute("tornado:sampler"), "blocks");
    EXPECT_EQ(spec.get_string_attribute("tornado:volumeMode"), "march+cache");
    EXPECT_EQ(spec.get_string_attribute("compression"), "zip");
    EXPECT_NE(spec.find_attribute("worldToCamera"), nullptr);
    EXPECT_NE(spec.find_attribute("worldToNDC"), nullptr);
    EXPECT_GE(spec.channelindex("Z"), 0);
    // -v prints each frame's phases; the NanoVDB sampler is recorded as such.
    const std::string cmd = std::string(TORNADOVDB_EXE) + " -v render --vdb '" + dir + "/t.0001.vdb' --out '" + dir +
                            "/nano.exr' --res 32x24 --sampler nanovdb >/dev/null 2>'" + dir + "/verbose.txt'";
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    std::ifstream verbose(dir + "/verbose.txt");
    std::stringstream log;
    log << verbose.rdbuf();
    for (const char* phase : {"frame 1: read ", "prepare ", "light cache ", "march ", "write "})
        EXPECT_NE(log.str().find(phase), std::string::npos) << phase << " in:\n" << log.str();
    EXPECT_EQ(header(dir + "/nano.exr").get_string_attribute("tornado:sampler"), "nanovdb");
}

// A sequence rendered in one process (each frame's EXR written while the next renders) equals the
// same frames rendered one process each, pixel for pixel, and each frame is its own.
TEST(RenderCli, SequenceInOneProcessMatchesFrameByFrame) {
    const std::string dir = tempDir("cli_seq_async");
    for (int f = 1; f <= 3; ++f)
        writeGrids(dir + "/t.000" + std::to_string(f) + ".vdb", {fogSphere(1.5f, {float(f) - 2.f, 2, 0}, 0.25f)});
    const std::string common = " --res 48x32 --spp 2 --debris 6 --position 0,2,12 --look-at 0,2,0";
    ASSERT_EQ(runRender("--vdb '" + dir + "/t.####.vdb' --frames 1-3 --out '" + dir + "/seq/t.####.exr'" + common, dir).code, 0);
    const auto pixels = [](const std::string& path) {
        auto in = OIIO::ImageInput::open(path);
        EXPECT_TRUE(in) << path;
        std::vector<float> v;
        if (!in) return v;
        const OIIO::ImageSpec& spec = in->spec();
        v.resize(size_t(spec.width) * spec.height * spec.nchannels);
        in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, v.data());
        return v;
    };
    std::vector<std::vector<float>> seq;
    for (int f = 1; f <= 3; ++f) {
        const std::string one = dir + "/one/t.000" + std::to_string(f) + ".exr";
        ASSERT_EQ(runRender("--vdb '" + dir + "/t.####.vdb' --frames " + std::to_string(f) + " --out '" + dir +
                                "/one/t.####.exr'" + common,
                            dir)
                      .code,
                  0);
        seq.push_back(pixels(dir + "/seq/t.000" + std::to_string(f) + ".exr"));
        const std::vector<float> alone = pixels(one);
        ASSERT_FALSE(alone.empty());
        EXPECT_EQ(seq.back(), alone) << "frame " << f;
    }
    EXPECT_NE(seq[0], seq[1]);  // the frames differ (the sphere moves), so a mix-up would show
    EXPECT_NE(seq[1], seq[2]);
}

// --movie: the sequence's H.264 movie beside its frames (t.mp4), every frame at the render's
// size showing the EXR's beauty (sRGB, as the PNGs); --out X.mp4 writes the movie alone. A
// failing ffmpeg exits 4 naming why and leaves no movie.
TEST(RenderCli, MovieBesideTheFramesShowsTheirBeautyAndAFailedFfmpegLeavesNone) {
    const std::string dir = tempDir("cli_movie");
    for (int f = 1; f <= 4; ++f)
        writeGrids(dir + "/t.000" + std::to_string(f) + ".vdb",
                   {fogSphere(1.5f, {0.4f * float(f) - 1.f, 2, 0}, 0.25f)});
    const std::string common = " --res 64x48 --spp 1 --position 0,2,12 --look-at 0,2,0";
    ASSERT_EQ(runRender("--vdb '" + dir + "/t.####.vdb' --out '" + dir + "/seq/t.####.exr' --movie" + common, dir).code,
              0);
    ASSERT_EQ(runRender("--vdb '" + dir + "/t.####.vdb' --frames 1-4 --out " + dir + "/alone/r.mp4" + common, dir).code,
              0);
    EXPECT_FALSE(fs::exists(dir + "/alone/r.0001.exr"));
    for (const std::string& movie : {dir + "/seq/t.mp4", dir + "/alone/r.mp4"}) {
        const tornado::test::DecodedMovie m = tornado::test::decodeMovie(movie);
        EXPECT_EQ(m.width, 64) << movie;
        EXPECT_EQ(m.height, 48) << movie;
        ASSERT_EQ(m.frames.size(), 4u) << movie;
        for (int f = 1; f <= 4; ++f) {
            auto in = OIIO::ImageInput::open(dir + "/seq/t.000" + std::to_string(f) + ".exr");
            ASSERT_TRUE(in);
            std::vector<float> rgb(64 * 48 * 3);
            ASSERT_TRUE(in->read_image(0, 0, 0, 3, OIIO::TypeDesc::FLOAT, rgb.data()));
            std::vector<uint8_t> ref(rgb.size());
            for (size_t i = 0; i < rgb.size(); ++i) ref[i] = tornado::srgbEncode8(rgb[i]);
            EXPECT_GE(tornado::test::psnr8(ref.data(), m.frames[size_t(f - 1)].data(), ref.size()), 35.0)
                << movie << " frame " << f;
        }
    }
    const std::string fake = dir + "/fake_ffmpeg.sh";
    std::ofstream(fake) << "#!/bin/sh\nhead -c 4000 >/dev/null\necho 'Conversion failed!' >&2\nexit 1\n";
    fs::permissions(fake, fs::perms::owner_all);
    const std::string cmd = "TORNADO_FFMPEG='" + fake + "' " + std::string(TORNADOVDB_EXE) + " -q render --vdb '" +
                            dir + "/t.####.vdb' --out " + dir + "/bad/r.mp4" + common + " 2>'" + dir + "/bad.txt'";
    const int status = std::system(cmd.c_str());
    EXPECT_EQ(WIFEXITED(status) ? WEXITSTATUS(status) : -1, 4);
    std::ifstream err(dir + "/bad.txt");
    std::stringstream msg;
    msg << err.rdbuf();
    EXPECT_NE(msg.str().find("r.mp4"), std::string::npos) << msg.str();
    EXPECT_NE(msg.str().find("exit status 1"), std::string::npos) << msg.str();
    EXPECT_NE(msg.str().find("Conversion failed!"), std::string::npos) << msg.str();
    EXPECT_TRUE(fs::is_empty(dir + "/bad")) << "no movie and no temporary may be left";
}

// Without geometry, pixels whose rays cannot reach the volume skip the march; with a ground plane
// (out of view here: the camera looks up) every pixel is traced. Both must give the same image,
// so the skipped region can never cut into the volume.
TEST(RenderCli, PixelsThatCannotSeeTheVolumeMatchTracedOnes) {
    const std::string dir = tempDir("cli_cull");
    writeGrids(dir + "/s.vdb", {fogSphere(1.f, {1.5f, 10.3f, 6.4f}, 0.1f)});  // small, right of centre
    const std::string common = "--vdb '" + dir + "/s.vdb' --res 96x64 --spp 3 --position 0,2,12 --look-at 0,20,0";
    ASSERT_EQ(runRender(common + " --no-ground --out '" + dir + "/culled.exr'", dir).code, 0);
    ASSERT_EQ(runRender(common + " --out '" + dir + "/traced.exr'", dir).code, 0);
    const auto pixels = [](const std::string& path, int& nch) {
        auto in = OIIO::ImageInput::open(path);
        EXPECT_TRUE(in) << path;
        std::vector<float> v;
        if (!in) return v;
        nch = in->spec().nchannels;
        v.resize(size_t(in->spec().width) * in->spec().height * nch);
        in->read_image(0, 0, 0, nch, OIIO::TypeDesc::FLOAT, v.data());
        return v;
    };
    int nc = 0, nt = 0;
    const std::vector<float> culled = pixels(dir + "/culled.exr", nc), traced = pixels(dir + "/traced.exr", nt);
    ASSERT_EQ(nc, nt);
    ASSERT_EQ(culled.size(), traced.size());
    EXPECT_EQ(culled, traced);
    size_t covered = 0;  // the volume is in view (alpha > 0 somewhere) but not everywhere
    for (size_t i = 3; i < culled.size(); i += size_t(nc)) covered += culled[i] > 0;
    EXPECT_GT(covered, 0u);
    EXPECT_LT(covered, culled.size() / size_t(nc) / 2);
}

// --zip-level trades write speed for size: the same pixels at every level, fewer bytes at 9 than
// at 1; outside [1, 9] it is refused before anything is written.
TEST(RenderCli, ZipLevelChangesTheSizeNotThePixels) {
    const std::string dir = tempDir("cli_zip_level");
    writeGrids(dir + "/s.vdb", {fogSphere(2.f, {0, 2, 0}, 0.25f)});
    const std::string common = "--vdb '" + dir + "/s.vdb' --res 96x64 --spp 2";
    ASSERT_EQ(runRender(common + " --zip-level 1 --out '" + dir + "/z1.exr'", dir).code, 0);
    ASSERT_EQ(runRender(common + " --zip-level 9 --out '" + dir + "/z9.exr'", dir).code, 0);
    const auto pixels = [](const std::string& path) {
        auto in = OIIO::ImageInput::open(path);
        EXPECT_TRUE(in) << path;
        std::vector<float> v;
        if (!in) return v;
        v.resize(size_t(in->spec().width) * in->spec().height * in->spec().nchannels);
        in->read_image(0, 0, 0, in->spec().nchannels, OIIO::TypeDesc::FLOAT, v.data());
        return v;
    };
    EXPECT_EQ(pixels(dir + "/z1.exr"), pixels(dir + "/z9.exr"));
    EXPECT_GT(fs::file_size(dir + "/z1.exr"), fs::file_size(dir + "/z9.exr"));
    const CliRun bad = runRender(common + " --zip-level 0 --out '" + dir + "/z0.exr'", dir);
    EXPECT_EQ(bad.code, 2) << bad.err;
    EXPECT_NE(bad.err.find("render.aovs.zip_level 0 is outside [1, 9] (--zip-level)"), std::string::npos) << bad.err;
    EXPECT_FALSE(fs::exists(dir + "/z0.exr"));
}

// render.medium.sampler in a scene: the `render SCENE.json` form renders with it and writes it
// into the effective scene; an unknown name is refused naming the key, the value and the choices.
TEST(RenderCli, SceneSamplerIsUsedAndWrittenAndABadOneIsRefused) {
    const std::string dir = tempDir("cli_scene_sampler");
    writeGrids(dir + "/s.vdb", {fogSphere(2.f, {0, 0, 0}, 0.5f)});
    const auto scene = [&](const std::string& name, const std::string& sampler) {
        const std::string path = dir + "/" + name + ".json";
        std::ofstream(path) << R"({"version": 1, "name": ")" << name << R"(", "output": ")" << dir << "/" << name
                            << R"(", "render": {"vdb": "s.vdb", "width": 32, "height": 24, "samples": 1,
                                  "medium": {"sampler": ")" << sampler << R"("}}})";
        return path;
    };
    CliRun r = runRender(scene("nano", "nanovdb"), dir);
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_TRUE(fs::exists(dir + "/nano/render/render.exr"));
    std::ifstream resolved(dir + "/nano/scene.resolved.json");
    const nlohmann::json j = nlohmann::json::parse(resolved);
    EXPECT_EQ(j["render"]["medium"]["sampler"], "nanovdb") << j["render"].dump();
    r = runRender(scene("bad", "nanovbd"), dir);
    EXPECT_EQ(r.code, 3) << r.err;
    EXPECT_NE(r.err.find("bad.json"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("$.render.medium.sampler: expected one of \"auto\", \"blocks\", \"nanovdb\", found "
                         "\"nanovbd\" (did you mean \"nanovdb\"?)"),
              std::string::npos)
        << r.err;
    EXPECT_FALSE(fs::exists(dir + "/bad"));
    // render.aovs.zip_level: read, written into the effective scene, range-checked by key.
    const auto zipScene = [&](const std::string& name, int level) {
        const std::string path = dir + "/" + name + ".json";
        std::ofstream(path) << R"({"version": 1, "name": ")" << name << R"(", "output": ")" << dir << "/" << name
                            << R"(", "render": {"vdb": "s.vdb", "width": 32, "height": 24, "samples": 1,
                                  "aovs": {"zip_level": )" << level << "}}}";
        return path;
    };
    r = runRender(zipScene("zip1", 1), dir);
    ASSERT_EQ(r.code, 0) << r.err;
    std::ifstream zipResolved(dir + "/zip1/scene.resolved.json");
    EXPECT_EQ(nlohmann::json::parse(zipResolved)["render"]["aovs"]["zip_level"], 1);
    r = runRender(zipScene("zip12", 12), dir);
    EXPECT_EQ(r.code, 3) << r.err;
    EXPECT_NE(r.err.find("$.render.aovs.zip_level"), std::string::npos) << r.err;
}

}  // namespace
