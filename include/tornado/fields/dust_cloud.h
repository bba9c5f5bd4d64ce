#pragma once
/// \file dust_cloud.h
/// The dust and debris cloud at the funnel's foot: a billowing ring standing on the ground round
/// the foot, widening as it rises (flung outwards), its edge ragged with fBm and its inside
/// lumpy, the lumps carried by the flow — swirling with the vortex, rising and moving outwards —
/// so that frame f+1's pattern is frame f's advected, never re-seeded. Its size is the footage's:
/// the ring's radius at the ground scales the fitted funnel's mean radius over its lowest tenth (a
/// silhouette that takes in the dust at the foot gives a wide one).
///
/// Geometry (world metres, Y up; c the foot's centre on the ground, rf the funnel's radius there,
/// h = y - c.y, u = h / H, r the horizontal distance from c):
///   H = heightFraction x the funnel's height, R(u) = radiusScale rf (1 + (spread - 1) u^0.6)
///   edge    R'(u) = R(u) (1 + ragged fBm(q / (2.5 feature)))
///   density = density x ramp((R' - r) / e) x (floor + (1 - floor) ramp((r - rf) / e))
///             x (1 - smooth((u - 0.25) / 0.75)) x ramp(h / 2 m) x clamp(0.4 + lumps fBm(q / feature), 0, 1.6)
/// where q is p in the flow's frame at time t: radius r - outflow t, angle θ - sign spin t,
/// height h - rise t. A volume layer of its own (dust.####.vdb, volume_layer.h).

#include <cstdint>
#include <memory>

#include "tornado/core/option_table.h"
#include "tornado/core/vec.h"
#include "tornado/fields/density_source.h"
#include "tornado/fields/noise.h"

namespace tornado {

/// The dust cloud's settings (the scene's `dust` section).
struct DustCloudParams {
    bool enabled = true;
    double voxelSizeMeters = 2;      ///< its grid's voxel (m)
    double radiusScale = 1.3;        ///< its radius at the ground / the funnel's mean radius over its lowest tenth
    double spread = 1.6;             ///< its radius at the top / at the ground (flung outwards)
    double heightFraction = 0.1;     ///< its height / the funnel's height
    /// Peak density (unit extinction per metre, the render's medium for layers: ~1.4 optical
    /// depths per metre per unit): a few optical depths through the cloud.
    double density = 0.03;
    double floor = 0.3;              ///< its density inside the funnel's foot radius / at the ring
    double featureMeters = 22;       ///< the lumps' first octave (m)
    double ragged = 0.35;            ///< the edge's fBm displacement / its radius
    double lumps = 0.9;              ///< the inside's fBm contrast
    double edgeMeters = 6;           ///< soft edges (m)
    double spinRadPerSecond = 0.12;  ///< the lumps' swirl (the vortex's sense)
    double riseMetersPerSecond = 3;  ///< the lumps' rise (m/s)
    double outflowMetersPerSecond = 2;  ///< the lumps' outward drift (m/s)
    FbmParams fbm{5, 2.02, 0.5};
    uint64_t seed = 11;
};

/// The `dust` section's keys, ranges and flags.
const OptionTable<DustCloudParams>& dustCloudTable();

class VolumeLayer;
class LayerSettings;
/// The dust cloud's volume layer, and its settings in a LayerSettings.
const VolumeLayer& dustCloudLayer();
DustCloudParams& dustCloudParams(LayerSettings& s);

/// One frame of the dust cloud. Copies what it needs of the funnel.
class DustCloud : public DensitySource {
public:
    /// `foot`: the funnel's centre at its foot (on the ground), `footRadius` its radius there,
    /// `funnelHeight` its height; `sign` +1 counter-clockwise; `timeSeconds` the frame's time.
    DustCloud(const DustCloudParams& params, const Vec3& foot, double footRadius, double funnelHeight, double sign,
              double timeSeconds);
    ~DustCloud() override;

    std::string name() const override { return "dust"; }
    std::string volume() const override { return "dust"; }
    double voxelMeters(double) const override { return p_.voxelSizeMeters; }
    BBox3 bounds() const override { return bounds_; }
    /// A twentieth of its own peak (it is far thinner than the funnel).
    double densityCutoff(double) const override { return 0.05 * p_.density; }
    float density(const Vec3& p) const override;
    float maxDensity(const BBox3& box) const override;
    double estimateGridBytes(double voxelMeters, double padMeters) const override;
    std::unique_ptr<SourceBaker> baker(double voxelMeters, double padMeters) const override;

    /// Where the point p of this frame was `dt` seconds earlier, carried by the flow the lumps
    /// follow (the inverse of their swirl, rise and outflow over dt).
    Vec3 advectedBack(const Vec3& p, double dt) const;
    /// The lumps' fBm at p (this frame's): the pattern the flow carries.
    float lumpsAt(const Vec3& p) const;
    double height() const { return height_; }
    double groundRadius() const { return radius0_; }

private:
    /// p in the flow's frame at this frame's time, in lattice units of `featureMeters`.
    void flowCoords(const Vec3& p, double featureMeters, float& x, float& y, float& z) const;

    DustCloudParams p_;
    Vec3 foot_;
    double footRadius_, height_, radius0_, maxRadius_, sign_, time_;
    BBox3 bounds_;
    std::unique_ptr<Fbm> edge_, lumps_;
};

}  // namespace tornado
