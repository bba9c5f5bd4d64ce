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
    RTCScene scene = nullptr;
    std::vector<RTCScene> prototypes;
    std::vector<Vec3f> prototypeAlbedo;
    std::vector<int> instanceProto;
    std::vector<Xform> instanceXform;
    std::vector<int> instanceOfGeom;  // top-level geometry id -> debris instance index (-1 = none)
    unsigned groundId = RTC_INVALID_GEOMETRY_ID;
    bool committed = false, hasGeometry = false;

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
    rtcReleaseScene(impl_->scene);
}

void GeometryScene::setGround(float y, float h, float cx, float cz) {
    const std::vector<Vec3f> v{{cx - h, y, cz - h}, {cx + h, y, cz - h}, {cx + h, y, cz + h}, {cx - h, y, cz + h}};
    RTCGeometry g = impl_->makeMesh(v, {{0, 2, 1}, {0, 3, 2}});
    impl_->groundId = rtcAttachGeometry(impl_->scene, g);
    rtcReleaseGeometry(g);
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
    impl_->hasGeometry = true;
}

void GeometryScene::commit() {
    rtcCommitScene(impl_->scene);
    impl_->committed = true;
}

bool GeometryScene::empty() const { return !impl_->hasGeometry; }

bool GeometryScene::intersect(const Ray& ray, float tMin, float tMax, SurfaceHit& hit) const {
    if (!impl_->hasGeometry) return false;
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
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
    rtcIntersect1(impl_->scene, &ctx, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
    Vec3f n{rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z};
    if (rh.hit.instID[0] != RTC_INVALID_GEOMETRY_ID) {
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
    RTCRay r;
    r.org_x = ray.origin.x; r.org_y = ray.origin.y; r.org_z = ray.origin.z;
    r.dir_x = ray.dir.x; r.dir_y = ray.dir.y; r.dir_z = ray.dir.z;
    r.tnear = tMin;
    r.tfar = tMax;
    r.mask = ~0u;
    r.flags = 0;
    r.time = 0;
    rtcOccluded1(impl_->scene, &ctx, &r);
    return r.tfar < 0;
}

Vec3f GeometryScene::debrisAlbedo(int instance) const {
    return impl_->prototypeAlbedo[size_t(impl_->instanceProto[size_t(instance)])];
}

}  // namespace tornado::render
