#pragma once
/// \file wind_model.h
/// The tornado's wind: an analytic vortex around the funnel's spine, sized per height from the
/// fitted funnel radius and a peak wind speed. Used to write the `vel` grid, to swirl the density
/// noise and (later) to move debris. No OpenVDB: plain `Vec3` in, m/s out.
///
/// Frame: world metres, Y up, ground at Y = 0. For a point p at height y, the local cylindrical
/// frame is centred on `shape.centreAt(y)`; r is the horizontal distance to it. The radius of
/// maximum tangential wind is R(y) = coreRadiusScale * shape.radiusAt(y).
///
/// Models (all share the same bounded inflow/updraft, see `inflowUpdraft`):
///  - BurgersRott (default): v_theta = Gamma/(2 pi r) (1 - exp(-r^2/rc^2)), rc = R/1.12091,
///    Gamma = 2 pi rc Vmax / 0.63817, so the peak Vmax sits at r = R.
///  - Rankine: v_theta = Vmax r/R inside R, Vmax R/r outside.
///  - SegmentChain: the paper's chain of straight vortex segments along the core line (one per
///    shape section, plus a long segment above cloud base), mirrored below the ground, each with
///    Biot-Savart with the Rosenhead-Moore smoothed kernel, delta = R and Gamma = 4 pi R Vmax per
///    segment (R at the segment's mid height), so a straight vertical chain peaks at Vmax at r = R.
/// Inflow and updraft: a bounded corner flow, divergence-free (for a straight funnel) by
/// construction. Burgers' v_y = 2 alpha y is 0 at the ground and weak for tens of metres, so it
/// would lift nothing near the ground; in a tornado the inflow is concentrated in a surface layer
/// a few tens of metres deep and turns upward in the corner region. So
///    v_y = W g(y) exp(-(r/Rin)^2),   g(y) = (1 - exp(-y/d)) (1 - (y/H)^2)   for 0 <= y <= H
///    v_r = -W g'(y) Rin^2 / (2 r) (1 - exp(-(r/Rin)^2))   (continuity: div v = 0)
///    Rin = inflowRadii * R, d = inflowDepthFraction * H, W = updraftSpeed / max g,
/// H the shape's top: max v_y on the axis equals updraftSpeed; the inflow peaks at the ground
/// (v_r ~ -0.32 W Rin / d at r = Rin) and decays over d; near the top it turns to outflow.

#include <string>
#include <vector>

#include "tornado/core/option_table.h"
#include "tornado/core/vec.h"

namespace tornado {

class FunnelShape;

/// Which analytic vortex gives the tangential wind.
enum class VortexType { BurgersRott, Rankine, SegmentChain };
/// Rotation sense seen from above (+Y up). Counter-clockwise is cyclonic (northern hemisphere).
enum class SwirlDirection { CounterClockwise, Clockwise };

/// Parameters of the wind model (all SI units).
struct WindModel {
    VortexType type = VortexType::BurgersRott;
    SwirlDirection direction = SwirlDirection::CounterClockwise;
    double peakSpeed = 70;        ///< m/s, maximum tangential wind (a strong EF3-EF4 tornado)
    double coreRadiusScale = 1;   ///< radius of max wind / funnel radius at the same height (> 0)
    double updraftSpeed = 35;     ///< m/s, maximum axial updraft on the axis (>= 0)
    double inflowRadii = 3;       ///< Rin / R: width of the updraft and inflow (> 0)
    double inflowDepthFraction = 0.05;  ///< d / H: depth of the surface inflow layer (in [0.001, 0.5])

    /// +1 for counter-clockwise seen from above, -1 for clockwise.
    double sign() const { return direction == SwirlDirection::CounterClockwise ? 1.0 : -1.0; }
    /// Every value outside its range (windTable()), naming the option under `prefix`.
    std::vector<std::string> validate(const std::string& prefix = "wind") const;
};

/// The one spelling of each model (burgers_rott, rankine, segment_chain) and direction (ccw, cw).
const EnumNames& vortexTypeNames();
const EnumNames& swirlDirectionNames();
/// The `wind` section: scene keys, ranges and flags of WindModel (core/option_table.h).
const OptionTable<WindModel>& windTable();

/// Burgers-Rott constants: r_max = kBurgersRmaxOverRc * rc, Vmax = kBurgersVmaxFactor Gamma/(2 pi rc).
inline constexpr double kBurgersRmaxOverRc = 1.12091;
inline constexpr double kBurgersVmaxFactor = 0.63817;

/// The wind of one frame: a model bound to a funnel shape, with the vortex chain precomputed.
/// Keeps a reference to `shape`, which must outlive it. Thread-safe (const after construction).
class WindField {
public:
    WindField(const WindModel& wind, const FunnelShape& shape);
    /// Velocity (m/s, world axes, Y up) at world point p (m). Zero below the ground (y < 0).
    Vec3 velocity(const Vec3& p) const;
    /// The same at a point whose spine centre c and funnel radius rf (m) at height p.y are known
    /// (saves the spline lookups when many points share a height).
    Vec3 velocityAt(const Vec3& p, const Vec3& c, double rf) const;
    const WindModel& model() const { return wind_; }

private:
    struct Segment {
        Vec3 a, b;         // end points (m)
        double gamma = 0;  // circulation (m^2/s), signed
        double delta = 0;  // core smoothing radius (m)
    };
    Vec3 chainVelocity(const Vec3& p) const;
    WindModel wind_;
    const FunnelShape& shape_;
    double height_ = 0, updraftScale_ = 0;  // H and W
    std::vector<Segment> chain_;
};

/// Wind velocity at world point p (m/s, world axes, Y up). Zero below the ground (y < 0).
/// Convenience for single points: builds a WindField per call (use WindField for many points).
Vec3 windVelocity(const WindModel& wind, const FunnelShape& shape, const Vec3& p);

/// Tangential speed (m/s, signed by direction) of the axisymmetric profile of `wind` at distance r
/// (m) from the axis, for a radius of max wind R (m). For SegmentChain the Burgers profile is used.
double tangentialSpeed(const WindModel& wind, double r, double R);
/// Angular speed v_theta / r (rad/s, positive = counter-clockwise from above) at distance r from
/// the axis; finite at r = 0 (the solid-body limit).
double angularSpeed(const WindModel& wind, double r, double R);
/// max over y in [0, H] of g(y) = (1 - exp(-y/d)) (1 - (y/H)^2) with d = depthFraction * H
/// (independent of H).
double updraftShapeMax(double depthFraction);
/// The inflow/updraft (v_r, v_y) in m/s at distance r from the axis and height y, for a radius of
/// max wind R and funnel height H (formulas in the file comment). `scale` is W; 0 computes it.
void inflowUpdraft(const WindModel& wind, double r, double y, double R, double H, double& vr, double& vy,
                   double scale = 0);
/// Circulation Gamma (m^2/s) of the Burgers-Rott vortex whose max speed `peakSpeed` is at R.
double burgersCirculation(double peakSpeed, double R);

}  // namespace tornado
