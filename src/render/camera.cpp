#include "tornado/render/camera.h"

#include <cmath>

#include "tornado/core/error.h"

namespace tornado::render {

Camera::Camera(const CameraOptions& o, int width, int height, const BBox3& bounds)
    : projection_(o.projection), width_(width), height_(height) {
    Vec3 position = o.position, target = o.lookAt, up = o.up;
    const double aspect = double(height) / double(width);
    double tanHalf = std::tan(o.fovDegrees * M_PI / 360.0);
    if (o.focalLengthMm > 0) tanHalf = 0.5 * o.filmWidthMm / o.focalLengthMm;
    double orthoWidth = o.orthoWidthMeters;
    if (o.autoFrame && !bounds.empty()) {
        // Front view (+Z toward -Z) of the box centre; the distance fits the box's bounding
        // sphere horizontally and vertically, with a 10% margin.
        const Vec3 c = (bounds.min + bounds.max) * 0.5;
        const Vec3 ext = bounds.max - bounds.min;
        const double radius = 0.5 * length(ext);
        const double tanMin = std::fmin(tanHalf, tanHalf * aspect);
        const double dist = 1.1 * radius / std::sin(std::atan(tanMin));
        target = c;
        position = c + Vec3{0, 0, dist};
        up = {0, 1, 0};
        if (orthoWidth <= 0) orthoWidth = 1.1 * std::fmax(ext.x, ext.y / aspect);
    }
    if (orthoWidth <= 0) orthoWidth = 2.0 * length(target - position) * tanHalf;
    eye_ = Vec3f(position);
    forward_ = normalize(Vec3f(target - position));
    right_ = normalize(cross(forward_, normalize(Vec3f(up))));
    upv_ = cross(right_, forward_);
    if (projection_ == Projection::Perspective) {
        halfWidth_ = float(tanHalf);
        halfHeight_ = float(tanHalf * aspect);
    } else {
        halfWidth_ = float(0.5 * orthoWidth);
        halfHeight_ = float(0.5 * orthoWidth * aspect);
    }
    if (!o.imageMotion.isIdentity()) {
        // From the motion's pixels to this raster's (the same scale on both axes: the fit's
        // working frame and the render keep the clip's aspect).
        const double k = o.imageMotionWidth > 0 ? double(width) / o.imageMotionWidth : 1.0;
        motion_ = o.imageMotion.rescaled(k);
        if (!motion_.finite() || !(std::abs(motion_.determinant()) > 1e-12))
            throw InputError("camera: the footage's camera motion is not an invertible map of the image");
        unmotion_ = motion_.inverse();
        moved_ = true;
    }
}

Ray Camera::generateRay(float px, float py) const {
    if (moved_) {
        const Point2 q = unmotion_({px, py});
        px = float(q.x);
        py = float(q.y);
    }
    const float sx = (2.f * px / float(width_) - 1.f) * halfWidth_;
    const float sy = (1.f - 2.f * py / float(height_)) * halfHeight_;
    if (projection_ == Projection::Perspective)
        return {eye_, normalize(forward_ + right_ * sx + upv_ * sy)};
    return {eye_ + right_ * sx + upv_ * sy, forward_};
}

bool Camera::project(const Vec3f& p, float& px, float& py) const {
    const Vec3f d = p - eye_;
    const float z = dot(d, forward_);
    float sx = dot(d, right_), sy = dot(d, upv_);
    if (projection_ == Projection::Perspective) {
        if (z <= 0) return false;
        sx /= z;
        sy /= z;
    }
    px = (sx / halfWidth_ + 1.f) * 0.5f * float(width_);
    py = (1.f - sy / halfHeight_) * 0.5f * float(height_);
    if (moved_) {
        const Point2 q = motion_({px, py});
        px = float(q.x);
        py = float(q.y);
    }
    return true;
}

namespace {

/// World -> camera space of a camera at `eye` with these axes. Rows of the rotation are the
/// camera axes (as columns in row-vector form).
Mat44 axesMatrix(const Vec3f& right, const Vec3f& up, const Vec3f& forward, const Vec3f& eye) {
    Mat44 m{};
    const Vec3f axes[3] = {right, up, forward};
    for (int c = 0; c < 3; ++c) {
        m[0][c] = axes[c].x;
        m[1][c] = axes[c].y;
        m[2][c] = axes[c].z;
        m[3][c] = -dot(axes[c], eye);
    }
    m[3][3] = 1;
    return m;
}

Mat44 times(const Mat44& a, const Mat44& b) {
    Mat44 r{};
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j)
            for (int k = 0; k < 4; ++k) r[i][j] += a[i][k] * b[k][j];
    return r;
}

}  // namespace

