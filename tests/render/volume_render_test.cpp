// Analytic renders: slab transmittance, empty grid, ground shadow, thread determinism.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstring>

#include "render_test_util.h"
#include "tornado/core/color.h"
#include "tornado/core/image_io.h"
#include "tornado/render/geometry.h"
#include "tornado/render/render_sequence.h"
#include "tornado/render/shadow_cache.h"

#include <OpenImageIO/imageio.h>

using namespace rtest;

namespace {

/// A w x h frame of `samples` spp looking straight at a sphere centred at (0, 15, 0) from 40 m.
RenderOptions sphereFront(int w, int h, int samples) {
    RenderOptions o;
    o.width = w;
    o.height = h;
    o.samples = samples;
    o.camera.autoFrame = false;
    o.camera.position = {0, 15, 40};
    o.camera.lookAt = {0, 15, 0};
    o.camera.fovDegrees = 30;
    return o;
}

/// A `Cd` grid (0.5 m voxels) holding `colour` over index box [lo, hi].
openvdb::Vec3SGrid::Ptr cdGrid(openvdb::Coord lo, openvdb::Coord hi, openvdb::Vec3s colour) {
    auto cd = openvdb::Vec3SGrid::create(openvdb::Vec3s(0.f));
    cd->setTransform(openvdb::math::Transform::createLinearTransform(0.5));
    cd->setName("Cd");
    cd->tree().denseFill(openvdb::CoordBBox(lo, hi), colour, true);
    return cd;
}

RenderOptions slabOptions() {
    RenderOptions o;
    o.medium.sigmaS = Vec3f{0.3f, 0.2f, 0.1f};
    o.medium.sigmaA = Vec3f{0.2f, 0.2f, 0.2f};
    o.medium.stepVoxels = 0.5f;
    return o;
}

// A slab of density 1 spanning x in [-5, 4.9] m (voxel 0.1 m): interior ray from x=-3 to x=3.
VolumeGrid slabField(const std::string& dir) {
    const std::string path = dir + "/slab.vdb";
    writeGrids(path, {fogBox({-50, -20, -20}, {49, 19, 19}, 1.f, 0.1f)});
    return loadVdbFrame(path, "", "").density;
}

TEST(VolumeRender, SlabTransmittanceMatchesBeerLambert) {
    const VolumeGrid field = slabField(tempDir("slab"));
    ASSERT_FALSE(field.empty());
    const RenderOptions o = slabOptions();
    const Ray ray{{-3.f, 0.05f, 0.02f}, {1, 0, 0}};
    const float d = 6.f;
    const Vec3f sigmaT = o.medium.sigmaS + o.medium.sigmaA;
    const Vec3f march = volumeTransmittance(field, o, ray, 0.f, d, false);
    const Vec3f ratio = volumeTransmittance(field, o, ray, 0.f, d, true, 200000);
    for (int c = 0; c < 3; ++c) {
        const float expected = std::exp(-sigmaT[c] * d);
        EXPECT_NEAR(march[c], expected, 1e-3f) << "march, channel " << c;
        EXPECT_NEAR(ratio[c], expected, 1e-3f) << "ratio tracking, channel " << c;
    }
}

TEST(VolumeRender, SlabAlphaThroughOrthoCamera) {
    // Through the whole slab along z: density 1 over 40 voxels plus a one-voxel linear ramp
    // (half a voxel each side of the outermost voxel centres) -> 4.0 m optical length.
    const VolumeGrid field = slabField(tempDir("slab_ortho"));
    RenderOptions o = slabOptions();
    o.width = 16;
    o.height = 16;
    o.samples = 4;
    o.sky.visible = false;
    o.sky.ambient = 0;
    o.camera.projection = Projection::Orthographic;
    o.camera.autoFrame = false;
    o.camera.position = {0, 0, 20};
    o.camera.lookAt = {0, 0, 0};
    o.camera.orthoWidthMeters = 2;
    const Camera cam(o.camera, o.width, o.height, field.bounds());
    FrameScene scene;
    scene.density = field;
    const Framebuffer fb = renderFrame(scene, cam, o);
    const Vec3f sigmaT = o.medium.sigmaS + o.medium.sigmaA;
    const float expected = 1.f - average(expNeg(sigmaT * 4.0f));
    for (int i = 0; i < o.width * o.height; ++i) ASSERT_NEAR(fb.volume[size_t(i) * 4 + 3], expected, 1e-3f);
    o.medium.mode = VolumeMode::Reference;
    o.samples = 256;
    const Framebuffer ref = renderFrame(scene, cam, o);
    double mean = 0;
    for (int i = 0; i < o.width * o.height; ++i) mean += ref.volume[size_t(i) * 4 + 3];
    EXPECT_NEAR(mean / (o.width * o.height), expected, 2e-3);
}

TEST(VolumeRender, EmptyGridRendersOnlySkyAndGround) {
    const std::string dir = tempDir("empty");
    auto g = openvdb::FloatGrid::create(0.f);
    g->setName("density");
    g->setGridClass(openvdb::GRID_FOG_VOLUME);
    writeGrids(dir + "/empty.vdb", {g});
    const VdbFrame vdb = loadVdbFrame(dir + "/empty.vdb", "", "");
    EXPECT_TRUE(vdb.density.empty());
    RenderOptions o;
    o.width = 48;
    o.height = 32;
    o.samples = 2;
    o.camera.autoFrame = false;
    o.camera.position = {0, 20, 60};
    o.camera.lookAt = {0, 10, 0};
    GeometryScene geo;
    geo.setGround(0, 1000, 0, 0);
    geo.commit();
    FrameScene scene;
    scene.density = vdb.density;
    scene.geometry = &geo;
    const Camera cam(o.camera, o.width, o.height, vdb.density.bounds());
    const Framebuffer fb = renderFrame(scene, cam, o);
    int groundPx = 0, skyPx = 0;
    for (int i = 0; i < o.width * o.height; ++i) {
        for (int c = 0; c < 4; ++c) ASSERT_EQ(fb.volume[size_t(i) * 4 + c], 0.f);
        const float* b = &fb.beauty[size_t(i) * 4];
        const float* gr = &fb.ground[size_t(i) * 3];
        for (int c = 0; c < 3; ++c) ASSERT_EQ(fb.debris[size_t(i) * 3 + c], 0.f);
        if (luma(gr) > 0) ++groundPx;
        else ++skyPx;
        // Alpha is the fraction of samples that hit the ground; pure-ground pixels show only
        // the ground, pure-sky pixels are transparent and carry no ground.
        ASSERT_TRUE(b[3] == 0.f || b[3] == 0.5f || b[3] == 1.f) << b[3];
        if (b[3] == 1.f) {
            for (int c = 0; c < 3; ++c) ASSERT_FLOAT_EQ(b[c], gr[c]);
        }
        if (b[3] == 0.f) {
            ASSERT_EQ(luma(gr), 0.f);
        }
    }
    EXPECT_GT(groundPx, 100);
    EXPECT_GT(skyPx, 100);
}

struct ShadowScene {
    VolumeGrid field;
    GeometryScene geo;
    RenderOptions o;
    Vec3f shadowCentre, litPoint;
};

void makeShadowScene(ShadowScene& s) {
    const std::string dir = tempDir("shadow");
    writeGrids(dir + "/sphere.vdb", {fogSphere(5.f, {0, 15, 0}, 0.25f)});
    s.field = loadVdbFrame(dir + "/sphere.vdb", "", "").density;
    s.o.width = 64;
    s.o.height = 48;
    s.o.samples = 2;
    s.o.sun.direction = {0.3, 1.0, 0.2};
    s.o.camera.autoFrame = false;
    s.o.camera.position = {0, 40, 60};
    s.o.camera.lookAt = {0, 0, 0};
    s.o.ground.texture = GroundTexture::Solid;
    s.geo.setGround(0, 1000, 0, 0);
    s.geo.commit();
    const Vec3f sun = normalize(Vec3f(s.o.sun.direction));
    s.shadowCentre = Vec3f{0, 15, 0} - sun * (15.f / sun.y);
    s.litPoint = s.shadowCentre + Vec3f{15, 0, 8};
}

float groundLumaAt(const Framebuffer& fb, const Camera& cam, const Vec3f& p) {
    float px, py;
    EXPECT_TRUE(cam.project(p, px, py));
    const int x = int(px), y = int(py);
    EXPECT_TRUE(x >= 0 && y >= 0 && x < fb.width && y < fb.height);
    return luma(&fb.ground[(size_t(y) * fb.width + x) * 3]);
}

TEST(VolumeRender, GroundIsDarkerInsideTheVolumeShadow) {
    ShadowScene s;
    makeShadowScene(s);
    const Camera cam(s.o.camera, s.o.width, s.o.height, s.field.bounds());
    FrameScene scene;
    scene.density = s.field;
    scene.geometry = &s.geo;
    for (const char* mode : {"cache", "ray", "reference"}) {
        RenderOptions o = s.o;
        o.medium.shadow = std::string(mode) == "ray" ? ShadowMode::Ray : ShadowMode::Cache;
        o.medium.mode = std::string(mode) == "reference" ? VolumeMode::Reference : VolumeMode::March;
        const Framebuffer fb = renderFrame(scene, cam, o);
        const float inShadow = groundLumaAt(fb, cam, s.shadowCentre);
        const float lit = groundLumaAt(fb, cam, s.litPoint);
        EXPECT_LT(inShadow, 0.5f * lit) << mode << ": shadow " << inShadow << " lit " << lit;
        EXPECT_GT(inShadow, 0.f) << mode << ": sky light still reaches the shadow";
    }
}

// A volume of its own (FrameScene::volumes, the storm's deck): the same sphere as another volume
// shadows the ground as the main one does, and a second volume composites with the main one in
// front-to-back order.
TEST(VolumeRender, AnotherVolumeShadowsTheGroundAndCompositesWithTheMainOne) {
    ShadowScene s;
    makeShadowScene(s);
    const Camera cam(s.o.camera, s.o.width, s.o.height, s.field.bounds());
    FrameScene asMain, asOther, empty;
    asMain.density = s.field;
    asOther.volumes.push_back(s.field);
    asMain.geometry = asOther.geometry = empty.geometry = &s.geo;
    const Framebuffer fm = renderFrame(asMain, cam, s.o), fo = renderFrame(asOther, cam, s.o),
                      fe = renderFrame(empty, cam, s.o);
    const float shadowOther = groundLumaAt(fo, cam, s.shadowCentre), litOther = groundLumaAt(fo, cam, s.litPoint);
    EXPECT_LT(shadowOther, 0.5f * litOther) << "the other volume shadows the ground";
    EXPECT_NEAR(groundLumaAt(fe, cam, s.shadowCentre), groundLumaAt(fe, cam, s.litPoint), 0.05f * litOther)
        << "no volume, no shadow";
    // The same density rendered as either kind: the same opacity. A pixel at the sphere's soft edge.
    size_t c = 0;
    for (size_t i = 0; i + 3 < fm.volume.size() && c == 0; i += 4)
        if (fm.volume[i + 3] > 0.2f && fm.volume[i + 3] < 0.6f) c = i;
    ASSERT_GT(c, 0u) << "no half-transparent pixel";
    EXPECT_NEAR(fo.volume[c + 3], fm.volume[c + 3], 2e-3f) << "alpha of the same density as either volume";
    // Both at once (one sample at the pixel's centre, so the alpha is one ray's): each attenuates
    // what the other shows, the transmittances multiply.
    FrameScene both = asMain;
    both.volumes.push_back(s.field);
    RenderOptions one = s.o;
    one.samples = 1;
    const Framebuffer fb = renderFrame(both, cam, one), f1 = renderFrame(asMain, cam, one);
    const float a = f1.volume[c + 3];
    EXPECT_NEAR(fb.volume[c + 3], 1 - (1 - a) * (1 - a), 0.02f) << "two copies: transmittances multiply";
    EXPECT_LE(fb.volume[c + 3], 1.f);
    // The main volume's alpha as seen (EXR funnel.A): the light it stops, held out by the other
    // where that lies in front. Two copies of one density, marched in step: each stops about half.
    ASSERT_EQ(fb.mainAlpha.size(), size_t(fb.width) * size_t(fb.height));
    size_t h = 0;  // a pixel the main volume alone covers about half
    for (size_t i = 0; i + 3 < f1.volume.size() && h == 0; i += 4)
        if (f1.volume[i + 3] > 0.3f && f1.volume[i + 3] < 0.7f) h = i;
    ASSERT_GT(h, 0u);
    // (Marched in chunks of two voxels, the main one first in each: a little more than half.)
    EXPECT_NEAR(fb.mainAlpha[h / 4], 0.5f * fb.volume[h + 3], 0.05f) << "the main volume's share of the opacity";
    EXPECT_LT(fb.mainAlpha[h / 4], f1.volume[h + 3] - 0.05f) << "held out by the other, not its alpha alone";
    EXPECT_TRUE(f1.mainAlpha.empty()) << "no other volume, no funnel.A";
}

/// Mean volume colour over the opaque pixels left and right of the centre column, and the sum of
/// the volume's alpha.
void sideMeans(const Framebuffer& fb, Vec3f& left, Vec3f& right, float& alpha) {
    left = right = Vec3f{};
    alpha = 0;
    int nl = 0, nr = 0;
    for (int y = 0; y < fb.height; ++y)
        for (int x = 0; x < fb.width; ++x) {
            const float* v = &fb.volume[(size_t(y) * fb.width + x) * 4];
            alpha += v[3];
            if (v[3] < 0.5f) continue;
            const Vec3f c{v[0], v[1], v[2]};
            if (x < fb.width / 2 - 3) left += c, ++nl;
            if (x > fb.width / 2 + 3) right += c, ++nr;
        }
    ASSERT_GT(nl, 20);
    ASSERT_GT(nr, 20);
    left = left * (1.f / float(nl));
    right = right * (1.f / float(nr));
}

/// A fog sphere (radius 5 m at (0, 15, 0)) whose `Cd` is red on its left (x < 0) and blue on its right.
void writeTwoColouredSphere(const std::string& path) {
    openvdb::FloatGrid::Ptr sphere = fogSphere(5.f, {0, 15, 0}, 0.25f);
    auto cd = cdGrid(openvdb::Coord(-12, 18, -12), openvdb::Coord(-1, 42, 12), openvdb::Vec3s(0.6f, 0.15f, 0.1f));
    cd->tree().denseFill(openvdb::CoordBBox(openvdb::Coord(0, 18, -12), openvdb::Coord(12, 42, 12)),
                         openvdb::Vec3s(0.1f, 0.2f, 0.6f), true);
    writeGrids(path, {sphere, cd});
}

// The reference mode (ratio tracking) honours what the march honours: the colour grid (a sphere
// red on its left, blue on its right renders so) and the plate-matched light gain
// (FrameScene::volumeGain scales its scattered light: the same random decisions, so exactly); its
// mean agrees with the march's within noise, tinted and scaled alike.
TEST(VolumeRender, ReferenceModeHonoursTheColourGridAndTheLightGain) {
    const std::string dir = tempDir("cd_reference");
    writeTwoColouredSphere(dir + "/tinted.vdb");
    const VdbFrame f = loadVdbFrame(dir + "/tinted.vdb", "", "", VolumeSampler::Auto, VolumeUp::Auto, "Cd");
    ASSERT_TRUE(f.colour);
    RenderOptions o = sphereFront(48, 36, 16);
    o.medium.multiScatterOctaves = 1;
    const auto render = [&](VolumeMode mode, float gain) {
        FrameScene scene;
        scene.density = f.density;
        scene.colour = f.colour;
        scene.volumeGain = gain;
        RenderOptions ro = o;
        ro.medium.mode = mode;
        return renderFrame(scene, Camera(ro.camera, ro.width, ro.height, f.density.bounds()), ro);
    };
    const Framebuffer ref1 = render(VolumeMode::Reference, 1.f), ref2 = render(VolumeMode::Reference, 2.f);
    const Framebuffer march2 = render(VolumeMode::March, 2.f);
    Vec3f l, r;
    float a = 0;
    sideMeans(ref1, l, r, a);
    EXPECT_GT(l.x, 1.5f * l.z) << "the red side is red";
    EXPECT_GT(r.z, 1.5f * r.x) << "the blue side is blue";
    double s1 = 0, s2 = 0, sm = 0;
    for (size_t i = 0; i < ref1.volume.size(); i += 4)
        for (int c = 0; c < 3; ++c) s1 += ref1.volume[i + c], s2 += ref2.volume[i + c], sm += march2.volume[i + c];
    ASSERT_GT(s1, 0);
    EXPECT_NEAR(s2 / s1, 2.0, 1e-3) << "the gain scales the reference's light";
    EXPECT_NEAR(sm / s2, 1.0, 0.05) << "march " << sm << " reference " << s2;
    for (size_t i = 3; i < ref1.volume.size(); i += 4) ASSERT_EQ(ref1.volume[i], ref2.volume[i]) << "alpha unchanged";
}

// A colour grid (`Cd`, as our caches bake from the footage) tints the light the medium scatters,
// relative to its mean: a sphere red on its left and blue on its right renders red on the left and
// blue on the right, at about the untinted brightness; without the grid (or with colour_grid "")
// both sides are the same grey. Its alpha does not change: Cd colours, it does not thicken.
TEST(VolumeRender, ColourGridTintsTheScatteredLightSideBySide) {
    const std::string dir = tempDir("cd_tint");
    writeTwoColouredSphere(dir + "/tinted.vdb");
    writeGrids(dir + "/plain.vdb", {fogSphere(5.f, {0, 15, 0}, 0.25f)});
    const RenderOptions o = sphereFront(64, 48, 2);
    const auto render = [&](const std::string& file, const std::string& colourGrid) {
        const VdbFrame f = loadVdbFrame(dir + "/" + file, "", "", VolumeSampler::Auto, VolumeUp::Auto, colourGrid);
        FrameScene scene;
        scene.density = f.density;
        scene.colour = f.colour;
        RenderOptions ro = o;
        ro.medium.colourGridName = colourGrid;
        return renderFrame(scene, Camera(ro.camera, ro.width, ro.height, f.density.bounds()), ro);
    };
    const auto sides = sideMeans;
    Vec3f tl, tr, pl, pr, nl, nr;
    float ta = 0, pa = 0, na = 0;
    sides(render("tinted.vdb", "Cd"), tl, tr, ta);
    sides(render("plain.vdb", "Cd"), pl, pr, pa);
    sides(render("tinted.vdb", ""), nl, nr, na);
    EXPECT_GT(tl.x, 1.5f * tl.z) << "the red side is red";
    EXPECT_GT(tr.z, 1.5f * tr.x) << "the blue side is blue";
    EXPECT_LT(pl.x, 1.3f * pl.z) << "untinted: grey";
    EXPECT_NEAR(nl.x / nl.z, pl.x / pl.z, 0.01f) << "colour_grid \"\" ignores the grid";
    const auto lum = [](const Vec3f& c) { return tornado::rec709Luminance(c.x, c.y, c.z); };
    const float tinted = lum(tl) + lum(tr), plain = lum(pl) + lum(pr);
    EXPECT_GT(tinted, 0.6f * plain);
    EXPECT_LT(tinted, 1.6f * plain);
    EXPECT_NEAR(ta, pa, 1e-3f * pa) << "the tint leaves the alpha alone";
}

// ground.texture plate: the ground shows the plate where the plate's camera saw it, darkened in the
// funnel's shadow; outside the plate the procedural ground.
TEST(VolumeRender, PlateGroundShowsThePlateAndTheVolumesShadow) {
    ShadowScene s;
    makeShadowScene(s);
    const Camera cam(s.o.camera, s.o.width, s.o.height, s.field.bounds());
    tornado::ImageF plate(s.o.width, s.o.height, 3, 0.f);
    for (int y = 0; y < plate.height(); ++y)
        for (int x = 0; x < plate.width(); ++x) {
            plate.at(x, y, 0) = 0.1f;
            plate.at(x, y, 1) = x < plate.width() / 2 ? 0.4f : 0.2f;  // two greens, left and right
            plate.at(x, y, 2) = 0.05f;
        }
    RenderOptions o = s.o;
    o.ground.texture = GroundTexture::Plate;
    FrameScene scene;
    scene.geometry = &s.geo;
    scene.plate = &plate;
    scene.plateCamera = &cam;
    const Framebuffer open = renderFrame(scene, cam, o);
    // Without a volume the ground is the plate, whatever the lighting.
    for (const Vec3f& p : {s.litPoint, s.shadowCentre}) {
        float px, py;
        ASSERT_TRUE(cam.project(p, px, py));
        const float* g = &open.ground[(size_t(py) * size_t(open.width) + size_t(px)) * 3];
        EXPECT_NEAR(g[0], 0.1f, 2e-3f);
        EXPECT_NEAR(g[1], px < plate.width() / 2 ? 0.4f : 0.2f, 0.02f);
    }
    scene.density = s.field;
    const Framebuffer shadowed = renderFrame(scene, cam, o);
    EXPECT_LT(groundLumaAt(shadowed, cam, s.shadowCentre), 0.6f * groundLumaAt(open, cam, s.shadowCentre))
        << "the funnel's shadow on the plate";
    EXPECT_NEAR(groundLumaAt(shadowed, cam, s.litPoint), groundLumaAt(open, cam, s.litPoint), 0.02f);
    // No plate: the fields texture, not the plate's colours.
    scene.plate = nullptr;
    const Framebuffer fields = renderFrame(scene, cam, o);
    EXPECT_GT(std::fabs(groundLumaAt(fields, cam, s.litPoint) - groundLumaAt(open, cam, s.litPoint)), 0.01f);
}

TEST(VolumeRender, BitIdenticalAcrossThreadCounts) {
    ShadowScene s;
    makeShadowScene(s);
    GeometryScene geo;
    geo.setGround(0, 1000, 0, 0);
    const int proto = geo.addPrototype(builtinDebrisMeshes()[0]);
    for (int i = 0; i < 10; ++i) {
        Xform x;
        x.translation = {float(i) * 2.f - 10.f, 1.f, 8.f};
        for (auto& c : x.columns) c *= 3.f;
        geo.addInstance(proto, x);
    }
    geo.commit();
    FrameScene scene;
    scene.density = s.field;
    scene.geometry = &geo;
    const Camera cam(s.o.camera, s.o.width, s.o.height, s.field.bounds());
    Framebuffer one, two;
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
        one = renderFrame(scene, cam, s.o);
    }
    {
        tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
        two = renderFrame(scene, cam, s.o);
    }
    ASSERT_EQ(one.beauty.size(), two.beauty.size());
    EXPECT_EQ(0, std::memcmp(one.beauty.data(), two.beauty.data(), one.beauty.size() * sizeof(float)));
    EXPECT_EQ(0, std::memcmp(one.volume.data(), two.volume.data(), one.volume.size() * sizeof(float)));
    EXPECT_EQ(0, std::memcmp(one.debris.data(), two.debris.data(), one.debris.size() * sizeof(float)));
    EXPECT_EQ(0, std::memcmp(one.depth.data(), two.depth.data(), one.depth.size() * sizeof(float)));
}

