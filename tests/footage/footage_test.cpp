#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>

#include "tornado/core/error.h"
#include "tornado/core/image_io.h"
#include "tornado/footage/footage.h"
#include "tornado/synth/synth_clip.h"

using namespace tornado;
namespace fs = std::filesystem;

namespace {

/// One small synthetic clip (mp4 + PNG sequence) shared by the tests of this file.
class FootageTest : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        dir_ = fs::temp_directory_path() / ("tornadovdb_footage_" + std::to_string(getpid()));
        fs::remove_all(dir_);
        opts_.width = 160;
        opts_.height = 120;
        opts_.frames = 10;
        opts_.fps = 12;
        opts_.crf = 18;
        mp4_ = writeSynthClip((dir_ / "mp4").string(), opts_).clip;
        SynthOptions png = opts_;
        png.video = false;
        seq_ = writeSynthClip((dir_ / "seq").string(), png).clip;
    }
    static void TearDownTestSuite() { fs::remove_all(dir_); }
    static fs::path dir_;
    static SynthOptions opts_;
    static std::string mp4_, seq_;
};
fs::path FootageTest::dir_;
SynthOptions FootageTest::opts_;
std::string FootageTest::mp4_, FootageTest::seq_;

double rmse(const ImageF& a, const ImageF& b) {
    double s = 0;
    for (size_t i = 0; i < a.data().size(); ++i) s += double(a.data()[i] - b.data()[i]) * (a.data()[i] - b.data()[i]);
    return std::sqrt(s / double(a.data().size()));
}

std::string errorOf(const std::function<void()>& f) {
    try {
        f();
    } catch (const InputError& e) {
        return e.what();
    }
    return "(no InputError)";
}

}  // namespace

TEST_F(FootageTest, Mp4KeepsFrameCountRateAndPixels) {
    Footage clip(mp4_, FootageOptions{"all", 0, 0});
    EXPECT_FALSE(clip.isSequence());
    EXPECT_EQ(clip.sourceLastFrame(), 10);
    EXPECT_EQ(clip.frameNumbers().size(), 10u);
    EXPECT_NEAR(clip.fps(), 12.0, 1e-9);
    EXPECT_EQ(clip.width(), 160);
    EXPECT_EQ(clip.height(), 120);
    // Frame 7 of the decoded video is close to rendered frame 7 and far from frame 1.
    const ImageF f7 = clip.read(7);
    const SynthFrame truth7 = renderSynthFrame(opts_, 7), truth1 = renderSynthFrame(opts_, 1);
    EXPECT_LT(rmse(f7, truth7.image), 0.03);
    EXPECT_LT(rmse(f7, truth7.image), rmse(f7, truth1.image));
}

TEST_F(FootageTest, LastFramesAreDecodedNotRepeated) {
    // OpenImageIO's ffmpeg reader leaves the decoder's delayed frames undrained; Footage must
    // still return every frame's own pixels up to the end of the clip.
    Footage clip(mp4_, FootageOptions{"all", 0, 0});
    for (int f = 7; f <= 10; ++f) {
        const ImageF img = clip.read(f);
        const double own = rmse(img, renderSynthFrame(opts_, f).image);
        const double before = rmse(img, renderSynthFrame(opts_, f - 1).image);
        EXPECT_LT(own, before) << "frame " << f << " looks like frame " << f - 1;
    }
}

TEST_F(FootageTest, RangeSelectionKeepsSourceNumbers) {
    Footage clip(mp4_, FootageOptions{"3-9x3", 0, 0});
    EXPECT_EQ(clip.frameNumbers(), (std::vector<int>{3, 6, 9}));
    const ImageF f6 = clip.read(6);
    EXPECT_LT(rmse(f6, renderSynthFrame(opts_, 6).image), 0.03);
}

TEST_F(FootageTest, WorkingWidthDownscalesKeepingAspect) {
    Footage clip(mp4_, FootageOptions{"1", 80, 0});
    EXPECT_EQ(clip.width(), 80);
    EXPECT_EQ(clip.height(), 60);
    EXPECT_EQ(clip.read(1).width(), 80);
    EXPECT_EQ(clip.sourceWidth(), 160);
}

