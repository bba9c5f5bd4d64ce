// Scene files. Every section is an OptionTable<Scene> (core/option_table.h) built from the
// stages' own tables, and names the stages whose outputs depend on it: reading, the effective
// JSON and the stage stamps all come from this one list (sceneSections()).
#include "tornado/scene/scene.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/json_fields.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace tornado {

namespace {

using SceneTable = OptionTable<Scene>;

/// Accessors from the scene to the option structs its sections fill.
template <class S>
std::function<S&(Scene&)> part(S Scene::*member) {
    return [member](Scene& s) -> S& { return s.*member; };
}

SceneTable footageSection() {
    SceneTable t("footage");
    t.value("path", &Scene::footagePath, "the clip or image-sequence pattern (relative to the scene file)");
    t.merge(part(&Scene::footage), footageTable());
    SceneTable::Entry synth;  // present: synthetic footage made on first use (the demo)
    synth.key = "synthetic";
    synth.read = [](JsonFields& f, Scene& s) {
        if (!f.has("synthetic")) return f.markKnown("synthetic");
        SynthOptions o;
        synthTable().read(f.object("synthetic"), o);
        s.synthetic = o;
    };
    synth.write = [](json& j, const Scene& s) {
        if (s.synthetic) j["synthetic"] = synthTable().toJson(*s.synthetic);
    };
    synth.describe = [](const Scene&, const std::string& path, std::vector<KeyDoc>& out) {
        out.push_back({SceneTable::join(path, "synthetic"), "{...}", nullptr, "", "",
                       "instead of path: a synthetic clip (with its truth) made on first use"});
        synthTable().describeInto(SynthOptions{}, SceneTable::join(path, "synthetic"), out);
    };
    t.custom(synth);
    return t;
}

SceneTable motionSection() {
    SceneTable t("motion");
    SceneTable::Entry all;  // the motion module parses (and reports on) the whole object itself
    all.read = [](JsonFields& f, Scene& s) {
        const json* j = f.self();
        f.markAllKnown();
        if (!j) return;
        try {
            s.cache.motion = motionFromJson(*j, f.path() + ".");
        } catch (const InputError& e) {
            f.errorHere(e.what());
        }
    };
    all.write = [](json& j, const Scene& s) { j = motionToJson(s.cache.motion); };
    all.describe = [](const Scene& s, const std::string& path, std::vector<KeyDoc>& out) {
        const json j = motionToJson(s.cache.motion);
        out.push_back({path + ".path.pivot", "X,Y,Z", j["path"]["pivot"], "", "",
                       "the point the path's rotate_y_deg turns the funnel about (m)"});
        out.push_back({path + ".path.keys", "[{...}, ...]", j["path"]["keys"], "", "",
                       "rigid path keys, interpolated with Catmull-Rom tangents in frame time"});
        out.push_back({path + ".path.keys[].frame", "NUMBER", nullptr, "", "", "the key's output frame (may be fractional)"});
        out.push_back({path + ".path.keys[].translate", "X,Y,Z", nullptr, "", "",
                       "translation added after the rotation (m)"});
        out.push_back({path + ".path.keys[].rotate_y_deg", "NUMBER", nullptr, "", "",
                       "rotation about +Y through the pivot (degrees, +Z towards +X)"});
        out.push_back({path + ".spine.keys", "[{...}, ...]", j["spine"]["keys"], "", "",
                       "spine keys: horizontal offsets of the spine's levels, interpolated as the path's"});
        out.push_back({path + ".spine.keys[].frame", "NUMBER", nullptr, "", "", "the key's output frame"});
        out.push_back({path + ".spine.keys[].offsets", "[[DX,DZ], ...]", nullptr, "", "",
                       "per spine level, bottom to top, its horizontal offset (m)"});
    };
    t.custom(all);
    return t;
}

SceneTable cacheSection() {
    SceneTable t("cache");
    t.value("enabled", &Scene::cacheEnabled, "bake the VDB cache");
    t.merge(std::function<CacheOptions&(Scene&)>([](Scene& s) -> CacheOptions& { return s.cache; }), cacheTable());
    return t;
}

SceneTable cameraSection() {
    SceneTable t("camera");
    t.value("match_footage", &Scene::matchFootageCamera,
            "render and preview through the footage's own view (a perspective camera calibrated from the clip)");
    t.value(
        "match_fov_deg", std::function<double&(Scene&)>([](Scene& s) -> double& { return s.match.fovDegrees; }),
        "the matched camera's horizontal field of view (degrees; a phone or video camera at its widest)", {5, 150});
    t.value(
        "match_height_m",
        std::function<double&(Scene&)>([](Scene& s) -> double& { return s.match.cameraHeightMeters; }),
        "the matched camera's eye height above the ground (m)", {0, 1000});
    t.merge(std::function<render::CameraOptions&(Scene&)>(
                [](Scene& s) -> render::CameraOptions& { return s.render.camera; }),
            render::cameraTable());
    return t;
}

template <class S>
SceneTable sectionOf(const std::string& key, std::function<S&(Scene&)> at, const OptionTable<S>& table) {
    SceneTable t(key);
    t.merge(at, table);
    return t;
}

SceneTable renderSection() {
    SceneTable t("render");
    t.value("enabled", &Scene::renderEnabled, "render the cache");
    t.value("vdb", &Scene::renderVdb, "render this VDB file or '#' pattern instead of the cache");
    t.value("frames", &Scene::renderFrames, "frames of a render.vdb pattern (\"\" = all found)").textFromNumbers();
    t.merge(part(&Scene::render), render::renderTable());
    return t;
}

SceneTable previewSection() {
    SceneTable t("preview");
    t.value("enabled", &Scene::previewEnabled, "the sprite preview");
    t.value("colour_from_footage", &Scene::previewColourFromFootage, "colour the particles from the footage");
    t.merge(part(&Scene::preview), preview::previewTable());
    return t;
}

SceneTable compareSection() {
    SceneTable t("compare");
    t.value("enabled", &Scene::compareEnabled, "compare preview and render");
    t.value("frames", &Scene::compareFrames, "frames to compare (\"\" = first, middle and last)").textFromNumbers();
    t.value("movie", &Scene::compareMovie,
            "also write compare/preview_vs_render.mp4 and compare/input_vs_render.mp4 over every frame (H.264)");
    t.value("hero_views", &Scene::compareHeroViews,
            "also render the cache from 45 and 90 degrees round the funnel (the matched camera's distance and "
            "height): contact-sheet rows and detail figures beside the footage's");
    t.value("hero_samples", &Scene::compareHeroSamples, "samples per pixel of the hero views (at least the render's)",
            {1, 4096});
    t.value("turntable", &Scene::compareTurntable,
            "also write compare/turntable.mp4: the middle compared frame from a full turn round the funnel", {},
            "--turntable");
    t.value("turntable_frames", &Scene::compareTurntableFrames, "views in the turntable's turn", {8, 3600});
    return t;
}

SceneTable extendSection() {
    SceneTable t("extend");
    t.value("frames", &Scene::extendFrames, "output length with video-texture loops (0 = off)", {0, 10000000});
    t.merge(part(&Scene::extend), extendTable());
    return t;
}

/// The scene's sections in file order, each with the stages whose outputs depend on it.
struct SceneSection {
    std::string key;
    std::vector<std::string> stages;
    SceneTable table;
};

const std::vector<SceneSection>& sceneSections() {
    static const std::vector<SceneSection> sections = [] {
        std::vector<SceneSection> v;
        v.push_back({"footage", {"footage", "segment"}, footageSection()});
        v.push_back(
            {"segment", {"segment"}, sectionOf<SegmentOptions>("segment", part(&Scene::segment), segmentTable())});
        v.push_back({"fit", {"fit"}, sectionOf<FitOptions>("fit", part(&Scene::fit), fitTable())});
        v.push_back({"extend", {"extend"}, extendSection()});
        // The footage without its funnel, which the deck's Cd and the render's ground and
        // background show.
        v.push_back({"plate", {"plate"}, sectionOf<CleanPlateOptions>("plate", part(&Scene::plate), cleanPlateTable())});
        // The funnel: shape, motion, density, wind and the cache's own settings. The preview draws
        // the same funnel (and frames its camera on the same density bounds).
        const std::vector<std::string> funnel{"cache", "preview"};
        v.push_back({"shape", funnel,
                     sectionOf<ShapeOptions>(
                         "shape", [](Scene& s) -> ShapeOptions& { return s.cache.shape; }, shapeTable())});
        v.push_back({"motion", funnel, motionSection()});
        v.push_back({"density", funnel,
                     sectionOf<DensityParams>(
                         "density", [](Scene& s) -> DensityParams& { return s.cache.density; }, densityTable())});
        // The volume layers (the storm base, ...): each its own section and VDB sequence, baked
        // with the funnel; the preview draws the same layers.
        for (const VolumeLayer* layer : volumeLayers())
            v.push_back({layer->name(), funnel,
                         sectionOf<LayerSettings>(
                             layer->name(), [](Scene& s) -> LayerSettings& { return s.cache.layers; }, layer->table())});
        v.push_back({"wind", funnel,
                     sectionOf<WindModel>(
                         "wind", [](Scene& s) -> WindModel& { return s.cache.wind; }, windTable())});
        v.push_back({"cache", funnel, cacheSection()});
        // One view for both renderers.
        const std::vector<std::string> view{"render", "preview"};
        v.push_back({"camera", view, cameraSection()});
        v.push_back({"sun", view,
                     sectionOf<render::SunOptions>(
                         "sun", [](Scene& s) -> render::SunOptions& { return s.render.sun; }, render::sunTable())});
        v.push_back({"sky", view,
                     sectionOf<render::SkyOptions>(
                         "sky", [](Scene& s) -> render::SkyOptions& { return s.render.sky; }, render::skyTable())});
        v.push_back(
            {"ground", view,
             sectionOf<render::GroundOptions>(
                 "ground", [](Scene& s) -> render::GroundOptions& { return s.render.ground; }, render::groundTable())});
        v.push_back({"render", {"render"}, renderSection()});
        v.push_back({"preview", {"preview"}, previewSection()});
        v.push_back({"compare", {"compare"}, compareSection()});
        return v;
    }();
    return sections;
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

}  // namespace

void applySceneOverride(json& root, const std::string& assignment, const std::string& file) {
    const std::string where = "--set '" + assignment + "'";
    const size_t eq = assignment.find('=');
    if (eq == std::string::npos || eq == 0) throw UsageError(where + ": expected PATH=VALUE, e.g. render.samples=64");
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
            throw InputError(file + ": " + walked + " is " + std::string(next.type_name()) +
                             ", not an object; cannot apply " + where);
        node = &next;
        start = dot + 1;
    }
}

