#include "tornado/preview/compare.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iterator>
#include <memory>
#include <regex>
#include <set>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/frame_range.h"
#include "tornado/core/image_io.h"
#include "tornado/core/image_module.h"
#include "tornado/core/log.h"
#include "tornado/core/movie_writer.h"
#include "tornado/core/raster.h"
#include "tornado/fit/fit_io.h"
#include "tornado/footage/footage.h"
#include "tornado/preview/contact_sheet.h"
#include "tornado/preview/image_metrics.h"
#include "tornado/render/render_sequence.h"

namespace tornado::preview {
namespace fs = std::filesystem;

namespace {

std::string sizeText(const ImageF& i) { return std::to_string(i.width()) + "x" + std::to_string(i.height()); }

/// "found frames 1-24 (24 files)" for a '#' pattern, or "no file matches".
std::string framesFound(const std::string& pattern) {
    const fs::path p(pattern);
    const std::string name = p.filename().string();
    const size_t a = name.find('#'), b = name.find_last_of('#');
    if (a == std::string::npos) return "";
    const auto quote = [](const std::string& s) { return std::regex_replace(s, std::regex(R"([.^$|()\[\]{}*+?\\])"), R"(\$&)"); };
    const std::regex re(quote(name.substr(0, a)) + "(\\d+)" + quote(name.substr(b + 1)));
    int lo = 0, hi = -1, n = 0;
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(p.parent_path().empty() ? fs::path(".") : p.parent_path(), ec)) {
        std::smatch m;
        const std::string fn = e.path().filename().string();
        if (!std::regex_match(fn, m, re)) continue;
        const int f = std::stoi(m[1].str());
        lo = n == 0 ? f : std::min(lo, f);
        hi = n == 0 ? f : std::max(hi, f);
        ++n;
    }
    if (n == 0) return " (no file matches '" + pattern + "')";
    return " (found frames " + std::to_string(lo) + "-" + std::to_string(hi) + ", " + std::to_string(n) + " files)";
}

/// A folder given as --preview or --render: the '#' pattern of the one EXR frame sequence in it
/// ("preview/tornado.####.exr"); anything else is returned as given.
std::string framePatternOf(const std::string& arg, const std::string& flag) {
    std::error_code ec;
    if (!fs::is_directory(arg, ec)) return arg;
    const std::regex re(R"((.*?)(\d+)\.exr)");
    std::set<std::pair<std::string, size_t>> sequences;  // (prefix, digits)
    for (const auto& e : fs::directory_iterator(arg, ec)) {
        std::smatch m;
        const std::string fn = e.path().filename().string();
        if (fn.empty() || fn[0] == '.' || !std::regex_match(fn, m, re)) continue;
        sequences.insert({m[1].str(), m[2].str().size()});
    }
    if (sequences.size() != 1) {
        std::string found;
        for (const auto& [prefix, digits] : sequences) found += (found.empty() ? "" : ", ") + prefix + std::string(digits, '#') + ".exr";
        throw UsageError(flag + " " + arg + ": a folder must hold one EXR frame sequence (NAME.####.exr), found " +
                         (found.empty() ? std::string("none") : found) + "; give the pattern instead");
    }
    const auto& [prefix, digits] = *sequences.begin();
    return (fs::path(arg) / (prefix + std::string(digits, '#') + ".exr")).string();
}

/// sRGB encoding of linear RGB for PNGs and panels.
ImageF toDisplay(const ImageF& linear) {
    ImageF d(linear.width(), linear.height(), 3);
    for (size_t i = 0; i < d.data().size(); ++i) {
        const float v = std::clamp(linear.data()[i], 0.f, 1.f);
        d.data()[i] = v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.f / 2.4f) - 0.055f;
    }
    return d;
}

/// |a - b| of display images, times 4, as grey (what a viewer sees differ).
ImageF differenceImage(const ImageF& a, const ImageF& b) {
    ImageF d(a.width(), a.height(), 3);
    for (int y = 0; y < a.height(); ++y)
        for (int x = 0; x < a.width(); ++x) {
            float s = 0;
            for (int c = 0; c < 3; ++c) s += std::fabs(a.at(x, y, c) - b.at(x, y, c));
            const float v = std::min(1.f, 4.f * s / 3.f);
            d.at(x, y, 0) = v;
            d.at(x, y, 1) = v * 0.85f;
            d.at(x, y, 2) = v * 0.6f;
        }
    return d;
}

/// Images of one height side by side, 4 px apart, each labelled.
ImageF sideBySide(const std::vector<const ImageF*>& images, const std::vector<std::string>& labels) {
    const int gap = 4, h = images[0]->height();
    int width = -gap;
    for (const ImageF* i : images) width += i->width() + gap;
    ImageF out(width, h, 3, 0.f);
    int x0 = 0;
    for (size_t i = 0; i < images.size(); ++i) {
        const int w = images[i]->width();
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x)
                for (int c = 0; c < 3; ++c) out.at(x0 + x, y, c) = images[i]->at(x, y, c);
        fillRect(out, x0, 0, x0 + textWidth(labels[i], 2) + 8, 22, {0, 0, 0}, 0.6f);
        drawText(out, x0 + 4, 4, labels[i], {1, 1, 1}, 2);
        x0 += w + gap;
    }
    return out;
}

