#include "tornado/fields/wind_model.h"

#include <algorithm>
#include <cmath>

#include "tornado/core/error.h"
#include "tornado/shape/funnel_shape.h"

namespace tornado {

namespace {
constexpr double kPi = 3.14159265358979323846;
}  // namespace

std::vector<std::string> WindModel::validate(const std::string& prefix) const {
    return windTable().validate(*this, prefix);
}

double burgersCirculation(double peakSpeed, double R) {
    const double rc = R / kBurgersRmaxOverRc;
    return 2 * kPi * rc * peakSpeed / kBurgersVmaxFactor;
}

double tangentialSpeed(const WindModel& wind, double r, double R) {
    const double V = wind.peakSpeed * wind.sign();
    if (wind.type == VortexType::Rankine) return r <= R ? V * r / R : V * R / r;
    const double rc = R / kBurgersRmaxOverRc;
    const double gamma = 2 * kPi * rc * V / kBurgersVmaxFactor;
    const double q = r * r / (rc * rc);
    // (1 - e^-q) / r loses precision near the axis; use -expm1.
    if (r < 1e-9 * rc) return gamma / (2 * kPi) * r / (rc * rc);
    return gamma / (2 * kPi * r) * -std::expm1(-q);
}

double angularSpeed(const WindModel& wind, double r, double R) {
    const double V = wind.peakSpeed * wind.sign();
    if (wind.type == VortexType::Rankine) return r <= R ? V / R : V * R / (r * r);
    const double rc = R / kBurgersRmaxOverRc;
    const double gamma = 2 * kPi * rc * V / kBurgersVmaxFactor;
    const double q = r * r / (rc * rc);
    // Omega = Gamma/(2 pi rc^2) * (1 - e^-q)/q, with the q -> 0 limit 1.
    const double f = q < 1e-8 ? 1 - 0.5 * q : -std::expm1(-q) / q;
    return gamma / (2 * kPi * rc * rc) * f;
}

double updraftShapeMax(double f) {
    // g(u) = (1 - exp(-u/f)) (1 - u^2) on u = y/H in [0, 1] is unimodal: golden-section search.
    const auto g = [f](double u) { return -std::expm1(-u / f) * (1 - u * u); };
    double a = 0, b = 1;
    const double k = 0.5 * (std::sqrt(5.0) - 1);
    for (int i = 0; i < 80; ++i) {
        const double c = b - k * (b - a), d = a + k * (b - a);
        (g(c) > g(d) ? b : a) = g(c) > g(d) ? d : c;
    }
    return g(0.5 * (a + b));
}

void inflowUpdraft(const WindModel& wind, double r, double y, double R, double H, double& vr, double& vy,
                   double scale) {
    vr = vy = 0;
    if (!(H > 0) || y < 0 || y > H) return;
    const double W = scale > 0 ? scale : wind.updraftSpeed / updraftShapeMax(wind.inflowDepthFraction);
    const double d = wind.inflowDepthFraction * H, Rin = wind.inflowRadii * R;
    const double e = std::exp(-y / d), u = y / H;
    const double g = (1 - e) * (1 - u * u), dg = e / d * (1 - u * u) - (1 - e) * 2 * u / H;
    const double s2 = (r / Rin) * (r / Rin);
    vy = W * g * std::exp(-s2);
    // Rin^2 / (2 r) (1 - exp(-s^2)), -> r / 2 on the axis.
    const double radial = s2 < 1e-8 ? 0.5 * r * (1 - 0.5 * s2) : -std::expm1(-s2) * Rin * Rin / (2 * r);
    vr = -W * dg * radial;
}

WindField::WindField(const WindModel& wind, const FunnelShape& shape) : wind_(wind), shape_(shape) {
    height_ = shape.topY();
    updraftScale_ = wind.updraftSpeed / updraftShapeMax(wind.inflowDepthFraction);
    if (wind.type != VortexType::SegmentChain || shape.sections().empty()) return;
    // Resample the core line at uniform heights: 8..24 segments keeps the cost per point bounded
    // while segments stay comparable to the core radius.
    const double y0 = shape.bottomY(), y1 = shape.topY();
    const int n = std::clamp(int(shape.sections().size()), 8, 24);
    std::vector<Vec3> pts;
    for (int i = 0; i <= n; ++i) pts.push_back(shape.centreAt(y0 + (y1 - y0) * i / n));
    pts.push_back(pts.back() + Vec3{0, 10 * std::max(y1 - y0, 1.0), 0});  // vortex lines do not end
    for (size_t i = 0; i + 1 < pts.size(); ++i) {
        const double R = wind.coreRadiusScale *
                         shape.radiusAt(std::min(0.5 * (pts[i].y + pts[i + 1].y), y1));
        Segment s{pts[i], pts[i + 1], 4 * kPi * R * wind.peakSpeed * wind.sign(), std::max(R, 1e-3)};
        chain_.push_back(s);
        // Image below the ground: mirrored points, reversed order (vertical parts continue the
        // filament, horizontal parts flip), so the ground sees no normal flow from the chain.
        Segment m = s;
        m.a = {s.b.x, -s.b.y, s.b.z};
        m.b = {s.a.x, -s.a.y, s.a.z};
        chain_.push_back(m);
    }
}

Vec3 WindField::chainVelocity(const Vec3& p) const {
    // Rosenhead-Moore closed form for a straight segment (the smoothed Biot-Savart kernel).
    Vec3 v{};
    for (const Segment& s : chain_) {
        const Vec3 d = s.b - s.a;
        const double len = length(d);
        if (len <= 0) continue;
        const Vec3 e = d / len, r1 = p - s.a, r2 = p - s.b;
        const Vec3 exr = cross(e, r1);
        const double d2 = s.delta * s.delta, rho2 = dot(exr, exr);
        const double bracket = dot(r1, e) / std::sqrt(dot(r1, r1) + d2) - dot(r2, e) / std::sqrt(dot(r2, r2) + d2);
        v += exr * (s.gamma / (4 * kPi) * bracket / (rho2 + d2));
    }
    return v;
}

Vec3 WindField::velocityAt(const Vec3& p, const Vec3& c, double rf) const {
    if (p.y < 0) return {};
    const double R = std::max(wind_.coreRadiusScale * rf, 1e-3);
    const double dx = p.x - c.x, dz = p.z - c.z, r = std::sqrt(dx * dx + dz * dz);
    double vr, vy;
    inflowUpdraft(wind_, r, p.y, R, height_, vr, vy, updraftScale_);
    // Unit radial (dx, dz)/r and tangential yhat x rhat = (dz, -dx)/r (counter-clockwise from above).
    Vec3 v{0, vy, 0};
    if (r > 0) {
        v.x += vr * dx / r;
        v.z += vr * dz / r;
    }
    if (wind_.type == VortexType::SegmentChain) return v + chainVelocity(p);
    const double omega = angularSpeed(wind_, r, R);  // v_theta / r, finite on the axis
    v.x += omega * dz;
    v.z -= omega * dx;
    return v;
}

Vec3 WindField::velocity(const Vec3& p) const {
    if (p.y < 0 || shape_.sections().empty()) return {};
    return velocityAt(p, shape_.centreAt(p.y), shape_.radiusAt(p.y));
}

Vec3 windVelocity(const WindModel& wind, const FunnelShape& shape, const Vec3& p) {
    return WindField(wind, shape).velocity(p);
}

const EnumNames& vortexTypeNames() {
    static const EnumNames n("wind model", {"burgers_rott", "rankine", "segment_chain"});
    return n;
}

const EnumNames& swirlDirectionNames() {
    static const EnumNames n("swirl direction", {"ccw", "cw"});
    return n;
}

const OptionTable<WindModel>& windTable() {
    static const OptionTable<WindModel> t = [] {
        using W = WindModel;
        OptionTable<W> t("wind");
        t.choice("model", &W::type, vortexTypeNames(), "vortex model of the tangential wind", "--wind");
        t.choice("swirl", &W::direction, swirlDirectionNames(), "rotation seen from above", "--swirl");
        t.value("peak_speed_m_per_s", &W::peakSpeed, "peak tangential wind (m/s)", {0.1, 200}, "--peak-speed");
        t.value("core_radius_scale", &W::coreRadiusScale, "radius of max wind / funnel radius", {0.01, 100},
                "--core-scale");
        t.value("updraft_m_per_s", &W::updraftSpeed, "peak axial updraft (m/s)", {0, 200}, "--updraft");
        t.value("inflow_radii", &W::inflowRadii, "width of the updraft and inflow / radius of max wind", {0.01, 100});
        t.value("inflow_depth_fraction", &W::inflowDepthFraction,
                "depth of the surface inflow layer / funnel height (the corner flow's)", {0.001, 0.5});
        return t;
    }();
    return t;
}

}  // namespace tornado