namespace {

/// Every key a scene may hold ("$.density.fbm.octaves"), from a scene with every section filled
/// (the defaults, synthetic footage included), for the "did you mean" of a key at the wrong level.
const std::vector<std::string>& sceneKeyPaths() {
    static const std::vector<std::string> paths = [] {
        Scene s;
        s.synthetic = SynthOptions{};
        json j = s.toJson();
        j["footage"]["path"] = "";
        return keyPaths(j);
    }();
    return paths;
}

/// A path relative to the scene file's folder (absolute paths as they are).
std::string besideScene(const std::string& path, const fs::path& base) {
    if (path.empty() || fs::path(path).is_absolute()) return path;
    return (base / path).lexically_normal().string();
}

/// Cross-field checks of the stages' options once every section was read (fitPath/outDir and
/// the like are the pipeline's, filled later).
void validateStages(const Scene& s, JsonDiagnostics& diag) {
    try {
        s.fit.validate();
    } catch (const Error& e) {
        diag.error("$.fit", e.what());
    }
    CacheOptions probe = s.cache;
    probe.fitPath = "fit.json";
    probe.outDir = s.outputDir;
    for (const std::string& problem : probe.validate()) diag.error("$", problem);
    const std::vector<std::string> renderProblems = s.render.validate();
    for (const std::string& problem : renderProblems) diag.error("$.render", problem);
    // The preview's own checks too, so none fails after the analysis stages ran; the view it
    // shares with the render was reported just above, the funnel with the cache.
    preview::PreviewOptions previewProbe = s.preview;
    previewProbe.fitPath = "fit.json";
    previewProbe.out = s.outputDir;
    const std::vector<std::string> cacheProblems = probe.validate();
    for (const std::string& problem : previewProbe.validate())
        if (std::find(renderProblems.begin(), renderProblems.end(), problem) == renderProblems.end() &&
            std::find(cacheProblems.begin(), cacheProblems.end(), problem) == cacheProblems.end())
            diag.error("$.preview", problem);
}

}  // namespace