TEST_F(FootageTest, ImageSequenceWithHashesAndPrintfPatterns) {
    Footage hashes(seq_, FootageOptions{"all", 0, 0});
    EXPECT_TRUE(hashes.isSequence());
    EXPECT_EQ(hashes.frameNumbers().size(), 10u);
    EXPECT_NEAR(hashes.fps(), 24.0, 1e-9);  // sequences carry no rate: default
    std::string printfPattern = seq_;
    printfPattern.replace(printfPattern.find("####"), 4, "%04d");
    Footage printfStyle(printfPattern, FootageOptions{"2-4", 0, 30});
    EXPECT_EQ(printfStyle.frameNumbers(), (std::vector<int>{2, 3, 4}));
    EXPECT_NEAR(printfStyle.fps(), 30.0, 1e-9);
    EXPECT_LT(rmse(hashes.read(4), renderSynthFrame(opts_, 4).image), 0.01);
    EXPECT_EQ(expandSequencePattern("a/f.####.png", 7), "a/f.0007.png");
    EXPECT_EQ(expandSequencePattern("f.%03d.exr", 12), "f.012.exr");
}

TEST_F(FootageTest, BadInputsNameTheFileAndFrame) {
    EXPECT_NE(errorOf([] { Footage f("/nonexistent/clip.mp4"); }).find("/nonexistent/clip.mp4"), std::string::npos);
    const std::string text = (dir_ / "notavideo.mp4").string();
    std::ofstream(text) << "hello, I am text";
    EXPECT_NE(errorOf([&] { Footage f(text); }).find("notavideo.mp4"), std::string::npos);
    EXPECT_NE(errorOf([&] { Footage f(mp4_, FootageOptions{"5-20", 0, 0}); }).find("1-10"), std::string::npos);
    EXPECT_NE(errorOf([&] { Footage f((dir_ / "empty" / "f.####.png").string()); }).find("f.####.png"), std::string::npos);
    fs::create_directories(dir_ / "nomatch");
    EXPECT_NE(errorOf([&] { Footage f((dir_ / "nomatch" / "f.####.png").string()); }).find("zero frames"), std::string::npos);
}

TEST_F(FootageTest, UnreadableImageInSequenceNamesFrame) {
    const fs::path broken = dir_ / "broken";
    fs::create_directories(broken);
    for (int f = 1; f <= 3; ++f) fs::copy_file(fs::path(expandSequencePattern(seq_, f)), broken / ("f." + std::to_string(1000 + f).substr(0) + ".png"));
    std::ofstream(broken / "f.1002.png", std::ios::trunc) << "garbage";
    Footage clip((broken / "f.####.png").string(), FootageOptions{"all", 0, 0});
    EXPECT_EQ(clip.frameNumbers(), (std::vector<int>{1001, 1002, 1003}));
    EXPECT_NO_THROW(clip.read(1001));
    const std::string msg = errorOf([&] { clip.read(1002); });
    EXPECT_NE(msg.find("f.1002.png"), std::string::npos) << msg;
    EXPECT_NE(msg.find("1002"), std::string::npos) << msg;
}

TEST_F(FootageTest, TruncatedVideoFailsWithAClearMessage) {
    const std::string cut = (dir_ / "truncated.mp4").string();
    const auto size = fs::file_size(mp4_);
    {
        std::ifstream in(mp4_, std::ios::binary);
        std::vector<char> bytes(size / 3);
        in.read(bytes.data(), std::streamsize(bytes.size()));
        std::ofstream(cut, std::ios::binary).write(bytes.data(), std::streamsize(bytes.size()));
    }
    // Either opening fails, or some frame cannot be decoded: never a crash, always the file name.
    std::string msg = errorOf([&] {
        Footage clip(cut, FootageOptions{"all", 0, 0});
        for (int f : clip.frameNumbers()) clip.read(f);
    });
    EXPECT_NE(msg.find("truncated.mp4"), std::string::npos) << msg;
}