Mat44 Camera::worldToCamera() const {
    // The image motion's roll (x toward y on the raster, y down) turns the camera about its view
    // axis: a point on the right axis moves down the image, so the right axis turns toward up.
    Vec3f right = right_, upv = upv_;
    if (moved_) {
        const float c = float(std::cos(motion_.angle())), s = float(std::sin(motion_.angle()));
        right = right_ * c + upv_ * s;
        upv = upv_ * c - right_ * s;
    }
    return axesMatrix(right, upv, forward_, eye_);
}

Mat44 Camera::worldToNDC() const {
    // camera -> NDC: x_ndc = (x/(z*hw) + 1)/2, y_ndc = (1 - y/(z*hh))/2; as a projective matrix
    // with w = z (perspective) or w = 1 (orthographic).
    Mat44 p{};
    const bool persp = projection_ == Projection::Perspective;
    p[0][0] = 0.5f / halfWidth_;
    p[1][1] = -0.5f / halfHeight_;
    if (persp) {
        p[2][0] = 0.5f;
        p[2][1] = 0.5f;
        p[2][2] = 1.f;
        p[2][3] = 1.f;
    } else {
        p[3][0] = 0.5f;
        p[3][1] = 0.5f;
        p[2][2] = 1.f;
        p[3][3] = 1.f;
    }
    // The view as placed, in its own axes (worldToCamera's are turned by the roll), then the motion.
    Mat44 r = times(axesMatrix(right_, upv_, forward_, eye_), p);
    if (moved_) {
        // The motion on NDC (x_ndc = px / W, y_ndc = py / H) acting on homogeneous (X, Y, ., W):
        // X' = m0 X + m1 (H/W) Y + m2/W W, Y' = m3 (W/H) X + m4 Y + m5/H W (row vectors).
        const float W = float(width_), H = float(height_);
        const auto& m = motion_.m;
        Mat44 n{};
        n[0][0] = float(m[0]);
        n[1][0] = float(m[1]) * H / W;
        n[0][1] = float(m[3]) * W / H;
        n[1][1] = float(m[4]);
        n[2][2] = 1;
        n[3][3] = 1;
        r = times(r, n);
        // The shift times w (r's column 3: the depth for perspective, 1 for orthographic).
        for (int i = 0; i < 4; ++i) {
            r[i][0] += float(m[2]) / W * r[i][3];
            r[i][1] += float(m[5]) / H * r[i][3];
        }
    }
    return r;
}

CameraOptions footageCamera(int imageWidth, int imageHeight, double metersPerPixel, double groundRow,
                            double depthMeters) {
    CameraOptions c;
    c.projection = Projection::Orthographic;
    c.autoFrame = false;
    const double centreY = (groundRow - 0.5 * imageHeight) * metersPerPixel;
    c.position = {0, centreY, depthMeters};
    c.lookAt = {0, centreY, 0};
    c.up = {0, 1, 0};
    c.orthoWidthMeters = imageWidth * metersPerPixel;
    return c;
}

namespace {

/// Row of a point at height y, horizontal distance d in front of a camera at height hc pitched up
/// by theta (focal length f, principal row cy).
double rowOf(double y, double d, double hc, double theta, double f, double cy) {
    const double up = y - hc;
    const double depth = d * std::cos(theta) + up * std::sin(theta);
    const double sy = up * std::cos(theta) - d * std::sin(theta);
    return cy - f * sy / depth;
}

}  // namespace

