#include "tornado/scene/scene.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/scene/json_fields.h"
#include "tornado/scene/scene_stages.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace tornado {

namespace {

void readSynthetic(JsonFields f, SynthOptions& o) {
    f.get("width", o.width, 32, 8192);
    f.get("height", o.height, 32, 8192);
    f.get("frames", o.frames, 1, 100000);
    f.get("fps", o.fps, 1e-3, 1000);
    f.get("seed", o.seed);
    f.get("noise", o.noiseSigma, 0, 0.5);
    f.get("crf", o.crf, 0, 51);
    f.get("sway", o.swayPixels, 0, 1e5);
    f.get("breathe", o.breathe, 0, 0.5);
    bool video = o.video;
    f.get("video", video);
    o.video = video;
    f.finish();
}

void readFootage(JsonFields f, Scene& s, const fs::path& base) {
    std::string path;
    f.get("path", path);
    f.get("frames", s.footage.frames);
    f.get("width", s.footage.workingWidth, 0, 1 << 16);
    f.get("fps", s.footage.fps, 0, 1000);
    if (f.has("synthetic")) {
        SynthOptions o;
        readSynthetic(f.object("synthetic"), o);
        s.synthetic = o;
    } else {
        f.markKnown("synthetic");
    }
    if (!path.empty()) s.footagePath = fs::path(path).is_absolute() ? path : (base / path).lexically_normal().string();
    f.finish();
}

void readSegment(JsonFields f, SegmentOptions& o) {
    f.get("threshold", o.threshold, 0, 1);
    const int pol = f.getEnum("polarity", {"dark", "bright"});
    if (pol >= 0) o.polarity = pol == 0 ? Polarity::Dark : Polarity::Bright;
    f.get("histogram_frames", o.histogramFrames, 1, 1000);
    f.get("roi", o.roi);
    f.get("ground_row", o.groundRow, 0, 1 << 16);
    f.get("cloud_base_row", o.cloudBaseRow, 0, 1 << 16);
    f.get("seed", o.seed);
    f.get("open_radius", o.openRadius, 0, 50);
    f.get("close_radius", o.closeRadius, 0, 50);
    f.get("temporal", o.temporal);
    f.finish();
}

void readFit(JsonFields f, FitOptions& o) {
    f.get("segments", o.segments, 1, 200);
    f.get("hierarchy", o.hierarchy, 1, 200);
    f.get("max_width_fraction", o.maxWidthFraction, 0.01, 1);
    f.get("penalty_weight", o.penaltyWeight, 0, 1e6);
    f.get("monotone_weight", o.monotoneWeight, 0, 1e6);
    f.get("restart_gain", o.restartGain, 0, 1);
    f.get("smooth", o.smoothSigma, 0, 1000);
    f.get("restarts", o.restarts, 0, 100);
    f.get("tolerance_px", o.tolerancePixels, 1e-6, 100);
    f.get("warm_tolerance_px", o.warmTolerancePixels, 1e-6, 100);
    const int warm = f.getEnum("warm_optimizer", {"blockwise", "simplex"});
    if (warm >= 0) o.warmOptimizer = warm == 0 ? WarmOptimizer::Blockwise : WarmOptimizer::NelderMead;
    f.get("max_evaluations", o.maxEvaluations, 10, 100000000);
    f.get("coarse_blur_px", o.coarseBlurSigma, 0, 100);
    f.get("min_funnel_area", o.minFunnelArea, 0, 1e9);
    f.get("refit_below_iou", o.refitBelowIoU, 0, 1);
    f.finish();
}

/// Work over a memory budget is refused when the scene loads (exit 5), not after the analysis
/// stages ran. With match_footage the resolution comes from the fit: checked by the stages then.
void checkSceneBudgets(const Scene& s, const std::string& file) {
    const auto refuse = [&](const std::string& path, double bytes, double budget, const std::string& what) {
        throw ResourceError(file + ": " + path + ": " + overBudgetMessage(what, bytes, budget));
    };
    const auto size = [](int w, int h) { return std::to_string(w) + "x" + std::to_string(h); };
    if (s.renderEnabled && !s.matchFootageCamera && s.render.estimateBytes() > s.render.memoryBudgetBytes)
        refuse("$.render", s.render.estimateBytes(), s.render.memoryBudgetBytes,
               "a " + size(s.render.width, s.render.height) + " render");
    if (s.previewEnabled && !s.matchFootageCamera && s.preview.estimateBytes() > s.preview.memoryBudgetBytes)
        refuse("$.preview", s.preview.estimateBytes(), s.preview.memoryBudgetBytes,
               "a " + size(s.preview.width, s.preview.height) + " preview");
    if (s.extendFrames > 0) {
        try {
            checkExtendBudget(s.extendFrames, s.fit.segments);
        } catch (const ResourceError& e) {
            throw ResourceError(file + ": $.extend.frames: " + e.what());
        }
    }
}

/// Applies one `--set PATH=VALUE` to the scene's JSON (objects along the path made as needed).
void applyOverride(json& root, const std::string& assignment, const std::string& file) {
    const std::string where = "--set '" + assignment + "'";
    const size_t eq = assignment.find('=');
    if (eq == std::string::npos || eq == 0)
        throw UsageError(where + ": expected PATH=VALUE, e.g. render.samples=64");
    std::string path = assignment.substr(0, eq);
    if (path.rfind("$.", 0) == 0) path = path.substr(2);
    const std::string text = assignment.substr(eq + 1);
    json value;
    try {
        value = json::parse(text);
    } catch (const json::exception&) {
        value = text;  // a bare word: a string ("footage.path=clip.mp4")
    }
    if (!root.is_object()) throw InputError(file + ": the scene is not a JSON object; cannot apply " + where);
    json* node = &root;
    std::string walked = "$";
    size_t start = 0;
    while (true) {
        const size_t dot = path.find('.', start);
        const std::string key = path.substr(start, dot == std::string::npos ? std::string::npos : dot - start);
        if (key.empty()) throw UsageError(where + ": empty key in the path '" + path + "'");
        if (dot == std::string::npos) {
            (*node)[key] = value;
            return;
        }
        walked += "." + key;
        json& next = (*node)[key];
        if (next.is_null()) next = json::object();
        if (!next.is_object())
            throw InputError(file + ": " + walked + " is " + std::string(next.type_name()) + ", not an object; cannot apply " +
                             where);
        node = &next;
        start = dot + 1;
    }
}

}  // namespace

