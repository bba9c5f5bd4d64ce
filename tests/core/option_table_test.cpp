#include "tornado/core/option_table.h"

#include <gtest/gtest.h>

using namespace tornado;
using nlohmann::json;

namespace {

enum class Shade { Light, Dark };

const EnumNames& shadeNames() {
    static const EnumNames n("shade", {"light", "dark"});
    return n;
}

struct Inner {
    double gain = 0.5;
    std::vector<int> levels{1, 2};
};

struct Outer {
    int count = 3;
    double size = 1.5;
    bool on = false;
    Shade shade = Shade::Light;
    std::optional<double> threshold;
    Vec3 where{1, 2, 3};
    Inner inner;
    Inner merged;
};

const OptionTable<Inner>& innerTable() {
    static const OptionTable<Inner> t = [] {
        OptionTable<Inner> t("inner");
        t.value("gain", &Inner::gain, "a gain", {0.01, 0.99}, "--gain");
        t.value("levels", &Inner::levels, "levels", {1, 10});
        return t;
    }();
    return t;
}

const OptionTable<Outer>& outerTable() {
    static const OptionTable<Outer> t = [] {
        OptionTable<Outer> t("outer");
        t.value("count", &Outer::count, "a count", {1, 10}, "--count");
        t.value("size_m", &Outer::size, "a size", {0, 100}, "--size");
        t.value("on", &Outer::on, "a switch", {}, "--on");
        t.choice("shade", &Outer::shade, shadeNames(), "a shade", "--shade");
        t.value("threshold", &Outer::threshold, "optional", {0, 1});
        t.value("where", &Outer::where, "a point");
        t.section("inner", &Outer::inner, innerTable());
        t.merge(std::function<Inner&(Outer&)>([](Outer& o) -> Inner& { return o.merged; }), innerTable());
        t.check([](const Outer& o, const std::string& path, std::vector<std::string>& e) {
            if (o.on && o.count > 5) e.push_back(path + ": on needs count <= 5");
        });
        return t;
    }();
    return t;
}

std::vector<std::string> readErrors(const json& j, Outer& o) {
    JsonDiagnostics diag("test.json");
    outerTable().read(JsonFields(&j, "$", diag), o);
    return diag.errors();
}

bool anyHas(const std::vector<std::string>& v, const std::string& s) {
    for (const std::string& m : v)
        if (m.find(s) != std::string::npos) return true;
    return false;
}

}  // namespace

TEST(OptionTable, ReadsEveryKeyAndReportsEveryProblemWithItsPath) {
    Outer o;
    const json good = json::parse(R"({"count": 4, "size_m": 2.5, "on": true, "shade": "dark", "threshold": 0.25,
                                      "where": [4, 5, 6], "inner": {"gain": 0.25, "levels": [3]}, "gain": 0.75})");
    EXPECT_TRUE(readErrors(good, o).empty());
    EXPECT_EQ(o.count, 4);
    EXPECT_EQ(o.size, 2.5);
    EXPECT_TRUE(o.on);
    EXPECT_EQ(o.shade, Shade::Dark);
    EXPECT_EQ(*o.threshold, 0.25);
    EXPECT_EQ(o.where, (Vec3{4, 5, 6}));
    EXPECT_EQ(o.inner.gain, 0.25);
    EXPECT_EQ(o.inner.levels, std::vector<int>{3});
    EXPECT_EQ(o.merged.gain, 0.75) << "a merged table's keys sit at the outer level";

    Outer bad;
    const json j = json::parse(R"({"count": 11, "size_m": "big", "shade": "drak", "inner": {"gain": 2, "gian": 1},
                                   "cuont": 1})");
    const std::vector<std::string> e = readErrors(j, bad);
    EXPECT_EQ(e.size(), 6u);
    EXPECT_TRUE(anyHas(e, "$.count: expected a number in [1, 10], found 11"));
    EXPECT_TRUE(anyHas(e, "$.size_m: expected a number, found \"big\""));
    EXPECT_TRUE(anyHas(e, "$.shade: expected one of \"light\", \"dark\", found \"drak\" (did you mean \"dark\"?)"));
    EXPECT_TRUE(anyHas(e, "$.inner.gain: expected a number in [0.01, 0.99], found 2"));
    EXPECT_TRUE(anyHas(e, "$.inner.gian: unknown key (did you mean \"gain\"?)"));
    EXPECT_TRUE(anyHas(e, "$.cuont: unknown key (did you mean \"count\"?)"));
    EXPECT_EQ(bad.count, 3) << "a bad value leaves the default";
}

