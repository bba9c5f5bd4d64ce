#include "tornado/core/image_module.h"

#include <dlfcn.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <mutex>

#include "tornado/core/error.h"

namespace tornado::imageio {
namespace {

constexpr const char* kFile = "libtornadovdb_oiio.so";

std::filesystem::path executableDir() {
    std::error_code ec;
    const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
    return ec ? std::filesystem::path() : exe.parent_path();
}

const Module* load() {
    std::vector<std::filesystem::path> dirs;
    if (const char* env = std::getenv("TORNADO_MODULE_DIR"); env && *env) dirs.emplace_back(env);
    dirs.push_back(executableDir());
#ifdef TORNADO_MODULE_BUILD_DIR
    dirs.emplace_back(TORNADO_MODULE_BUILD_DIR);
#endif
#ifdef TORNADO_MODULE_INSTALL_DIR
    dirs.emplace_back(TORNADO_MODULE_INSTALL_DIR);
#endif
    std::string tried;
    for (const auto& dir : dirs) {
        if (dir.empty()) continue;
        const std::filesystem::path file = dir / kFile;
        std::error_code ec;
        tried += (tried.empty() ? "" : ", ") + file.string();
        if (!std::filesystem::exists(file, ec)) continue;
        void* handle = dlopen(file.c_str(), RTLD_NOW | RTLD_LOCAL);
        if (!handle) throw InternalError(std::string("cannot load the image module ") + file.string() + ": " + dlerror());
        using Entry = const Module* (*)();
        auto entry = reinterpret_cast<Entry>(dlsym(handle, "tornadovdb_image_module"));
        if (!entry) throw InternalError(file.string() + " is not a tornadovdb image module (no entry point)");
        const Module* m = entry();
        if (!m || m->abi != kAbi)
            throw InternalError(file.string() + " is from another tornadovdb build (interface " +
                                std::to_string(m ? m->abi : -1) + ", expected " + std::to_string(kAbi) + ")");
        return m;  // never unloaded: readers it made may outlive any scope
    }
    throw InternalError("the image module " + std::string(kFile) + " (OpenImageIO) was not found; looked for " +
                        tried + " (set TORNADO_MODULE_DIR to its folder)");
}

}  // namespace

const Module& module() {
    static std::once_flag once;
    static const Module* m = nullptr;
    static std::string failure;
    std::call_once(once, [] {
        try {
            m = load();
        } catch (const InternalError& e) {
            failure = e.what();
        }
    });
    if (!m) throw InternalError(failure);
    return *m;
}

}  // namespace tornado::imageio
