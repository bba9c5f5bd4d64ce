#include "tornado/core/atomic_file.h"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "tornado/core/error.h"

namespace fs = std::filesystem;

namespace tornado {

AtomicFile::AtomicFile(std::string finalPath) : final_(std::move(finalPath)) {
    const fs::path p(final_);
    // Hidden name in the same folder (rename stays on one filesystem), extension kept last.
    temp_ = (p.parent_path() / ("." + p.stem().string() + ".tmp" + std::to_string(getpid()) +
                                p.extension().string()))
                .string();
}

AtomicFile::~AtomicFile() {
    if (!committed_) {
        std::error_code ec;
        fs::remove(temp_, ec);
    }
}

void AtomicFile::commit() {
    if (std::rename(temp_.c_str(), final_.c_str()) != 0)
        throw OutputError("cannot move " + temp_ + " to " + final_ + ": " + std::strerror(errno));
    committed_ = true;
}

void writeTextFileAtomic(const std::string& path, const std::string& text) {
    AtomicFile file(path);
    {
        std::ofstream out(file.tempPath(), std::ios::binary | std::ios::trunc);
        if (!out) throw OutputError("cannot write " + path + ": " + std::strerror(errno));
        out << text;
        out.flush();
        if (!out) throw OutputError("writing " + path + " failed (disk full?): " + std::strerror(errno));
    }
    file.commit();
}

std::string readTextFile(const std::string& path) {
    std::error_code ec;
    if (!fs::exists(path, ec)) throw InputError(path + ": no such file");
    if (fs::is_directory(path, ec)) throw InputError(path + ": is a folder, expected a file");
    std::ifstream in(path, std::ios::binary);
    if (!in) throw InputError(path + ": cannot open for reading: " + std::strerror(errno));
    std::ostringstream os;
    os << in.rdbuf();
    return os.str();
}

void ensureOutputDir(const std::string& dir) {
    std::error_code ec;
    if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
        throw OutputError("output folder " + dir + " exists and is not a folder");
    fs::create_directories(dir, ec);
    if (ec) throw OutputError("cannot create output folder " + dir + ": " + ec.message());
    // Permission bits do not tell the whole story (root, read-only mounts): try a real file.
    const std::string probe = (fs::path(dir) / (".tornadovdb-write-test." + std::to_string(getpid()))).string();
    FILE* f = std::fopen(probe.c_str(), "wb");
    if (!f) throw OutputError("output folder " + dir + " is not writable: " + std::strerror(errno));
    std::fclose(f);
    fs::remove(probe, ec);
}

std::string framePath(const std::string& dir, const std::string& prefix, int frame,
                      const std::string& ext) {
    char num[32];
    std::snprintf(num, sizeof num, "%04d", frame);
    return (fs::path(dir) / (prefix + "." + num + "." + ext)).string();
}

}  // namespace tornado
