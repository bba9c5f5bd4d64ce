// The lit-block cache (lit_blocks.h): blocks are lit on first use by a camera ray, each by one
// thread; a block's values depend only on the block.
#include "lit_blocks.h"

#include <algorithm>
#include <cmath>
#include <thread>

namespace tornado::render {

void LitBlocks::init(const VoxelBlocks& blocks, const Lighting& lighting) {
    light_ = lighting;
    LitBlocks& lit_ = *this;
    const VoxelBlocks* vb = &blocks;
    lit_.blocks = vb;
    lit_.sky = maxComponent(light_.skyAvg) > 0;
    lit_.colour = light_.colour != nullptr;
    lit_.radiance = lit_.colour && light_.radiance;
    lit_.records = 1 + int(lit_.sky) + int(lit_.colour);
    lit_.values.resize(vb->values.size() * size_t(lit_.records));  // no write pass: pages fault in as slots are lit
    lit_.cells.resize(vb->slots() * 8);
    const size_t slots = vb->slots();
    // The slot's block origin: invert the table once (slot -> block index).
    lit_.blockOfSlot.assign(slots, 0);
    for (size_t i = 0; i < vb->slot.size(); ++i)
        if (vb->slot[i] >= 0) lit_.blockOfSlot[size_t(vb->slot[i])] = uint32_t(i);
    lit_.state.reset(new std::atomic<uint8_t>[slots]);
    for (size_t i = 0; i < slots; ++i) lit_.state[i].store(0, std::memory_order_relaxed);
}

void LitBlocks::ensureLit(size_t sl) const {
    std::atomic<uint8_t>& st = state[sl];
    if (st.load(std::memory_order_acquire) == 2) return;
    uint8_t expected = 0;
    if (st.compare_exchange_strong(expected, 1, std::memory_order_acquire)) {
        lightSlot(sl);
        st.store(2, std::memory_order_release);
        return;
    }
    while (st.load(std::memory_order_acquire) != 2) std::this_thread::yield();  // a short wait: one block's lighting
}

void LitBlocks::lightSlot(size_t sl) const {
    const LitBlocks& lit_ = *this;
    const TransmittanceCache& sunCache_ = *light_.sun;
    const TransmittanceCache& upCache_ = *light_.up;
    const VolumeGrid& field_ = *light_.field;
    const VoxelBlocks* vb = lit_.blocks;
    constexpr int P = VoxelBlocks::kPitch, N = VoxelBlocks::kVoxels;
    const bool sky = lit_.sky, skyShadow = !upCache_.empty();
    const int R = lit_.records;
    const uint32_t bi = lit_.blockOfSlot[sl];
    const int bx = int(bi % uint32_t(vb->dims[0])), by = int(bi / uint32_t(vb->dims[0]) % uint32_t(vb->dims[1])),
              bz = int(bi / (uint32_t(vb->dims[0]) * uint32_t(vb->dims[1])));
    const Vec3f first(float(vb->origin[0] + 8 * bx), float(vb->origin[1] + 8 * by), float(vb->origin[2] + 8 * bz));
    const float* d = vb->values.data() + sl * N;
    Lit* out = lit_.values.data() + sl * N * size_t(lit_.records);
    float sun[P], up[P] = {}, other[P];
    Vec3f tint[P];
    const bool others = !light_.otherSun.empty() || !light_.otherUp.empty();
    float skyOpen[P];  // the sky's light the other volumes let through, per voxel of the row
    const Vec3f dx = field_.worldOf(first + Vec3f(1, 0, 0)) - field_.worldOf(first);
    // The colour is coarse (the cache bakes Cd at 2 density voxels or coarser): sampled on a
    // lattice every 2 voxels over the block (5^3 points, not 9^3) and interpolated trilinearly.
    static_assert(P == 9, "the tint lattice assumes 9-voxel block pitch");
    constexpr int TL = 5;
    Vec3f lattice[TL][TL][TL];
    if (lit_.colour)
        for (int z = 0; z < TL; ++z)
            for (int y = 0; y < TL; ++y)
                light_.colour->sampleRow(field_.worldOf(first + Vec3f(0.f, float(2 * y), float(2 * z))), dx * 2.f, TL,
                                         lattice[z][y]);
    const Lit sigT{light_.sigmaT.x, light_.sigmaT.y, light_.sigmaT.z, 0.f};
    const Lit sunSigma = sigT * splat(-light_.deepestOctaveWeight), upSigma = sigT * splat(-0.5f);
    const Lit skyAvg{light_.skyAvg.x, light_.skyAvg.y, light_.skyAvg.z, 0.f};
    for (int z = 0; z < P; ++z)
        for (int y = 0; y < P; ++y) {
            const Vec3f w0 = field_.worldOf(first + Vec3f(0.f, float(y), float(z)));
            sunCache_.opticalDepthRow(w0, dx, P, sun, 1);
            if (skyShadow) upCache_.opticalDepthRow(w0, dx, P, up, 1);
            if (others) {
                for (const Lighting::Other& c : light_.otherSun) {
                    c.cache->opticalDepthRow(w0, dx, P, other, 1);
                    for (int x = 0; x < P; ++x) sun[x] += c.relativeSigma * other[x];
                }
                for (int x = 0; x < P; ++x) skyOpen[x] = 0.f;
                for (const Lighting::Other& c : light_.otherUp) {
                    c.cache->opticalDepthRow(w0, dx, P, other, 1);
                    for (int x = 0; x < P; ++x) skyOpen[x] += c.relativeSigma * other[x];
                }
                // Grey: the mean extinction of the three channels.
                const float sig = (light_.sigmaT.x + light_.sigmaT.y + light_.sigmaT.z) * (1.f / 3.f);
                for (int x = 0; x < P; ++x)
                    skyOpen[x] = light_.openSky + (1.f - light_.openSky) * std::exp(-sig * skyOpen[x]);
            }
            const int row = (z * P + y) * P;
            if (lit_.colour) {
                const int z0 = std::min(z / 2, TL - 2), y0 = std::min(y / 2, TL - 2);
                const float fz = 0.5f * float(z - 2 * z0), fy = 0.5f * float(y - 2 * y0);
                for (int x = 0; x < P; ++x) {
                    const int x0 = std::min(x / 2, TL - 2);
                    const float fx = 0.5f * float(x - 2 * x0);
                    const auto lerp = [](const Vec3f& a, const Vec3f& b, float t) { return a + (b - a) * t; };
                    const auto row = [&](int zz, int yy) {
                        return lerp(lattice[zz][yy][x0], lattice[zz][yy][x0 + 1], fx);
                    };
                    tint[x] = lerp(lerp(row(z0, y0), row(z0, y0 + 1), fy), lerp(row(z0 + 1, y0), row(z0 + 1, y0 + 1), fy), fz);
                }
            }
            for (int x = 0; x < P; ++x) {
                const Lit e = exp4(sunSigma * splat(sun[x]));
                Lit* o = out + size_t(R) * size_t(row + x);
                o[0] = Lit{d[row + x], e[0], e[1], e[2]};
                if (sky) {
                    o[1] = skyAvg * exp4(upSigma * splat(up[x]));
                    if (light_.ownOpenSky > 0)
                        o[1] = o[1] * splat(1.f - light_.ownOpenSky) + skyAvg * splat(light_.ownOpenSky);
                    if (others) o[1] *= splat(skyOpen[x]);
                }
                if (lit_.colour) {
                    const Vec3f t = tint[x] * light_.colourScale;
                    o[R - 1] = Lit{std::clamp(t.x, 0.f, kMaxTint), std::clamp(t.y, 0.f, kMaxTint),
                                   std::clamp(t.z, 0.f, kMaxTint), 0.f};
                }
            }
        }
    // Cell occupancy, separably on bit rows: voxel x of row (y, z) is bit x; a cell needs a
    // non-zero voxel in the pair x, x + 1, then in rows y, y + 1, then in slices z, z + 1.
    uint32_t cx[P][P];
    for (int z = 0; z < P; ++z)
        for (int y = 0; y < P; ++y) {
            const float* v = d + (z * P + y) * P;
            uint32_t bits = 0;
            for (int x = 0; x < P; ++x) bits |= uint32_t(v[x] != 0.f) << x;
            cx[z][y] = (bits | (bits >> 1)) & 0xffu;
        }
    uint64_t* words = lit_.cells.data() + sl * 8;
    for (int z = 0; z < 8; ++z) {
        uint64_t w = 0;
        for (int y = 0; y < 8; ++y) w |= uint64_t(cx[z][y] | cx[z][y + 1] | cx[z + 1][y] | cx[z + 1][y + 1]) << (8 * y);
        words[z] = w;
    }
}

}  // namespace tornado::render
