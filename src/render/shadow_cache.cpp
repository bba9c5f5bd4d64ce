#include "tornado/render/shadow_cache.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#ifdef __SSE2__
#include <emmintrin.h>
#endif

namespace tornado::render {

TransmittanceCache::TransmittanceCache(const VolumeGrid& field, const Vec3f& toLight, float cellMeters,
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
    tau_.resize(size_t(nu) * nv * nw);  // zeros (column starts stay 0), no write pass
    // One march per light-space column, two midpoint samples per cell.
    tbb::parallel_for(tbb::blocked_range<int>(0, nu * nv), [&](const tbb::blocked_range<int>& r) {
        VolumeGrid::Sampler density(field);
        std::vector<Span> spans;
        for (int c = r.begin(); c < r.end(); ++c) {
            const int i = c % nu, j = c / nu;
            const Ray ray{origin_ + u_ * (float(i) * h_) + v_ * (float(j) * h_), w_};
            field.spans(ray, 0.f, float(nw) * h_, spans);
            float* col = &tau_[size_t(c) * nw];
            float tau = 0;
            size_t s = 0;
            for (int k = 0; k < n_[2]; ++k) {
                // Between spans: jump to two cells before the next span starts (every sample
                // skipped lies before it), carrying tau; past the last span, fill the column.
                while (s < spans.size() && spans[s].t1 < (float(k) + 0.25f) * h_) ++s;
                const int jump = s < spans.size() ? std::min(n_[2], int(spans[s].t0 * invH_) - 2) : n_[2];
                if (jump > k) {
                    std::fill(col + k + 1, col + jump + 1, tau);
                    k = jump - 1;
                    continue;
                }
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
    int i = 0;
#ifdef __SSE2__
    // Four lookups at a time, the same operations as lookup() lane by lane (so the same values):
    // node offsets are computed in float, exact below 2^24 nodes (maxCells keeps caches far below).
    if (tau_.size() < (size_t(1) << 24)) {
        const float* tau = tau_.data();
        const __m128 zero = _mm_setzero_ps(), fn0 = _mm_set1_ps(float(n_[0])), fn1 = _mm_set1_ps(float(n_[1])),
                     fn2 = _mm_set1_ps(float(n_[2]));
        const __m128 last0 = _mm_set1_ps(float(n_[0] - 1)), last1 = _mm_set1_ps(float(n_[1] - 1)),
                     last2 = _mm_set1_ps(float(n_[2] - 1));
        const __m128 nw = _mm_set1_ps(float(n_[2] + 1)), nu = _mm_set1_ps(float(n_[0] + 1));
        const size_t strideU = size_t(n_[2]) + 1, strideV = (size_t(n_[0]) + 1) * strideU;
        for (; i + 4 <= n; i += 4) {
            const __m128 fi = _mm_setr_ps(float(i), float(i + 1), float(i + 2), float(i + 3));
            const __m128 qu = _mm_add_ps(_mm_set1_ps(q0[0]), _mm_mul_ps(_mm_set1_ps(dq[0]), fi));
            const __m128 qv = _mm_add_ps(_mm_set1_ps(q0[1]), _mm_mul_ps(_mm_set1_ps(dq[1]), fi));
            const __m128 qr = _mm_add_ps(_mm_set1_ps(q0[2]), _mm_mul_ps(_mm_set1_ps(dq[2]), fi));
            const __m128 inside = _mm_and_ps(_mm_and_ps(_mm_cmpge_ps(qu, zero), _mm_cmpge_ps(qv, zero)),
                                             _mm_and_ps(_mm_cmple_ps(qu, fn0), _mm_cmple_ps(qv, fn1)));
            if (_mm_movemask_ps(inside) == 0) {
                for (int l = 0; l < 4; ++l) out[size_t(i + l) * stride] = 0.f;
                continue;
            }
            // Lanes outside the footprint are clamped in (any valid node) and zeroed at the end.
            const __m128 cu = _mm_min_ps(_mm_max_ps(qu, zero), fn0), cv = _mm_min_ps(_mm_max_ps(qv, zero), fn1);
            const __m128 cw = _mm_min_ps(_mm_max_ps(qr, zero), fn2);
            const __m128 iu = _mm_min_ps(_mm_cvtepi32_ps(_mm_cvttps_epi32(cu)), last0);
            const __m128 iv = _mm_min_ps(_mm_cvtepi32_ps(_mm_cvttps_epi32(cv)), last1);
            const __m128 iw = _mm_min_ps(_mm_cvtepi32_ps(_mm_cvttps_epi32(cw)), last2);
            const __m128 fu = _mm_sub_ps(cu, iu), fv = _mm_sub_ps(cv, iv), fw = _mm_sub_ps(cw, iw);
            alignas(16) int32_t base[4];
            _mm_store_si128(reinterpret_cast<__m128i*>(base),
                            _mm_cvttps_epi32(_mm_add_ps(_mm_mul_ps(_mm_add_ps(_mm_mul_ps(iv, nu), iu), nw), iw)));
            alignas(16) float c[8][4];  // corner (u, v, w) bits -> value per lane
            for (int l = 0; l < 4; ++l) {
                const float* c00 = tau + size_t(base[l]);
                const float* c10 = c00 + strideU;
                const float* c01 = c00 + strideV;
                const float* c11 = c01 + strideU;
                c[0][l] = c00[0]; c[1][l] = c00[1]; c[2][l] = c10[0]; c[3][l] = c10[1];
                c[4][l] = c01[0]; c[5][l] = c01[1]; c[6][l] = c11[0]; c[7][l] = c11[1];
            }
            auto lerp = [](__m128 a, __m128 b, __m128 f) { return _mm_add_ps(a, _mm_mul_ps(_mm_sub_ps(b, a), f)); };
            auto ld = [&](int k) { return _mm_load_ps(c[k]); };
            const __m128 a = lerp(ld(0), ld(1), fw), b = lerp(ld(2), ld(3), fw);
            const __m128 cc = lerp(ld(4), ld(5), fw), dd = lerp(ld(6), ld(7), fw);
            const __m128 ab = lerp(a, b, fu), cd = lerp(cc, dd, fu);
            alignas(16) float r[4];
            _mm_store_ps(r, _mm_and_ps(lerp(ab, cd, fv), inside));
            for (int l = 0; l < 4; ++l) out[size_t(i + l) * stride] = r[l];
        }
    }
#endif
    for (; i < n; ++i) {
        const float q[3] = {q0[0] + dq[0] * float(i), q0[1] + dq[1] * float(i), q0[2] + dq[2] * float(i)};
        out[size_t(i) * stride] = lookup(tau_.data(), n_, q);
    }
}

}  // namespace tornado::render
