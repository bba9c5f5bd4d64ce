#pragma once
/// \file camera.h
/// Pinhole perspective and orthographic cameras. Camera space follows the OpenEXR/RenderMan
/// convention written to EXR headers: left-handed, +x right, +y up, +z the view direction.
/// Raster (0,0) is the top-left corner of the top-left pixel; pixel centres are at +0.5.

#include <array>

#include "tornado/render/render_options.h"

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
    /// EXR `worldToCamera`.
    Mat44 worldToCamera() const;
    /// EXR `worldToNDC` (x right, y down, the display window maps to [0,1]^2).
    Mat44 worldToNDC() const;

private:
    Projection projection_;
    int width_, height_;
    Vec3f eye_, right_, upv_, forward_;
    float halfWidth_, halfHeight_;  // tangent of the half angles, or metres for orthographic
};

/// Options for a camera that matches the footage: frontal (looking along -Z), orthographic,
/// the ground line at `groundRow` and world X = 0 at the image centre column, as the fit's
/// pixel-to-metre mapping (FunnelShape::fromFit) places the funnel.
CameraOptions footageCamera(int imageWidth, int imageHeight, double metersPerPixel, double groundRow,
                            double depthMeters = 2000);

}  // namespace tornado::render