TEST(VolumeRender, MarchAgreesWithUnbiasedReference) {
    // Same pixel samples (64 spp, so anti-aliasing noise at the sphere's edge averages out).
    ShadowScene s;
    makeShadowScene(s);
    s.o.medium.multiScatterOctaves = 1;
    s.o.width = 32;
    s.o.height = 24;
    s.o.samples = 64;
    FrameScene scene;
    scene.density = s.field;
    const Camera cam(s.o.camera, s.o.width, s.o.height, s.field.bounds());
    RenderOptions ref = s.o;
    ref.medium.mode = VolumeMode::Reference;
    const Framebuffer b = renderFrame(scene, cam, ref);
    for (ShadowMode shadow : {ShadowMode::Cache, ShadowMode::Ray}) {
        s.o.medium.shadow = shadow;
        const Framebuffer a = renderFrame(scene, cam, s.o);
        double sa = 0, sb = 0;
        for (size_t i = 0; i < a.volume.size(); ++i) {
            sa += a.volume[i];
            sb += b.volume[i];
        }
        EXPECT_NEAR(sa / sb, 1.0, 0.02) << "march " << sa << " reference " << sb;
    }
}

}  // namespace

// The dense-block sampler must read exactly what NanoVDB reads: leaves, apron voxels across
// block faces, active tiles above leaf level (a 64^3 constant box becomes a tile) and empty space.
TEST(VolumeRender, BlockSamplerMatchesNanoVdbIncludingTiles) {
    const std::string dir = tempDir("blocks_vs_nanovdb");
    auto grid = fogSphere(3.f, {0.5f, 0.2f, -0.3f}, 0.1f);
    grid->tree().fill(openvdb::CoordBBox({64, 0, 0}, {127, 63, 63}), 0.75f, true);  // one 64^3 tile
    grid->tree().setValue(openvdb::Coord(130, 5, 5), 0.4f);  // a lone voxel beside the tile
    ASSERT_GT(grid->tree().activeTileCount(), 0u) << "the test needs an active tile";
    writeGrids(dir + "/mixed.vdb", {grid});
    const VolumeGrid blocks = loadVdbFrame(dir + "/mixed.vdb", "", "", VolumeSampler::Blocks).density;
    const VolumeGrid nano = loadVdbFrame(dir + "/mixed.vdb", "", "", VolumeSampler::NanoVdb).density;
    ASSERT_NE(blocks.blocks(), nullptr);
    ASSERT_EQ(nano.blocks(), nullptr);
    VolumeGrid::Sampler a(blocks), b(nano);
    PixelRng rng(7, 0, 0, 0);
    int nonZero = 0;
    for (int i = 0; i < 200000; ++i) {
        // Points over the sphere, the tile, the lone voxel and the empty space around them.
        const Vec3f p{-4.f + 18.f * rng.next(), -4.f + 11.f * rng.next(), -4.f + 11.f * rng.next()};
        const float va = a(p), vb = b(p);
        ASSERT_NEAR(va, vb, 1e-5f) << "at " << p.x << ", " << p.y << ", " << p.z;
        nonZero += va > 0;
    }
    EXPECT_GT(nonZero, 20000);
    EXPECT_NEAR(a(Vec3f{9.6f, 3.2f, 3.2f}), 0.75f, 1e-6f) << "inside the tile";
    EXPECT_NEAR(a(Vec3f{13.0f, 0.5f, 0.5f}), 0.4f, 1e-6f) << "the lone voxel's centre";
}

