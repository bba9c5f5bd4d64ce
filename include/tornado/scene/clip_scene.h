#pragma once
/// \file clip_scene.h
/// Starting from footage: `tornadovdb run CLIP.mp4` and `tornadovdb init CLIP.mp4` make the
/// scene for a clip — the real clip's settings (the sections of scenes/cone_static.json), the
/// matched view, an output folder named after the clip — and write it as <output>/scene.json,
/// where a user edits it and runs it again (`tornadovdb run <output>/scene.json`).

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace tornado {

/// True when `arg` names a scene file rather than footage: it ends in .json (any case), or it is
/// a file whose first non-blank byte is '{'. Anything else (a movie, an image-sequence pattern,
/// a missing file with a movie's name) is footage.
bool isSceneFile(const std::string& arg);

/// The output folder named after a clip, in the current directory: `<name>_tornado`, the name
/// being the clip's file name without its extension (`storms/cone.mp4` -> `cone_tornado`); for
/// an image sequence without its frame-number token and the separators around it
/// (`shots/take_####.png` -> `take_tornado`), or its folder's name when nothing is left
/// (`shots/####.png` -> `shots_tornado`).
std::string clipOutputDir(const std::string& clip);

/// The sections every clip scene starts from: those of the real clip's scene
/// (scenes/cone_static.json) but its clip, name, output and compared frames (a clip's own are its
/// first, middle and last).
nlohmann::json clipSceneDefaults();

/// The scene made for a clip.
struct ClipScene {
    std::string clip;        ///< as given
    std::string outputArg;   ///< the output folder as given ("" = the default, clipOutputDir)
    std::string sceneFile;   ///< <output>/scene.json
    nlohmann::json scene;    ///< the scene: clipSceneDefaults(), the clip, name and output (absolute)
    std::string text;        ///< what scene.json holds (version, name, output, then the sections in order)
    std::string footage;     ///< what was found: "1920x1080, 373 frames at 29.97 fps"
};

/// The scene for `clip`, its outputs in `outputDir` ("" = clipOutputDir(clip)), with the command
/// line's `--set PATH=VALUE` overrides applied: the clip is opened first (InputError naming it,
/// what was found and what is expected when it is missing or not footage), and the scene is
/// validated as a scene file is (parseScene). Nothing is written.
ClipScene makeClipScene(const std::string& clip, const std::string& outputDir,
                        const std::vector<std::string>& overrides = {});

/// Writes scene.sceneFile (atomically, its folder made). An existing file holding the same scene
/// is kept as it is (returns false); one that differs (edited by hand) is refused with a
/// UsageError naming it and how to go on, unless `overwrite`. Returns true when written.
bool writeClipScene(const ClipScene& scene, bool overwrite);

}  // namespace tornado