TEST(OptionTable, JsonRoundTripsThroughTheSameTable) {
    Outer o;
    o.count = 7;
    o.shade = Shade::Dark;
    o.inner.levels = {2, 4, 8};
    const json j = outerTable().toJson(o);
    EXPECT_EQ(j["shade"], "dark");
    EXPECT_TRUE(j["threshold"].is_null());
    EXPECT_EQ(j["inner"]["levels"], json::array({2, 4, 8}));
    EXPECT_TRUE(j.contains("gain")) << "merged keys are written at this level";
    Outer back;
    EXPECT_TRUE(readErrors(j, back).empty());
    EXPECT_EQ(outerTable().toJson(back), j);
}

TEST(OptionTable, ValidateNamesThePathTheValueTheRangeAndTheFlag) {
    Outer o;
    o.count = 0;
    o.inner.gain = 5;
    o.on = true;
    o.count = 8;
    const std::vector<std::string> e = outerTable().validate(o);
    ASSERT_EQ(e.size(), 2u) << testing::PrintToString(e);
    EXPECT_EQ(e[0], "outer.inner.gain 5 is outside [0.01, 0.99] (--gain)");
    EXPECT_EQ(e[1], "outer: on needs count <= 5");
    o.count = 0;
    o.inner.gain = 0.5;
    o.on = false;
    EXPECT_EQ(outerTable().validate(o), std::vector<std::string>{"outer.count 0 is outside [1, 10] (--count)"});
}

TEST(OptionTable, FlagEntriesParseTextAndIncludeNestedSections) {
    Outer o;
    std::vector<std::string> flags;
    for (const auto& e : outerTable().flagEntries()) flags.push_back(e.flag);
    EXPECT_EQ(flags, (std::vector<std::string>{"--count", "--size", "--on", "--shade", "--gain", "--gain"}))
        << "the section's and the merged table's --gain both appear (a command adds one of them)";
    for (const auto& e : outerTable().flagEntries()) {
        if (e.flag == "--shade") {
            e.parse(o, "dark");
            EXPECT_EQ(e.show(o), "dark");
            try {
                e.parse(o, "dim");
                FAIL() << "expected UsageError";
            } catch (const UsageError& ex) {
                EXPECT_EQ(std::string(ex.what()), "--shade 'dim' is not one of: light, dark");
            }
        }
        if (e.flag == "--count") {
            e.parse(o, "9");
            EXPECT_THROW(e.parse(o, "9x"), UsageError);
        }
    }
    EXPECT_EQ(o.shade, Shade::Dark);
    EXPECT_EQ(o.count, 9);
    const auto inner = outerTable().flagEntries()[4];
    inner.parse(o, "0.125");
    EXPECT_EQ(o.inner.gain, 0.125) << "a nested section's flag acts on the nested struct";
}

// An unsigned setting's range is checked as the others' are, read and validated, with whole
// bounds in full (a seed the EXR header stores as an int: [0, 2^31 - 1]).
TEST(OptionTable, UnsignedRangesAreReadAndValidatedWithBoundsInFull) {
    struct Seeded {
        uint64_t seed = 1;
    };
    OptionTable<Seeded> t("seeded");
    t.value("seed", &Seeded::seed, "a seed", {0, 2147483647}, "--seed");
    Seeded s;
    JsonDiagnostics diag("test.json");
    const json j = json::parse(R"({"seed": 3000000000})");
    t.read(JsonFields(&j, "$", diag), s);
    ASSERT_EQ(diag.errors().size(), 1u);
    EXPECT_EQ(diag.errors()[0], "$.seed: expected an integer in [0, 2147483647], found 3000000000");
    EXPECT_EQ(s.seed, 1u) << "a bad value leaves the default";
    s.seed = 3000000000ULL;
    const std::vector<std::string> e = t.validate(s);
    ASSERT_EQ(e.size(), 1u);
    EXPECT_EQ(e[0], "seeded.seed 3000000000 is outside [0, 2147483647] (--seed)");
    s.seed = 2147483647ULL;
    EXPECT_TRUE(t.validate(s).empty());
}
