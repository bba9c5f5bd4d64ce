#pragma once
/// \file geometry.h
/// The renderer's surfaces (ground plane and debris instances) behind one interface; Embree 3
/// is included only by src/render/embree_scene.cpp.

#include <array>
#include <memory>
#include <vector>

#include "tornado/render/mesh.h"

namespace tornado::render {

/// What a ray hit.
enum class SurfaceKind { None, Ground, Debris };

/// A surface hit: distance, world-space unit normal facing the ray, and what was hit.
struct SurfaceHit {
    float t = 0;            ///< metres along the ray
    Vec3f position, normal;
    SurfaceKind kind = SurfaceKind::None;
    int instance = -1;      ///< debris instance index (Debris only)
};

/// Rotation times uniform scale, then translation: p' = linear * p + translation.
struct Xform {
    std::array<Vec3f, 3> columns{Vec3f{1, 0, 0}, Vec3f{0, 1, 0}, Vec3f{0, 0, 1}};
    Vec3f translation;
    Vec3f apply(const Vec3f& p) const { return columns[0] * p.x + columns[1] * p.y + columns[2] * p.z + translation; }
};

/// Ground and debris, built once per frame then queried from many threads.
class GeometryScene {
public:
    GeometryScene();
    ~GeometryScene();
    GeometryScene(const GeometryScene&) = delete;
    GeometryScene& operator=(const GeometryScene&) = delete;

    /// A square ground plane at height `y` (m), `halfSize` metres around (cx, cz).
    void setGround(float y, float halfSize, float cx, float cz);
    /// Registers a mesh to instance; returns its prototype id.
    int addPrototype(const TriangleMesh& mesh);
    /// Places prototype `prototype`; the instance index is the order of calls from 0.
    void addInstance(int prototype, const Xform& xform);
    /// Builds the acceleration structures; call once after adding everything.
    void commit();

    bool empty() const;
    /// Nearest hit with t in (tMin, tMax); false when nothing is hit.
    bool intersect(const Ray& ray, float tMin, float tMax, SurfaceHit& hit) const;
    /// True when anything blocks the ray within (tMin, tMax).
    bool occluded(const Ray& ray, float tMin, float tMax) const;
    /// Albedo of debris instance i.
    Vec3f debrisAlbedo(int instance) const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace tornado::render
