// libFuzzer target: the fit.json loader must turn any bytes into a FitSequence or a
// tornado::InputError, never a crash or another exception.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "tornado/core/error.h"
#include "tornado/fit/fit_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string text(reinterpret_cast<const char*>(data), size);
    nlohmann::json j;
    try {
        j = nlohmann::json::parse(text);
    } catch (const nlohmann::json::exception&) {
        return 0;  // readFitJson reports this as InputError; covered by the unit tests
    }
    try {
        const tornado::FitSequence seq = tornado::fitFromJson(j, "/fuzz/fit.json");
        // Whatever validated must be usable: finite, positive heights, matching level counts.
        for (const auto& f : seq.frames) {
            if (!f.params.valid() || int(f.params.left.size()) != seq.segments + 1) __builtin_trap();
        }
        const tornado::FitSequence again = tornado::fitFromJson(tornado::fitToJson(seq), "/fuzz/fit.json");
        if (again.frames.size() != seq.frames.size()) __builtin_trap();
    } catch (const tornado::InputError&) {
    }
    return 0;
}