/// Frame numbers of a '#' pattern's files on disk, ascending.
std::vector<int> sequenceFrames(const std::string& pattern) {
    const fs::path p(pattern);
    const std::string name = p.filename().string();
    const size_t a = name.find('#'), b = name.find_last_of('#');
    std::vector<int> out;
    if (a == std::string::npos) return out;
    const auto quote = [](const std::string& s) {
        return std::regex_replace(s, std::regex(R"([.^$|()\[\]{}*+?\\])"), R"(\$&)");
    };
    const std::regex re(quote(name.substr(0, a)) + "(\\d+)" + quote(name.substr(b + 1)));
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(p.parent_path().empty() ? fs::path(".") : p.parent_path(), ec)) {
        std::smatch m;
        const std::string fn = e.path().filename().string();
        if (std::regex_match(fn, m, re)) out.push_back(std::stoi(m[1].str()));
    }
    std::sort(out.begin(), out.end());
    return out;
}

/// The frame number in the lower left corner of a movie frame.
void labelFrame(ImageF& img, int frame) {
    const std::string t = "frame " + std::to_string(frame);
    const int y = img.height() - 22;
    fillRect(img, 0, y, textWidth(t, 2) + 8, img.height(), {0, 0, 0}, 0.6f);
    drawText(img, 4, y + 4, t, {1, 1, 1}, 2);
}

/// job.movie: preview | render, and input | render with footage, over every frame both EXR
/// sequences have. Each frame's EXRs are read once, for both movies.
void writeCompareMovies(const CompareJob& job, Footage* footage, double fps, CompareReport& report) {
    std::vector<int> frames;
    const std::vector<int> p = sequenceFrames(job.preview), r = sequenceFrames(job.render);
    std::set_intersection(p.begin(), p.end(), r.begin(), r.end(), std::back_inserter(frames));
    if (frames.empty()) {
        if (job.preview.find('#') == std::string::npos || job.render.find('#') == std::string::npos)
            frames = parseFrameSpec(job.frames, 99999999, "--frames", 0);  // single files
        if (frames.size() != 1)
            throw InputError("compare --movie: '" + job.preview + "' and '" + job.render + "' have no frame in common");
    }
    MovieOptions mo;
    mo.fps = fps;
    std::unique_ptr<MovieWriter> pr, ir;
    std::vector<int> inputFrames;
    for (int f : frames) {
        const RenderedFrame pv = readRenderedFrame(render::expandFramePattern(job.preview, f), f);
        const RenderedFrame rd = readRenderedFrame(render::expandFramePattern(job.render, f), f);
        if (pv.rgb.width() != rd.rgb.width() || pv.rgb.height() != rd.rgb.height())
            throw InputError("frame " + std::to_string(f) + ": '" + rd.path + "' is " + sizeText(rd.rgb) + " but '" +
                             pv.path + "' is " + sizeText(pv.rgb) +
                             " (expected the same size: render both at one --res)");
        const ImageF a = toDisplay(pv.rgb), b = toDisplay(rd.rgb);
        ImageF pair = sideBySide({&a, &b}, {"preview", "render"});
        labelFrame(pair, f);
        if (!pr)
            pr = std::make_unique<MovieWriter>((fs::path(job.out) / "preview_vs_render.mp4").string(), pair.width(),
                                               pair.height(), mo);
        if (pair.width() != pr->width() || pair.height() != pr->height())
            throw InputError("frame " + std::to_string(f) + ": '" + rd.path + "' is " + sizeText(rd.rgb) +
                             ", not the size of the sequence's first frame (compare --movie)");
        pr->addFrame(pair);
        if (!footage || f < footage->sourceFirstFrame() || f > footage->sourceLastFrame()) continue;
        ImageF in = footage->read(f);
        if (in.height() != b.height())
            in = resizeImage(in, std::max(1, int(std::lround(double(in.width()) * b.height() / in.height()))),
                             b.height());
        ImageF both = sideBySide({&in, &b}, {"input", "render"});
        labelFrame(both, f);
        if (!ir)
            ir = std::make_unique<MovieWriter>((fs::path(job.out) / "input_vs_render.mp4").string(), both.width(),
                                               both.height(), mo);
        if (both.width() != ir->width() || both.height() != ir->height()) continue;
        ir->addFrame(both);
        inputFrames.push_back(f);
    }
    pr->finish();
    report.movies.push_back(pr->path());
    report.movieFrames = pr->frames();
    if (ir) {
        ir->finish();
        report.movies.push_back(ir->path());
        if (int(inputFrames.size()) != pr->frames())
            logWarn("compare: input_vs_render.mp4 has " + std::to_string(inputFrames.size()) + " of the " +
                    std::to_string(pr->frames()) + " frames (the others are not in the footage)");
    }
}

/// Nearest-neighbour resample of a mask to w x h.
Mask resampleMask(const Mask& m, int w, int h) {
    Mask out(w, h, 1, 0);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            out.at(x, y) = m.at(std::min(m.width() - 1, int((x + 0.5) * m.width() / w)),
                                std::min(m.height() - 1, int((y + 0.5) * m.height() / h)));
    return out;
}