Scene parseScene(const std::string& text, const std::string& file, const std::vector<std::string>& overrides) {
    json root;
    try {
        root = json::parse(text);
    } catch (const json::exception& e) {  // parse_error, and out_of_range for numbers too large
        throw InputError(file + ": not valid JSON: " + e.what());
    }
    for (const std::string& o : overrides) applySceneOverride(root, o, file);
    JsonDiagnostics diag(file);
    diag.setKnownPaths(sceneKeyPaths());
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
            diag.error("$.version",
                       "found " + root["version"].dump() + ", expected " + std::to_string(Scene::kVersion));
    }
    top.get("name", s.name);
    s.outputDir = "out/" + s.name;
    top.get("output", s.outputDir);
    for (const SceneSection& section : sceneSections()) section.table.read(top.object(section.key), s);
    top.finish();
    s.footagePath = besideScene(s.footagePath, base);
    s.renderVdb = besideScene(s.renderVdb, base);
    // One view for both renderers, and the preview's funnel is the cache's funnel.
    s.preview.camera = s.render.camera;
    s.preview.sun = s.render.sun;
    s.preview.sky = s.render.sky;
    s.preview.ground = s.render.ground;
    s.preview.shape = s.cache.shape;
    s.preview.density = s.cache.density;
    s.preview.layers = s.cache.layers;
    s.preview.voxelSizeMeters = s.cache.voxelSizeMeters;
    s.preview.wind = s.cache.wind;
    s.preview.motion = s.cache.motion;
    if (s.synthetic && root["footage"].contains("path"))
        diag.error("$.footage", "give either \"path\" or \"synthetic\", not both");
    if (!s.synthetic && s.footagePath.empty() && s.renderVdb.empty())
        diag.error("$.footage.path",
                   "missing; expected a clip, an image-sequence pattern, or a \"synthetic\" block "
                   "(or render.vdb to render an existing VDB)");
    if (diag.ok()) validateStages(s, diag);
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
    for (const SceneSection& section : sceneSections()) j[section.key] = section.table.toJson(*this);
    // The clip as an absolute path (the resolved scene may be read from elsewhere); synthetic
    // footage is made by the pipeline, so its path is not a setting.
    json& foot = j["footage"];
    if (synthetic || footagePath.empty()) foot.erase("path");
    else foot["path"] = fs::absolute(footagePath).string();
    return j;
}

