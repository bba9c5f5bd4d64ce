// The fit's pictures and files: fit.json, model masks, overlays and the parameter plot.
#include "tornado/fit/fit_outputs.h"

#include <cstdio>
#include <filesystem>

#include "tornado/core/atomic_file.h"
#include "tornado/core/image_io.h"
#include "tornado/core/log.h"
#include "tornado/core/raster.h"
#include "tornado/footage/footage.h"
#include "tornado/plot/plot.h"

namespace fs = std::filesystem;

namespace tornado {

ImageF fitOverlay(ImageF base, const Mask& silhouette, const FitFrame& f) {
    const RGB cyan{0.1f, 0.9f, 0.95f}, red{1.0f, 0.15f, 0.1f}, yellow{1.0f, 0.85f, 0.1f};
    drawMaskOutline(base, silhouette, cyan, 1);
    const FunnelParams& p = f.params;
    drawMaskOutline(base, rasterizeModel(p, base.width(), base.height()), red, 1);
    for (int k = 0; k <= p.segments(); ++k) {
        // Spine through the level centres, and a tick at each level's left and right end.
        const float ly = float(p.levelY(k));
        if (k < p.segments())
            drawLine(base, float(p.centreX(k)), ly, float(p.centreX(k + 1)), float(p.levelY(k + 1)), yellow);
        const float l = float(p.x + p.left[size_t(k)]), r = float(p.x + p.right[size_t(k)]);
        drawLine(base, l - 2, ly, l + 2, ly, red);
        drawLine(base, r - 2, ly, r + 2, ly, red);
    }
    char label[128];
    std::snprintf(label, sizeof label, "frame %d  iou %.3f  cost %.0f%s", f.frame, f.iou, f.cost,
                  f.held ? "  held (no funnel)" : "");
    drawText(base, 4, 4, label, {1, 1, 1}, 1);
    return base;
}

ImageF fitParamsPlot(const FitSequence& seq) {
    PlotSeries x{"x", {}, {}, {0.1f, 0.3f, 0.8f}}, y{"y", {}, {}, {0.8f, 0.2f, 0.1f}};
    PlotSeries h{"height", {}, {}, {0.1f, 0.6f, 0.2f}};
    PlotSeries iou{"iou", {}, {}, {0.1f, 0.1f, 0.1f}};
    const int ns = seq.segments;
    const int levels[3] = {0, ns / 2, ns};
    const RGB colours[3] = {{0.1f, 0.3f, 0.8f}, {0.8f, 0.5f, 0.1f}, {0.5f, 0.1f, 0.7f}};
    std::vector<PlotSeries> widths;
    for (int i = 0; i < 3; ++i) widths.push_back({"width level " + std::to_string(levels[i]), {}, {}, colours[i]});
    auto add = [](PlotSeries& s, double t, double v) {
        s.x.push_back(t);
        s.y.push_back(v);
    };
    for (const FitFrame& f : seq.frames) {
        add(x, f.frame, f.params.x);
        add(y, f.frame, f.params.y);
        add(h, f.frame, f.params.height);
        for (int i = 0; i < 3; ++i) add(widths[size_t(i)], f.frame, f.params.width(levels[i]));
        add(iou, f.frame, f.iou);
    }
    return stackVertical({plotLines("spine x, bottom y, height", {x, y, h}, 720, 240, "frame", "pixels"),
                          plotLines("widths", widths, 720, 240, "frame", "pixels"),
                          plotLines("IoU of model vs silhouette", {iou}, 720, 200, "frame", "IoU")});
}

void writeFitOutputs(const std::string& dir, const FitSequence& seq, const std::vector<Mask>& silhouettes,
                     Footage* footage) {
    TORNADO_CHECK_EQ(silhouettes.size(), seq.frames.size());
    ensureOutputDir(dir);
    writeFitJson((fs::path(dir) / "fit.json").string(), seq);
    Progress progress("fit: writing images", seq.frames.size());
    // Sequential: footage frames decode in order.
    for (size_t i = 0; i < seq.frames.size(); ++i) {
        const FitFrame& f = seq.frames[i];
        writeMask(framePath(dir, "model", f.frame, "png"), rasterizeModel(f.params, seq.imageWidth, seq.imageHeight));
        ImageF base = footage ? footage->read(f.frame) : maskToRGB(silhouettes[i]);
        if (!footage)
            for (float& v : base.data()) v *= 0.35f;  // dim the silhouette so the outlines show
        writeImage8(framePath(dir, "overlay", f.frame, "png"), fitOverlay(std::move(base), silhouettes[i], f));
        progress.done();
    }
    progress.finish();
    writeImage8((fs::path(dir) / "params.png").string(), fitParamsPlot(seq));
}

}  // namespace tornado