/// IoU of an image's alpha against a silhouette of the same aspect (-1 and a warning otherwise).
double silhouetteIoU(const ImageF& alpha, const Mask& silhouette, float threshold, int frame, const std::string& what) {
    const double a = double(alpha.width()) / alpha.height(), s = double(silhouette.width()) / silhouette.height();
    if (std::fabs(a / s - 1.0) > 0.01) {
        logWarn("frame " + std::to_string(frame) + ": the " + what + " (" + sizeText(alpha) + ") and the silhouette (" +
                std::to_string(silhouette.width()) + "x" + std::to_string(silhouette.height()) +
                ") differ in aspect; render with the footage camera to measure the reprojection IoU");
        return -1;
    }
    return maskIoU(resampleMask(alphaMask(alpha, threshold), silhouette.width(), silhouette.height()), silhouette);
}

/// Everything read for one frame before any output is written.
struct FrameInputs {
    int frame = 0;
    RenderedFrame preview, render;
    ImageF input;        // footage frame (display RGB), may be empty
    Mask silhouette;     // may be empty
    ImageF model;        // fitted-model raster (display RGB), may be empty
};

FrameInputs readInputs(const CompareJob& job, int f, Footage* footage, const FitSequence* fit) {
    FrameInputs in;
    in.frame = f;
    const std::string p = render::expandFramePattern(job.preview, f), r = render::expandFramePattern(job.render, f);
    if (!fs::exists(p))
        throw InputError("frame " + std::to_string(f) + ": preview '" + p + "' does not exist" + framesFound(job.preview));
    if (!fs::exists(r))
        throw InputError("frame " + std::to_string(f) + ": render '" + r + "' does not exist" + framesFound(job.render));
    in.preview = readRenderedFrame(p, f);
    in.render = readRenderedFrame(r, f);
    if (in.preview.rgb.width() != in.render.rgb.width() || in.preview.rgb.height() != in.render.rgb.height())
        throw InputError("frame " + std::to_string(f) + ": '" + r + "' is " + sizeText(in.render.rgb) + " but '" + p +
                         "' is " + sizeText(in.preview.rgb) + " (expected the same size: render both at one --res)");
    if (footage) in.input = footage->read(f);
    if (!job.silhouettes.empty()) {
        const std::string s = framePath(job.silhouettes, "silhouette", f, "png");
        if (!fs::exists(s)) throw InputError("frame " + std::to_string(f) + ": silhouette '" + s + "' does not exist");
        in.silhouette = readMask(s);
    }
    if (fit) {
        const auto it = std::find_if(fit->frames.begin(), fit->frames.end(), [f](const FitFrame& x) { return x.frame == f; });
        if (it == fit->frames.end())
            throw InputError("frame " + std::to_string(f) + " is not in the fit '" + job.fit + "' (it has frames " +
                             std::to_string(fit->frames.front().frame) + "-" + std::to_string(fit->frames.back().frame) + ")");
        in.model = maskToRGB(rasterizeModel(it->params, fit->imageWidth, fit->imageHeight));
    }
    return in;
}

FrameComparison measure(const CompareJob& job, const FrameInputs& in) {
    FrameComparison c;
    c.frame = in.frame;
    c.width = in.preview.rgb.width();
    c.height = in.preview.rgb.height();
    c.rmse = rmse(in.preview.rgb, in.render.rgb);
    c.psnr = psnr(c.rmse);
    c.ssim = ssim(displayLuma(in.preview.rgb), displayLuma(in.render.rgb));
    c.alphaIoU = maskIoU(alphaMask(in.preview.alpha, job.alphaThreshold), alphaMask(in.render.alpha, job.alphaThreshold));
    c.previewSeconds = in.preview.renderSeconds;
    c.renderSeconds = in.render.renderSeconds;
    const auto& a = in.preview.worldToCamera;
    const auto& b = in.render.worldToCamera;
    if (a.size() == 16 && b.size() == 16)
        for (size_t i = 0; i < 16; ++i) c.camerasMatch = c.camerasMatch && std::fabs(a[i] - b[i]) <= 1e-3f * (1.f + std::fabs(b[i]));
    if (!in.silhouette.empty()) {
        c.previewSilhouetteIoU = silhouetteIoU(in.preview.funnelAlpha, in.silhouette, job.alphaThreshold, in.frame, "preview");
        c.renderSilhouetteIoU = silhouetteIoU(in.render.funnelAlpha, in.silhouette, job.alphaThreshold, in.frame, "render");
        // Looks like the footage: at the silhouette's size (an aspect mismatch was reported above).
        if (!in.input.empty() && c.renderSilhouetteIoU >= 0) {
            c.looked = true;
            c.previewLook = measureLook(in.preview.rgb, in.preview.alpha, in.input, in.silhouette);
            c.renderLook = measureLook(in.render.rgb, in.render.alpha, in.input, in.silhouette);
            const ImageF footage = in.input.width() == in.silhouette.width() && in.input.height() == in.silhouette.height()
                                       ? in.input
                                       : resampleBox(in.input, in.silhouette.width(), in.silhouette.height());
            c.footageDetail = measureDetail(footage, in.silhouette);
            c.renderDetail = measureDetail(toDisplay(in.render.rgb), alphaMask(in.render.funnelAlpha, job.alphaThreshold));
        }
    }
    return c;
}