std::vector<KeyDoc> sceneKeyDocs() {
    const Scene defaults;
    std::vector<KeyDoc> out{
        {"version", "INT", Scene::kVersion, "", "", "the scene format's version (required)"},
        {"name", "TEXT", defaults.name, "", "", "the scene's name (the default output folder is out/<name>)"},
        {"output", "TEXT", "out/<name>", "", "--out", "the output folder (relative to the working directory)"},
    };
    for (const SceneSection& section : sceneSections()) section.table.describeInto(defaults, section.key, out);
    return out;
}

std::string keyUnit(const KeyDoc& k) {
    static const std::vector<std::pair<std::string, std::string>> suffixes{
        {"_m_per_s", "m/s"}, {"_mm", "mm"}, {"_m", "m"}, {"_km", "km"}, {"_deg", "degrees"}, {"_px", "pixels"},
        {"_s", "s"}, {"_gb", "GB"}, {"_mb", "MB"}, {"_percent", "%"}, {"_fps", "frames/s"}};
    const std::string leaf = k.key.substr(k.key.rfind('.') + 1);
    for (const auto& [suffix, unit] : suffixes)
        if (leaf.size() > suffix.size() && leaf.compare(leaf.size() - suffix.size(), suffix.size(), suffix) == 0)
            return unit;
    static const std::vector<std::pair<std::string, std::string>> words{
        {"(m)", "m"}, {"(m/s)", "m/s"}, {"(mm)", "mm"}, {"(degrees", "degrees"}, {"(pixels", "pixels"},
        {"(px", "pixels"}, {"(frames", "frames"}, {"(s)", "s"}, {"(seconds", "s"}, {"(linear", "linear RGB"},
        {"(m per pixel", "m/pixel"}, {" m)", "m"}, {"(bytes", "bytes"}};
    for (const auto& [word, unit] : words)
        if (k.doc.find(word) != std::string::npos) return unit;
    return "";
}

