#include <gtest/gtest.h>
#include <unistd.h>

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
