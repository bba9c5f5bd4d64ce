#include "brick_dda.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace tornado::render {

void brickSpans(const BrickGrid& g, const Vec3f& idxOrigin, const Vec3f& idxDir, float tMin,
                float tMax, std::vector<Span>& out) {
    if (g.maxDensity.empty() || !(tMax > tMin)) return;
    // Brick space: brick b covers continuous index [o + b*B - 0.5, o + (b+1)*B - 0.5).
    const float B = float(g.brickVoxels);
    Vec3f o, d;
    for (int a = 0; a < 3; ++a) {
        o[a] = (idxOrigin[a] - (float(g.originIndex[a]) - 0.5f)) / B;
        d[a] = idxDir[a] / B;
    }
    // Clip [tMin, tMax] to the grid box [0, dims].
    float t0 = tMin, t1 = tMax;
    const float lo[3] = {0.f, 0.f, 0.f}, hi[3] = {float(g.dims[0]), float(g.dims[1]), float(g.dims[2])};
    if (!clipToSlabs(o, d, lo, hi, t0, t1) || !(t1 > t0)) return;
    int cell[3], step[3];
    float tNext[3], tDelta[3];
    const float inf = std::numeric_limits<float>::infinity();
    for (int a = 0; a < 3; ++a) {
        const float p = o[a] + d[a] * t0;
        cell[a] = std::min(std::max(int(std::floor(p)), 0), g.dims[a] - 1);
        if (d[a] > 0) {
            step[a] = 1;
            tNext[a] = t0 + (float(cell[a] + 1) - p) / d[a];
            tDelta[a] = 1.f / d[a];
        } else if (d[a] < 0) {
            step[a] = -1;
            tNext[a] = t0 + (float(cell[a]) - p) / d[a];
            tDelta[a] = -1.f / d[a];
        } else {
            step[a] = 0;
            tNext[a] = inf;
            tDelta[a] = inf;
        }
    }
    float t = t0;
    while (t < t1) {
        const int axis = (tNext[0] < tNext[1]) ? (tNext[0] < tNext[2] ? 0 : 2) : (tNext[1] < tNext[2] ? 1 : 2);
        const float tExit = std::fmin(tNext[axis], t1);
        const float m = g.at(cell[0], cell[1], cell[2]);
        if (m > 0 && tExit > t) {
            if (!out.empty() && out.back().t1 == t && out.back().majorant == m)
                out.back().t1 = tExit;  // same bound: extend instead of starting a new span
            else
                out.push_back({t, tExit, m});
        }
        t = tExit;
        cell[axis] += step[axis];
        if (cell[axis] < 0 || cell[axis] >= g.dims[axis]) break;
        tNext[axis] += tDelta[axis];
    }
}

}  // namespace tornado::render