std::string fmt(double v, const char* f = "%.4f") {
    if (std::isinf(v)) return "inf";
    char b[64];
    std::snprintf(b, sizeof b, f, v);
    return b;
}

/// A hero view as compare keeps it: its display image and its funnel's matte.
struct HeroImage {
    double turn = 0;
    ImageF display;
    Mask matte;
};

/// The display image and the funnel's matte (funnel.A with other volumes, else the volume's A)
/// of a rendered view.
HeroImage heroImage(const render::Framebuffer& fb, double turn, float threshold) {
    HeroImage h;
    h.turn = turn;
    ImageF linear(fb.width, fb.height, 3);
    ImageF alpha(fb.width, fb.height, 1);
    for (size_t i = 0; i < size_t(fb.width) * size_t(fb.height); ++i) {
        for (int c = 0; c < 3; ++c) linear.data()[3 * i + size_t(c)] = fb.beauty[4 * i + size_t(c)];
        alpha.data()[i] = fb.mainAlpha.empty() ? fb.volume[4 * i + 3] : fb.mainAlpha[i];
    }
    h.display = toDisplay(linear);
    h.matte = alphaMask(alpha, threshold);
    return h;
}

/// The hero job of a frame: the render's job at the hero views' samples, with the camera of the
/// frame's render EXR when asked.
render::RenderJob heroJob(const CompareJob& job, int samples, const RenderedFrame& render) {
    render::RenderJob j = *job.heroRender;
    j.options.samples = std::max(j.options.samples, samples);
    if (job.heroCameraFromRender) {
        j.options.camera = cameraOfRenderedFrame(render);
        j.options.width = render.rgb.width();
        j.options.height = render.rgb.height();
    }
    return j;
}

std::string turnText(double deg) {
    char b[32];
    std::snprintf(b, sizeof b, "%.0f deg round", deg);
    return b;
}

/// DIR/turntable.mp4: frame f from `views` turns evenly spaced over a full turn, each labelled.
void writeTurntable(const CompareJob& job, const FrameInputs& in, double fps, CompareReport& report) {
    const int f = in.frame;
    std::vector<double> turns;
    for (int i = 0; i < job.turntableFrames; ++i) turns.push_back(360.0 * i / job.turntableFrames);
    const render::TurnedViews v = render::renderTurnedViews(heroJob(job, 0, in.render), f, turns);
    MovieOptions mo;
    mo.fps = fps;
    MovieWriter movie((fs::path(job.out) / "turntable.mp4").string(), v.images.front().width, v.images.front().height, mo);
    for (size_t i = 0; i < v.images.size(); ++i) {
        HeroImage h = heroImage(v.images[i], turns[i], job.alphaThreshold);
        const std::string t = "frame " + std::to_string(f) + ", " + turnText(turns[i]);
        const int y = h.display.height() - 22;
        fillRect(h.display, 0, y, textWidth(t, 2) + 8, h.display.height(), {0, 0, 0}, 0.6f);
        drawText(h.display, 4, y + 4, t, {1, 1, 1}, 2);
        movie.addFrame(h.display);
    }
    movie.finish();
    report.turntable = movie.path();
    report.turntableFrames = movie.frames();
}

void writeContactSheet(const CompareJob& job, const std::vector<FrameInputs>& inputs,
                       const std::vector<std::vector<HeroImage>>& heroes, const std::string& path) {
    std::vector<std::string> labels;
    SheetRow input{"input", {}}, sil{"silhouette", {}}, model{"fitted model", {}}, prev{"preview", {}}, rend{"volume render", {}};
    for (const FrameInputs& in : inputs) {
        labels.push_back("frame " + std::to_string(in.frame));
        input.panels.push_back(in.input);
        sil.panels.push_back(in.silhouette.empty() ? ImageF() : maskToRGB(in.silhouette));
        model.panels.push_back(in.model);
        prev.panels.push_back(toDisplay(in.preview.rgb));
        rend.panels.push_back(toDisplay(in.render.rgb));
    }
    std::vector<SheetRow> rows;
    if (!inputs.front().input.empty()) rows.push_back(input);
    if (!inputs.front().silhouette.empty()) rows.push_back(sil);
    if (!inputs.front().model.empty()) rows.push_back(model);
    rows.push_back(prev);
    rows.push_back(rend);
    for (size_t k = 0; !heroes.empty() && k < heroes.front().size(); ++k) {
        SheetRow h{turnText(heroes.front()[k].turn), {}};
        for (const std::vector<HeroImage>& frame : heroes) h.panels.push_back(frame[k].display);
        rows.push_back(h);
    }
    SheetLayout layout;
    layout.panelWidth = job.panelWidth;
    writeImage8(path, makeContactSheet(labels, rows, layout));
}

}  // namespace

