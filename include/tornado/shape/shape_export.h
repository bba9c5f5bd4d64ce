#pragma once
/// \file shape_export.h
/// A fitted sequence as 3D funnels: the scene scale (one metres-per-pixel for the whole clip, so
/// breathing persists), per-frame shapes, and the animator export (a mesh per frame plus the
/// keyframed control points in JSON).

#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tornado/fit/fit_io.h"
#include "tornado/shape/funnel_shape.h"

namespace tornado {

/// The sequence's scale in metres per pixel: options.metersPerPixel when > 0, otherwise
/// funnelHeightMeters / height (pixels) of the first frame that has a funnel (the first frame if
/// none has). Throws InputError for an empty sequence or funnelHeightMeters <= 0.
double metersPerPixelFor(const FitSequence& seq, const ShapeOptions& options);

/// `options` with the image size taken from `seq` where it is 0 and metersPerPixel resolved.
ShapeOptions resolvedShapeOptions(const FitSequence& seq, const ShapeOptions& options);

/// The 3D funnel of `frame` (one of seq's frame numbers). Throws InputError when it is absent.
FunnelShape shapeForFrame(const FitSequence& seq, const ShapeOptions& options, int frame);

/// Settings of writeShapeExports.
struct ShapeExportOptions {
    std::string format = "obj";  ///< "obj" or "ply"
    int rings = 64;              ///< mesh rings in height (>= 2)
    int segments = 48;           ///< mesh vertices around each ring (>= 3)
    /// Optional change applied to each frame's shape before export (e.g. applyMotion); receives
    /// the shape and the frame number. Control points are written after it too.
    std::function<FunnelShape(const FunnelShape&, int frame)> transform;
    std::string source;          ///< fit.json path, recorded as provenance ("" = none)
};

/// What writeShapeExports wrote.
struct ShapeExportResult {
    std::vector<std::string> meshes;  ///< DIR/funnel.####.<format>, one per frame
    std::string controlPoints;        ///< DIR/control_points.json (every frame with a mesh in DIR)
    double metersPerPixel = 0;
};

/// Control points of `shapes` (frame numbers alongside) as JSON: "format":
/// "tornadovdb-control-points", "version": 1, units, scale and per frame each level's centre
/// [x, y, z] and radius in metres.
nlohmann::json controlPointsJson(const std::vector<FunnelShape>& shapes, const std::vector<int>& frames,
                                 const ShapeOptions& resolved, const ShapeExportOptions& exportOptions);

/// Writes DIR/funnel.####.obj (or .ply) for each of `frames` (frame numbers of seq; empty = all)
/// and DIR/control_points.json, every file atomically. control_points.json holds every frame of
/// seq whose mesh (in this format) is in DIR, those of earlier calls too (resumed runs, farm
/// chunks), and is written under an flock on DIR/control_points.lock so concurrent calls on one
/// folder lose no frame. Throws UsageError for a bad format, InputError for a frame not in seq,
/// OutputError when DIR is not writable.
ShapeExportResult writeShapeExports(const std::string& dir, const FitSequence& seq,
                                    const ShapeOptions& options, const std::vector<int>& frames,
                                    const ShapeExportOptions& exportOptions = {});

}  // namespace tornado
