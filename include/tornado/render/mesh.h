#pragma once
/// \file mesh.h
/// Small triangle meshes for debris: built-in boards, shingles and chunks, and OBJ loading.
/// Meshes are centred on the origin and scaled so their longest side is 1 (metre).

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "tornado/render/render_math.h"

namespace tornado::render {

/// An indexed triangle mesh with a diffuse albedo.
struct TriangleMesh {
    std::string name;
    std::vector<Vec3f> vertices;                 ///< metres
    std::vector<std::array<uint32_t, 3>> triangles;
    Vec3f albedo{0.4f, 0.3f, 0.2f};
};

/// Built-in debris: "board" (2x4 plank), "shingle" (thin roof tile), "chunk" (irregular lump).
std::vector<TriangleMesh> builtinDebrisMeshes();
/// Reads vertices and faces (polygons are fan-triangulated) of a Wavefront OBJ; centres and
/// normalises it. Throws InputError naming the file and line for missing files or bad indices.
TriangleMesh loadObjMesh(const std::string& path);
/// Centres on the bounding-box centre and scales the longest side to 1.
void normalizeMesh(TriangleMesh& mesh);

}  // namespace tornado::render