// The fast path (blocks with the sun's optical depth beside the density) and the general march
// (NanoVDB lookups, light cache queried per sample) render the same picture.
TEST(VolumeRender, BlockMarchMatchesNanoVdbMarch) {
    const std::string dir = tempDir("block_march");
    writeGrids(dir + "/sphere.vdb", {fogSphere(4.f, {0, 5, 0}, 0.1f)});
    RenderOptions o;
    o.width = 48;
    o.height = 36;
    o.samples = 2;
    o.ground.enabled = false;
    Framebuffer fb[2];
    for (int m = 0; m < 2; ++m) {
        FrameScene scene;
        scene.density = loadVdbFrame(dir + "/sphere.vdb", "", "", m ? VolumeSampler::NanoVdb : VolumeSampler::Blocks).density;
        const Camera camera(o.camera, o.width, o.height, scene.density.bounds());
        fb[m] = renderFrame(scene, camera, o);
    }
    double sum = 0, diff = 0;
    for (size_t i = 0; i < fb[0].volume.size(); ++i) {
        sum += fb[1].volume[i];
        diff = std::max(diff, double(std::fabs(fb[0].volume[i] - fb[1].volume[i])));
    }
    EXPECT_GT(sum, 10.0) << "the sphere must be visible";
    EXPECT_LT(diff, 0.01) << "largest per-channel difference between the two paths";
}

