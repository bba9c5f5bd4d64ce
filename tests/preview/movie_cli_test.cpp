// Movies of rendered sequences end to end (issue 14 and issue 12's "watchable output"): the
// preview's flipbook (`preview --out X.mp4`, `--movie`), `compare --movie`, and what a failed
// ffmpeg leaves (nothing that looks finished, and a message naming why); and the preview's EXRs
// for one and two threads.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <OpenImageIO/imageio.h>

#include "../common/movie_probe.h"
#include "../common/run_tool.h"
#include "../common/scratch_dir.h"
#include "../shape/synthetic_fit.h"
#include "tornado/core/atomic_file.h"
#include "tornado/core/color.h"
#include "tornado/core/image_io.h"
#include "tornado/fit/fit_io.h"
#include "tornado/preview/compare.h"

namespace fs = std::filesystem;
using tornado::test::contains;
using tornado::test::runTool;
using tornado::test::ScratchDir;
using tornado::test::ToolRun;

namespace {

/// A small preview of the synthetic fit: 6 frames, 160x90 (a size H.264 needs no padding for).
const char* kSmall = " --res 160x90 --particles 600 --sheath-particles 150 --skirt-particles 100 --sprites 2";

std::string writeFit(const std::string& dir, int frames) {
    const std::string fit = dir + "/fit.json";
    tornado::writeFitJson(fit, tornado::testing::syntheticFit(frames));
    return fit;
}

/// The EXR's beauty as the movie should show it: 8-bit sRGB, rows top first.
std::vector<uint8_t> beautySrgb8(const std::string& exr, int frame) {
    const tornado::preview::RenderedFrame f = tornado::preview::readRenderedFrame(exr, frame);
    std::vector<uint8_t> out(f.rgb.data().size());
    for (size_t i = 0; i < out.size(); ++i) out[i] = tornado::srgbEncode8(f.rgb.data()[i]);
    return out;
}

/// Every channel of an EXR as floats (empty when unreadable), and its channel names.
std::vector<float> allChannels(const std::string& path, std::vector<std::string>* names = nullptr) {
    auto in = OIIO::ImageInput::open(path);
    std::vector<float> v;
    if (!in) return v;
    const OIIO::ImageSpec& spec = in->spec();
    v.resize(size_t(spec.width) * size_t(spec.height) * size_t(spec.nchannels));
    if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, v.data())) v.clear();
    if (names) *names = spec.channelnames;
    return v;
}

/// Names in `dir`, hidden temporaries included.
std::vector<std::string> entries(const std::string& dir) {
    std::vector<std::string> out;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir, ec)) out.push_back(e.path().filename().string());
    std::sort(out.begin(), out.end());
    return out;
}

/// An executable stand-in for ffmpeg running `body`.
std::string fakeFfmpeg(const std::string& dir, const std::string& body) {
    const std::string path = dir + "/fake_ffmpeg.sh";
    std::ofstream(path) << "#!/bin/sh\n" << body << "\n";
    chmod(path.c_str(), 0755);
    return path;
}

}  // namespace

// The flipbook has every frame, at the preview's size, and each frame is the EXR's beauty as
// its PNG would show it; written alone (--out X.mp4: no EXR) or beside the EXRs (--movie).
TEST(PreviewMovie, FlipbookHasEveryFrameAtItsSizeAndShowsTheExrBeauty) {
    const ScratchDir scratch("tornado_preview_movie");
    const std::string& dir = scratch.path();
    const std::string fit = writeFit(dir, 6);
    const ToolRun both = runTool("-q preview --fit " + fit + " --out '" + dir + "/pv/t.####.exr' --movie" + kSmall);
    ASSERT_EQ(both.code, 0) << both.both;
    EXPECT_TRUE(contains(both.out, dir + "/pv/t.mp4")) << both.out;
    const ToolRun alone = runTool("-q preview --fit " + fit + " --out " + dir + "/flip/flipbook.mp4" + kSmall);
    ASSERT_EQ(alone.code, 0) << alone.both;
    EXPECT_EQ(entries(dir + "/flip"), std::vector<std::string>{"flipbook.mp4"}) << "a movie alone writes no frames";
    EXPECT_TRUE(contains(alone.out, "previewed 6 frame(s)")) << alone.out;
    for (const std::string& movie : {dir + "/pv/t.mp4", dir + "/flip/flipbook.mp4"}) {
        const tornado::test::DecodedMovie m = tornado::test::decodeMovie(movie);
        EXPECT_EQ(m.width, 160) << movie;
        EXPECT_EQ(m.height, 90) << movie;
        ASSERT_EQ(m.frames.size(), 6u) << movie;
        for (int f = 1; f <= 6; ++f) {
            const std::vector<uint8_t> ref = beautySrgb8(tornado::framePath(dir + "/pv", "t", f, "exr"), f);
            ASSERT_EQ(ref.size(), m.frames[size_t(f - 1)].size());
            EXPECT_GE(tornado::test::psnr8(ref.data(), m.frames[size_t(f - 1)].data(), ref.size()), 35.0)
                << movie << " frame " << f;
        }
    }
    // Frames do not come out in another order: frame 1 of the movie is far from EXR frame 6.
    const tornado::test::DecodedMovie m = tornado::test::decodeMovie(dir + "/pv/t.mp4");
    ASSERT_EQ(m.frames.size(), 6u);
    const std::vector<uint8_t> last = beautySrgb8(tornado::framePath(dir + "/pv", "t", 6, "exr"), 6);
    const std::vector<uint8_t> first = beautySrgb8(tornado::framePath(dir + "/pv", "t", 1, "exr"), 1);
    EXPECT_GT(tornado::test::psnr8(first.data(), m.frames[0].data(), first.size()),
              tornado::test::psnr8(last.data(), m.frames[0].data(), last.size()) + 3.0);
}