Scene parseScene(const std::string& text, const std::string& file, const std::vector<std::string>& overrides) {
    json root;
    try {
        root = json::parse(text);
    } catch (const json::exception& e) {  // parse_error, and out_of_range for numbers too large
        throw InputError(file + ": not valid JSON: " + e.what());
    }
    for (const std::string& o : overrides) applyOverride(root, o, file);
    JsonDiagnostics diag(file);
    Scene s;
    s.file = file;
    const fs::path base = file.empty() ? fs::current_path() : fs::absolute(file).parent_path();
    JsonFields top(&root, "$", diag);
    if (!root.is_object()) diag.throwIfErrors();
    if (!root.contains("version")) {
        diag.error("$.version", "missing; expected " + std::to_string(Scene::kVersion));
    } else {
        int version = 0;
        top.get("version", version);
        if (version != Scene::kVersion && root["version"].is_number_integer())
            diag.error("$.version", "found " + root["version"].dump() + ", expected " + std::to_string(Scene::kVersion));
    }
    top.get("name", s.name);
    s.outputDir = "out/" + s.name;
    top.get("output", s.outputDir);
    readFootage(top.object("footage"), s, base);
    readSegment(top.object("segment"), s.segment);
    readFit(top.object("fit"), s.fit);
    readExtendSection(top.object("extend"), s.extendFrames, s.extend);
    readShapeSection(top.object("shape"), s.cache.shape);
    top.markKnown("motion");
    readMotionSection(&root, file, diag, s.cache.motion);
    const json* densityRoot = root.contains("density") ? &root["density"] : nullptr;
    readDensitySection(top.object("density"), densityRoot, diag, s.cache.density);
    readWindSection(top.object("wind"), s.cache.wind);
    readCacheSection(top.object("cache"), s.cache, s.cacheEnabled);
    SceneView view{s.render.camera, s.render.sun, s.render.sky, s.render.ground};
    readViewSections(top, view);
    readRenderSection(top.object("render"), s.render, s.renderEnabled, s.renderVdb, s.renderFrames);
    if (!s.renderVdb.empty() && !fs::path(s.renderVdb).is_absolute())
        s.renderVdb = (base / s.renderVdb).lexically_normal().string();
    readPreviewSection(top.object("preview"), s.preview, s.previewEnabled, s.previewColourFromFootage);
    readCompareSection(top.object("compare"), s.compareFrames, s.compareEnabled);
    top.finish();
    // One view for both renderers, and the preview's funnel is the cache's funnel.
    s.render.camera = s.preview.camera = view.camera;
    s.render.sun = s.preview.sun = view.sun;
    s.render.sky = s.preview.sky = view.sky;
    s.render.ground = s.preview.ground = view.ground;
    s.matchFootageCamera = view.matchFootage;
    s.preview.shape = s.cache.shape;
    s.preview.density = s.cache.density;
    s.preview.wind = s.cache.wind;
    s.preview.motion = s.cache.motion;
    if (s.synthetic && root["footage"].contains("path"))
        diag.error("$.footage", "give either \"path\" or \"synthetic\", not both");
    if (!s.synthetic && s.footagePath.empty() && s.renderVdb.empty())
        diag.error("$.footage.path", "missing; expected a clip, an image-sequence pattern, or a \"synthetic\" block "
                   "(or render.vdb to render an existing VDB)");
    if (diag.ok()) {
        try {
            s.fit.validate();
        } catch (const Error& e) {
            diag.error("$.fit", e.what());
        }
        // Cross-field checks of the cache (fitPath/outDir are the pipeline's, filled later).
        CacheOptions probe = s.cache;
        probe.fitPath = "fit.json";
        probe.outDir = s.outputDir;
        for (const std::string& problem : probe.validate()) diag.error("$", problem);
        const std::vector<std::string> renderProblems = s.render.validate();
        for (const std::string& problem : renderProblems) diag.error("$.render", problem);
        // The preview's own checks too (particles, sprites...), so none fails after the analysis
        // stages ran; the view it shares with the render was reported just above.
        preview::PreviewOptions previewProbe = s.preview;
        previewProbe.fitPath = "fit.json";
        previewProbe.out = s.outputDir;
        for (const std::string& problem : previewProbe.validate())
            if (std::find(renderProblems.begin(), renderProblems.end(), problem) == renderProblems.end())
                diag.error("$.preview", problem);
    }
    diag.throwIfErrors();
    checkSceneBudgets(s, file);
    if (s.synthetic) s.footagePath = (fs::path(s.outputDir) / "footage" / "clip.mp4").string();
    return s;
}