// A farm chunk (or a resumed render) that starts mid-sequence frames the camera on the
// sequence's first frame, as the uninterrupted render does: frame 3 comes out the same.
TEST(VolumeRender, AutoFramedCameraDoesNotDependOnTheFirstRenderedFrame) {
    const std::string dir = tempDir("chunk_camera");
    for (int f = 1; f <= 3; ++f)  // the sphere grows: the frame-1 and frame-2 bounds differ
        writeGrids(dir + "/s." + std::to_string(f) + ".vdb", {fogSphere(2.f + float(f), {0, 6, 0}, 0.25f)});
    auto render = [&](const std::string& frames, const std::string& out) {
        RenderJob job;
        job.vdb = dir + "/s.#.vdb";
        job.frames = frames;
        job.out = dir + "/" + out + ".#.exr";
        job.options.width = 32;
        job.options.height = 24;
        job.options.samples = 1;
        renderSequence(job);
        auto in = OIIO::ImageInput::open(dir + "/" + out + ".3.exr");
        EXPECT_TRUE(in) << OIIO::geterror();
        std::vector<float> px(size_t(32) * 24 * size_t(in->spec().nchannels));
        in->read_image(0, 0, 0, in->spec().nchannels, OIIO::TypeDesc::FLOAT, px.data());
        return px;
    };
    const std::vector<float> whole = render("1-3", "whole"), chunk = render("2-3", "chunk");
    ASSERT_EQ(whole.size(), chunk.size());
    EXPECT_TRUE(whole == chunk) << "frame 3 differs between a 1-3 and a 2-3 render";
}