// ffmpeg missing (not on PATH, or a path that does not exist), failing (exit 1) or killed: the
// preview exits 4 naming the movie and why, and leaves no movie nor temporary. A missing ffmpeg
// is found before any frame is drawn, so nothing at all is written.
TEST(PreviewMovie, AFailedFfmpegLeavesNoMovieAndSaysWhy) {
    const ScratchDir scratch("tornado_preview_movie_fail");
    const std::string& dir = scratch.path();
    const std::string fit = writeFit(dir, 6);
    const std::string args = " preview --fit " + fit + kSmall;
    // `env VARS tornadovdb ...` through the shell (the tool by its absolute path: PATH only
    // steers where it looks for ffmpeg); `out` is shell text.
    const auto failing = [&](const std::string& env, const std::string& out) {
        const std::string cmd = "env " + env + " " + std::string(TORNADOVDB_EXE) + " -q" + args + " --out " + out;
        ToolRun r;
        FILE* p = popen((cmd + " 2>&1; echo \"exit=$?\"").c_str(), "r");
        char buf[4096];
        for (size_t n; p && (n = std::fread(buf, 1, sizeof buf, p)) > 0;) r.both.append(buf, n);
        if (p) pclose(p);
        const size_t at = r.both.rfind("exit=");
        r.code = at == std::string::npos ? -1 : std::stoi(r.both.substr(at + 5));
        return r;
    };
    const auto leftIn = [](const std::string& d) {
        const std::vector<std::string> e = entries(d);
        return e.empty() ? std::string("nothing") : e.front() + " (" + std::to_string(e.size()) + " entries)";
    };
    {
        fs::create_directories(dir + "/nopath");
        const ToolRun r = failing("PATH=/nonexistent", dir + "/nopath/flip.mp4");
        EXPECT_EQ(r.code, 4) << r.both;
        EXPECT_TRUE(contains(r.both, "flip.mp4")) << r.both;
        EXPECT_TRUE(contains(r.both, "could not be started")) << r.both;
        EXPECT_TRUE(contains(r.both, "install_deps")) << r.both;
        EXPECT_TRUE(entries(dir + "/nopath").empty()) << leftIn(dir + "/nopath");
    }
    {  // beside EXRs: refused before the first frame, so no EXR either
        fs::create_directories(dir + "/missing");
        const ToolRun r =
            failing("TORNADO_FFMPEG=" + dir + "/no_such_ffmpeg", "'" + dir + "/missing/t.####.exr' --movie");
        EXPECT_EQ(r.code, 4) << r.both;
        EXPECT_TRUE(contains(r.both, "t.mp4")) << r.both;
        EXPECT_TRUE(contains(r.both, "no_such_ffmpeg")) << r.both;
        EXPECT_TRUE(entries(dir + "/missing").empty()) << leftIn(dir + "/missing");
    }
    const std::string fakes = dir + "/fakes";
    fs::create_directories(fakes);
    {
        const std::string fake =
            fakeFfmpeg(fakes, "head -c 30000 >/dev/null; echo 'Unknown encoder libx264' >&2; exit 1");
        fs::create_directories(dir + "/exit1");
        const ToolRun r = failing("TORNADO_FFMPEG=" + fake, dir + "/exit1/flip.mp4");
        EXPECT_EQ(r.code, 4) << r.both;
        EXPECT_TRUE(contains(r.both, "flip.mp4")) << r.both;
        EXPECT_TRUE(contains(r.both, "exit status 1")) << r.both;
        EXPECT_TRUE(contains(r.both, "Unknown encoder libx264")) << r.both;
        EXPECT_TRUE(entries(dir + "/exit1").empty()) << leftIn(dir + "/exit1");
    }
    {
        const std::string fake = fakeFfmpeg(fakes, "head -c 50000 >/dev/null; kill -9 $$");
        fs::create_directories(dir + "/killed");
        const ToolRun r = failing("TORNADO_FFMPEG=" + fake, "'" + dir + "/killed/t.####.exr' --movie");
        EXPECT_EQ(r.code, 4) << r.both;
        EXPECT_TRUE(contains(r.both, "t.mp4")) << r.both;
        EXPECT_TRUE(contains(r.both, "killed by signal 9")) << r.both;
        for (const std::string& e : entries(dir + "/killed"))
            EXPECT_TRUE(e.size() > 4 && e.substr(e.size() - 4) == ".exr" && e[0] != '.')
                << "only finished EXR frames may be left, found " << e;
    }
}

