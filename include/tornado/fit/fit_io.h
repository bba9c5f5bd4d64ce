#pragma once
/// \file fit_io.h
/// The fitted revolute sequence and its file, fit.json ("format": "tornadovdb-fit",
/// "version": 1). Later stages (motion, 3D shape) read it through readFitJson, which validates
/// everything they rely on.

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tornado/core/affine2.h"
#include "tornado/fit/revolute_model.h"
#include "tornado/track/camera_track.h"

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
    /// The segmentation's confidence in the frame's silhouette (segment_report.json), -1 when
    /// unknown (silhouettes without a report).
    double confidence = -1;
    /// A silhouette was found but not trusted (segment_report.json low_confidence): the frame
    /// has no funnel and is held, drawn as "low confidence - held" rather than empty.
    bool lowConfidence = false;
    /// The camera (fit.json frames[].camera): this frame's working pixels -> its shot's
    /// reference frame's working pixels, and how well the background registered to the previous
    /// frame and to the reference (gradient correlation, 1 where there is nothing to register).
    Affine2 toReference;
    double correlationPrevious = 1, correlationReference = 1;
    int shot = 0;  ///< 0-based index of its shot in FitSequence::shots (0 without shots)
    /// After selectShot (its params then in the reference's pixels, toReference the identity):
    /// the frame's own camera, the to_reference it was fitted with, which the matched view
    /// follows (render::CameraOptions::imageMotion is its inverse). The identity in a fit.json as
    /// read and for an extension's new frames. Not written to fit.json.
    Affine2 viewToReference;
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
    /// The shots (fit.json "shots"), ascending, covering every frame; empty = one shot of every
    /// frame with the first as its reference and no camera motion (fit.json files without "shots",
    /// and sequences made from one shot: extend's).
    std::vector<Shot> shots;
};

/// The shots of `seq`: its own, or the one shot of every frame when it has none.
std::vector<Shot> shotsOf(const FitSequence& seq);

/// The sequence the 3D stages (shape, motion, extend, cache, preview) use: the frames of one
/// shot (`choice`: "longest" or a 1-based number), their parameters mapped into the shot's
/// reference frame (stabilised: only the funnel's own motion is left) and their cameras reset
/// to the identity (each frame's own kept in viewToReference), the shot kept in `shots`. Logs which shot it uses when there are several.
/// Throws UsageError for a shot that does not exist (listing the shots), InputError naming
/// the frames when the chosen shot is a single frame of a longer fit (a whip pan or cuts: nothing
/// moves in 3D from one frame); a fit of one frame is one shot and passes, a still funnel.
FitSequence selectShot(const FitSequence& seq, const std::string& choice, const std::string& file);
/// A frame's parameters in its reference frame's pixels: the base point, each level's centre
/// and the height mapped by `toReference` (a similarity), widths scaled by its zoom.
FunnelParams stabilisedParams(const FunnelParams& p, const Affine2& toReference);
/// readFitJson then selectShot.
FitSequence readFitShot(const std::string& path, const std::string& choice);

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
