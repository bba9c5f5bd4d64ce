// Rigid path and spine control: interpolation, application to a funnel, JSON and its errors.
#include "tornado/motion/motion.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"

namespace tornado {
namespace {

constexpr double kPi = 3.14159265358979323846;

FunnelShape straightFunnel() {
    std::vector<CrossSection> s;
    for (int k = 0; k <= 4; ++k) s.push_back({{10, 100.0 * k, 0}, 20.0 + 10 * k});
    return FunnelShape::fromSections(s);
}

Motion sampleMotion() {
    Motion m;
    m.path.keys = {{1, {0, 0, 0}, 0}, {11, {100, 0, 50}, 90}, {31, {100, 0, 250}, 90}, {41, {0, 0, 0}, 0}};
    m.spine.keys = {{1, {{0, 0}, {1, 0}, {2, 0}, {3, 0}, {4, 0}}}, {21, {{0, 0}, {0, 5}, {0, 10}, {0, 15}, {0, 20}}}};
    return m;
}

std::string errorOf(const nlohmann::json& j) {
    try {
        motionFromJson(j);
    } catch (const InputError& e) {
        return e.what();
    }
    return "(no error)";
}

TEST(RigidPath, ExactAtKeysSmoothBetweenHeldOutside) {
    const Motion m = sampleMotion();
    for (const PathKey& k : m.path.keys) {
        const PathKey at = m.path.at(k.frame);
        EXPECT_EQ(at.translate, k.translate) << "frame " << k.frame;
        EXPECT_EQ(at.rotateYDeg, k.rotateYDeg) << "frame " << k.frame;
    }
    EXPECT_EQ(m.path.at(-5).translate, m.path.keys.front().translate);
    EXPECT_EQ(m.path.at(100).rotateYDeg, 0);
    // Between keys: inside the neighbourhood of the keys and C1 across key 11.
    const PathKey mid = m.path.at(6);
    EXPECT_GT(mid.translate.x, 0);
    EXPECT_LT(mid.translate.x, 100);
    const double h = 1e-4;
    const double before = (m.path.at(11).translate.z - m.path.at(11 - h).translate.z) / h;
    const double after = (m.path.at(11 + h).translate.z - m.path.at(11).translate.z) / h;
    EXPECT_NEAR(before, after, 1e-2);
    EXPECT_NEAR(before, (250.0 - 0) / (31 - 1), 1e-2) << "Catmull-Rom tangent at key 11";
    // A single key is constant; no keys is the identity.
    RigidPath one;
    one.keys = {{5, {1, 2, 3}, 45}};
    EXPECT_EQ(one.at(0).translate, Vec3(1, 2, 3));
    EXPECT_EQ(RigidPath{}.at(3).translate, Vec3{});
}

TEST(ApplyMotion, TranslatesAndRotatesAboutThePivotKeepingRadii) {
    const FunnelShape f = straightFunnel();
    Motion m;
    m.path.keys = {{1, {5, 0, -7}, 90}};
    const FunnelShape g = applyMotion(f, m, 1);
    ASSERT_EQ(g.sections().size(), f.sections().size());
    for (size_t k = 0; k < f.sections().size(); ++k) {
        // (10, y, 0) rotated 90 deg about +Y takes +X to -Z: (0, y, -10), then translated.
        EXPECT_NEAR(g.sections()[k].centre.x, 0 + 5, 1e-9);
        EXPECT_NEAR(g.sections()[k].centre.z, -10 - 7, 1e-9);
        EXPECT_NEAR(g.sections()[k].centre.y, f.sections()[k].centre.y, 1e-12);
        EXPECT_EQ(g.sections()[k].radius, f.sections()[k].radius);
    }
    m.path.pivot = {10, 0, 0};  // rotating about the funnel's own axis leaves it in place
    const FunnelShape h = applyMotion(f, m, 1);
    EXPECT_NEAR(h.sections()[2].centre.x, 15, 1e-9);
    EXPECT_NEAR(h.sections()[2].centre.z, -7, 1e-9);
    EXPECT_EQ(applyMotion(f, Motion{}, 3).sections()[3].centre, f.sections()[3].centre);
}

TEST(ApplyMotion, SpineOffsetsMoveEachLevel) {
    const FunnelShape f = straightFunnel();
    Motion m;
    m.spine.keys = sampleMotion().spine.keys;
    const FunnelShape a = applyMotion(f, m, 1), b = applyMotion(f, m, 21);
    for (size_t k = 0; k < 5; ++k) {
        EXPECT_NEAR(a.sections()[k].centre.x - f.sections()[k].centre.x, double(k), 1e-9) << "level " << k;
        EXPECT_NEAR(a.sections()[k].centre.z, 0, 1e-9);
        EXPECT_NEAR(b.sections()[k].centre.x - f.sections()[k].centre.x, 0, 1e-9) << "level " << k;
        EXPECT_NEAR(b.sections()[k].centre.z, 5.0 * k, 1e-9) << "level " << k;
    }
    // Between keys the offsets blend; with fewer offsets than levels they are interpolated in height.
    EXPECT_GT(applyMotion(f, m, 11).sections()[4].centre.z, 1);
    Motion coarse;
    coarse.spine.keys = {{1, {{0, 0}, {10, 0}}}};
    EXPECT_NEAR(applyMotion(f, coarse, 1).sections()[2].centre.x, 10 + 5, 1e-9);
}

TEST(MotionJson, RoundTripsThroughTheSceneFormat) {
    const nlohmann::json j = nlohmann::json::parse(R"({
        "path": {"pivot": [1, 0, 2], "keys": [{"frame": 1, "translate": [0, 0, 0], "rotate_y_deg": 0},
                                              {"frame": 50, "translate": [300, 0, 20], "rotate_y_deg": 30}]},
        "spine": {"keys": [{"frame": 1, "offsets": [[0, 0], [5, -2], [10, 3]]}]}})");
    const Motion m = j.get<Motion>();
    ASSERT_EQ(m.path.keys.size(), size_t(2));
    EXPECT_EQ(m.path.pivot, Vec3(1, 0, 2));
    EXPECT_EQ(m.path.keys[1].translate, Vec3(300, 0, 20));
    EXPECT_EQ(m.path.keys[1].rotateYDeg, 30);
    ASSERT_EQ(m.spine.keys[0].offsets.size(), size_t(3));
    EXPECT_EQ(m.spine.keys[0].offsets[1][1], -2);
    const nlohmann::json back = m;
    EXPECT_EQ(motionToJson(motionFromJson(back)), back);
    EXPECT_TRUE(motionFromJson(nlohmann::json::object()).empty());
}

// scenes/motion/path_and_spine.json, the example docs/usage.md documents: every key as written, exact at the keys.
TEST(MotionJson, TheDocumentedExampleFileDoesWhatTheReadmeSays) {
    const std::string path = std::string(TORNADO_TEST_DATA_DIR) + "/../../scenes/motion/path_and_spine.json";
    const Motion m = motionFromJson(nlohmann::json::parse(readTextFile(path)), path + ": ");
    ASSERT_EQ(m.path.keys.size(), size_t(3));
    ASSERT_EQ(m.spine.keys.size(), size_t(3));
    const FunnelShape f = straightFunnel();  // 5 sections at x = 10, y = 0..400
    // Frame 48: the spine offsets (3 values over 5 levels: interpolated in height) first, then
    // the path: rotated 45 degrees about +Y round the pivot (the origin), translated (100, 0, -40).
    const FunnelShape moved = applyMotion(f, m, 48);
    const double c = std::cos(kPi / 4), s = std::sin(kPi / 4);
    const auto expect = [&](int level, double dx, double dz) {
        const double x = 10 + dx, z = dz;  // offset, then rotate (+Z towards +X) and translate
        EXPECT_NEAR(moved.sections()[size_t(level)].centre.x, c * x + s * z + 100, 1e-9) << "level " << level;
        EXPECT_NEAR(moved.sections()[size_t(level)].centre.z, -s * x + c * z - 40, 1e-9) << "level " << level;
        EXPECT_EQ(moved.sections()[size_t(level)].radius, f.sections()[size_t(level)].radius);
    };
    expect(0, 0, 0);
    expect(2, -10, 12);
    expect(4, -35, 30);
    expect(1, -5, 6);  // halfway between the first two offsets
    // Before the first key and after the last one the motion is held.
    EXPECT_EQ(applyMotion(f, m, -5).sections()[4].centre, applyMotion(f, m, 1).sections()[4].centre);
    EXPECT_EQ(applyMotion(f, m, 90).sections()[4].centre, moved.sections()[4].centre);
}

TEST(MotionJson, ErrorsNameTheKeyTheValueFoundAndExpected) {
    using nlohmann::json;
    std::string e = errorOf(json::parse(R"({"path": {"keys": [{"frame": 1, "rotate_y_deg": "abc"}]}})"));
    EXPECT_NE(e.find("motion.path.keys[0].rotate_y_deg: found \"abc\", expected"), std::string::npos) << e;
    e = errorOf(json::parse(R"({"path": {"keys": [{"frame": 1, "rotate_y": 3}]}})"));
    EXPECT_NE(e.find("motion.path.keys[0].rotate_y: found an unknown key"), std::string::npos) << e;
    EXPECT_NE(e.find("did you mean"), std::string::npos) << e;
    e = errorOf(json::parse(R"({"path": {"keys": [{"frame": 5}, {"frame": 5}]}})"));
    EXPECT_NE(e.find("motion.path.keys[1].frame: found 5"), std::string::npos) << e;
    e = errorOf(json::parse(R"({"path": {"keys": [{"frame": 1, "translate": [1, 2]}]}})"));
    EXPECT_NE(e.find("motion.path.keys[0].translate: found [1,2], expected an array of 3"), std::string::npos) << e;
    e = errorOf(json::parse(R"({"spine": {"keys": [{"frame": 1, "offsets": [[0, 0]]},
                                                  {"frame": 2, "offsets": [[0, 0], [1, 1]]}]}})"));
    EXPECT_NE(e.find("motion.spine.keys[1].offsets: found"), std::string::npos) << e;
    EXPECT_NE(e.find("expected an array of 1 [dx, dz] pairs"), std::string::npos) << e;
    e = errorOf(json::parse(R"({"spine": {"keys": [{"frame": 1, "offsets": [[0, "x"]]}]}})"));
    EXPECT_NE(e.find("motion.spine.keys[0].offsets[0]: found"), std::string::npos) << e;
    e = errorOf(json::parse(R"({"spine": {"keys": [{"offsets": [[0, 1]]}]}})"));
    EXPECT_NE(e.find("motion.spine.keys[0].frame: found nothing (missing key)"), std::string::npos) << e;
    e = errorOf(json::parse(R"({"paths": {}})"));
    EXPECT_NE(e.find("motion.paths: found an unknown key, expected \"path\""), std::string::npos) << e;
    e = errorOf(json::parse(R"([1, 2])"));
    EXPECT_NE(e.find("motion.: found [1,2], expected an object"), std::string::npos) << e;
}

}  // namespace
}  // namespace tornado