RenderedFrame readRenderedFrame(const std::string& path, int frame) {
    const std::string where = "frame " + std::to_string(frame) + ": '" + path + "'";
    std::string error;
    auto in = imageio::module().open(path, error);
    if (!in) throw InputError(where + " cannot be read: " + error);
    const imageio::Spec& spec = in->spec();
    const auto channel = [&](const char* name) {
        for (int c = 0; c < spec.channels && size_t(c) < spec.channelNames.size(); ++c)
            if (spec.channelNames[size_t(c)] == name) return c;
        return -1;
    };
    const int r = channel("R"), g = channel("G"), b = channel("B");
    if (r < 0 || g < 0 || b < 0) throw InputError(where + " has no R, G, B channels");
    std::vector<float> px(size_t(spec.width) * size_t(spec.height) * size_t(spec.channels));
    if (!in->readFloat(0, spec.channels, px.data(), error)) throw InputError(where + " cannot be decoded: " + error);
    RenderedFrame f;
    f.path = path;
    f.frame = frame;
    int a = channel("volume.A");
    f.alphaChannel = "volume.A";
    if (a < 0) {
        a = channel("A");
        f.alphaChannel = a < 0 ? "" : "A";
    }
    f.rgb = ImageF(spec.width, spec.height, 3);
    f.alpha = ImageF(spec.width, spec.height, 1, 1.f);
    const int rgb[3] = {r, g, b};
    for (size_t i = 0; i < size_t(spec.width) * size_t(spec.height); ++i) {
        const float* p = px.data() + i * size_t(spec.channels);
        for (int c = 0; c < 3; ++c) f.rgb.data()[i * 3 + size_t(c)] = p[rgb[c]];
        if (a >= 0) f.alpha.data()[i] = p[a];
    }
    f.funnelAlpha = f.alpha;
    if (const int fa = channel("funnel.A"); fa >= 0)
        for (size_t i = 0; i < size_t(spec.width) * size_t(spec.height); ++i)
            f.funnelAlpha.data()[i] = px[i * size_t(spec.channels) + size_t(fa)];
    const auto seconds = spec.floats.find("tornado:renderSeconds");
    f.renderSeconds = seconds == spec.floats.end() ? -1.f : seconds->second;
    const auto mode = spec.strings.find("tornado:volumeMode");
    if (mode != spec.strings.end()) f.mode = mode->second;
    const auto w2c = spec.matrices.find("worldToCamera");
    if (w2c != spec.matrices.end()) f.worldToCamera = w2c->second;
    const auto w2n = spec.matrices.find("worldToNDC");
    if (w2n != spec.matrices.end()) f.worldToNDC = w2n->second;
    return f;
}

render::CameraOptions cameraOfRenderedFrame(const RenderedFrame& frame) {
    const std::string where = "frame " + std::to_string(frame.frame) + ": '" + frame.path + "'";
    if (frame.worldToCamera.size() != 16 || frame.worldToNDC.size() != 16)
        throw InputError(where + " has no worldToCamera/worldToNDC matrices (expected an EXR written by render)");
    const auto& m = frame.worldToCamera;
    // Rows are world axes, columns camera axes (row vectors): column c holds camera axis c.
    const Vec3 right{m[0], m[4], m[8]}, up{m[1], m[5], m[9]}, fwd{m[2], m[6], m[10]};
    const Vec3 eye = -(right * double(m[12]) + up * double(m[13]) + fwd * double(m[14]));
    // A point 2 m ahead and 2 m to the right lands at x_ndc = (1 / tan(half fov) + 1) / 2, with
    // w = its depth, 2 (an orthographic view's w is 1).
    const auto& n = frame.worldToNDC;
    const Vec3 p = eye + fwd * 2.0 + right * 2.0;
    const double X = p.x * n[0] + p.y * n[4] + p.z * n[8] + n[12];
    const double W = p.x * n[3] + p.y * n[7] + p.z * n[11] + n[15];
    const double x = W != 0 ? X / W : 0;
    if (!(std::fabs(W - 2) < 1e-2) || !(x > 0.5))
        throw InputError(where + " is not a perspective view (its worldToNDC), so its camera cannot be turned round the funnel");
    render::CameraOptions o;
    o.autoFrame = false;
    o.position = eye;
    o.lookAt = eye + fwd * 100.0;
    o.up = {0, 1, 0};
    o.fovDegrees = 2 * std::atan(1 / (2 * x - 1)) * 180 / 3.14159265358979323846;
    return o;
}

void writeExrSequenceMovie(const std::string& pattern, const std::vector<int>& frames, const std::string& moviePath,
                           double fps, int crf) {
    if (frames.empty()) throw InternalError("movie " + moviePath + ": no frames");
    MovieOptions mo;
    mo.fps = fps;
    mo.crf = crf;
    std::unique_ptr<MovieWriter> movie;
    for (int f : frames) {
        const RenderedFrame fr = readRenderedFrame(render::expandFramePattern(pattern, f), f);
        if (!movie) movie = std::make_unique<MovieWriter>(moviePath, fr.rgb.width(), fr.rgb.height(), mo);
        if (fr.rgb.width() != movie->width() || fr.rgb.height() != movie->height())
            throw InputError("frame " + std::to_string(f) + ": '" + fr.path + "' is " + sizeText(fr.rgb) + ", not " +
                             std::to_string(movie->width()) + "x" + std::to_string(movie->height()) +
                             " as the sequence's first frame");
        movie->addLinearFrame(fr.rgb.data().data(), 3);
    }
    movie->finish();
}

