// The only file that includes Embree: ground plane and instanced debris meshes.
#include <embree3/rtcore.h>

#include <cmath>
#include <limits>
#include <string>

#include "tornado/core/error.h"
#include "tornado/core/log.h"
#include "tornado/render/geometry.h"

namespace tornado::render {

namespace {

void reportEmbreeError(void*, RTCError code, const char* message) {
    logWarn("Embree error " + std::to_string(int(code)) + ": " + (message ? message : "(no message)"));
}

/// The process's one Embree device, shared by every scene (one per rendered frame) instead of a
/// device per scene set up and torn down every frame: made on first use (a function-local
/// static, so thread-safe; a failed creation throws and the next call tries again), errors
/// reported as warnings. Never released, on purpose: scenes retain it while they live, and a
/// static destructor would release it at exit in an unspecified order against Embree's and
/// TBB's own globals; the process's end frees it.
RTCDevice sharedDevice() {
    static const RTCDevice device = [] {
        RTCDevice d = rtcNewDevice(nullptr);
        if (!d)
            throw InternalError("Embree device creation failed (error " +
                                std::to_string(int(rtcGetDeviceError(nullptr))) + ")");
        rtcSetDeviceErrorFunction(d, reportEmbreeError, nullptr);
        return d;
    }();
    return device;
}

}  // namespace

struct GeometryScene::Impl {
    RTCDevice device = nullptr;  // sharedDevice(), not owned
    RTCScene scene = nullptr;        // the debris instances
    RTCScene groundScene = nullptr;  // the ground quad alone: a ray that cannot reach its plane skips it,
                                     // and the debris BVH is not widened by a 40 km box
    float groundY = 0;
    std::vector<RTCScene> prototypes;
    std::vector<Vec3f> prototypeAlbedo;
    std::vector<int> instanceProto;
    std::vector<Xform> instanceXform;
    std::vector<int> instanceOfGeom;  // top-level geometry id -> debris instance index (-1 = none)
    bool committed = false, hasGeometry = false, hasDebris = false;

    /// Whether `ray` can meet the ground's plane (starts on it or heads toward it).
    bool mayHitGround(const Ray& ray) const {
        if (!groundScene) return false;
        const float above = ray.origin.y - groundY;
        return above == 0.f || above * ray.dir.y < 0.f;
    }

    RTCGeometry makeMesh(const std::vector<Vec3f>& v, const std::vector<std::array<uint32_t, 3>>& tri) {
        RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
        auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                               3 * sizeof(float), v.size()));
        auto* ib = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                                  3 * sizeof(uint32_t), tri.size()));
        if (!vb || !ib) throw ResourceError("Embree could not allocate a mesh buffer");
        for (size_t i = 0; i < v.size(); ++i) {
            vb[3 * i] = v[i].x;
            vb[3 * i + 1] = v[i].y;
            vb[3 * i + 2] = v[i].z;
        }
        for (size_t i = 0; i < tri.size(); ++i)
            for (int k = 0; k < 3; ++k) ib[3 * i + k] = tri[i][k];
        rtcCommitGeometry(g);
        return g;
    }
};

GeometryScene::GeometryScene() : impl_(std::make_unique<Impl>()) {
    impl_->device = sharedDevice();
    impl_->scene = rtcNewScene(impl_->device);
    rtcSetSceneFlags(impl_->scene, RTC_SCENE_FLAG_ROBUST);
}

GeometryScene::~GeometryScene() {
    for (RTCScene s : impl_->prototypes) rtcReleaseScene(s);
    if (impl_->groundScene) rtcReleaseScene(impl_->groundScene);
    rtcReleaseScene(impl_->scene);
}

void GeometryScene::setGround(float y, float h, float cx, float cz) {
    TORNADO_CHECK(!impl_->groundScene);
    impl_->groundScene = rtcNewScene(impl_->device);
    rtcSetSceneFlags(impl_->groundScene, RTC_SCENE_FLAG_ROBUST);  // watertight along the quad's diagonal
    const std::vector<Vec3f> v{{cx - h, y, cz - h}, {cx + h, y, cz - h}, {cx + h, y, cz + h}, {cx - h, y, cz + h}};
    RTCGeometry g = impl_->makeMesh(v, {{0, 2, 1}, {0, 3, 2}});
    rtcAttachGeometry(impl_->groundScene, g);
    rtcReleaseGeometry(g);
    impl_->groundY = y;
    impl_->hasGeometry = true;
}

int GeometryScene::addPrototype(const TriangleMesh& mesh) {
    RTCScene s = rtcNewScene(impl_->device);
    RTCGeometry g = impl_->makeMesh(mesh.vertices, mesh.triangles);
    rtcAttachGeometry(s, g);
    rtcReleaseGeometry(g);
    rtcCommitScene(s);
    impl_->prototypes.push_back(s);
    impl_->prototypeAlbedo.push_back(mesh.albedo);
    return int(impl_->prototypes.size()) - 1;
}

