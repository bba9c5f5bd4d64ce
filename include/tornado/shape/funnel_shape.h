#pragma once
/// \file funnel_shape.h
/// The 3D funnel of one frame: the paper's revolve of the 2D fit into cross-section circles along
/// a spine, with a smooth (Catmull-Rom) loft between levels. World space: metres, Y up, ground at
/// Y = 0, image x maps to world X (centred on the image), world Z is depth (0 unless the spine
/// is given depth variation).

#include <array>
#include <string>
#include <vector>

#include "tornado/core/vec.h"
#include "tornado/fit/revolute_model.h"

namespace tornado {

/// How a fit in pixels becomes metres.
struct ShapeOptions {
    double funnelHeightMeters = 400;   ///< height of the first frame's funnel in metres
    double metersPerPixel = 0;         ///< 0 = funnelHeightMeters / first frame height in pixels
    double depthVariation = 0;         ///< spine Z sway as a fraction of the spine X sway (paper's Y-Z fix)
    int imageWidth = 0, imageHeight = 0;  ///< fit image size (pixels)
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
    /// bottom is put at Y = 0, X = (pixel x - imageWidth/2) * metersPerPixel.
    static FunnelShape fromFit(const FunnelParams& p, const ShapeOptions& options, double metersPerPixel,
                               int frame = 0);
    /// Builds directly from sections (bottom to top, strictly increasing Y).
    static FunnelShape fromSections(std::vector<CrossSection> sections);

    const std::vector<CrossSection>& sections() const { return sections_; }
    double bottomY() const;
    double topY() const;
    /// Smooth spine centre and radius at height y (clamped to [bottomY, topY]); Catmull-Rom in height.
    Vec3 centreAt(double y) const;
    double radiusAt(double y) const;
    /// Approximate signed distance to the lofted surface (negative inside): horizontal distance
    /// to the spine minus the radius, combined with the caps. Accurate near the surface for
    /// funnels whose walls are steep (|dr/dy| < 1).
    double signedDistance(const Vec3& p) const;
    /// Bounds of the lofted surface (no padding).
    BBox3 bounds() const;

private:
    std::vector<CrossSection> sections_;
};

/// A triangle mesh of the lofted surface: `rings` rows in height, `segments` around.
struct TriangleMesh {
    std::vector<Vec3> vertices;
    std::vector<std::array<int, 3>> triangles;
};
TriangleMesh loftMesh(const FunnelShape& shape, int rings = 64, int segments = 48);
/// Writes OBJ or PLY (by extension), atomically; throws OutputError.
void writeMesh(const std::string& path, const TriangleMesh& mesh);

}  // namespace tornado
