// Sprite preview frames: deterministic for any thread count, sprites where the funnel is.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "../shape/synthetic_fit.h"
#include "tornado/core/image_io.h"
#include "tornado/fields/dust_cloud.h"
#include "tornado/footage/footage.h"
#include "tornado/render/render_sequence.h"
#include "tornado/preview/preview_sequence.h"
#include "tornado/preview/sprite_atlas.h"

namespace tornado::preview {
namespace {

PreviewOptions smallPreview() {
    PreviewOptions o;
    o.fitPath = "synthetic";
    o.out = "unused.####.exr";
    o.width = 192;
    o.height = 108;
    o.tileSize = 16;
    o.particles.layers[0].count = 1500;
    o.particles.layers[1].count = 600;
    o.particles.layers[2].count = 300;
    o.sprites.count = 4;
    o.sprites.resolution = 32;
    o.frames = "1-6";
    return o;
}

/// smallPreview's frame 1 seen from below the deck, looking up at the funnel's top.
PreviewOptions underTheDeck() {
    PreviewOptions o = smallPreview();
    o.camera.autoFrame = false;
    o.camera.position = {0, 100, 900};
    o.camera.lookAt = {0, 300, 0};
    o.frames = "1";
    return o;
}

render::Framebuffer renderFrame(const PreviewOptions& o, int frame, int threads) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
    PreviewSequence seq(o, testing::syntheticFit(8));
    return seq.render(frame);
}

TEST(SpriteAtlas, PuffsAreSoftOpaqueBlobsWithClearBorders) {
    SpriteOptions o;
    o.count = 3;
    o.resolution = 32;
    const SpriteAtlas atlas(o);
    for (int s = 0; s < atlas.count(); ++s) {
        EXPECT_GT(atlas.texel(s, 16, 16)[0], 0.5f);   // dense centre
        EXPECT_LT(atlas.texel(s, 0, 0)[0], 1e-3f);    // transparent corner
        EXPECT_GT(atlas.meanAlpha(s), 0.1);
        EXPECT_LT(atlas.meanAlpha(s), 0.9);
    }
    // Different puffs, not copies.
    EXPECT_NE(atlas.meanAlpha(0), atlas.meanAlpha(1));
}

TEST(SpritePreview, SameSeedGivesIdenticalFramesForAnyThreadCount) {
    const PreviewOptions o = smallPreview();
    const render::Framebuffer one = renderFrame(o, 6, 1), two = renderFrame(o, 6, 2), four = renderFrame(o, 6, 4);
    EXPECT_EQ(one.beauty, two.beauty);
    EXPECT_EQ(one.beauty, four.beauty);
    EXPECT_EQ(one.volume, four.volume);
    EXPECT_EQ(one.depth, four.depth);
    EXPECT_EQ(one.mainAlpha, four.mainAlpha);
    // The storm deck is in the view (drawn in parallel too): opacity beyond the particles'.
    double deck = 0;
    for (size_t i = 0; i < one.mainAlpha.size(); ++i) deck += one.volume[i * 4 + 3] - one.mainAlpha[i];
    EXPECT_GT(deck, 100.0);
    PreviewOptions other = o;
    other.particles.seed = 99;
    EXPECT_NE(renderFrame(other, 6, 2).volume, one.volume);
}

// The sprites' AVX2 loop (the default where the CPU has it) and the portable one do the same
// float operations in the same order: bit-identical frames, every layer.
TEST(SpritePreview, Avx2AndPortableSpriteLoopsGiveIdenticalFrames) {
    PreviewOptions o = smallPreview();
    o.width = 203;  // rows that are not a multiple of 8 pixels, a tile cut at the edge
    o.tileSize = 24;
    const render::Framebuffer simd = renderFrame(o, 5, 2);
    useScalarSprites(true);
    const render::Framebuffer scalar = renderFrame(o, 5, 2);
    useScalarSprites(false);
    EXPECT_EQ(simd.beauty, scalar.beauty);
    EXPECT_EQ(simd.volume, scalar.volume);
    EXPECT_EQ(simd.ground, scalar.ground);
    EXPECT_EQ(simd.depth, scalar.depth);
    double opacity = 0;
    for (size_t i = 3; i < simd.volume.size(); i += 4) opacity += simd.volume[i];
    EXPECT_GT(opacity, 100.0) << "the frame has sprites to compare";
}

// A sequence draws into framebuffers it drew before: the frame is the same as into a new one.
TEST(SpritePreview, DrawingIntoAUsedFramebufferGivesTheSameFrame) {
    const PreviewOptions o = smallPreview();
    PreviewSequence a(o, testing::syntheticFit(8)), b(o, testing::syntheticFit(8));
    render::Framebuffer used(o.width, o.height);
    a.render(2, used);
    a.render(5, used);
    b.render(2);
    const render::Framebuffer fresh = b.render(5);
    EXPECT_EQ(used.beauty, fresh.beauty);
    EXPECT_EQ(used.volume, fresh.volume);
    EXPECT_EQ(used.ground, fresh.ground);
    EXPECT_EQ(used.depth, fresh.depth);
    EXPECT_EQ(used.debris, fresh.debris);
}

TEST(SpritePreview, FrameDependsOnlyOnTheSeedAndFrameNotOnTheSelection) {
    // A fixed camera (auto-framing has its own test below).
    PreviewOptions a = smallPreview();
    a.camera.autoFrame = false;
    a.camera.position = {0, 150, 900};
    a.camera.lookAt = {0, 150, 0};
    PreviewOptions b = a;
    a.frames = "6";
    PreviewSequence all(b, testing::syntheticFit(8)), only(a, testing::syntheticFit(8));
    all.render(2);
    EXPECT_EQ(all.render(6).beauty, only.render(6).beauty);
    EXPECT_THROW(all.render(3), UsageError);  // no going back
}

TEST(SpritePreview, AutoFramedCameraFramesTheSequencesFirstFrameWhateverTheSelection) {
    // A farm chunk or a resumed preview starting at frame 6 frames like the whole sequence.
    PreviewOptions a = smallPreview();
    a.camera.autoFrame = true;
    PreviewOptions b = a;
    a.frames = "6";
    PreviewSequence all(b, testing::syntheticFit(8)), only(a, testing::syntheticFit(8));
    EXPECT_EQ(all.render(6).beauty, only.render(6).beauty);
}

TEST(SpritePreview, SpritesCoverTheFunnelAndTheSkyStaysClear) {
    PreviewOptions o = smallPreview();
    o.camera.position = {0, 100, 700};
    o.camera.lookAt = {0, 100, 0};
    o.camera.autoFrame = false;
    PreviewSequence seq(o, testing::syntheticFit(8));
    const render::Framebuffer fb = seq.render(1);
    const auto alpha = [&](int x, int y) { return fb.volume[(size_t(y) * size_t(fb.width) + size_t(x)) * 4 + 3]; };
    // The spine projects near the image centre column; the upper corners are sky.
    float centre = 0;
    for (int y = 20; y < 80; ++y) centre = std::fmax(centre, alpha(fb.width / 2, y));
    EXPECT_GT(centre, 0.5f);
    EXPECT_EQ(alpha(2, 2), 0.f);
    EXPECT_EQ(alpha(fb.width - 3, 2), 0.f);
}

// The storm base: the render's deck (the cache's deck section), behind the particles here,
// covers the view above the funnel's top; funnel.A (mainAlpha) keeps the particles alone; with
// the deck disabled the sky there stays clear.
TEST(SpritePreview, TheDeckCoversTheViewAboveTheFunnelsTop) {
    PreviewOptions o = smallPreview();
    o.camera.autoFrame = false;
    o.camera.position = {0, 100, 900};
    o.camera.lookAt = {0, 300, 0};
    const auto frame = [&](bool deck, int& topRow) {
        PreviewOptions p = o;
        deckParams(p.layers).enabled = deck;
        dustCloudParams(p.layers).enabled = false;  // the deck alone
        PreviewSequence seq(p, testing::syntheticFit(8));
        render::Framebuffer fb = seq.render(1);
        const FunnelShape& shape = seq.shape(1);
        const Vec3 top = shape.centreAt(shape.topY());
        float px = 0, py = 0;
        EXPECT_TRUE(seq.camera().project(render::Vec3f(Vec3{top.x, shape.topY(), top.z}), px, py));
        topRow = int(py);
        return fb;
    };
    int topRow = 0;
    const render::Framebuffer with = frame(true, topRow), without = frame(false, topRow);
    ASSERT_GT(topRow, 12) << "the view shows rows above the funnel's top";
    ASSERT_EQ(with.mainAlpha.size(), size_t(with.width) * size_t(with.height));
    EXPECT_TRUE(without.mainAlpha.empty()) << "no deck, no funnel.A";
    int covered = 0, clear = 0, n = 0;
    double sprites = 0;
    for (int y = 1; y < topRow - 4; ++y)
        for (int x = o.width / 4; x < 3 * o.width / 4; ++x, ++n) {
            const size_t i = size_t(y) * size_t(o.width) + size_t(x);
            covered += with.volume[i * 4 + 3] >= 0.8f;
            clear += without.volume[i * 4 + 3] < 0.2f;
            sprites += with.mainAlpha[i];
            ASSERT_GE(with.volume[i * 4 + 3], with.mainAlpha[i]);
        }
    EXPECT_GE(covered, 0.9 * n) << covered << " of " << n << " pixels above the funnel's top";
    EXPECT_GE(clear, 0.8 * n) << "without the deck: sky (the top particles reach a little above it)";
    EXPECT_LT(sprites / n, 0.2) << "the particles do not cover it";
    // Without a plate the deck takes the look's deck colour (shaded by its billows, x 0.6-1.4).
    const PlateLook look = defaultPlateLook();
    const size_t i = size_t(topRow / 2) * size_t(o.width) + size_t(o.width / 2);
    const float a = with.volume[i * 4 + 3];
    ASSERT_GT(a, 0.8f);
    for (int c = 0; c < 3; ++c) {
        const double want = look.deck.linear[c];
        EXPECT_GT(with.volume[i * 4 + c] / a, 0.55 * want);
        EXPECT_LT(with.volume[i * 4 + c] / a, 1.45 * want);
    }
}

// The funnel the footage shows inside the cloud (PreviewOptions::inCloudFraction, the cache's
// fractions from `run`): the preview's deck is the cache's deck for that fraction (the deck
// layer's source with it, as the cache's frame sources), and without the fraction the cache's too; its wall
// cloud does not hang below the funnel's top (where the cache's funnel fades out, followed into
// the cloud), where without it the wall cloud hangs over the band above the top that the
// cache's funnel fades into.
TEST(SpritePreview, TheWallCloudDoesNotHangOverTheFunnelFollowedIntoTheCloud) {
    const PreviewOptions o = underTheDeck();
    PreviewOptions followed = o;
    followed.inCloudFraction[1] = 0.1;
    followed.inCloudFraction[2] = 0.2;  // another frame's: not this one's
    PreviewSequence plain(o, testing::syntheticFit(8)), in(followed, testing::syntheticFit(8));
    const FunnelShape& shape = in.shape(1);
    const std::unique_ptr<DensitySource> before = plain.layerSource(deckLayer(), 1),
                                         after = in.layerSource(deckLayer(), 1);
    ASSERT_TRUE(before && after);
    SourceContext sc;  // the cache's deck of this frame with the fraction (frameSourceContext's)
    sc.density = &followed.density;
    sc.layers = &followed.layers;
    sc.wind = &followed.wind;
    sc.shape = &shape;
    sc.timeSeconds = 1 / in.fit().fps;
    sc.inCloudFraction = 0.1;
    const std::unique_ptr<DensitySource> cache = makeLayerSource(deckLayer(), sc);
    sc.inCloudFraction = 0;
    const std::unique_ptr<DensitySource> cachePlain = makeLayerSource(deckLayer(), sc);
    const double H = shape.topY(), rt = shape.radiusAt(H), fade = followed.density.topFadeFraction * H;
    const Vec3 c = shape.centreAt(H);
    double hanging = 0, left = 0;
    for (double y = H - fade; y < H + fade; y += 0.1 * fade)
        for (double frac : {-0.9, 0.0, 0.5, 0.9}) {
            const Vec3 p{c.x + frac * rt, y, c.z};
            EXPECT_EQ(after->density(p), cache->density(p)) << "the cache's deck at y = " << y;
            EXPECT_EQ(before->density(p), cachePlain->density(p)) << "the cache's deck without it at y = " << y;
            if (y < H - 0.05 * fade) left += after->density(p);
            if (y > H + 0.3 * fade) hanging += before->density(p);
        }
    EXPECT_GT(hanging, 0.5) << "without the fraction the wall cloud hangs over the band the funnel fades into";
    EXPECT_EQ(left, 0.0) << "with it, no wall cloud below the funnel's top";
}

// The deck is drawn where it lies along each ray, as the render's volumes: a particle inside the
// wall cloud, behind its underside from the camera, is covered by it (the frame shows the deck
// there as without the particle; funnel.A keeps the particle); a particle below the deck, in front
// of it, covers the deck.
TEST(SpritePreview, TheDeckCoversTheParticlesItIsInFrontOf) {
    const PreviewOptions o = underTheDeck();
    PreviewSequence seq(o, testing::syntheticFit(8));
    const FunnelShape& shape = seq.shape(1);
    const std::unique_ptr<DensitySource> source = seq.layerSource(deckLayer(), 1);
    ASSERT_TRUE(source);
    const CloudDeck* deck = dynamic_cast<const CloudDeck*>(source.get());
    ASSERT_TRUE(deck);
    const double H = shape.topY();
    const Vec3 c = shape.centreAt(H);
    double bottom = 0, top = 0;
    deck->heights(c.x, c.z, bottom, top);
    ASSERT_LT(bottom, H) << "the wall cloud hangs around the funnel's top";
    const auto particle = [](const Vec3& p, uint32_t id) {
        ParticleInstance q;
        q.position = p;
        q.normal = Vec3{0, 0, 1};
        q.diameterMeters = 40;
        q.opacity = 1;
        q.id = id;
        return q;
    };
    // Inside the wall cloud above the funnel's top (the ray to it comes up through the underside
    // nearer the camera), and below the deck, in front of it.
    const ParticleInstance inside = particle(Vec3{c.x, 0.5 * (bottom + top), c.z}, 0);
    const ParticleInstance below = particle(Vec3{c.x, 0.6 * H, c.z}, 1);
    const SpriteAtlas atlas(o.sprites);
    const SpriteRenderer renderer(o, atlas, seq.camera());
    PreviewBackdrop backdrop;
    backdrop.layers.push_back({&deckLayer(), deck, nullptr, {0.065f, 0.073f, 0.095f}});
    const FootageView noFootage;
    const render::Framebuffer both = renderer.render(shape, {inside, below}, noFootage, nullptr, backdrop);
    const render::Framebuffer none = renderer.render(shape, {}, noFootage, nullptr, backdrop);
    const auto pixel = [&](const ParticleInstance& q) {
        float px = 0, py = 0;
        EXPECT_TRUE(seq.camera().project(render::Vec3f(q.position), px, py));
        EXPECT_TRUE(px >= 0 && py >= 0 && px < o.width && py < o.height);
        return size_t(py) * size_t(o.width) + size_t(px);
    };
    const size_t hidden = pixel(inside), shown = pixel(below);
    ASSERT_GT(none.volume[hidden * 4 + 3], 0.95f) << "the deck is opaque there";
    EXPECT_LT(both.mainAlpha[hidden], 0.05f) << "funnel.A, the funnel's matte as seen: held out by the deck";
    EXPECT_GT(both.mainAlpha[shown], 0.5f);
    double hiddenDiff = 0, shownDiff = 0;
    for (int k = 0; k < 3; ++k) {
        hiddenDiff = std::fmax(hiddenDiff, std::fabs(both.beauty[hidden * 4 + k] - none.beauty[hidden * 4 + k]));
        shownDiff = std::fmax(shownDiff, std::fabs(both.beauty[shown * 4 + k] - none.beauty[shown * 4 + k]));
    }
    EXPECT_LT(hiddenDiff, 0.01) << "the wall cloud in front of the particle covers it";
    EXPECT_GT(shownDiff, 0.05) << "the particle in front of the deck shows";
    EXPECT_EQ(both.depth[hidden], none.depth[hidden]) << "Z: the deck's, nearer than the particle";
    EXPECT_LT(both.depth[shown], none.depth[shown]) << "Z: the particle's";
}

// ground.texture plate under the matched view: the preview's ground is the plate projected through
// the plate's camera, as the render's (render::plateColourAt): a ground pixel that the funnel does
// not shadow shows the plate's pixel; without a plate the procedural ground.
TEST(SpritePreview, TheGroundUnderTheMatchedViewTakesThePlatesColour) {
    const std::string dir = (std::filesystem::temp_directory_path() /
                             ("tornado_preview_plate_" + std::to_string(::getpid()))).string();
    std::filesystem::create_directories(dir);
    PreviewOptions o = smallPreview();
    deckParams(o.layers).enabled = false;
    o.camera.autoFrame = false;
    o.camera.position = {0, 30, 800};
    o.camera.lookAt = {0, 20, 0};
    // A plate twice the preview's size whose red grows to the right and green downwards.
    ImageF img(2 * o.width, 2 * o.height, 3);
    for (int y = 0; y < img.height(); ++y)
        for (int x = 0; x < img.width(); ++x) {
            img.at(x, y, 0) = float(x) / float(img.width());
            img.at(x, y, 1) = float(y) / float(img.height());
            img.at(x, y, 2) = 0.3f;
        }
    writeImage8(dir + "/plate.0001.png", img);
    o.plate.footagePath = dir + "/plate.####.png";
    o.plate.workingWidth = img.width();
    o.plate.camera = o.camera;
    PreviewSequence seq(o, testing::syntheticFit(8));
    const render::Framebuffer fb = seq.render(1);
    Footage clip(o.plate.footagePath, [&] {
        FootageOptions fo;
        fo.workingWidth = img.width();
        return fo;
    }());
    const ImageF plate = render::framePlate(clip, 1);
    const render::Camera plateCamera(o.camera, plate.width(), plate.height(), BBox3{});
    o.plate = PlateInput{};
    PreviewSequence procedural(o, testing::syntheticFit(8));
    const render::Framebuffer fields = procedural.render(1);
    int matched = 0, darker = 0, ground = 0, differs = 0;
    for (int y = o.height / 2 + 4; y < o.height; ++y)
        for (int x = 0; x < o.width; ++x) {
            const size_t i = size_t(y) * size_t(o.width) + size_t(x);
            if (fb.volume[i * 4 + 3] > 0.f) continue;  // particles in front
            const render::Ray ray = seq.camera().generateRay(float(x) + 0.5f, float(y) + 0.5f);
            if (!(ray.dir.y < 0)) continue;
            const render::Vec3f p = ray.at(-ray.origin.y / ray.dir.y);
            render::Vec3f want;
            ASSERT_TRUE(render::plateColourAt(plate, plateCamera, p, want));
            ++ground;
            bool same = true;
            for (int c = 0; c < 3; ++c) same = same && std::fabs(fb.beauty[i * 4 + c] - want[c]) < 1e-4f;
            matched += same;
            darker += !same && fb.beauty[i * 4] <= want.x + 1e-6f && fb.beauty[i * 4 + 1] <= want.y + 1e-6f;
            differs += std::fabs(fields.beauty[i * 4] - want.x) > 0.02f;
        }
    ASSERT_GT(ground, 1000);
    EXPECT_EQ(matched + darker, ground) << "the plate, or the plate in the funnel's shadow";
    EXPECT_GT(matched, 0.8 * ground);
    EXPECT_GT(differs, 0.8 * ground) << "without a plate the procedural ground";
    std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace tornado::preview

namespace tornado::preview {
namespace {

TEST(FootageView, WorldPointsSampleTheMatchedFitPixel) {
    // A 40x30 image whose red channel encodes x and green encodes y; a fit at 80x60 (scale 0.5).
    ImageF img(40, 30, 3);
    for (int y = 0; y < 30; ++y)
        for (int x = 0; x < 40; ++x) {
            img.at(x, y, 0) = float(x) / 40.f;
            img.at(x, y, 1) = float(y) / 30.f;
        }
    FootageView v;
    v.image = &img;
    v.metersPerPixel = 2;
    v.fitWidth = 80;
    v.bottomRow = 50;
    v.scaleX = v.scaleY = 0.5;
    // Fit pixel (61, 21) centre -> image pixel (30, 10) centre; world X = (61 - 40) * 2, Y = (50 - 21) * 2.
    const render::Vec3f c = v.colourAt(Vec3{(61.0 - 40.0) * 2, (50.0 - 21.0) * 2, 123});
    EXPECT_NEAR(c.x, 30.f / 40.f, 1e-5);
    EXPECT_NEAR(c.y, 10.f / 30.f, 1e-5);
}

}  // namespace
}  // namespace tornado::preview