void GeometryScene::addInstance(int prototype, const Xform& x) {
    TORNADO_CHECK(prototype >= 0 && prototype < int(impl_->prototypes.size()));
    RTCGeometry inst = rtcNewGeometry(impl_->device, RTC_GEOMETRY_TYPE_INSTANCE);
    rtcSetGeometryInstancedScene(inst, impl_->prototypes[size_t(prototype)]);
    float m[12];
    for (int c = 0; c < 3; ++c) {
        m[3 * c] = x.columns[size_t(c)].x;
        m[3 * c + 1] = x.columns[size_t(c)].y;
        m[3 * c + 2] = x.columns[size_t(c)].z;
    }
    m[9] = x.translation.x;
    m[10] = x.translation.y;
    m[11] = x.translation.z;
    rtcSetGeometryTransform(inst, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, m);
    rtcCommitGeometry(inst);
    const unsigned id = rtcAttachGeometry(impl_->scene, inst);
    rtcReleaseGeometry(inst);
    if (impl_->instanceOfGeom.size() <= id) impl_->instanceOfGeom.resize(id + 1, -1);
    impl_->instanceOfGeom[id] = int(impl_->instanceProto.size());
    impl_->instanceProto.push_back(prototype);
    impl_->instanceXform.push_back(x);
    impl_->hasGeometry = impl_->hasDebris = true;
}

void GeometryScene::commit() {
    rtcCommitScene(impl_->scene);
    if (impl_->groundScene) rtcCommitScene(impl_->groundScene);
    impl_->committed = true;
}

bool GeometryScene::empty() const { return !impl_->hasGeometry; }

namespace {

RTCRayHit rayHit(const Ray& ray, float tMin, float tMax) {
    RTCRayHit rh;
    rh.ray.org_x = ray.origin.x; rh.ray.org_y = ray.origin.y; rh.ray.org_z = ray.origin.z;
    rh.ray.dir_x = ray.dir.x; rh.ray.dir_y = ray.dir.y; rh.ray.dir_z = ray.dir.z;
    rh.ray.tnear = tMin;
    rh.ray.tfar = tMax;
    rh.ray.mask = ~0u;
    rh.ray.flags = 0;
    rh.ray.time = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    return rh;
}

}  // namespace

bool GeometryScene::intersect(const Ray& ray, float tMin, float tMax, SurfaceHit& hit) const {
    if (!impl_->hasGeometry) return false;
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    // The ground first (when the ray can reach its plane), then the debris up to the ground's hit.
    bool ground = false;
    RTCRayHit rh = rayHit(ray, tMin, tMax);
    if (impl_->mayHitGround(ray)) {
        rtcIntersect1(impl_->groundScene, &ctx, &rh);
        ground = rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
    }
    if (impl_->hasDebris) {
        RTCRayHit rd = rayHit(ray, tMin, rh.ray.tfar);
        rtcIntersect1(impl_->scene, &ctx, &rd);
        if (rd.hit.geomID != RTC_INVALID_GEOMETRY_ID) {
            rh = rd;
            ground = false;
        }
    }
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
    Vec3f n{rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z};
    if (!ground) {
        // Instance normals come back in object space; uniform scale lets the linear part map them.
        hit.instance = impl_->instanceOfGeom[rh.hit.instID[0]];
        const Xform& x = impl_->instanceXform[size_t(hit.instance)];
        n = x.columns[0] * n.x + x.columns[1] * n.y + x.columns[2] * n.z;
        hit.kind = SurfaceKind::Debris;
    } else {
        hit.kind = SurfaceKind::Ground;
        hit.instance = -1;
    }
    n = normalize(n);
    if (dot(n, ray.dir) > 0) n = -n;
    hit.normal = n;
    hit.t = rh.ray.tfar;
    hit.position = ray.at(hit.t);
    return true;
}

bool GeometryScene::occluded(const Ray& ray, float tMin, float tMax) const {
    if (!impl_->hasGeometry) return false;
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    const auto blocked = [&](RTCScene scene) {
        RTCRay r = rayHit(ray, tMin, tMax).ray;
        rtcOccluded1(scene, &ctx, &r);
        return r.tfar < 0;
    };
    return (impl_->hasDebris && blocked(impl_->scene)) || (impl_->mayHitGround(ray) && blocked(impl_->groundScene));
}

Vec3f GeometryScene::debrisAlbedo(int instance) const {
    return impl_->prototypeAlbedo[size_t(impl_->instanceProto[size_t(instance)])];
}

}  // namespace tornado::render
