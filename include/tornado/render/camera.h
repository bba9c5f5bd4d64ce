#pragma once
/// \file camera.h
/// Pinhole perspective and orthographic cameras. Camera space follows the OpenEXR/RenderMan
/// convention written to EXR headers: left-handed, +x right, +y up, +z the view direction.
/// Raster (0,0) is the top-left corner of the top-left pixel; pixel centres are at +0.5.

#include <array>

#include "tornado/render/render_options.h"
#include "tornado/shape/funnel_shape.h"

namespace tornado::render {

/// 4x4 matrix, row-vector convention (p' = p * M, translation in the last row) as Imath uses.
using Mat44 = std::array<std::array<float, 4>, 4>;

/// A camera placed in the world.
class Camera {
public:
    /// Builds the camera. With `options.autoFrame` and non-empty `frameBounds`, looks from +Z at
    /// the bounds' centre from a distance that fits the whole box (10% margin).
    Camera(const CameraOptions& options, int width, int height, const BBox3& frameBounds);

    /// Primary ray through raster position (px, py) in pixels.
    Ray generateRay(float px, float py) const;
    /// Raster position of world point p; false when p is behind the camera.
    bool project(const Vec3f& p, float& px, float& py) const;
    /// Camera-space depth (m along the view axis) of world point p.
    float depth(const Vec3f& p) const { return dot(p - eye_, forward_); }

    const Vec3f& eye() const { return eye_; }
    const Vec3f& forward() const { return forward_; }
    /// EXR `worldToCamera`. With an image motion (CameraOptions::imageMotion) the axes are
    /// turned about the view axis by its roll, so worldToCamera and worldToNDC stay one pinhole
    /// (its zoom and principal point in worldToNDC).
    Mat44 worldToCamera() const;
    /// EXR `worldToNDC` (x right, y down, the display window maps to [0,1]^2), the image motion
    /// included: a world point lands where project() puts it.
    Mat44 worldToNDC() const;
    /// The image motion in this camera's raster pixels (identity without one).
    const Affine2& rasterMotion() const { return motion_; }
    bool perspective() const { return projection_ == Projection::Perspective; }
    int width() const { return width_; }
    int height() const { return height_; }
    /// The pinhole's focal length in raster pixels as placed (before the image motion's zoom);
    /// perspective cameras only.
    double focalPixels() const { return 0.5 * double(width_) / double(halfWidth_); }
    /// The width (m) one pixel covers at camera depth `depth` (as placed).
    double metersPerPixelAt(double depth) const {
        return 2.0 * double(halfWidth_) / double(width_) * (perspective() ? depth : 1.0);
    }

private:
    Projection projection_;
    int width_, height_;
    Vec3f eye_, right_, upv_, forward_;
    float halfWidth_, halfHeight_;  // tangent of the half angles, or metres for orthographic
    Affine2 motion_, unmotion_;     // the view as placed -> this view's raster, and back
    bool moved_ = false;
};

/// Options for a camera that matches the footage: frontal (looking along -Z), orthographic,
/// the ground line at `groundRow` and world X = 0 at the image centre column, as the fit's
/// pixel-to-metre mapping (FunnelShape::fromFit) places the funnel.
CameraOptions footageCamera(int imageWidth, int imageHeight, double metersPerPixel, double groundRow,
                            double depthMeters = 2000);

/// What a clip tells about its camera, in the fit's working pixels (single-view metrology):
/// where the horizon is, where the funnel's foot and top are, and the scale the
/// fit's 3D funnel was built at (world X = (column - width/2) * metersPerPixel, the foot at Y = 0).
struct FootageView {
    int imageWidth = 0, imageHeight = 0;
    double horizonRow = -1;      ///< the horizon's row (-1: unknown, level camera at the foot)
    double baseRow = 0;          ///< the funnel's foot (fit params.y)
    double topRow = 0;           ///< the funnel's top (params.y - params.height)
    double baseColumn = 0;       ///< the foot's centre column
    double metersPerPixel = 1;   ///< the fit's scale
};

/// Settings of the matched camera.
struct MatchOptions {
    double fovDegrees = 60;          ///< horizontal field of view (a phone or video camera at its widest)
    double cameraHeightMeters = 2;   ///< eye height above the ground
};

/// A matched perspective camera and what fixing it found.
struct MatchedCamera {
    CameraOptions camera;      ///< perspective, placed (no auto-framing)
    /// The same pinhole for the shape stage (ShapeOptions::projection): the fit's levels
    /// back-projected through it reproject onto their pixels.
    FootageProjection projection;
    double distanceMeters = 0; ///< horizontal distance from the camera to the funnel's foot
    double pitchDegrees = 0;   ///< up is positive
    double horizonRow = 0;     ///< where this camera sees the horizon (the footage's, up to the residual)
};

/// The perspective camera that sees the fitted funnel where the footage shows it: horizontal
/// field of view `fovDegrees` (focal length f = (W/2) / tan(fov/2), principal point at the image
/// centre), eye `cameraHeightMeters` above the ground on the funnel's +Z side, looking toward -Z.
/// Its distance and pitch are solved so that the foot (at Y = 0) and the top (at Y = the funnel's
/// height, (baseRow - topRow) * metersPerPixel) project exactly onto baseRow and topRow, and its
/// X so that the foot projects onto baseColumn; the horizon then falls within a pixel or two of
/// the footage's horizon row (reported). A funnel built through `projection` reprojects onto the
/// fit's pixels at every level. Throws InputError for a degenerate view.
MatchedCamera matchedCamera(const FootageView& view, const MatchOptions& options);

}  // namespace tornado::render
