#pragma once
/// \file funnel_shape.h
/// The 3D funnel of one frame: the paper's revolve of the 2D fit into cross-section circles along
/// a spine, with a smooth (Catmull-Rom) loft between levels. World space: metres, Y up, ground at
/// Y = 0, image x maps to world X (centred on the image), world Z is depth (0 unless the spine
/// is given depth variation).

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "tornado/core/option_table.h"
#include "tornado/core/vec.h"
#include "tornado/fit/revolute_model.h"

namespace tornado {

/// A pinhole camera the fit's pixels were seen through (the matched camera of the footage,
/// render::matchedCamera): pixel (col, row) is the ray eye + t (forward + ((col - cx) right -
/// (row - cy) up) / focalPixels). Its rows must stay level (right horizontal).
struct FootageProjection {
    Vec3 eye, right{1, 0, 0}, up{0, 1, 0}, forward{0, 0, -1};
    double focalPixels = 1, cx = 0, cy = 0;
    /// Where the ray through pixel (col, row) meets the vertical plane Z = 0.
    Vec3 onPlane(double col, double row) const;
    /// The pixel (col, row) world point p is seen at; false when p is behind the camera.
    bool project(const Vec3& p, double& col, double& row) const;
};

/// How a fit in pixels becomes metres.
/// Depth variation (the paper's fix for the mirror-symmetric Y-Z profile): each level's Z is
/// `depthVariation` times the spine's X offset from its mean X (over this frame's levels),
/// read a third of the funnel height higher up (mirrored back down at the top), then centred so
/// the mean Z over levels is 0. The spine therefore bends out of the image plane at different
/// heights than in it; it is a pure function of the frame's fit, so it is smooth in time.
struct ShapeOptions {
    double funnelHeightMeters = 400;   ///< height of the first frame's funnel in metres
    double metersPerPixel = 0;         ///< 0 = funnelHeightMeters / first frame height in pixels
    double depthVariation = 0;         ///< spine Z sway as a fraction of the spine X sway (paper's Y-Z fix)
    /// Which shot of the fit the 3D stages use: "longest" or a 1-based number (selectShot).
    std::string shot = "longest";
    int imageWidth = 0, imageHeight = 0;  ///< fit image size (pixels)
    /// When set, each level's edges are the rays through their pixels met on the plane Z = 0
    /// (perspective-consistent with the camera that renders the matched view), the foot moved to
    /// Y = 0; else the linear mapping X = (column - width/2) metersPerPixel, Y up from the foot.
    std::optional<FootageProjection> projection;
    /// With a projection: each level's edges are moved in by what its cross-section, an ellipse
    /// when seen from below, adds to the outline beyond the fit's flat section (the flare's
    /// underside and top), so the revolved funnel's perspective outline is the fit's.
    bool perspectiveOutline = true;
    /// With perspectiveOutline: keep the top level at the fit's top row. Off, the top stops where
    /// its circle's near rim reaches that row (visibleTopLevel), so no dome of the near rim shows
    /// above it; on, the dome is left to a cloud in front of it (the storm deck's lowering along
    /// the view plane of the top row, CloudDeck) and the funnel keeps its full width there.
    bool keepFitTop = false;
};

/// One cross-section circle (horizontal), bottom to top.
struct CrossSection {
    Vec3 centre;      ///< metres
    double radius;    ///< metres
};

/// Smooth 3D funnel of one frame.
class FunnelShape {
public:
    FunnelShape() = default;
    /// Builds from a frame's fit (levels bottom to top). `metersPerPixel` must be > 0; the funnel
    /// bottom is put at Y = 0, X = (pixel x - imageWidth/2) * metersPerPixel, level k at
    /// Y = k * height / Ns * metersPerPixel, radius = max(0, width/2) * metersPerPixel.
    /// `frame` is informative only (the shape is a pure function of `p` and `options`).
    /// Throws InputError for invalid params or metersPerPixel <= 0.
    static FunnelShape fromFit(const FunnelParams& p, const ShapeOptions& options, double metersPerPixel,
                               int frame = 0);
    /// Builds directly from sections (at least 2, bottom to top, strictly increasing Y, radii
    /// >= 0, finite). Throws InputError otherwise.
    static FunnelShape fromSections(std::vector<CrossSection> sections);

