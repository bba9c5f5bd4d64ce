#include "tornado/plot/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace tornado {

namespace {

constexpr RGB kBlack{0.f, 0.f, 0.f};
constexpr RGB kGrey{0.8f, 0.8f, 0.8f};
constexpr RGB kText{0.15f, 0.15f, 0.15f};

std::string fmt(double v) {
    char buf[32];
    const double a = std::abs(v);
    if (a != 0 && (a >= 1e5 || a < 1e-2)) std::snprintf(buf, sizeof buf, "%.2g", v);
    else if (a >= 100) std::snprintf(buf, sizeof buf, "%.0f", v);
    else std::snprintf(buf, sizeof buf, "%.3g", v);
    return buf;
}

/// Plot frame: margins, axes, ticks, labels; maps data to pixels.
struct Axes {
    int left = 52, right = 12, top = 24, bottom = 30;
    int w, h;
    double x0, x1, y0, y1;
    double px(double x) const { return left + (x - x0) / (x1 - x0) * (w - left - right); }
    double py(double y) const { return h - bottom - (y - y0) / (y1 - y0) * (h - top - bottom); }
};

void expandRange(double& lo, double& hi) {
    if (!(hi > lo)) { lo -= 0.5; hi += 0.5; }
    const double pad = 0.05 * (hi - lo);
    lo -= pad;
    hi += pad;
}

void drawAxes(ImageF& img, const Axes& ax, const std::string& title, const std::string& xLabel,
              const std::string& yLabel) {
    for (int i = 0; i <= 4; ++i) {
        const double fy = ax.y0 + (ax.y1 - ax.y0) * i / 4.0;
        const double fx = ax.x0 + (ax.x1 - ax.x0) * i / 4.0;
        drawLine(img, float(ax.left), float(ax.py(fy)), float(ax.w - ax.right), float(ax.py(fy)), kGrey);
        drawLine(img, float(ax.px(fx)), float(ax.top), float(ax.px(fx)), float(ax.h - ax.bottom), kGrey);
        const std::string ly = fmt(fy), lx = fmt(fx);
        drawText(img, ax.left - 4 - textWidth(ly), int(ax.py(fy)) - 4, ly, kText);
        drawText(img, int(ax.px(fx)) - textWidth(lx) / 2, ax.h - ax.bottom + 4, lx, kText);
    }
    drawLine(img, float(ax.left), float(ax.top), float(ax.left), float(ax.h - ax.bottom), kBlack);
    drawLine(img, float(ax.left), float(ax.h - ax.bottom), float(ax.w - ax.right), float(ax.h - ax.bottom), kBlack);
    drawText(img, ax.left, 6, title, kBlack, 1);
    if (!xLabel.empty()) drawText(img, ax.w - ax.right - textWidth(xLabel), ax.h - 12, xLabel, kText);
    if (!yLabel.empty()) drawText(img, 4, ax.top - 12 < 0 ? 0 : 14, yLabel, kText);
}

}  // namespace

ImageF plotLines(const std::string& title, const std::vector<PlotSeries>& series, int width, int height,
                 const std::string& xLabel, const std::string& yLabel, const std::vector<PlotMarker>& markers) {
    ImageF img(width, height, 3, 1.f);
    Axes ax;
    ax.w = width;
    ax.h = height;
    ax.x0 = ax.y0 = std::numeric_limits<double>::infinity();
    ax.x1 = ax.y1 = -std::numeric_limits<double>::infinity();
    for (const auto& s : series)
        for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
            if (!std::isfinite(s.y[i])) continue;
            ax.x0 = std::min(ax.x0, s.x[i]); ax.x1 = std::max(ax.x1, s.x[i]);
            ax.y0 = std::min(ax.y0, s.y[i]); ax.y1 = std::max(ax.y1, s.y[i]);
        }
    if (!std::isfinite(ax.x0)) { ax.x0 = 0; ax.x1 = 1; ax.y0 = 0; ax.y1 = 1; }
    if (!(ax.x1 > ax.x0)) { ax.x0 -= 0.5; ax.x1 += 0.5; }
    expandRange(ax.y0, ax.y1);
    drawAxes(img, ax, title, xLabel, yLabel);
    for (const auto& m : markers) {
        drawLine(img, float(ax.px(m.x)), float(ax.top), float(ax.px(m.x)), float(ax.h - ax.bottom), m.color);
        drawText(img, int(ax.px(m.x)) + 3, ax.top + 2, m.label, m.color);
    }
    int legendY = ax.top + 2;
    for (const auto& s : series) {
        for (size_t i = 1; i < s.x.size() && i < s.y.size(); ++i)
            if (std::isfinite(s.y[i - 1]) && std::isfinite(s.y[i]))
                drawLine(img, float(ax.px(s.x[i - 1])), float(ax.py(s.y[i - 1])), float(ax.px(s.x[i])),
                         float(ax.py(s.y[i])), s.color, 2);
        if (s.x.size() == 1) fillRect(img, int(ax.px(s.x[0])) - 2, int(ax.py(s.y[0])) - 2, int(ax.px(s.x[0])) + 3, int(ax.py(s.y[0])) + 3, s.color);
        const int lx = ax.w - ax.right - textWidth(s.name) - 20;
        fillRect(img, lx, legendY + 3, lx + 12, legendY + 5, s.color);
        drawText(img, lx + 16, legendY, s.name, kText);
        legendY += 11;
    }
    return img;
}

ImageF plotHistogram(const std::string& title, const std::vector<double>& counts, double xMin, double xMax,
                     int width, int height, const std::vector<PlotMarker>& markers) {
    ImageF img(width, height, 3, 1.f);
    Axes ax;
    ax.w = width;
    ax.h = height;
    ax.x0 = xMin;
    ax.x1 = xMax;
    ax.y0 = 0;
    ax.y1 = 1;
    for (double c : counts) ax.y1 = std::max(ax.y1, c);
    ax.y1 *= 1.05;
    drawAxes(img, ax, title, "value", "count");
    const size_t n = counts.size();
    for (size_t i = 0; i < n; ++i) {
        const double a = xMin + (xMax - xMin) * double(i) / double(n);
        const double b = xMin + (xMax - xMin) * double(i + 1) / double(n);
        fillRect(img, int(std::floor(ax.px(a))), int(std::floor(ax.py(counts[i]))), int(std::ceil(ax.px(b))),
                 int(ax.py(0)), RGB{0.25f, 0.4f, 0.75f});
    }
    for (const auto& m : markers) {
        drawLine(img, float(ax.px(m.x)), float(ax.top), float(ax.px(m.x)), float(ax.h - ax.bottom), m.color, 2);
        drawText(img, int(ax.px(m.x)) + 4, ax.top + 2, m.label, m.color);
    }
    return img;
}

ImageF stackVertical(const std::vector<ImageF>& images) {
    int w = 0, h = 0;
    for (const auto& im : images) { w = std::max(w, im.width()); h += im.height(); }
    ImageF out(w, h, 3, 1.f);
    int y0 = 0;
    for (const auto& im : images) {
        for (int y = 0; y < im.height(); ++y)
            for (int x = 0; x < im.width(); ++x)
                for (int c = 0; c < 3; ++c) out.at(x, y0 + y, c) = im.at(x, y, std::min(c, im.channels() - 1));
        y0 += im.height();
    }
    return out;
}

}  // namespace tornado
