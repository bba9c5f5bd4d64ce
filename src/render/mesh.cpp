#include "tornado/render/mesh.h"

#include <cmath>
#include <fstream>
#include <sstream>

#include "tornado/core/error.h"

namespace tornado::render {
namespace {

TriangleMesh box(const std::string& name, Vec3f size, Vec3f albedo) {
    TriangleMesh m;
    m.name = name;
    m.albedo = albedo;
    for (int i = 0; i < 8; ++i)
        m.vertices.push_back({(i & 1 ? 0.5f : -0.5f) * size.x, (i & 2 ? 0.5f : -0.5f) * size.y,
                              (i & 4 ? 0.5f : -0.5f) * size.z});
    const uint32_t quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
    for (const auto& q : quads) {
        m.triangles.push_back({q[0], q[1], q[2]});
        m.triangles.push_back({q[0], q[2], q[3]});
    }
    return m;
}

// An irregular lump: an icosahedron-like ring with deterministic per-vertex offsets.
TriangleMesh chunk() {
    TriangleMesh m;
    m.name = "chunk";
    m.albedo = {0.35f, 0.3f, 0.27f};
    const int ring = 6;
    m.vertices.push_back({0, 0.5f, 0});
    for (int r = 0; r < 2; ++r)
        for (int i = 0; i < ring; ++i) {
            const float a = 2.f * kPi * (float(i) + 0.5f * float(r)) / float(ring);
            const float rad = 0.45f + 0.12f * float((i * 7 + r * 3) % 5) / 4.f;
            m.vertices.push_back({rad * std::cos(a), r == 0 ? 0.18f : -0.18f, rad * std::sin(a) * 0.8f});
        }
    m.vertices.push_back({0.05f, -0.45f, 0});
    const uint32_t top = 0, bottom = uint32_t(m.vertices.size() - 1);
    for (uint32_t i = 0; i < ring; ++i) {
        const uint32_t a = 1 + i, b = 1 + (i + 1) % ring, c = 1 + ring + i, d = 1 + ring + (i + 1) % ring;
        m.triangles.push_back({top, b, a});
        m.triangles.push_back({a, b, c});
        m.triangles.push_back({b, d, c});
        m.triangles.push_back({c, d, bottom});
    }
    normalizeMesh(m);
    return m;
}

}  // namespace

void normalizeMesh(TriangleMesh& m) {
    if (m.vertices.empty()) return;
    Vec3f lo = m.vertices[0], hi = m.vertices[0];
    for (const Vec3f& v : m.vertices)
        for (int a = 0; a < 3; ++a) {
            lo[a] = std::fmin(lo[a], v[a]);
            hi[a] = std::fmax(hi[a], v[a]);
        }
    const Vec3f c = (lo + hi) * 0.5f;
    const float s = maxComponent(hi - lo);
    for (Vec3f& v : m.vertices) v = (v - c) * (s > 0 ? 1.f / s : 1.f);
}

std::vector<TriangleMesh> builtinDebrisMeshes() {
    std::vector<TriangleMesh> out;
    out.push_back(box("board", {1.f, 0.09f, 0.035f}, {0.55f, 0.42f, 0.28f}));
    out.push_back(box("shingle", {1.f, 0.012f, 0.35f}, {0.16f, 0.15f, 0.15f}));
    out.push_back(chunk());
    return out;
}

TriangleMesh loadObjMesh(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw InputError("cannot open OBJ mesh '" + path + "'");
    TriangleMesh m;
    m.name = path;
    m.albedo = {0.4f, 0.38f, 0.35f};
    std::string line;
    int lineNo = 0;
    while (std::getline(in, line)) {
        ++lineNo;
        std::istringstream is(line);
        std::string tag;
        is >> tag;
        if (tag == "v") {
            Vec3f v;
            if (!(is >> v.x >> v.y >> v.z)) throw InputError(path + ":" + std::to_string(lineNo) + ": bad vertex");
            m.vertices.push_back(v);
        } else if (tag == "f") {
            std::vector<uint32_t> idx;
            std::string tok;
            while (is >> tok) {
                const long i = std::strtol(tok.c_str(), nullptr, 10);  // "7/2/3" -> 7
                const long n = long(m.vertices.size());
                const long k = i < 0 ? n + i : i - 1;
                if (i == 0 || k < 0 || k >= n)
                    throw InputError(path + ":" + std::to_string(lineNo) + ": face index " + tok +
                                     " outside 1.." + std::to_string(n));
                idx.push_back(uint32_t(k));
            }
            for (size_t j = 2; j < idx.size(); ++j) m.triangles.push_back({idx[0], idx[j - 1], idx[j]});
        }
    }
    if (m.triangles.empty()) throw InputError("OBJ mesh '" + path + "' has no faces");
    normalizeMesh(m);
    return m;
}

}  // namespace tornado::render