// The light cache's row lookups (four at a time with SSE, what lights the march's voxel blocks)
// give the point lookups' values: inside the footprint, across its edges and outside it.
TEST(TransmittanceCache, RowLookupsMatchPointLookups) {
    const std::string dir = tempDir("cache_rows");
    writeGrids(dir + "/sphere.vdb", {fogSphere(3.f, {0.5f, 4.f, -0.3f}, 0.1f)});
    const VolumeGrid field = loadVdbFrame(dir + "/sphere.vdb", "", "").density;
    const TransmittanceCache cache(field, normalize(Vec3f{0.3f, 0.8f, 0.2f}), 0.1f, 2000000);
    ASSERT_FALSE(cache.empty());
    PixelRng rng(11, 0, 0, 0);
    int inside = 0, zero = 0;
    for (int r = 0; r < 20000; ++r) {
        // Rows of 1..19 points, from inside the sphere to well outside the cache's footprint.
        const Vec3f p0{-5.f + 11.f * rng.next(), -1.f + 10.f * rng.next(), -5.5f + 11.f * rng.next()};
        const Vec3f dp = Vec3f{rng.next() - 0.5f, rng.next() - 0.5f, rng.next() - 0.5f} * 0.4f;
        const int n = 1 + int(rng.next() * 19.f);
        float row[19];
        cache.opticalDepthRow(p0, dp, n, row, 1);
        for (int i = 0; i < n; ++i) {
            const float point = cache.opticalDepth(p0 + dp * float(i));
            // The row steps its light-space coordinate by dq, the point lookup projects p: the
            // two differ by rounding only.
            ASSERT_NEAR(row[i], point, 1e-3f + 1e-4f * point) << "row " << r << " element " << i;
            inside += point > 0.1f;
            zero += row[i] == 0.f;
        }
    }
    EXPECT_GT(inside, 20000) << "the rows must cross the shadowed part of the cache";
    EXPECT_GT(zero, 1000) << "and leave its footprint";
}