// The preview's EXRs are a pure function of the options and the frame: every channel of every
// frame is the same with one thread as with two (the header's date and timings aside).
TEST(PreviewMovie, ExrsAreIdenticalForOneAndTwoThreads) {
    const ScratchDir scratch("tornado_preview_threads");
    const std::string& dir = scratch.path();
    const std::string fit = writeFit(dir, 5);
    for (const char* t : {"1", "2"}) {
        const ToolRun r = runTool(std::string("-q --threads ") + t + " preview --fit " + fit + " --out '" + dir + "/t" +
                                  t + "/p.####.exr' --frames 2-5 --res 200x120 --particles 1500 --sprites 3");
        ASSERT_EQ(r.code, 0) << r.both;
    }
    for (int f = 2; f <= 5; ++f) {
        std::vector<std::string> names;
        const std::vector<float> one = allChannels(tornado::framePath(dir + "/t1", "p", f, "exr"), &names);
        const std::vector<float> two = allChannels(tornado::framePath(dir + "/t2", "p", f, "exr"));
        ASSERT_FALSE(one.empty()) << "frame " << f;
        EXPECT_EQ(names.size(), 16u) << "beauty RGBA, Z, volume RGBA, ground RGB, debris RGB, and the deck's funnel.A";
        EXPECT_TRUE(one == two) << "frame " << f << " differs between 1 and 2 threads";
    }
}

// compare --movie: preview | render and input | render over every frame both sequences have
// (not only --frames), the input scaled to the render's height, each frame the two beside.
TEST(CompareMovie, WritesPreviewAndInputBesideTheRenderForEveryFrame) {
    const ScratchDir scratch("tornado_compare_movie");
    const std::string& dir = scratch.path();
    const std::string fit = writeFit(dir, 4);
    // The same frames twice (a render stand-in): the preview's own EXRs.
    ASSERT_EQ(runTool("-q preview --fit " + fit + " --out '" + dir + "/p/tornado.####.exr'" + kSmall).code, 0);
    ASSERT_EQ(
        runTool("-q preview --fit " + fit + " --out '" + dir + "/r/tornado.####.exr'" + kSmall + " --sun-dir 0.3,0.8,0")
            .code,
        0);
    // Footage of another size (the fit's 480x360 would be scaled to 90 rows): a flat colour.
    fs::create_directories(dir + "/clip");
    for (int f = 1; f <= 4; ++f)
        tornado::writeImage8(tornado::framePath(dir + "/clip", "frame", f, "png"),
                             tornado::ImageF(240, 180, 3, 0.25f * float(f)));
    const ToolRun r = runTool("-q compare --preview " + dir + "/p --render " + dir + "/r --frames 2 --out " + dir +
                              "/cmp --footage '" + dir + "/clip/frame.####.png' --movie");
    ASSERT_EQ(r.code, 0) << r.both;
    EXPECT_TRUE(contains(r.out, "preview_vs_render.mp4 (4 frames)")) << r.out;
    const tornado::test::DecodedMovie pr = tornado::test::decodeMovie(dir + "/cmp/preview_vs_render.mp4");
    EXPECT_EQ(pr.width, 2 * 160 + 4);
    EXPECT_EQ(pr.height, 90);
    ASSERT_EQ(pr.frames.size(), 4u);
    const tornado::test::DecodedMovie ir = tornado::test::decodeMovie(dir + "/cmp/input_vs_render.mp4");
    EXPECT_EQ(ir.width, 120 + 4 + 160);  // 240x180 scaled to 120x90
    EXPECT_EQ(ir.height, 90);
    ASSERT_EQ(ir.frames.size(), 4u);
    for (int f = 1; f <= 4; ++f) {
        // The right-hand panel is the render's beauty (below the label, above the frame number).
        const std::vector<uint8_t> ref = beautySrgb8(tornado::framePath(dir + "/r", "tornado", f, "exr"), f);
        const auto panelPsnr = [&](const tornado::test::DecodedMovie& m, int x0) {
            std::vector<uint8_t> a, b;
            for (int y = 24; y < 90 - 24; ++y)
                for (int x = 0; x < 160; ++x)
                    for (int c = 0; c < 3; ++c) {
                        a.push_back(ref[(size_t(y) * 160 + size_t(x)) * 3 + size_t(c)]);
                        b.push_back(
                            m.frames[size_t(f - 1)][(size_t(y) * size_t(m.width) + size_t(x0 + x)) * 3 + size_t(c)]);
                    }
            return tornado::test::psnr8(a.data(), b.data(), a.size());
        };
        EXPECT_GE(panelPsnr(pr, 164), 35.0) << "preview_vs_render frame " << f;
        EXPECT_GE(panelPsnr(ir, 124), 35.0) << "input_vs_render frame " << f;
        // The input panel is the clip's grey of that frame (its middle, away from the labels).
        const uint8_t grey = ir.frames[size_t(f - 1)][(size_t(45) * size_t(ir.width) + 60) * 3];
        EXPECT_NEAR(grey, std::lround(0.25 * f * 255), 3) << "frame " << f;
    }
}