    const std::vector<CrossSection>& sections() const { return sections_; }
    double bottomY() const;
    double topY() const;
    /// Smooth spine centre and radius at height y (clamped to [bottomY, topY]); Catmull-Rom in height.
    /// The curve passes through every section (cubic Hermite with Catmull-Rom tangents
    /// (c[k+1]-c[k-1])/(y[k+1]-y[k-1]), one-sided at the ends); radii are clamped at >= 0.
    Vec3 centreAt(double y) const;
    double radiusAt(double y) const;
    /// d(centre)/dy and d(radius)/dy of the loft at height y (clamped), dimensionless.
    Vec3 centreSlopeAt(double y) const;
    double radiusSlopeAt(double y) const;
    /// Approximate signed distance to the lofted surface (negative inside): horizontal distance
    /// to the spine minus the radius, combined with the caps. Accurate near the surface for
    /// funnels whose walls are steep (|dr/dy| < 1).
    double signedDistance(const Vec3& p) const;
    /// Bounds of the lofted surface (no padding).
    BBox3 bounds() const;
    /// The eye of the camera the fit was seen through, in the shape's frame, when fromFit kept the
    /// fit's top for a cloud in front of it to hide its dome (ShapeOptions::keepFitTop); empty
    /// otherwise. The storm deck's lowering is shaped on its view (CloudDeck's TopView).
    const std::optional<Vec3>& viewEye() const { return viewEye_; }
    /// With viewEye: the point above the top section's centre that the eye sees on the fit's top
    /// row (the row's plane through the eye meets the top's vertical axis there).
    const Vec3& topRowPoint() const { return topRowPoint_; }
    void setView(const std::optional<Vec3>& eye, const Vec3& topRowPoint) { viewEye_ = eye, topRowPoint_ = topRowPoint; }

private:
    int segmentAt(double y, double& t, double& h) const;
    std::vector<CrossSection> sections_;
    std::vector<Vec3> centreTangent_;    // d(centre)/dy at each section (Catmull-Rom)
    std::vector<double> radiusTangent_;  // d(radius)/dy at each section
    std::optional<Vec3> viewEye_;
    Vec3 topRowPoint_;
};

/// A triangle mesh of the lofted surface: `rings` rows in height, `segments` around.
struct TriangleMesh {
    std::vector<Vec3> vertices;                   ///< metres
    std::vector<std::array<int, 3>> triangles;    ///< 0-based vertex indices, CCW seen from outside
};
/// Closed mesh of the loft: `rings` (>= 2) rings evenly spaced in Y from bottomY to topY, each
/// with `segments` (>= 3) vertices at angle 2*pi*j/segments (X = cos, Z = sin), then the bottom
/// and the top cap centres: rings*segments + 2 vertices, 2*rings*segments triangles, normals
/// pointing outwards. Throws InputError for rings < 2 or segments < 3.
TriangleMesh loftMesh(const FunnelShape& shape, int rings = 64, int segments = 48);
/// Writes OBJ or ASCII PLY (by the extension .obj / .ply), atomically; `comment` (one line, e.g.
/// provenance) goes into the file header. Throws OutputError (also for another extension).
void writeMesh(const std::string& path, const TriangleMesh& mesh, const std::string& comment = "");
/// Reads a mesh written by writeMesh (OBJ "v"/"f" lines or ASCII PLY). Throws InputError naming
/// the file and line.
TriangleMesh readMesh(const std::string& path);

/// The `shape` section's keys, ranges and flags (image size excluded: it comes from the fit).
const OptionTable<ShapeOptions>& shapeTable();

}  // namespace tornado
