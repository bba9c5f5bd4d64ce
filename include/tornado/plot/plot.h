#pragma once
/// \file plot.h
/// Simple raster plots for reports: parameter curves over time and histograms, with axes and
/// labels drawn with the built-in bitmap font.

#include <string>
#include <vector>

#include "tornado/core/image.h"
#include "tornado/core/raster.h"

namespace tornado {

/// One curve of a line plot.
struct PlotSeries {
    std::string name;
    std::vector<double> x, y;
    RGB color{0.1f, 0.3f, 0.8f};
};

/// A vertical marker line (e.g. the chosen threshold) with a label.
struct PlotMarker {
    double x = 0;
    std::string label;
    RGB color{0.85f, 0.1f, 0.1f};
};

/// Draws several curves sharing axes into a `width` x `height` picture with a legend.
ImageF plotLines(const std::string& title, const std::vector<PlotSeries>& series, int width,
                 int height, const std::string& xLabel = "", const std::string& yLabel = "",
                 const std::vector<PlotMarker>& markers = {});
/// Draws a histogram (bar per bin over [xMin, xMax]) with optional markers.
ImageF plotHistogram(const std::string& title, const std::vector<double>& counts, double xMin,
                     double xMax, int width, int height,
                     const std::vector<PlotMarker>& markers = {});
/// Stacks several plots vertically (same width) into one picture.
ImageF stackVertical(const std::vector<ImageF>& images);

}  // namespace tornado