// The ground and the debris live in separate Embree scenes (the ground is only tested by rays
// that can reach its plane): every query must still see the nearest of both.
TEST(Geometry, GroundAndDebrisAreBothSeenFromEverySide) {
    GeometryScene geo;
    geo.setGround(2.f, 1000.f, 0.f, 0.f);
    TriangleMesh quad;  // a 2 m square facing +z at z = 0, x, y in [-1, 1], lifted to y = 5 below
    quad.vertices = {{-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0}};
    quad.triangles = {{0, 1, 2}, {0, 2, 3}};
    Xform x;
    x.translation = {0, 5, 0};
    geo.addInstance(geo.addPrototype(quad), x);
    geo.commit();
    SurfaceHit hit;
    // Down onto the ground from above, and up onto it from below.
    ASSERT_TRUE(geo.intersect({{10, 12, 0}, {0, -1, 0}}, 0.f, 1e9f, hit));
    EXPECT_EQ(hit.kind, SurfaceKind::Ground);
    EXPECT_NEAR(hit.t, 10.f, 1e-4f);
    ASSERT_TRUE(geo.intersect({{10, -3, 0}, {0, 1, 0}}, 0.f, 1e9f, hit));
    EXPECT_EQ(hit.kind, SurfaceKind::Ground);
    EXPECT_NEAR(hit.t, 5.f, 1e-4f);
    // Heading away from the plane: nothing (no debris that way).
    EXPECT_FALSE(geo.intersect({{10, 12, 0}, {0, 1, 0}}, 0.f, 1e9f, hit));
    // Debris in front of the ground wins; behind the ground (past tMax of the ground hit) it does not.
    const Vec3f down = normalize(Vec3f{0, -1, -1});
    ASSERT_TRUE(geo.intersect({{0, 10, 5}, down}, 0.f, 1e9f, hit));  // crosses z = 0 at y = 5
    EXPECT_EQ(hit.kind, SurfaceKind::Debris);
    EXPECT_EQ(hit.instance, 0);
    ASSERT_TRUE(geo.intersect({{0, 20, 25}, down}, 0.f, 1e9f, hit));  // meets the ground at z = 7 first
    EXPECT_EQ(hit.kind, SurfaceKind::Ground);
    // Occlusion: the debris blocks a ray from the ground up through it; the ground blocks a ray
    // from above that goes down through it; a ray up from the ground past everything is free.
    EXPECT_TRUE(geo.occluded({{0, 2.001f, 2}, normalize(Vec3f{0, 3, -2})}, 0.f, 1e9f));
    EXPECT_TRUE(geo.occluded({{50, 12, 0}, {0, -1, 0}}, 0.f, 1e9f));
    EXPECT_FALSE(geo.occluded({{50, 2.001f, 0}, {0, 1, 0}}, 0.f, 1e9f));
    EXPECT_FALSE(geo.occluded({{50, 12, 0}, {0, -1, 0}}, 0.f, 5.f));  // stops short of the ground
}

