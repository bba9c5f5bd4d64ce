#pragma once
/// \file contact_sheet.h
/// The paper's Fig. 6 layout: one column per chosen frame, one row per stage (input frame |
/// silhouette | fitted model | preview | volume render), each panel scaled to a common size,
/// rows labelled on the left and columns on top with the built-in bitmap font.

#include <string>
#include <vector>

#include "tornado/core/image.h"

namespace tornado::preview {

/// One row of panels: display-referred RGB in [0, 1], one per column (an empty image draws a
/// dark "missing" panel).
struct SheetRow {
    std::string label;
    std::vector<ImageF> panels;
};

/// Sizes of the sheet, in pixels.
struct SheetLayout {
    int panelWidth = 240;   ///< every panel is scaled to this width
    int gap = 6;            ///< between panels and around the sheet
    int textScale = 2;      ///< bitmap font scale (7 * scale pixels tall)
};

/// Where everything lands for `columns` columns, `rows` rows and panels of `panelHeight` pixels.
struct SheetGeometry {
    int width = 0, height = 0;
    int panelWidth = 0, panelHeight = 0;
    int labelWidth = 0, headerHeight = 0, gap = 0;
    /// Top-left pixel of panel (row, column).
    int panelX(int column) const { return labelWidth + gap + column * (panelWidth + gap); }
    int panelY(int row) const { return headerHeight + gap + row * (panelHeight + gap); }
};

/// Geometry of a sheet whose panels keep the aspect of a `sourceWidth` x `sourceHeight` image and
/// whose longest row label is `labelChars` characters.
SheetGeometry sheetGeometry(int columns, int rows, int sourceWidth, int sourceHeight, int labelChars,
                            const SheetLayout& layout = {});
/// Draws the sheet. Panel aspect comes from the first non-empty panel. Every row must have
/// `columnLabels.size()` panels (CHECKed); at least one panel must be non-empty.
ImageF makeContactSheet(const std::vector<std::string>& columnLabels, const std::vector<SheetRow>& rows,
                        const SheetLayout& layout = {});
/// Area-averaged resize of an RGB image to w x h (w, h >= 1).
ImageF resizeImage(const ImageF& img, int w, int h);

}  // namespace tornado::preview
