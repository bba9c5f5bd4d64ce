#pragma once
/// \file motion.h
/// Artist controls on top of the fitted motion: a rigid path (keyframed translation and rotation
/// about Y) and spine control (keyframed horizontal offsets of the spine per level). Keys are
/// interpolated with cubic Hermite curves with Catmull-Rom tangents in frame time (exact at a
/// key, C1 between, held constant before the first and after the last key).
///
/// JSON (snake_case keys, unknown keys are errors):
///   {"path":  {"pivot": [x, y, z], "keys": [{"frame": 1, "translate": [x, y, z], "rotate_y_deg": 0}]},
///    "spine": {"keys": [{"frame": 1, "offsets": [[dx, dz], ...]}]}}
/// Both sections and "pivot" are optional.

#include <array>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "tornado/core/vec.h"
#include "tornado/shape/funnel_shape.h"

namespace tornado {

/// One key of the rigid path.
struct PathKey {
    double frame = 1;        ///< output frame number (may be fractional)
    Vec3 translate;          ///< metres, added after the rotation
    double rotateYDeg = 0;   ///< degrees, right-handed about +Y (takes +Z towards +X); not wrapped
};

/// Keyframed rigid motion: p' = R_y(rotate) * (p - pivot) + pivot + translate.
struct RigidPath {
    Vec3 pivot;                 ///< metres; default the world origin (image centre on the ground)
    std::vector<PathKey> keys;  ///< strictly increasing frames; empty = identity
    /// Interpolated key at `frame`.
    PathKey at(double frame) const;
};

/// One key of the spine control: horizontal offsets (dx, dz) in metres at evenly spaced
/// normalised heights bottom (s = 0) to top (s = 1). With as many offsets as the funnel has
/// levels, offset k moves level k exactly; otherwise they are interpolated linearly in s.
struct SpineKey {
    double frame = 1;
    std::vector<std::array<double, 2>> offsets;  ///< >= 1 entries, the same count in every key
};

/// Keyframed spine offsets.
struct SpineControl {
    std::vector<SpineKey> keys;  ///< strictly increasing frames; empty = no offsets
    /// Offset (dx, 0, dz) at normalised height s in [0,1] and `frame`, metres.
    Vec3 offsetAt(double s, double frame) const;
};

/// Both controls; the spine offsets apply first (in the funnel's own frame), then the path.
struct Motion {
    RigidPath path;
    SpineControl spine;
    bool empty() const { return path.keys.empty() && spine.keys.empty(); }
};

/// The funnel moved by `motion` at `frame`: every section's centre is offset by the spine
/// control at its normalised height (Y - bottomY)/(topY - bottomY), then rigidly transformed.
/// Radii are unchanged (rotation about Y keeps the sections horizontal).
FunnelShape applyMotion(const FunnelShape& shape, const Motion& motion, double frame);

/// Parses a motion object; `where` prefixes every error (e.g. "scene.json: motion."). Throws
/// InputError naming the key, the value found and the value expected.
Motion motionFromJson(const nlohmann::json& j, const std::string& where = "motion.");
/// Serialises (motionFromJson(motionToJson(m)) == m).
nlohmann::json motionToJson(const Motion& m);

/// nlohmann adaptors (errors as in motionFromJson with where = "motion.").
void from_json(const nlohmann::json& j, Motion& m);
void to_json(nlohmann::json& j, const Motion& m);

}  // namespace tornado
