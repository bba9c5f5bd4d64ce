#pragma once
/// \file fit_clip.h
/// Footage to fit in one pass, as `tornadovdb fit CLIP` and the `run` pipeline's segment and
/// fit stages do it: the clip is decoded once (Footage::stream), each frame segmented, its
/// silhouette written and fitted (SequenceFitter), and its overlay drawn from the same decoded
/// frame as soon as the frame's fit is final. Or, from silhouettes already on disk, the same
/// fit and pictures, the clip decoded once for the overlays' backgrounds. Memory stays bounded
/// whatever the clip's length: frames are held only while segmentation calibrates (see
/// SegmentOptions::calibrationHoldBytes) and while a fit waits on later frames.

#include <functional>
#include <string>
#include <vector>

#include "tornado/fit/fit_io.h"
#include "tornado/fit/fit_outputs.h"
#include "tornado/fit/fitter.h"
#include "tornado/look/plate_analysis.h"
#include "tornado/segment/segmenter.h"
#include "tornado/track/camera_track.h"

namespace tornado {

class Footage;

/// What fitClip reads and writes.
struct ClipFitJob {
    /// The clip: segmented (when `segment`) and the overlays' backgrounds. May be null when
    /// silhouettes are given: the overlays are then drawn over the silhouettes.
    Footage* footage = nullptr;
    /// Segment the footage's selection into silhouetteDir (silhouette.####.png,
    /// segment_report.json, histogram.png); else read silhouetteDir/silhouette.####.png of
    /// `frames`.
    bool segment = true;
    std::vector<int> frames;  ///< the silhouettes' frames when !segment (ascending)
    std::string silhouetteDir;
    SegmentOptions segmentOptions;
    FitOptions fitOptions;
    std::string fitDir;       ///< fit.json and the pictures
    FitPictures pictures;
    double fps = 0;           ///< the sequence's rate (> 0; the movie's too)
    std::string sourceClip;   ///< provenance in fit.json ("" without a clip)
    /// Backgrounds waiting for their frame's fit (frames without a funnel wait for their
    /// nearest good frame) are dropped beyond this many bytes: those overlays are drawn over
    /// the silhouette instead.
    size_t backgroundHoldBytes = size_t(256) << 20;
    /// When segmenting: also measure the clip's look (PlateLook) and write silhouetteDir/look.json,
    /// the text analysePlate(footage, frames, silhouettes, infos, plateOptions) gives over the
    /// whole selection: its sampled frames (plateSampleIndices) are kept at the working size as
    /// they pass, with their silhouettes and rows, not decoded again. `run`'s segment stage and
    /// `fit CLIP` ask for it.
    bool plateLook = false;
    PlateOptions plateOptions;
    /// Track the camera and find the shots (with a clip): fit.json's shots and
    /// frames[].camera, cold fits at every shot's first frame, the cuts marked in the pictures
    /// and DIR/stabilised.mp4. Without a clip there is nothing to track: one shot.
    bool trackCamera = true;
    TrackOptions trackOptions;
    /// Every frame decoded, as it passes (its number and its working-size picture, 8-bit as the
    /// pictures take it, toBytes of what Footage reads): a later stage's copy of the frames
    /// without decoding the clip again (`run`'s clean plate). Called on the calling thread.
    std::function<void(int frame, const Image<uint8_t>& rgb)> onFrame;
};

/// Where fitClip's time went, in seconds. The stages overlap: decoding and resampling run on
/// threads of their own and PNGs on worker threads beside segmentation and fitting, and ffmpeg
/// encodes the movie in its own process.
struct ClipFitTimes {
    double wall = 0;         ///< the whole call
    double decode = 0;       ///< decoding to RGB at the source size (decoder thread)
    double resample = 0;     ///< to the working size (resampler thread)
    double decodeWait = 0;   ///< the calling thread waiting for decoded frames
    double segment = 0;      ///< luminance, calibration and segmentation (calling thread)
    double readSilhouettes = 0;  ///< reading silhouette PNGs (when not segmenting)
    double fit = 0;          ///< fitting (calling thread)
    double draw = 0;         ///< drawing overlays and feeding the movie (calling thread)
    double pngs = 0;         ///< PNG writes (silhouettes, models, overlays), summed over threads
    double encode = 0;       ///< ffmpeg's CPU time encoding the movie
    double track = 0;        ///< the camera track (calling thread)
    double look = 0;         ///< the plate analysis and look.json (a thread of its own, once
                             ///< segmentation is done; 0 when not asked for)
    /// One line: "decode X s, resample X s (...), segment X s, fit X s, pictures X s (...)
    /// [, look X s (...)]; X s in all".
    std::string summary() const;
};

/// What fitClip made.
struct ClipFitResult {
    FitSequence fit;       ///< as written to fitDir/fit.json
    SegmentReport report;  ///< when it segmented
    ClipFitTimes times;
};

/// Runs `job`; progress on stderr. Throws InputError (clip, silhouettes, no funnel anywhere),
/// OutputError (folders, disk, ffmpeg), UsageError (options).
ClipFitResult fitClip(const ClipFitJob& job);

}  // namespace tornado
