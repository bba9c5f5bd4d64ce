// SSIM, RMSE/PSNR and the contact sheet's layout.
#include <gtest/gtest.h>

#include <cmath>

#include "tornado/preview/contact_sheet.h"
#include "tornado/preview/image_metrics.h"
#include "tornado/render/render_math.h"

namespace tornado::preview {
namespace {

/// A textured grey image: smooth blobs plus hashed detail, values in [0, 1].
ImageF texture(int w, int h, int shiftX = 0) {
    ImageF img(w, h, 1);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const int u = x - shiftX;
            const float detail = float(render::mix64(uint64_t(uint32_t(u)) * 7919u + uint64_t(y)) >> 40) / 16777216.f;
            img.at(x, y) = 0.5f + 0.3f * std::sin(0.21f * float(u)) * std::cos(0.17f * float(y)) + 0.2f * (detail - 0.5f);
        }
    return img;
}

TEST(ImageMetrics, SsimOfAnImageWithItselfIsOne) {
    const ImageF a = texture(96, 64);
    EXPECT_NEAR(ssim(a, a), 1.0, 1e-9);
    EXPECT_EQ(rmse(a, a), 0.0);
    EXPECT_TRUE(std::isinf(psnr(0.0)));
}

TEST(ImageMetrics, SsimDropsForAShiftedCopy) {
    const ImageF a = texture(96, 64), b = texture(96, 64, 3), c = texture(96, 64, 12);
    const double s3 = ssim(a, b), s12 = ssim(a, c);
    EXPECT_LT(s3, 0.9);
    EXPECT_LT(s12, s3 + 0.05);
    EXPECT_GT(rmse(a, b), 0.01);
    EXPECT_LT(psnr(rmse(a, b)), 40.0);
}

TEST(ImageMetrics, PsnrAndAlphaMasks) {
    EXPECT_NEAR(psnr(0.1), 20.0, 1e-12);
    ImageF alpha(4, 1, 1);
    alpha.at(0, 0) = 0.2f;
    alpha.at(1, 0) = 0.7f;
    const Mask m = alphaMask(alpha, 0.5f);
    EXPECT_EQ(m.at(0, 0), 0);
    EXPECT_EQ(m.at(1, 0), 255);
}

TEST(ContactSheet, HasTheExpectedSizeAndPanels) {
    // 3 frames x 4 rows of 64x36 panels, each a flat colour that tells its row and column.
    std::vector<std::string> labels = {"frame 1", "frame 12", "frame 24"};
    std::vector<SheetRow> rows;
    const char* names[4] = {"input", "silhouette", "preview", "volume render"};
    for (int r = 0; r < 4; ++r) {
        SheetRow row{names[r], {}};
        for (int c = 0; c < 3; ++c) row.panels.push_back(ImageF(64, 36, 3, 0.1f + 0.2f * r + 0.05f * c));
        rows.push_back(row);
    }
    SheetLayout layout;
    layout.panelWidth = 120;
    const ImageF sheet = makeContactSheet(labels, rows, layout);
    const SheetGeometry g = sheetGeometry(3, 4, 64, 36, 13, layout);
    EXPECT_EQ(g.panelHeight, 68);  // 120 * 36 / 64 rounded
    EXPECT_EQ(sheet.width(), g.width);
    EXPECT_EQ(sheet.height(), g.height);
    EXPECT_EQ(g.width, g.labelWidth + 3 * (120 + layout.gap) + layout.gap);
    EXPECT_EQ(g.height, g.headerHeight + 4 * (68 + layout.gap) + layout.gap);
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 3; ++c) {
            const int x = g.panelX(c) + g.panelWidth / 2, y = g.panelY(r) + g.panelHeight / 2;
            EXPECT_NEAR(sheet.at(x, y, 0), 0.1f + 0.2f * r + 0.05f * c, 1e-5) << r << "," << c;
        }
    // Labels are drawn: the header above the first panel holds some ink.
    float ink = 0;
    for (int y = 0; y < g.headerHeight; ++y)
        for (int x = g.panelX(0); x < g.panelX(0) + g.panelWidth; ++x) ink = std::fmax(ink, sheet.at(x, y, 0));
    EXPECT_GT(ink, 0.5f);
}

}  // namespace
}  // namespace tornado::preview