Scene loadScene(const std::string& path, const std::vector<std::string>& overrides) {
    return parseScene(readTextFile(path), path, overrides);
}

json Scene::toJson() const {
    json j = {{"version", kVersion}, {"name", name}, {"output", outputDir}};
    json foot = {{"frames", footage.frames}, {"width", footage.workingWidth}, {"fps", footage.fps}};
    if (synthetic) {
        const SynthOptions& o = *synthetic;
        foot["synthetic"] = {{"width", o.width}, {"height", o.height}, {"frames", o.frames}, {"fps", o.fps},
                             {"seed", o.seed}, {"noise", o.noiseSigma}, {"crf", o.crf}, {"sway", o.swayPixels},
                             {"breathe", o.breathe}, {"video", o.video}};
    } else if (!footagePath.empty()) {
        foot["path"] = fs::absolute(footagePath).string();
    }
    j["footage"] = foot;
    json seg = {{"polarity", segment.polarity == Polarity::Dark ? "dark" : "bright"},
                {"histogram_frames", segment.histogramFrames},
                {"open_radius", segment.openRadius},
                {"close_radius", segment.closeRadius},
                {"temporal", segment.temporal}};
    seg["threshold"] = segment.threshold ? json(*segment.threshold) : json(nullptr);
    seg["roi"] = segment.roi ? json(*segment.roi) : json(nullptr);
    seg["ground_row"] = segment.groundRow ? json(*segment.groundRow) : json(nullptr);
    seg["cloud_base_row"] = segment.cloudBaseRow ? json(*segment.cloudBaseRow) : json(nullptr);
    seg["seed"] = segment.seed ? json(*segment.seed) : json(nullptr);
    j["segment"] = seg;
    j["fit"] = {{"segments", fit.segments},
                {"hierarchy", fit.hierarchy},
                {"max_width_fraction", fit.maxWidthFraction},
                {"penalty_weight", fit.penaltyWeight},
                {"monotone_weight", fit.monotoneWeight},
                {"restart_gain", fit.restartGain},
                {"smooth", fit.smoothSigma},
                {"restarts", fit.restarts},
                {"tolerance_px", fit.tolerancePixels},
                {"warm_tolerance_px", fit.warmTolerancePixels},
                {"warm_optimizer", warmOptimizerName(fit.warmOptimizer)},
                {"max_evaluations", fit.maxEvaluations},
                {"coarse_blur_px", fit.coarseBlurSigma},
                {"min_funnel_area", fit.minFunnelArea},
                {"refit_below_iou", fit.refitBelowIoU}};
    for (const json& part : {stagesToJson(*this), renderPreviewToJson(*this)})
        for (auto it = part.begin(); it != part.end(); ++it) j[it.key()] = it.value();
    return j;
}

}  // namespace tornado
