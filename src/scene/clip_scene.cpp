// The scene made for a clip (`run CLIP`, `init CLIP`).
#include "tornado/scene/clip_scene.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/footage/footage.h"
#include "tornado/scene/scene.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace tornado {

namespace {

/// What a clip argument may be, for messages.
constexpr const char* kExpected =
    "expected a movie (mp4, mov, avi, gif, ...: what OpenImageIO's ffmpeg reader opens), an image "
    "sequence such as frames/frame.####.png or frames/frame.%04d.png, or a scene file SCENE.json";

std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return s;
}

/// `name` without the frame-number token (%0Nd, %d or a run of '#') and the separators around it.
std::string withoutFrameToken(const std::string& name) {
    std::string out;
    for (size_t i = 0; i < name.size();) {
        if (name[i] == '#') {
            while (i < name.size() && name[i] == '#') ++i;
            continue;
        }
        if (name[i] == '%') {
            size_t j = i + 1;
            while (j < name.size() && std::isdigit(static_cast<unsigned char>(name[j]))) ++j;
            if (j < name.size() && name[j] == 'd') {
                i = j + 1;
                continue;
            }
        }
        out += name[i++];
    }
    const auto sep = [](char c) { return c == '.' || c == '_' || c == '-' || c == ' '; };
    while (!out.empty() && sep(out.back())) out.pop_back();
    while (!out.empty() && sep(out.front())) out.erase(out.begin());
    return out;
}

/// The clip's name: its file name without extension (and frame token), else its folder's.
std::string clipName(const std::string& clip) {
    const fs::path p(clip);
    std::string name = isSequencePattern(clip) ? withoutFrameToken(p.stem().string()) : p.stem().string();
    if (name.empty()) name = fs::absolute(p).parent_path().filename().string();
    return name.empty() ? "clip" : name;
}

/// A scene as a person writes one: "version", "name" and "output" first, then the sections in
/// file order (what a user reads and edits; keys inside a section stay sorted).
std::string sceneText(const json& scene) {
    nlohmann::ordered_json out;
    std::vector<std::string> order{"version", "name", "output"};
    for (const std::string& k : sceneSectionKeys()) order.push_back(k);
    for (const std::string& k : order)
        if (scene.contains(k)) out[k] = scene.at(k);
    for (const auto& [k, v] : scene.items())
        if (!out.contains(k)) out[k] = v;  // an unknown key: parseScene names it
    return out.dump(2) + "\n";
}

}  // namespace

bool isSceneFile(const std::string& arg) {
    if (lower(fs::path(arg).extension().string()) == ".json") return true;
    std::error_code ec;
    if (!fs::is_regular_file(arg, ec)) return false;
    std::ifstream in(arg, std::ios::binary);
    char c = 0;
    while (in.get(c))
        if (!std::isspace(static_cast<unsigned char>(c))) return c == '{';
    return false;
}

std::string clipOutputDir(const std::string& clip) { return clipName(clip) + "_tornado"; }

json clipSceneDefaults() {
    // The real clip's settings (scenes/cone_static.json; SceneTest.ClipScenesStartFromTheRealClipsSettings
    // holds the two together): the clip at 480 px wide, every frame; Otsu over 12 frames; the
    // fit's hierarchy and temporal smoothing; render and preview through the footage's own view,
    // under a sun of 2 (a storm's light is mostly its sky's; the default 3 lit the funnel's rim
    // past the plate: Lab inside 9.5-10.3 on the real clip against 8.2-8.8).
    return json::parse(R"({
        "footage": { "frames": "all", "width": 480 },
        "segment": { "polarity": "auto", "histogram_frames": 12 },
        "fit": { "segments": 20, "hierarchy": [5, 10, 20], "smooth": 1.0 },
        "camera": { "match_footage": true },
        "sun": { "intensity": 2 }
    })");
}

ClipScene makeClipScene(const std::string& clip, const std::string& outputDir, const std::vector<std::string>& overrides) {
    ClipScene cs;
    cs.clip = clip;
    std::error_code ec;
    if (!isSequencePattern(clip) && !fs::exists(clip, ec))
        throw InputError(clip + ": no such file; " + kExpected);
    try {
        Footage footage(clip, FootageOptions{});
        char found[160];
        std::snprintf(found, sizeof found, "%s %dx%d, %zu frames at %.4g fps", footage.isSequence() ? "sequence" : "movie",
                      footage.sourceWidth(), footage.sourceHeight(), footage.frameNumbers().size(), footage.fps());
        cs.footage = found;
    } catch (const InputError& e) {
        throw InputError(std::string(e.what()) + "; " + kExpected);
    }
    const std::string out = outputDir.empty() ? clipOutputDir(clip) : outputDir;
    cs.outputArg = outputDir;
    cs.sceneFile = (fs::path(out) / "scene.json").string();
    // Problems are checked before scene.json exists: they are the command line's, not the file's.
    const std::string made = "the scene for " + clip + (overrides.empty() ? "" : " with the --set values") +
                             " (nothing written)";
    json scene = {{"version", Scene::kVersion},
                  {"name", clipName(clip)},
                  {"output", fs::absolute(out).lexically_normal().string()}};
    scene.update(clipSceneDefaults());
    scene["footage"]["path"] = fs::absolute(clip).lexically_normal().string();
    for (const std::string& o : overrides) applySceneOverride(scene, o, made);
    cs.text = sceneText(scene);
    parseScene(cs.text, made);  // every problem now, before anything is written
    cs.scene = std::move(scene);
    return cs;
}

bool writeClipScene(const ClipScene& cs, bool overwrite) {
    std::error_code ec;
    if (!overwrite && fs::exists(cs.sceneFile, ec)) {
        json existing;
        try {
            existing = json::parse(readTextFile(cs.sceneFile));
        } catch (const json::exception&) {
            // not JSON: it differs
        }
        if (existing == cs.scene) return false;
        throw UsageError(cs.sceneFile + " exists and holds another scene than the one for " + cs.clip +
                         " (edited by hand, or other --set values); to use it: tornadovdb run " +
                         shellQuote(cs.sceneFile) + "; to replace it: tornadovdb init " + shellQuote(cs.clip) +
                         (cs.outputArg.empty() ? "" : " --out " + shellQuote(cs.outputArg)) +
                         " --force (with the --set values you want)");
    }
    ensureOutputDir(fs::path(cs.sceneFile).parent_path().string());
    writeTextFileAtomic(cs.sceneFile, cs.text);
    return true;
}

}  // namespace tornado
