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

float TransmittanceCache::opticalDepth(const Vec3f& p) const {
    if (tau_.empty()) return 0.f;
    const Vec3f d = p - origin_;
    float q[3] = {dot(d, u_) * invH_, dot(d, v_) * invH_, dot(d, w_) * invH_};
    if (q[0] < 0 || q[1] < 0 || q[0] > float(n_[0]) || q[1] > float(n_[1])) return 0.f;
    q[2] = std::fmin(std::fmax(q[2], 0.f), float(n_[2]));
    int i0[3];
    float f[3];
    for (int a = 0; a < 3; ++a) {
        i0[a] = std::min(int(q[a]), n_[a] - 1);
        f[a] = q[a] - float(i0[a]);
    }
    const int nw = n_[2] + 1, nu = n_[0] + 1;
    auto at = [&](int i, int j, int k) { return tau_[(size_t(j) * nu + i) * nw + k]; };
    float r = 0;
    for (int c = 0; c < 8; ++c) {
        const int di = c & 1, dj = (c >> 1) & 1, dk = (c >> 2) & 1;
        const float wgt = (di ? f[0] : 1 - f[0]) * (dj ? f[1] : 1 - f[1]) * (dk ? f[2] : 1 - f[2]);
        r += wgt * at(i0[0] + di, i0[1] + dj, i0[2] + dk);
    }
    return r;
}

}  // namespace tornado::render
