#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "tornado/core/error.h"
#include "tornado/core/image_io.h"
#include "tornado/core/raster.h"
#include "tornado/plot/plot.h"

using namespace tornado;
namespace fs = std::filesystem;

TEST(ImageIO, MaskRoundTripAndIoU) {
    const fs::path d = fs::temp_directory_path() / ("tornadovdb_io_" + std::to_string(getpid()));
    fs::create_directories(d);
    Mask m(17, 11);
    for (int y = 2; y < 9; ++y)
        for (int x = 3; x < 10; ++x) m.at(x, y) = 255;
    const std::string p = (d / "m.png").string();
    writeMask(p, m);
    const Mask back = readMask(p);
    EXPECT_EQ(back, m);
    EXPECT_DOUBLE_EQ(maskIoU(back, m), 1.0);
    Mask half = m;
    for (int y = 2; y < 9; ++y)
        for (int x = 3; x < 10; ++x)
            if (x >= 7) half.at(x, y) = 0;  // 4 of 7 columns kept
    EXPECT_NEAR(maskIoU(half, m), 4.0 / 7.0, 1e-12);
    EXPECT_EQ(maskArea(m), 49u);
    fs::remove_all(d);
}

TEST(ImageIO, MissingAndCorruptFilesNameTheFile) {
    const fs::path d = fs::temp_directory_path() / ("tornadovdb_io2_" + std::to_string(getpid()));
    fs::create_directories(d);
    const std::string bad = (d / "bad.png").string();
    FILE* f = std::fopen(bad.c_str(), "wb");
    std::fputs("this is not a png", f);
    std::fclose(f);
    try {
        readImageRGB(bad);
        FAIL();
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("bad.png"), std::string::npos);
    }
    EXPECT_THROW(readMask((d / "none.png").string()), InputError);
    fs::remove_all(d);
}

TEST(Raster, TextAndPlotsDrawInk) {
    ImageF img(60, 12, 3, 1.f);
    drawText(img, 1, 1, "IoU 0.98", RGB{0, 0, 0});
    int dark = 0;
    for (float v : img.data()) dark += v < 0.5f;
    EXPECT_GT(dark, 30);
    const ImageF plot = plotLines("t", {PlotSeries{"a", {1, 2, 3}, {0, 1, 0}}}, 200, 120);
    EXPECT_EQ(plot.width(), 200);
    int blue = 0;
    for (size_t i = 0; i < plot.pixelCount(); ++i) blue += plot.data()[i * 3 + 2] > 0.7f && plot.data()[i * 3] < 0.3f;
    EXPECT_GT(blue, 20);
}

// unitToByte is lround(clamp(v, 0, 1) * 255) without libm: on every float of [0, 1] near a
// rounding boundary, on a dense sweep, and outside the range.
TEST(ImageBytes, UnitToByteIsLroundOfTheClampedProduct) {
    auto reference = [](float v) { return uint8_t(std::lround(std::clamp(v, 0.f, 1.f) * 255.f)); };
    size_t checked = 0;
    for (int k = 0; k < 255; ++k) {
        float v = (float(k) + 0.5f) / 255.f;
        for (int i = 0; i < 40; ++i) v = std::nextafter(v, 0.f);
        for (int i = 0; i < 80; ++i, v = std::nextafter(v, 1.f), ++checked) ASSERT_EQ(tornado::unitToByte(v), reference(v)) << v;
    }
    for (int i = 0; i <= 1 << 20; ++i, ++checked) {
        const float v = float(i) / float(1 << 20);
        ASSERT_EQ(tornado::unitToByte(v), reference(v)) << v;
    }
    EXPECT_EQ(tornado::unitToByte(-0.3f), 0);
    EXPECT_EQ(tornado::unitToByte(1.7f), 255);
    EXPECT_EQ(tornado::unitToByte(std::nanf("")), 0);
    tornado::ImageF img(2, 1, 3);
    img.at(1, 0, 2) = 0.5f;
    const tornado::Image<uint8_t> bytes = tornado::toBytes(img);
    EXPECT_EQ(bytes.at(1, 0, 2), 128);
    EXPECT_EQ(tornado::fromBytes(bytes).at(1, 0, 2), 128.f / 255.f);
    EXPECT_GT(checked, 1000000u);
}
