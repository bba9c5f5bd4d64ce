#include "tornado/render/shadow_cache.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cmath>

namespace tornado::render {

TransmittanceCache::TransmittanceCache(const DensityField& field, const Vec3f& toLight, float cellMeters,
                                       size_t maxCells) {
    if (field.empty()) return;
    const Basis basis(-normalize(toLight));
    u_ = basis.u;
    v_ = basis.v;
    w_ = basis.w;
    // Light-space extent of the field's bounds.
    const BBox3 b = field.bounds();
    float lo[3] = {1e30f, 1e30f, 1e30f}, hi[3] = {-1e30f, -1e30f, -1e30f};
    for (int c = 0; c < 8; ++c) {
        const Vec3f p(float(c & 1 ? b.max.x : b.min.x), float(c & 2 ? b.max.y : b.min.y),
                      float(c & 4 ? b.max.z : b.min.z));
        const float q[3] = {dot(p, u_), dot(p, v_), dot(p, w_)};
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::fmin(lo[a], q[a]);
            hi[a] = std::fmax(hi[a], q[a]);
        }
    }
    h_ = cellMeters;
    auto count = [&](float h) {
        double n = 1;
        for (int a = 0; a < 3; ++a) n *= std::ceil((hi[a] - lo[a]) / h) + 1;
        return n;
    };
    while (count(h_) > double(maxCells)) h_ *= 1.25f;
    invH_ = 1.f / h_;
    for (int a = 0; a < 3; ++a) n_[a] = std::max(1, int(std::ceil((hi[a] - lo[a]) / h_)));
    origin_ = u_ * lo[0] + v_ * lo[1] + w_ * lo[2];
    const int nu = n_[0] + 1, nv = n_[1] + 1, nw = n_[2] + 1;
    tau_.assign(size_t(nu) * nv * nw, 0.f);
    // One march per light-space column, two midpoint samples per cell.
    tbb::parallel_for(tbb::blocked_range<int>(0, nu * nv), [&](const tbb::blocked_range<int>& r) {
        DensityField::Sampler density(field);
        std::vector<Span> spans;
        for (int c = r.begin(); c < r.end(); ++c) {
            const int i = c % nu, j = c / nu;
            const Ray ray{origin_ + u_ * (float(i) * h_) + v_ * (float(j) * h_), w_};
            field.spans(ray, 0.f, float(nw) * h_, spans);
            float* col = &tau_[size_t(c) * nw];
            float tau = 0;
            size_t s = 0;
            for (int k = 0; k < n_[2]; ++k) {
                for (int half = 0; half < 2; ++half) {
                    const float t = (float(k) + 0.25f + 0.5f * float(half)) * h_;
                    while (s < spans.size() && spans[s].t1 < t) ++s;
                    if (s < spans.size() && spans[s].t0 <= t) tau += 0.5f * h_ * density(ray.at(t));
                }
                col[k + 1] = tau;
            }
        }
    });
}

namespace {

/// Trilinear lookup at light-space cell coordinate q (in cells); 0 outside the light footprint.
inline float lookup(const float* tau, const int n[3], const float q[3]) {
    const float fn0 = float(n[0]), fn1 = float(n[1]), fn2 = float(n[2]);
    if (!(q[0] >= 0 && q[1] >= 0 && q[0] <= fn0 && q[1] <= fn1)) return 0.f;
    const float qw = q[2] < 0 ? 0.f : (q[2] > fn2 ? fn2 : q[2]);
    int i = int(q[0]), j = int(q[1]), k = int(qw);
    i = i < n[0] - 1 ? i : n[0] - 1;
    j = j < n[1] - 1 ? j : n[1] - 1;
    k = k < n[2] - 1 ? k : n[2] - 1;
    const float fu = q[0] - float(i), fv = q[1] - float(j), fw = qw - float(k);
    const size_t nw = size_t(n[2]) + 1, nu = size_t(n[0]) + 1;
    const float* c00 = tau + (size_t(j) * nu + size_t(i)) * nw + size_t(k);  // (i, j)
    const float* c10 = c00 + nw;                                                // (i + 1, j)
    const float* c01 = c00 + nu * nw;                                           // (i, j + 1)
    const float* c11 = c01 + nw;                                                // (i + 1, j + 1)
    const float a = c00[0] + (c00[1] - c00[0]) * fw, b = c10[0] + (c10[1] - c10[0]) * fw;
    const float c = c01[0] + (c01[1] - c01[0]) * fw, d = c11[0] + (c11[1] - c11[0]) * fw;
    const float ab = a + (b - a) * fu, cd = c + (d - c) * fu;
    return ab + (cd - ab) * fv;
}

}  // namespace

float TransmittanceCache::opticalDepth(const Vec3f& p) const {
    if (tau_.empty()) return 0.f;
    const Vec3f d = p - origin_;
    const float q[3] = {dot(d, u_) * invH_, dot(d, v_) * invH_, dot(d, w_) * invH_};
    return lookup(tau_.data(), n_, q);
}

void TransmittanceCache::opticalDepthRow(const Vec3f& p0, const Vec3f& dp, int n, float* out, size_t stride) const {
    if (tau_.empty()) {
        for (int i = 0; i < n; ++i) out[size_t(i) * stride] = 0.f;
        return;
    }
    const Vec3f d = p0 - origin_;
    const float q0[3] = {dot(d, u_) * invH_, dot(d, v_) * invH_, dot(d, w_) * invH_};
    const float dq[3] = {dot(dp, u_) * invH_, dot(dp, v_) * invH_, dot(dp, w_) * invH_};
    for (int i = 0; i < n; ++i) {
        const float q[3] = {q0[0] + dq[0] * float(i), q0[1] + dq[1] * float(i), q0[2] + dq[2] * float(i)};
        out[size_t(i) * stride] = lookup(tau_.data(), n_, q);
    }
}

}  // namespace tornado::render
