#include "tornado/preview/contact_sheet.h"

#include <algorithm>
#include <cmath>

#include "tornado/core/raster.h"

namespace tornado::preview {

ImageF resizeImage(const ImageF& img, int w, int h) {
    TORNADO_CHECK(w >= 1 && h >= 1 && !img.empty());
    const int ch = std::min(3, img.channels());
    ImageF out(w, h, 3);
    const double sx = double(img.width()) / w, sy = double(img.height()) / h;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            // Average the source pixels whose centres fall in the target pixel (at least one).
            const int x0 = int(std::floor(x * sx)), y0 = int(std::floor(y * sy));
            const int x1 = std::max(x0 + 1, int(std::floor((x + 1) * sx))), y1 = std::max(y0 + 1, int(std::floor((y + 1) * sy)));
            float acc[3] = {0, 0, 0};
            int n = 0;
            for (int v = y0; v < std::min(y1, img.height()); ++v)
                for (int u = x0; u < std::min(x1, img.width()); ++u, ++n)
                    for (int c = 0; c < 3; ++c) acc[c] += img.at(u, v, std::min(c, ch - 1));
            for (int c = 0; c < 3; ++c) out.at(x, y, c) = n ? acc[c] / float(n) : 0.f;
        }
    return out;
}

SheetGeometry sheetGeometry(int columns, int rows, int sourceWidth, int sourceHeight, int labelChars,
                            const SheetLayout& layout) {
    SheetGeometry g;
    g.gap = layout.gap;
    g.panelWidth = layout.panelWidth;
    g.panelHeight = std::max(1, int(std::lround(double(layout.panelWidth) * sourceHeight / std::max(1, sourceWidth))));
    g.labelWidth = textWidth(std::string(size_t(std::max(0, labelChars)), 'M'), layout.textScale) + 2 * layout.gap;
    g.headerHeight = 7 * layout.textScale + 2 * layout.gap;
    g.width = g.panelX(columns);
    g.height = g.panelY(rows);
    return g;
}

ImageF makeContactSheet(const std::vector<std::string>& columnLabels, const std::vector<SheetRow>& rows,
                        const SheetLayout& layout) {
    const ImageF* first = nullptr;
    size_t labelChars = 0;
    for (const SheetRow& r : rows) {
        TORNADO_CHECK_EQ(r.panels.size(), columnLabels.size());
        labelChars = std::max(labelChars, r.label.size());
        for (const ImageF& p : r.panels)
            if (!first && !p.empty()) first = &p;
    }
    TORNADO_CHECK(first != nullptr);
    const SheetGeometry g = sheetGeometry(int(columnLabels.size()), int(rows.size()), first->width(), first->height(),
                                          int(labelChars), layout);
    ImageF sheet(g.width, g.height, 3, 0.08f);
    const RGB ink{0.92f, 0.92f, 0.92f};
    const int ts = layout.textScale;
    for (size_t c = 0; c < columnLabels.size(); ++c) {
        const int x = g.panelX(int(c)) + (g.panelWidth - textWidth(columnLabels[c], ts)) / 2;
        drawText(sheet, x, layout.gap, columnLabels[c], ink, ts);
    }
    for (size_t r = 0; r < rows.size(); ++r) {
        const int y = g.panelY(int(r));
        drawText(sheet, layout.gap, y + (g.panelHeight - 7 * ts) / 2, rows[r].label, ink, ts);
        for (size_t c = 0; c < rows[r].panels.size(); ++c) {
            const int x = g.panelX(int(c));
            const ImageF& p = rows[r].panels[c];
            if (p.empty()) {
                fillRect(sheet, x, y, x + g.panelWidth, y + g.panelHeight, {0.18f, 0.05f, 0.05f});
                drawText(sheet, x + 4, y + 4, "missing", ink, ts);
                continue;
            }
            const ImageF s = resizeImage(p, g.panelWidth, g.panelHeight);
            for (int v = 0; v < g.panelHeight; ++v)
                for (int u = 0; u < g.panelWidth; ++u)
                    for (int k = 0; k < 3; ++k) sheet.at(x + u, y + v, k) = std::clamp(s.at(u, v, k), 0.f, 1.f);
        }
    }
    return sheet;
}

}  // namespace tornado::preview
