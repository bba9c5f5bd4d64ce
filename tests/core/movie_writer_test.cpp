#include "tornado/core/movie_writer.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "../common/movie_probe.h"
#include "../common/scratch_dir.h"
#include "tornado/core/error.h"

using namespace tornado;
namespace fs = std::filesystem;

namespace {

/// A smooth, moving colour pattern (what a render looks like to an encoder).
std::vector<uint8_t> pattern(int w, int h, int frame) {
    std::vector<uint8_t> px(size_t(w) * h * 3);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            uint8_t* p = &px[(size_t(y) * w + x) * 3];
            p[0] = uint8_t(128 + 100 * std::sin(0.05 * (x + 3 * frame)));
            p[1] = uint8_t(255.0 * y / (h - 1));
            p[2] = uint8_t(128 + 90 * std::cos(0.07 * (x + y) - 0.2 * frame));
        }
    return px;
}

/// Names left in `dir` (the movie and any temporary).
std::vector<std::string> entries(const std::string& dir) {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(dir)) out.push_back(e.path().filename().string());
    return out;
}

/// An executable stand-in for ffmpeg.
std::string fakeFfmpeg(const std::string& dir, const std::string& body) {
    const std::string path = dir + "/fake_ffmpeg.sh";
    std::ofstream(path) << "#!/bin/sh\n" << body << "\n";
    chmod(path.c_str(), 0755);
    return path;
}

struct FfmpegOverride {
    explicit FfmpegOverride(const std::string& program) { setenv("TORNADO_FFMPEG", program.c_str(), 1); }
    ~FfmpegOverride() { unsetenv("TORNADO_FFMPEG"); }
};

}  // namespace

TEST(MovieWriter, FramesComeBackWithTheirCountSizeAndPixels) {
    test::ScratchDir dir("movie_ok");
    const std::string path = dir.path() + "/clip.mp4";
    const int w = 96, h = 64, n = 12;
    {
        MovieWriter movie(path, w, h, MovieOptions{24, 18, "veryfast"});
        for (int f = 0; f < n; ++f) movie.addFrame(pattern(w, h, f).data());
        EXPECT_FALSE(fs::exists(path)) << "the movie must not appear before it is finished";
        movie.finish();
        EXPECT_EQ(movie.frames(), n);
    }
    ASSERT_TRUE(fs::exists(path));
    EXPECT_EQ(entries(dir.path()), std::vector<std::string>{"clip.mp4"}) << "temporaries left behind";
    const test::DecodedMovie m = test::decodeMovie(path);
    EXPECT_EQ(m.width, w);
    EXPECT_EQ(m.height, h);
    ASSERT_EQ(m.frames.size(), size_t(n));
    for (int f = 0; f < n; ++f) {
        const std::vector<uint8_t> ref = pattern(w, h, f);
        EXPECT_GE(test::psnr8(ref.data(), m.frames[size_t(f)].data(), ref.size()), 35.0) << "frame " << f;
    }
}

TEST(MovieWriter, OddSizesArePaddedAndImagesAreAccepted) {
    test::ScratchDir dir("movie_odd");
    const std::string path = dir.path() + "/odd.mov";
    ImageF img(63, 41, 4, 0.5f);
    MovieWriter movie(path, 63, 41);
    movie.addFrame(img);
    movie.addFrame(img);
    movie.finish();
    const test::DecodedMovie m = test::decodeMovie(path);
    EXPECT_EQ(m.width, 64);
    EXPECT_EQ(m.height, 42);
    ASSERT_EQ(m.frames.size(), 2u);
    EXPECT_NEAR(m.frames[0][(10 * 64 + 10) * 3], 128, 3);
    EXPECT_THROW(movie.addFrame(img), OutputError);
}

TEST(MovieWriter, MissingFfmpegSaysWhyAndLeavesNothing) {
    test::ScratchDir dir("movie_missing");
    FfmpegOverride fake(dir.path() + "/no_such_ffmpeg");
    try {
        MovieWriter movie(dir.path() + "/a.mp4", 32, 32);
        FAIL() << "expected OutputError";
    } catch (const OutputError& e) {
        const std::string msg = e.what();
        EXPECT_NE(msg.find("a.mp4"), std::string::npos) << msg;
        EXPECT_NE(msg.find("could not be started"), std::string::npos) << msg;
        EXPECT_NE(msg.find("install_deps"), std::string::npos) << msg;
    }
    EXPECT_TRUE(entries(dir.path()).empty());
}

/// Writes 200 frames through a stand-in ffmpeg running `body`; returns the OutputError's message
/// ("" when none was thrown) and checks that only the stand-in is left in the folder.
std::string failingMovie(const test::ScratchDir& dir, const std::string& body) {
    FfmpegOverride fake(fakeFfmpeg(dir.path(), body));
    std::string msg;
    try {
        MovieWriter movie(dir.path() + "/b.mp4", 64, 64);
        for (int f = 0; f < 200; ++f) movie.addFrame(pattern(64, 64, f).data());
        movie.finish();
    } catch (const OutputError& e) {
        msg = e.what();
    }
    EXPECT_EQ(entries(dir.path()), std::vector<std::string>{"fake_ffmpeg.sh"}) << "a movie or temporary was left";
    return msg;
}

TEST(MovieWriter, AFailingFfmpegIsReportedWithItsMessage) {
    test::ScratchDir dir("movie_fail");
    const std::string msg = failingMovie(dir, "head -c 5000 >/dev/null; echo 'Unknown encoder libx264' >&2; exit 1");
    EXPECT_NE(msg.find("b.mp4"), std::string::npos) << msg;
    EXPECT_NE(msg.find("exit status 1"), std::string::npos) << msg;
    EXPECT_NE(msg.find("Unknown encoder libx264"), std::string::npos) << msg;
}

TEST(MovieWriter, AKilledFfmpegLeavesNoMovie) {
    test::ScratchDir dir("movie_killed");
    const std::string msg = failingMovie(dir, "head -c 20000 >/dev/null; kill -9 $$");
    EXPECT_NE(msg.find("killed by signal 9"), std::string::npos) << msg;
}

TEST(MovieWriter, AbandonedMovieLeavesNothing) {
    test::ScratchDir dir("movie_abandon");
    {
        MovieWriter movie(dir.path() + "/d.mp4", 32, 32);
        movie.addFrame(pattern(32, 32, 0).data());
    }  // destroyed without finish(), as when an exception unwinds a sequence
    EXPECT_TRUE(entries(dir.path()).empty());
}
