#pragma once
/// \file commands.h
/// Subcommand registration. Each cmd_<name>.cpp adds one CLI11 subcommand and the function that
/// runs it; main parses, applies the global flags, runs the chosen command and maps exceptions
/// to exit codes.

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "tornado/footage/footage.h"
#include "tornado/pipeline/pipeline.h"
#include "tornado/scene/scene.h"
#include "tornado/segment/segmenter.h"

namespace tornado::cli {

/// What runs after parsing succeeded; returns the process exit code (0 on success).
using Runner = std::function<int()>;

/// Registers a subcommand: `add` builds the CLI11 subcommand and returns the runner that will be
/// called if the user chose it.
void registerCommand(CLI::App& root, const std::string& name, const std::string& description,
                     const std::function<Runner(CLI::App&)>& add);

/// The runner selected during parsing (empty when no subcommand was given).
Runner& selectedRunner();

/// `tornadovdb --check CMD ...`: parse the command line and validate the scene it names with its
/// --set values (run, init, and the SCENE form of cache, render and preview; a clip: the scene
/// made for it), then exit 0: nothing runs, nothing is written. Other commands only parse.
bool& checkOnly();
/// What --check prints once the command line passed (stdout), returning exit code 0.
int reportChecked(const std::string& command);

/// A subcommand's --help footer: its example command lines ("Examples:", one a line, each
/// starting with "tornadovdb "; tests/cli/doc_examples_test.cpp checks every one with --check),
/// then the exit codes.
std::string helpFooter(const std::vector<std::string>& examples);

void addSynthCommand(CLI::App& root);
void addRunCommand(CLI::App& root);
void addSegmentCommand(CLI::App& root);
void addFitCommand(CLI::App& root);
void addShapeCommand(CLI::App& root);
void addExtendCommand(CLI::App& root);
void addCacheCommand(CLI::App& root);
void addRenderCommand(CLI::App& root);
void addPreviewCommand(CLI::App& root);
void addCompareCommand(CLI::App& root);
void addInitCommand(CLI::App& root);
void addExportCommand(CLI::App& root);
void addKeysCommand(CLI::App& root);
void addPlateCommand(CLI::App& root);

/// The scene of `tornadovdb run CLIP` and `init CLIP` (clip_scene.h): made for the clip, with
/// its outputs in `out` ("" = ./<clip name>_tornado) and the `--set` overrides; when `write`,
/// written as OUT/scene.json (an edited one refused unless `overwrite`) and printed on stdout.
::tornado::Scene sceneForClip(const std::string& clip, const std::string& out, const std::vector<std::string>& sets,
                              bool overwrite, bool write);

/// Adds --frames and --width (the clip's frame selection and working width).
void addFootageFlags(CLI::App& app, ::tornado::FootageOptions& options);
/// Adds the segmentation flags (--threshold, --polarity, --roi, --ground-row, --cloud-base-row,
/// --seed, ...) shared by `segment` and `fit`.
void addSegmentFlags(CLI::App& app, ::tornado::SegmentOptions& options);

/// The SCENE.json form of `cache`, `render` and `preview`: the positional SCENE argument and the
/// repeatable `--set PATH=VALUE` overrides of the scene's values.
struct SceneArgs {
    std::string file;
    std::vector<std::string> sets;
    CLI::App* app = nullptr;  ///< the subcommand, to find flags that do not apply to a scene
};
/// Runs the scene's pipeline up to and including `stage` (earlier stages resume or skip as `run`
/// does), then prints where it wrote. The subcommand's own flags other than --out and --frames
/// describe the non-scene form: given with a SCENE they are refused (a UsageError naming them and
/// the --set that does the job), never silently ignored.
int runSceneStage(const SceneArgs& scene, const std::string& stage, const std::string& out, const std::string& frames);
/// Adds the optional positional SCENE argument and --set; returns what they fill.
std::shared_ptr<SceneArgs> addSceneArgument(CLI::App& app, const std::string& stage);

/// A scene file with `--set` overrides and `--out` (the scene's output folder, "" = the file's).
::tornado::Scene loadSceneWithOverrides(const std::string& file, const std::string& out,
                                        const std::vector<std::string>& sets);

/// What `run` prints when it is done: where each stage wrote (stdout), the stages' times (log).
void printSummary(const ::tornado::RunSummary& summary);

/// Validator for frame specs ("1-241", "1-90x2", "5,7,9", "all").
std::string frameSpecHelp();

}  // namespace tornado::cli