CompareReport runCompare(const CompareJob& given) {
    if (given.preview.empty() || given.render.empty()) throw UsageError("compare needs --preview and --render");
    CompareJob job = given;  // folders become their frame patterns
    job.preview = framePatternOf(given.preview, "--preview");
    job.render = framePatternOf(given.render, "--render");
    if (job.frames.empty()) throw UsageError("compare needs --frames (e.g. 1,12,24)");
    if (job.out.empty()) throw UsageError("compare needs --out DIR");
    if (!(job.alphaThreshold >= 0 && job.alphaThreshold < 1)) throw UsageError("--alpha-threshold must be in [0, 1)");
    if (job.panelWidth < 16 || job.panelWidth > 4096) throw UsageError("--panel-width must be in [16, 4096]");
    if (job.turntable && !job.heroRender)
        throw UsageError("compare --turntable needs the cache the render was made from (--vdb)");
    if (job.heroRender && (job.heroSamples < 1 || job.heroSamples > 4096))
        throw UsageError("--hero-spp must be in [1, 4096], found " + std::to_string(job.heroSamples));
    if (job.turntable && (job.turntableFrames < 8 || job.turntableFrames > 3600))
        throw UsageError("--turntable-frames must be in [8, 3600], found " + std::to_string(job.turntableFrames));
    if (job.frames == "all" || job.frames.back() == '-')
        throw UsageError("--frames '" + job.frames + "': list the frames to compare (e.g. 1,12,24 or 1-24x4); "
                         "open ranges and 'all' are not supported");
    const std::vector<int> frames = parseFrameSpec(job.frames, 99999999, "--frames", 0);
    if (frames.size() > 200) throw UsageError("--frames selects " + std::to_string(frames.size()) + " frames; at most 200");
    if (frames.size() > 1 && (job.preview.find('#') == std::string::npos || job.render.find('#') == std::string::npos))
        throw UsageError("comparing " + std::to_string(frames.size()) + " frames needs '#' patterns in --preview and --render");
    // Read and check every input first: a bad frame leaves no output behind.
    std::unique_ptr<FitSequence> fit;
    if (!job.fit.empty()) fit = std::make_unique<FitSequence>(readFitJson(job.fit));
    std::unique_ptr<Footage> footage;
    if (!job.footage.empty()) {
        FootageOptions fo;
        fo.workingWidth = fit ? fit->imageWidth : 0;
        footage = std::make_unique<Footage>(job.footage, fo);
        for (int f : frames)
            if (f < footage->sourceFirstFrame() || f > footage->sourceLastFrame())
                throw InputError("frame " + std::to_string(f) + " is not in the footage '" + job.footage + "' (it has frames " +
                                 std::to_string(footage->sourceFirstFrame()) + "-" + std::to_string(footage->sourceLastFrame()) + ")");
    }
    std::vector<FrameInputs> inputs;
    for (int f : frames) inputs.push_back(readInputs(job, f, footage.get(), fit.get()));
    CompareReport report;
    for (const FrameInputs& in : inputs) report.frames.push_back(measure(job, in));
    for (const FrameComparison& c : report.frames)
        if (!c.camerasMatch)
            logWarn("frame " + std::to_string(c.frame) + ": the two EXRs have different worldToCamera matrices; "
                    "the metrics compare different views (give both the same --position/--look-at)");

    std::vector<std::vector<HeroImage>> heroes;  // per frame, per turn
    if (job.heroRender && !job.heroTurns.empty())
        for (size_t i = 0; i < inputs.size(); ++i) {
            const render::TurnedViews v = render::renderTurnedViews(heroJob(job, job.heroSamples, inputs[i].render), inputs[i].frame,
                                                                  job.heroTurns);
            heroes.emplace_back();
            for (size_t k = 0; k < v.images.size(); ++k) {
                heroes.back().push_back(heroImage(v.images[k], job.heroTurns[k], job.alphaThreshold));
                HeroView h;
                h.turnDegrees = job.heroTurns[k];
                h.detail = measureDetail(heroes.back().back().display, heroes.back().back().matte);
                report.frames[i].heroes.push_back(h);
            }
        }

    ensureOutputDir(job.out);
    for (size_t i = 0; i < heroes.size(); ++i)
        for (size_t k = 0; k < heroes[i].size(); ++k) {
            char name[32];
            std::snprintf(name, sizeof name, "hero_%03d", int(std::lround(job.heroTurns[k])));
            HeroView& h = report.frames[i].heroes[k];
            h.image = framePath(job.out, name, inputs[i].frame, "png");
            writeImage8(h.image, heroes[i][k].display);
        }
    for (size_t i = 0; i < inputs.size(); ++i) {
        const ImageF p = toDisplay(inputs[i].preview.rgb), r = toDisplay(inputs[i].render.rgb);
        const ImageF d = differenceImage(p, r);
        FrameComparison& c = report.frames[i];
        c.sideBySide = framePath(job.out, "side_by_side", c.frame, "png");
        c.difference = framePath(job.out, "difference", c.frame, "png");
        writeImage8(c.sideBySide, sideBySide({&p, &r, &d}, {"preview", "render", "|diff| x4"}));
        writeImage8(c.difference, d);
    }
    report.contactSheet = (fs::path(job.out) / "contact_sheet.png").string();
    writeContactSheet(job, inputs, heroes, report.contactSheet);
    report.summaryJson = (fs::path(job.out) / "summary.json").string();
    report.summaryMarkdown = (fs::path(job.out) / "summary.md").string();
    writeTextFileAtomic(report.summaryJson, compareJson(job, report).dump(2) + "\n");
    writeTextFileAtomic(report.summaryMarkdown, compareMarkdown(job, report));
    const double fps = fit && fit->fps > 0 ? fit->fps : footage && footage->fps() > 0 ? footage->fps() : 24.0;
    if (job.movie) writeCompareMovies(job, footage.get(), fps, report);
    if (job.turntable) writeTurntable(job, inputs[inputs.size() / 2], fps, report);
    return report;
}