namespace {

/// Mean luminance of the beauty where the volume's alpha passes 0.5, of `path` (an EXR).
float funnelLuminance(const std::string& path) {
    auto in = OIIO::ImageInput::open(path);
    EXPECT_TRUE(in) << OIIO::geterror();
    if (!in) return 0;
    const OIIO::ImageSpec& spec = in->spec();
    std::vector<float> px(size_t(spec.width) * spec.height * size_t(spec.nchannels));
    in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, px.data());
    const int a = spec.channelindex("A"), r = spec.channelindex("R"), g = spec.channelindex("G"),
              b = spec.channelindex("B");
    double sum = 0;
    int n = 0;
    for (size_t i = 0; i < size_t(spec.width) * spec.height; ++i) {
        const float* p = &px[i * spec.nchannels];
        if (p[a] <= 0.5f) continue;
        const float c[3] = {p[r], p[g], p[b]};
        sum += luma(c), ++n;
    }
    EXPECT_GT(n, 50) << path;
    return n ? float(sum / n) : 0.f;
}

}  // namespace

// medium.match_plate: seen through the plate's own camera, the funnel's scattered light is scaled
// so that its mean luminance where it covers the frame is the plate's there, for a dark plate
// and a bright one; off, the light is the scene's (neither plate's).
TEST(VolumeRender, MatchPlateGivesTheFunnelThePlatesBrightness) {
    const std::string dir = tempDir("match_plate");
    writeGrids(dir + "/s.1.vdb", {fogSphere(5.f, {0, 15, 0}, 0.25f)});
    const auto plateOf = [&](const std::string& name, float linear) {
        tornado::ImageF img(64, 48, 3);
        for (float& v : img.data()) v = tornado::srgbEncode(linear);
        tornado::writeImage8(dir + "/" + name + ".0001.png", img);
        return dir + "/" + name + ".####.png";
    };
    const std::string dark = plateOf("dark", 0.12f), bright = plateOf("bright", 0.6f);
    const auto render = [&](const std::string& plate, bool match, const std::string& out) {
        RenderJob job;
        job.vdb = dir + "/s.#.vdb";
        job.out = dir + "/" + out + ".#.exr";
        job.options = sphereFront(64, 48, 2);
        RenderOptions& o = job.options;
        o.ground.texture = GroundTexture::Plate;
        o.medium.matchPlate = match;
        job.plate = plate;
        job.plateWidth = 64;
        job.plateCamera = o.camera;
        renderSequence(job);
        return funnelLuminance(dir + "/" + out + ".1.exr");
    };
    const float d = render(dark, true, "dark"), b = render(bright, true, "bright");
    const float off = render(bright, false, "off");
    EXPECT_NEAR(d, 0.12f, 0.1f * 0.12f) << "dark plate";
    EXPECT_NEAR(b, 0.6f, 0.1f * 0.6f) << "bright plate";
    EXPECT_GT(std::abs(off - 0.6f), 0.2f * 0.6f) << "match_plate false keeps the scene's light: " << off;
    EXPECT_GT(std::abs(off - 0.12f), 0.2f * 0.12f) << off;
}

