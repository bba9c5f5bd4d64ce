// libFuzzer target: the scene parser must turn any bytes into a Scene or a tornado::Error,
// never a crash, hang or other exception.
#include <cstddef>
#include <cstdint>
#include <string>

#include "tornado/core/error.h"
#include "tornado/scene/scene.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string text(reinterpret_cast<const char*>(data), size);
    try {
        const tornado::Scene s = tornado::parseScene(text, "/fuzz/scene.json");
        // A scene that parsed must serialise and parse back to the same effective scene.
        const tornado::Scene again = tornado::parseScene(s.toJson().dump(), "/fuzz/scene.json");
        if (again.toJson() != s.toJson()) __builtin_trap();
    } catch (const tornado::Error&) {
    }
    return 0;
}