namespace {

const char* const kLookRegions =
    "at the silhouette's size W x H: inside = the silhouette; storm base = the max(4, 0.06 H) rows above its top row "
    "over its columns in its top rows widened by max(4, 0.03 W) px each side; ground = as many rows below its foot "
    "over its columns in its lowest rows, widened alike; Lab = mean per-pixel CIE76 distance (sRGB, D65)";
const char* const kLookTargets = "issue 12: silhouette IoU >= 0.90, Lab inside <= 10, storm base <= 15 with alpha >= 0.8, "
                                 "ground <= 20, row-luminance r >= 0.5";

const char* const kDetailFigures =
    "over the funnel's matte M (the silhouette for the footage; alpha > the threshold of funnel.A, else of the volume's A, "
    "for a render): outline roughness = RMS of each row's left and right edge about the line fitted to it over the "
    "2h + 1 rows round it (h = max(2, rows/20)), over M's median width; high-pass L* = RMS of L* minus its Gaussian mean over M (sigma max(1, 0.015 H) px) "
    "inside M eroded by 2 sigma";

nlohmann::json lookJson(const LookFigures& f) {
    const auto orNull = [](double v) { return v < 0 || !std::isfinite(v) ? nlohmann::json() : nlohmann::json(v); };
    return {{"lab_inside", orNull(f.labInside)},
            {"lab_inside_mean_colour", orNull(f.labInsideMeanColour)},
            {"lab_storm_base", orNull(f.labBase)},
            {"lab_storm_base_mean_colour", orNull(f.labBaseMeanColour)},
            {"alpha_storm_base", orNull(f.alphaBase)},
            {"lab_ground", orNull(f.labGround)},
            {"lab_ground_mean_colour", orNull(f.labGroundMeanColour)},
            {"row_luminance_r", f.rowLuminanceMeasured ? nlohmann::json(f.rowLuminanceR) : nlohmann::json()},
            {"pixels", {{"inside", f.insidePixels}, {"storm_base", f.basePixels}, {"ground", f.groundPixels}}}};
}

nlohmann::json detailJson(const DetailFigures& f) {
    const auto orNull = [](double v) { return v < 0 || !std::isfinite(v) ? nlohmann::json() : nlohmann::json(v); };
    return {{"outline_roughness", orNull(f.outlineRoughness)}, {"high_pass_l", orNull(f.highPassL)},
            {"rows", f.rows}, {"pixels", f.pixels}};
}

}  // namespace

nlohmann::json compareJson(const CompareJob& job, const CompareReport& report) {
    nlohmann::json frames = nlohmann::json::array();
    const auto orNull = [](double v) { return v < 0 || !std::isfinite(v) ? nlohmann::json() : nlohmann::json(v); };
    for (const FrameComparison& c : report.frames) {
        const double ratio = c.previewSeconds > 0 && c.renderSeconds > 0 ? c.renderSeconds / c.previewSeconds : -1;
        frames.push_back({{"frame", c.frame}, {"width", c.width}, {"height", c.height}, {"rmse", c.rmse},
                          {"psnr_db", std::isfinite(c.psnr) ? nlohmann::json(c.psnr) : nlohmann::json("inf")},
                          {"ssim", c.ssim}, {"alpha_iou", c.alphaIoU},
                          {"preview_seconds", orNull(c.previewSeconds)}, {"render_seconds", orNull(c.renderSeconds)},
                          {"speedup", orNull(ratio)},
                          {"preview_silhouette_iou", orNull(c.previewSilhouetteIoU)},
                          {"render_silhouette_iou", orNull(c.renderSilhouetteIoU)},
                          {"cameras_match", c.camerasMatch}, {"side_by_side", c.sideBySide},
                          {"difference", c.difference}});
        if (c.looked) frames.back()["look"] = {{"preview", lookJson(c.previewLook)}, {"render", lookJson(c.renderLook)}};
        if (c.looked || !c.heroes.empty()) {
            nlohmann::json d;
            if (c.looked) {
                d["footage"] = detailJson(c.footageDetail);
                d["render"] = detailJson(c.renderDetail);
            }
            nlohmann::json h = nlohmann::json::array();
            for (const HeroView& v : c.heroes) {
                nlohmann::json e = detailJson(v.detail);
                e["turn_degrees"] = v.turnDegrees;
                e["image"] = v.image;
                h.push_back(e);
            }
            d["heroes"] = h;
            frames.back()["detail"] = d;
        }
    }
    return {{"format", "tornadovdb-compare"}, {"version", 1}, {"tool", std::string("tornadovdb ") + TORNADO_VERSION},
            {"preview", job.preview}, {"render", job.render}, {"footage", job.footage},
            {"silhouettes", job.silhouettes}, {"fit", job.fit}, {"alpha_threshold", job.alphaThreshold},
            {"contact_sheet", report.contactSheet}, {"look_regions", kLookRegions}, {"look_targets", kLookTargets},
            {"detail_figures", kDetailFigures}, {"turntable", report.turntable.empty() ? nlohmann::json() : nlohmann::json(report.turntable)},
            {"frames", frames}};
}

