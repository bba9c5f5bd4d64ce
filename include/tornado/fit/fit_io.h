#pragma once
/// \file fit_io.h
/// The fitted revolute sequence and its file, fit.json ("format": "tornadovdb-fit",
/// "version": 1). Later stages (motion, 3D shape) read it through readFitJson, which validates
/// everything they rely on.

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tornado/fit/revolute_model.h"

namespace tornado {

/// The fit of one frame.
struct FitFrame {
    int frame = 0;            ///< 1-based source frame number (as in silhouette.0061.png)
    FunnelParams params;      ///< at the sequence's final segment count
    double cost = 0;          ///< continuous XOR area in pixels (constraint penalties excluded)
    double iou = 0;           ///< IoU of rasterizeModel(params) vs the silhouette, in [0,1]
    double seconds = 0;       ///< wall time of this frame's fit
    int evaluations = 0;      ///< cost evaluations spent
    bool warmStarted = false; ///< started from the previous frame's fit
    bool noFunnel = false;    ///< the silhouette was empty or too small to fit
    bool held = false;        ///< params copied from the nearest good frame (with noFunnel)
};

/// A fitted sequence with its provenance.
struct FitSequence {
    static constexpr const char* kFormat = "tornadovdb-fit";
    static constexpr int kVersion = 1;
    int imageWidth = 0, imageHeight = 0;  ///< silhouette size in pixels
    double fps = 0;                       ///< frames per second of the source (> 0)
    int segments = 0;                     ///< Ns of every frame's params
    std::string sourceClip;               ///< clip path, or "" when fitted from silhouettes only
    std::string silhouetteDir;            ///< where the silhouettes came from / were written
    nlohmann::json options = nlohmann::json::object();  ///< the effective fit options
    std::vector<FitFrame> frames;         ///< ascending frame numbers
};

/// Serialises a sequence (tool version included).
nlohmann::json fitToJson(const FitSequence& seq);
/// Parses and validates; `file` names the source in error messages. Throws InputError naming
/// the file, the key or frame, the value found and the value expected.
FitSequence fitFromJson(const nlohmann::json& j, const std::string& file);
/// Writes `seq` to `path` atomically (pretty-printed). Throws OutputError.
void writeFitJson(const std::string& path, const FitSequence& seq);
/// Reads and validates fit.json. Throws InputError for a missing file, text that is not JSON, a
/// wrong format or version, or missing/NaN/negative/inconsistent values.
FitSequence readFitJson(const std::string& path);

}  // namespace tornado