namespace {

/// Every frame of `clip`'s selection from one stream, each checked bit for bit against
/// Footage::read of the same frame (a Footage of its own, so reading cannot disturb the stream).
void expectStreamEqualsRead(const std::string& clip, const FootageOptions& options) {
    Footage streamed(clip, options), random(clip, options);
    std::unique_ptr<FrameStream> stream = streamed.stream();
    std::vector<int> seen;
    int frame = 0;
    ImageF image;
    while (stream->next(frame, image)) {
        seen.push_back(frame);
        const ImageF read = random.read(frame);
        ASSERT_EQ(image.width(), read.width()) << clip << " frame " << frame;
        ASSERT_EQ(image.height(), read.height()) << clip << " frame " << frame;
        size_t differ = 0;
        for (size_t i = 0; i < read.data().size(); ++i) differ += image.data()[i] != read.data()[i];
        EXPECT_EQ(differ, 0u) << clip << " frame " << frame << " (width " << options.workingWidth << "): "
                              << differ << " samples differ from Footage::read";
    }
    EXPECT_EQ(seen, streamed.frameNumbers()) << clip;
    EXPECT_FALSE(stream->next(frame, image));  // stays at the end
}

/// A clip made by the ffmpeg tool from its test pattern; "" when this ffmpeg cannot make it.
std::string ffmpegClip(const fs::path& dir, const std::string& name, const std::string& args) {
    fs::create_directories(dir);
    const std::string path = (dir / name).string();
    const std::string cmd = "ffmpeg -nostdin -loglevel error -y -f lavfi -i testsrc2=size=96x64:rate=10 -frames:v 20 " +
                            args + " -c:v libx264 '" + path + "' 2>/dev/null";
    return std::system(cmd.c_str()) == 0 && fs::exists(path) ? path : "";
}

}  // namespace

TEST_F(FootageTest, StreamEqualsReadOnEveryFrame) {
    // Frames 1-2 come from OpenImageIO's reader, 3-10 (the last eight) from the ffmpeg tool:
    // the stream's one decoder reproduces both, at the source size and resampled.
    expectStreamEqualsRead(mp4_, FootageOptions{"all", 0, 0});
    expectStreamEqualsRead(mp4_, FootageOptions{"all", 80, 0});
    expectStreamEqualsRead(mp4_, FootageOptions{"2-9x3", 56, 0});  // 2, 5, 8; an uneven box
    expectStreamEqualsRead(seq_, FootageOptions{"3-7", 80, 0});
}

TEST_F(FootageTest, StreamEqualsReadForDeepAndFullRangeVideo) {
    // 10-bit video comes from OpenImageIO at 16 bits per sample; full-range (JPEG) YUV is read
    // as limited range by OpenImageIO and as tagged by the ffmpeg tool.
    const std::string deep = ffmpegClip(dir_ / "deep", "p10.mp4", "-pix_fmt yuv420p10le");
    const std::string full = ffmpegClip(dir_ / "full", "jpeg.mp4", "-pix_fmt yuvj420p");
    const std::string untagged = ffmpegClip(dir_ / "bt601", "untagged.mov", "-pix_fmt yuv444p");
    if (deep.empty() || full.empty() || untagged.empty()) GTEST_SKIP() << "this ffmpeg cannot encode the test clips";
    for (const std::string& clip : {deep, full, untagged}) {
        expectStreamEqualsRead(clip, FootageOptions{"all", 0, 0});
        expectStreamEqualsRead(clip, FootageOptions{"4-", 40, 0});
    }
}

TEST_F(FootageTest, StreamStoppedEarlyAndRangeChecks) {
    Footage clip(mp4_, FootageOptions{"all", 0, 0});
    {
        std::unique_ptr<FrameStream> stream = clip.stream();
        int frame = 0;
        ImageF image;
        ASSERT_TRUE(stream->next(frame, image));
        EXPECT_EQ(frame, 1);
        // Destroyed with eight frames left: the decoding threads stop (no hang, no leak).
    }
    std::unique_ptr<FrameStream> some = clip.stream({4, 9});
    int frame = 0;
    ImageF image;
    ASSERT_TRUE(some->next(frame, image));
    EXPECT_EQ(frame, 4);
    ASSERT_TRUE(some->next(frame, image));
    EXPECT_EQ(frame, 9);
    EXPECT_FALSE(some->next(frame, image));
    EXPECT_THROW(clip.stream({5, 3}), InternalError);
    EXPECT_THROW(clip.stream({11}), InternalError);
}

// The real clip: the stream's pixels equal those of OpenImageIO's reader and of the tail decoder
// (the last eight frames).
TEST(FootageRealClip, StreamEqualsReadOnSampledFrames) {
    const std::string clip = TORNADO_SHARED_DIR "/footage/cone_static_1080p.mp4";
    if (!fs::exists(clip)) GTEST_SKIP() << "real footage not available: " << clip;
    expectStreamEqualsRead(clip, FootageOptions{"1,2,187,365,366,373", 480, 0});
}