std::string compareMarkdown(const CompareJob& job, const CompareReport& report) {
    std::string s = "# Preview vs render\n\npreview `" + job.preview + "`, render `" + job.render + "`, alpha > " +
                    fmt(job.alphaThreshold, "%.2f") + "\n\n";
    const bool sil = !job.silhouettes.empty();
    s += "| frame | RMSE | PSNR (dB) | SSIM | alpha IoU | preview s | render s | speed-up |";
    s += sil ? " preview vs silhouette IoU | render vs silhouette IoU |\n" : "\n";
    s += "|---:|---:|---:|---:|---:|---:|---:|---:|";
    s += sil ? "---:|---:|\n" : "\n";
    const auto opt = [](double v, const char* f) { return v < 0 ? std::string("-") : fmt(v, f); };
    for (const FrameComparison& c : report.frames) {
        const double ratio = c.previewSeconds > 0 && c.renderSeconds > 0 ? c.renderSeconds / c.previewSeconds : -1;
        s += "| " + std::to_string(c.frame) + " | " + fmt(c.rmse) + " | " + fmt(c.psnr, "%.2f") + " | " + fmt(c.ssim) +
             " | " + fmt(c.alphaIoU, "%.3f") + " | " + opt(c.previewSeconds, "%.4f") + " | " +
             opt(c.renderSeconds, "%.3f") + " | " + opt(ratio, "%.1fx") + " |";
        if (sil) s += " " + opt(c.previewSilhouetteIoU, "%.3f") + " | " + opt(c.renderSilhouetteIoU, "%.3f") + " |";
        s += c.camerasMatch ? "\n" : " (cameras differ)\n";
    }
    if (std::any_of(report.frames.begin(), report.frames.end(), [](const FrameComparison& c) { return c.looked; })) {
        s += "\n## Looks like the footage\n\n" + std::string(kLookRegions) + ".\nTargets (" + kLookTargets + ").\n\n";
        s += "| frame | image | IoU vs silhouette | Lab inside | Lab storm base | alpha storm base | Lab ground | row luminance r |\n";
        s += "|---:|---|---:|---:|---:|---:|---:|---:|\n";
        for (const FrameComparison& c : report.frames) {
            if (!c.looked) continue;
            const auto row = [&](const char* name, const LookFigures& f, double iou) {
                s += "| " + std::to_string(c.frame) + " | " + name + " | " + opt(iou, "%.3f") + " | " +
                     opt(f.labInside, "%.1f") + " | " + opt(f.labBase, "%.1f") + " | " + opt(f.alphaBase, "%.2f") +
                     " | " + opt(f.labGround, "%.1f") + " | " +
                     (f.rowLuminanceMeasured ? fmt(f.rowLuminanceR, "%.2f") : std::string("-")) + " |\n";
            };
            row("preview", c.previewLook, c.previewSilhouetteIoU);
            row("render", c.renderLook, c.renderSilhouetteIoU);
        }
    }
    const bool heroes = std::any_of(report.frames.begin(), report.frames.end(), [](const FrameComparison& c) { return !c.heroes.empty(); });
    const bool details = heroes || std::any_of(report.frames.begin(), report.frames.end(), [](const FrameComparison& c) { return c.looked; });
    if (details) {
        s += "\n## Seen from round the funnel\n\n" + std::string(kDetailFigures) +
             ". A surface of revolution scores about 0 on both; the footage's figures are of its one view.\n\n";
        s += "| frame | view | outline roughness | high-pass L* | rows |\n|---:|---|---:|---:|---:|\n";
        const auto row = [&](int frame, const std::string& view, const DetailFigures& f) {
            s += "| " + std::to_string(frame) + " | " + view + " | " + opt(f.outlineRoughness, "%.4f") + " | " +
                 opt(f.highPassL, "%.2f") + " | " + std::to_string(f.rows) + " |\n";
        };
        for (const FrameComparison& c : report.frames) {
            if (c.looked) {
                row(c.frame, "footage", c.footageDetail);
                row(c.frame, "render (matched view)", c.renderDetail);
            }
            for (const HeroView& h : c.heroes) row(c.frame, "render, " + turnText(h.turnDegrees), h.detail);
        }
    }
    s += "\nContact sheet: `" + report.contactSheet + "`\n";
    if (!report.turntable.empty())
        s += "Turntable: `" + report.turntable + "` (" + std::to_string(report.turntableFrames) + " frames)\n";
    return s;
}

}  // namespace tornado::preview