std::string sceneKeysMarkdown() {
    const auto cell = [](std::string text) {
        std::string out;
        for (char c : text) {
            if (c == '|') out += "\\|";
            else if (c == '\n') out += ' ';
            else out += c;
        }
        return out;
    };
    std::string md =
        "# Scene keys\n\n"
        "Every key a scene file (`scene.json`) can hold, with its built-in default. Generated by "
        "`tornadovdb keys --markdown > docs/keys.md`; a test fails when this file is stale.\n\n"
        "Set any of them on the command line with `--set KEY=VALUE` (`--set render.samples=64`, "
        "`--set footage.frames=1-40`); a key with a flag can also be given as that flag to the commands that "
        "take it. `scene.resolved.json` in an output folder holds every key with the values a run used.\n";
    std::string section = "";
    for (const KeyDoc& k : sceneKeyDocs()) {
        const std::string top = k.key.substr(0, k.key.find('.'));
        const bool topLevel = k.key.find('.') == std::string::npos;
        const std::string heading = topLevel ? "(top level)" : top;
        if (heading != section) {
            section = heading;
            md += "\n## " + (topLevel ? std::string("Top level") : "`" + top + "`") + "\n\n"
                  "| key | type | default | range | unit | flag | what it does |\n|---|---|---|---|---|---|---|\n";
        }
        std::string def = k.defaultValue.is_null() ? "" : k.defaultValue.dump();
        if (def.size() > 60) def = def.substr(0, 57) + "...";
        md += "| `" + k.key + "` | " + cell(k.type) + " | " + (def.empty() ? "" : "`" + cell(def) + "`") + " | " +
              cell(k.range) + " | " + keyUnit(k) + " | " + (k.flag.empty() ? "" : "`" + cell(k.flag) + "`") + " | " +
              cell(k.doc) + " |\n";
    }
    return md;
}

std::string sceneKeyOfFlag(const std::string& flag, const std::string& stage) {
    const std::vector<std::string> own = sceneSectionsOf(stage);
    std::string any;
    for (const KeyDoc& k : sceneKeyDocs()) {
        const std::vector<std::string> names = detail::splitList(k.flag);
        if (std::find(names.begin(), names.end(), flag) == names.end()) continue;
        const std::string section = k.key.substr(0, k.key.find('.'));
        if (std::find(own.begin(), own.end(), section) != own.end()) return k.key;
        if (any.empty()) any = k.key;
    }
    return any;
}

std::vector<std::string> sceneSectionKeys() {
    std::vector<std::string> keys;
    for (const SceneSection& section : sceneSections()) keys.push_back(section.key);
    return keys;
}

std::vector<std::string> sceneSectionsOf(const std::string& stage) {
    std::vector<std::string> keys;
    for (const SceneSection& section : sceneSections())
        if (std::find(section.stages.begin(), section.stages.end(), stage) != section.stages.end())
            keys.push_back(section.key);
    return keys;
}

json stageSettings(const json& sceneJson, const std::string& stage) {
    json out = json::object();
    for (const std::string& key : sceneSectionsOf(stage)) out[key] = sceneJson.at(key);
    return out;
}

}  // namespace tornado
