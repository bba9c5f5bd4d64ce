#pragma once
/// \file scene.h
/// Scene files: JSON with a top-level "version". Parse -> validate -> load -> run: every problem
/// is reported at once, before a single frame is decoded. Input paths are relative to the scene
/// file's folder; the output folder is relative to the current directory (like --out).

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tornado/fit/fitter.h"
#include "tornado/footage/footage.h"
#include "tornado/segment/segmenter.h"
#include "tornado/motion/video_texture.h"
#include "tornado/preview/preview_options.h"
#include "tornado/render/camera.h"
#include "tornado/render/render_options.h"
#include "tornado/synth/synth_clip.h"
#include "tornado/track/clean_plate.h"
#include "tornado/vdb/cache_options.h"

namespace tornado {

/// A parsed, validated scene.
struct Scene {
    static constexpr int kVersion = 1;
    std::string file;          ///< the scene file it came from ("" when built in code)
    std::string name = "scene";
    std::string outputDir;     ///< where every stage writes its folder
    /// Footage: a clip/sequence path, or synthetic footage made on first use.
    std::string footagePath;   ///< resolved; for synthetic footage, <output>/footage/clip.mp4
    std::optional<SynthOptions> synthetic;
    FootageOptions footage;
    SegmentOptions segment;
    FitOptions fit;
    /// Video-texture extension of the fitted sequence (0 frames = off, use the fit as is).
    int extendFrames = 0;
    ExtendOptions extend;
    /// Shape scale, motion controls, density, wind and the VDB cache settings (fitPath/outDir
    /// are filled by the pipeline).
    CacheOptions cache;
    bool cacheEnabled = true;
    /// Volume render of the cache; camera, sun, sky and ground are shared with the preview.
    render::RenderOptions render;
    bool renderEnabled = true;
    /// camera.match_footage: render and preview through the footage's own view: a perspective
    /// camera calibrated from the clip (render::matchedCamera: the funnel's foot and top on their
    /// rows, the ground visible below the horizon) at the fit's image size, so they lay over the
    /// input; the cache builds the funnel through the same pinhole.
    bool matchFootageCamera = false;
    /// The clean plate (plate/clean.####.exr): the footage without its funnel, for the render's
    /// ground and background and the deck's Cd.
    CleanPlateOptions plate;
    /// camera.match_fov_deg / camera.match_height_m: the matched camera's horizontal field of
    /// view and eye height above the ground.
    render::MatchOptions match;
    /// render.vdb: render this VDB file or '#' pattern (anyone's fog volume) instead of our cache;
    /// a scene with it needs no footage, and `run` only renders.
    std::string renderVdb;
    std::string renderFrames;  ///< render.frames: frame spec for a renderVdb pattern ("" = all found)
    /// Sprite preview (its view, shape, density, wind and motion come from the sections above).
    preview::PreviewOptions preview;
    bool previewEnabled = true;
    bool previewColourFromFootage = true;
    /// Preview-vs-render comparison of these frames ("" = first, middle and last).
    std::string compareFrames;
    bool compareEnabled = true;
    bool compareMovie = false;  ///< compare.movie: preview | render and input | render movies of every frame
    bool compareHeroViews = true;  ///< compare.hero_views: the cache seen from 45 and 90 degrees round the funnel
    int compareHeroSamples = 16;   ///< compare.hero_samples
    bool compareTurntable = false; ///< compare.turntable: compare/turntable.mp4
    int compareTurntableFrames = 48;

    /// The effective scene (defaults filled in, paths resolved) as JSON, loadable again.
    nlohmann::json toJson() const;
};

/// Parses and validates scene JSON text; `file` names it in messages and anchors relative paths.
/// Throws InputError listing every problem (JSON path, found, expected, did-you-mean).
/// `overrides` are the command line's `--set PATH=VALUE` assignments ("render.samples=64",
/// "footage.frames=[1,40]"), applied to the JSON before validation, so an override is checked
/// like the file's own values (an unknown key gets its "did you mean"). VALUE is JSON when it
/// parses as JSON, a string otherwise.
Scene parseScene(const std::string& text, const std::string& file, const std::vector<std::string>& overrides = {});
/// Applies one `--set PATH=VALUE` to a scene's JSON (objects along the path made as needed), as
/// parseScene does with its overrides; `file` names the scene in messages.
void applySceneOverride(nlohmann::json& root, const std::string& assignment, const std::string& file);
/// Reads and parses a scene file (InputError when missing or not JSON).
Scene loadScene(const std::string& path, const std::vector<std::string>& overrides = {});

/// Every key a scene file can hold, in file order, with its built-in default, type, range, flag
/// and doc: the source of `tornadovdb keys` and of docs/keys.md.
std::vector<KeyDoc> sceneKeyDocs();
/// The unit a key's value is in, from its name's suffix (`_m`, `_deg`, ...) or its doc's
/// parenthesis ("(m)", "(pixels)"); "" when neither states one.
std::string keyUnit(const KeyDoc& k);
/// The key reference as Markdown: one table per scene section.
std::string sceneKeysMarkdown();
/// The scene key a stage's command-line flag sets ("--voxel-size" -> "cache.voxel_size", "--spp"
/// -> "render.samples"), a section of `stage` first; "" when no scene key has that flag.
std::string sceneKeyOfFlag(const std::string& flag, const std::string& stage = "");

/// The scene's sections in file order ("footage", "segment", "fit", ..., "compare").
std::vector<std::string> sceneSectionKeys();
/// The scene sections whose settings the outputs of `stage` depend on ("cache": shape, motion,
/// density, wind, cache). Each section declares its stages where it is declared (scene.cpp), so
/// a stamp built from this list cannot forget a section.
std::vector<std::string> sceneSectionsOf(const std::string& stage);
/// Those sections of an effective scene (Scene::toJson()), as one object: a stage stamp's settings.
nlohmann::json stageSettings(const nlohmann::json& sceneJson, const std::string& stage);

}  // namespace tornado