// medium.match_plate with a storm deck (another volume): the deck's light is matched too, on
// the pixels it covers without the funnel (the plate's dark storm base above a lighter funnel),
// so the deck is as dark as the plate's cloud; off, it is the scene's light.
TEST(VolumeRender, MatchPlateGivesTheDeckThePlatesBrightnessToo) {
    const std::string dir = tempDir("match_plate_deck");
    writeGrids(dir + "/s.1.vdb", {fogSphere(5.f, {0, 15, 0}, 0.25f)});
    writeGrids(dir + "/deck.1.vdb", {fogBox(openvdb::Coord(-40, 42, -20), openvdb::Coord(40, 70, 10), 1.f, 0.5f)});
    constexpr int W = 64, H = 48, kDeckRows = 8;  // the deck covers the top rows (y > 21 m)
    tornado::ImageF img(W, H, 3);
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x)
            for (int c = 0; c < 3; ++c) img.data()[(size_t(y) * W + x) * 3 + c] = tornado::srgbEncode(y < kDeckRows ? 0.05f : 0.3f);
    tornado::writeImage8(dir + "/plate.0001.png", img);
    const auto render = [&](bool match, const std::string& out, float& funnel) {
        RenderJob job;
        job.vdb = dir + "/s.#.vdb";
        job.volumes = {dir + "/deck.#.vdb"};
        job.out = dir + "/" + out + ".#.exr";
        job.options = sphereFront(W, H, 2);
        RenderOptions& o = job.options;
        o.ground.texture = GroundTexture::Plate;
        o.medium.matchPlate = match;
        job.plate = dir + "/plate.####.png";
        job.plateWidth = W;
        job.plateCamera = o.camera;
        renderSequence(job);
        auto in = OIIO::ImageInput::open(dir + "/" + out + ".1.exr");
        EXPECT_TRUE(in) << OIIO::geterror();
        if (!in) return 0.f;
        const OIIO::ImageSpec& spec = in->spec();
        std::vector<float> px(size_t(spec.width) * spec.height * size_t(spec.nchannels));
        in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, px.data());
        const int fa = spec.channelindex("funnel.A"), va = spec.channelindex("volume.A");
        EXPECT_GE(fa, 0) << "a render with a deck writes funnel.A";
        if (fa < 0) return 0.f;
        double deck = 0, fun = 0;
        int nd = 0, nf = 0;
        for (int y = 0; y < spec.height; ++y)
            for (int x = 0; x < spec.width; ++x) {
                const float* p = &px[(size_t(y) * spec.width + x) * spec.nchannels];
                const float c[3] = {p[spec.channelindex("R")], p[spec.channelindex("G")], p[spec.channelindex("B")]};
                if (y < kDeckRows && p[fa] < 0.02f && p[va] > 0.95f) deck += luma(c), ++nd;
                if (p[fa] > 0.5f) fun += luma(c), ++nf;
            }
        EXPECT_GT(nd, 50) << "the deck's pixels";
        EXPECT_GT(nf, 50) << "the funnel's pixels";
        funnel = nf ? float(fun / nf) : 0.f;
        return nd ? float(deck / nd) : 0.f;
    };
    float funnelOn = 0, funnelOff = 0;
    const float on = render(true, "on", funnelOn), off = render(false, "off", funnelOff);
    EXPECT_NEAR(on, 0.05f, 0.15f * 0.05f) << "the deck as dark as the plate's storm base";
    EXPECT_NEAR(funnelOn, 0.3f, 0.1f * 0.3f) << "the funnel as the plate's funnel";
    EXPECT_GT(std::abs(off - 0.05f), 0.3f * 0.05f) << "match_plate false keeps the deck's light: " << off;
}

// With Cd the light's own colour is divided out: under a warm sun and sky, a blue-grey Cd
// renders blue-grey (the blue : red of the funnel's scattered light is Cd's within 10 %); the
// light's colour is what tints an untinted volume.
TEST(VolumeRender, ColourGridShowsItsOwnHueUnderAWarmLight) {
    const std::string dir = tempDir("cd_warm");
    openvdb::FloatGrid::Ptr sphere = fogSphere(5.f, {0, 15, 0}, 0.25f);
    const openvdb::Vec3s blueGrey(0.08f, 0.095f, 0.11f);
    writeGrids(dir + "/tinted.vdb", {sphere, cdGrid(openvdb::Coord(-12, 18, -12), openvdb::Coord(12, 42, 12), blueGrey)});
    RenderOptions o = sphereFront(48, 36, 2);
    o.medium.sigmaS = Vec3f{1.15f};
    o.medium.sigmaA = Vec3f{0.28f};
    o.sun.color = {1.f, 0.8f, 0.6f};
    o.sky.zenith = {0.5f, 0.42f, 0.35f};
    o.sky.horizon = {0.6f, 0.5f, 0.4f};
    const auto blueOverRed = [&](const std::string& colourGrid) {
        const VdbFrame f = loadVdbFrame(dir + "/tinted.vdb", "", "", VolumeSampler::Auto, VolumeUp::Auto, colourGrid);
        FrameScene scene;
        scene.density = f.density;
        scene.colour = f.colour;
        RenderOptions ro = o;
        ro.medium.colourGridName = colourGrid;
        const Framebuffer fb = renderFrame(scene, Camera(ro.camera, ro.width, ro.height, f.density.bounds()), ro);
        double r = 0, b = 0;
        for (size_t i = 0; i < size_t(fb.width) * fb.height; ++i)
            if (fb.volume[4 * i + 3] > 0.5f) r += fb.volume[4 * i], b += fb.volume[4 * i + 2];
        EXPECT_GT(r, 0);
        return b / r;
    };
    const double want = blueGrey.z() / blueGrey.x();
    EXPECT_NEAR(blueOverRed("Cd"), want, 0.1 * want) << "Cd's hue, not the light's";
    EXPECT_LT(blueOverRed(""), 0.8) << "untinted, the warm light shows";
}