MatchedCamera matchedCamera(const FootageView& v, const MatchOptions& o) {
    if (v.imageWidth < 2 || v.imageHeight < 2 || !(v.metersPerPixel > 0) || !(v.baseRow > v.topRow) ||
        !(o.fovDegrees > 1 && o.fovDegrees < 170) || !(o.cameraHeightMeters >= 0))
        throw InputError("cannot match a camera to the footage: image " + std::to_string(v.imageWidth) + "x" +
                         std::to_string(v.imageHeight) + ", funnel rows " + std::to_string(v.topRow) + " to " +
                         std::to_string(v.baseRow) + " (expected a funnel of positive height)");
    const double W = v.imageWidth, H = v.imageHeight, cx = 0.5 * W, cy = 0.5 * H;
    const double f = 0.5 * W / std::tan(o.fovDegrees * M_PI / 360.0);
    const double heightM = (v.baseRow - v.topRow) * v.metersPerPixel, hc = o.cameraHeightMeters;
    // Pitch from the horizon as a start, then (distance, pitch) so that foot and top land on their
    // rows: the distance sets the funnel's pixel height (monotone: bisection), the pitch its place.
    double theta = v.horizonRow >= 0 ? std::atan((v.horizonRow - cy) / f) : std::atan((v.baseRow - cy) / f);
    double d = f * heightM / (v.baseRow - v.topRow);
    for (int iter = 0; iter < 50; ++iter) {
        double lo = 0.05 * heightM + hc, hi = 1e7;
        for (int k = 0; k < 200; ++k) {  // pixel height falls as the distance grows
            const double mid = std::sqrt(lo * hi);
            const double span = rowOf(0, mid, hc, theta, f, cy) - rowOf(heightM, mid, hc, theta, f, cy);
            (span > v.baseRow - v.topRow ? lo : hi) = mid;
        }
        d = std::sqrt(lo * hi);
        // Turn the camera so the foot lands on its row (its row moves one for one with the pitch
        // near the axis): a few Newton steps on the exact projection.
        const double err = rowOf(0, d, hc, theta, f, cy) - v.baseRow;
        const double dTheta = 1e-6;
        const double slope = (rowOf(0, d, hc, theta + dTheta, f, cy) - rowOf(0, d, hc, theta, f, cy)) / dTheta;
        if (std::abs(err) < 1e-9) break;
        theta -= err / slope;
    }
    // The camera's X: the foot (world X_b) projects onto baseColumn at its depth. (The fit's
    // metres per pixel is one scale for the whole funnel, a perspective camera's f / depth varies
    // a little with height: a funnel far off the image centre lands its top a fraction of a pixel
    // off per per cent of that variation.)
    const double xb = (v.baseColumn - 0.5 * W) * v.metersPerPixel;
    const double depthB = d * std::cos(theta) - hc * std::sin(theta);
    const double xc = xb - (v.baseColumn - cx) * depthB / f;
    MatchedCamera m;
    m.distanceMeters = d;
    m.pitchDegrees = theta * 180 / M_PI;
    m.horizonRow = cy + f * std::tan(theta);
    CameraOptions& c = m.camera;
    c.projection = Projection::Perspective;
    c.autoFrame = false;
    c.fovDegrees = o.fovDegrees;
    c.focalLengthMm = 0;
    c.position = {xc, hc, d};
    c.lookAt = {xc, hc + std::sin(theta), d - std::cos(theta)};
    c.up = {0, 1, 0};
    FootageProjection& pr = m.projection;
    pr.eye = c.position;
    pr.forward = {0, std::sin(theta), -std::cos(theta)};
    pr.right = {1, 0, 0};
    pr.up = {0, std::cos(theta), std::sin(theta)};
    pr.focalPixels = f;
    pr.cx = cx;
    pr.cy = cy;
    return m;
}

}  // namespace tornado::render
