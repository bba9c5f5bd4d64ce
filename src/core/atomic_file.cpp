#include "tornado/core/atomic_file.h"

#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "tornado/core/error.h"

namespace fs = std::filesystem;

namespace tornado {

const std::string& hostTag() {
    static const std::string tag = [] {
        char buf[256] = {};
        if (gethostname(buf, sizeof buf - 1) != 0) return std::string("host");
        std::string t;
        for (const char* c = buf; *c && *c != '.'; ++c)
            t += (std::isalnum(static_cast<unsigned char>(*c)) || *c == '-' || *c == '_') ? *c : '_';
        return t.empty() ? std::string("host") : t;
    }();
    return tag;
}

std::string temporaryOwnerTag() { return "tmp" + std::to_string(getpid()) + "@" + hostTag(); }

bool processIsRunning(long pid) {
    if (pid <= 0) return false;
    return kill(pid_t(pid), 0) == 0 || errno != ESRCH;
}

namespace {

/// Parses the owner tag of a hidden temporary's file name; false when the name is not one.
bool parseOwner(const std::string& name, long& pid, std::string& host) {
    if (name.size() < 2 || name[0] != '.') return false;
    const size_t at = name.rfind('@');
    if (at == std::string::npos) return false;
    const size_t tmp = name.rfind(".tmp", at);
    if (tmp == std::string::npos || tmp + 4 >= at) return false;
    const std::string digits = name.substr(tmp + 4, at - tmp - 4);
    if (digits.size() > 9 || !std::all_of(digits.begin(), digits.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); }))
        return false;
    const size_t dot = name.find('.', at);
    host = name.substr(at + 1, dot == std::string::npos ? std::string::npos : dot - at - 1);
    pid = std::stol(digits);
    return !host.empty();
}

size_t removeStale(const std::string& dir, bool recursive);

}  // namespace

AtomicFile::AtomicFile(std::string finalPath) : final_(std::move(finalPath)) {
    const fs::path p(final_);
    // Hidden name in the same folder (rename stays on one filesystem), extension kept last. The
    // owner (pid and host) is in the name so a later run can tell a dead writer's leftover from
    // a live one's file (removeStaleTemporaries).
    temp_ = (p.parent_path() / ("." + p.stem().string() + "." + temporaryOwnerTag() + p.extension().string())).string();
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
    const std::string probe = (fs::path(dir) / (".tornadovdb-write-test." + temporaryOwnerTag())).string();
    FILE* f = std::fopen(probe.c_str(), "wb");
    if (!f) throw OutputError("output folder " + dir + " is not writable: " + std::strerror(errno));
    std::fclose(f);
    fs::remove(probe, ec);
    // What a killed or interrupted writer of this machine left here goes before anything new is
    // written beside it (the folder's own files; `run` sweeps its whole tree).
    removeStale(dir, false);
}

namespace {

/// removeStaleTemporaries over `dir`'s own entries, or (recursive) everything under it.
size_t removeStale(const std::string& dir, bool recursive) {
    size_t removed = 0;
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) return 0;
    const pid_t self = getpid();
    for (fs::recursive_directory_iterator it(dir, ec), end; !ec && it != end; it.increment(ec)) {
        const std::string name = it->path().filename().string();
        std::error_code tec;
        const bool folder = it->is_directory(tec);
        if (folder && !recursive) it.disable_recursion_pending();
        long pid = 0;
        std::string host;
        if (!parseOwner(name, pid, host) || host != hostTag()) continue;
        if (folder) it.disable_recursion_pending();  // its files are the temporary's own
        else if (!it->is_regular_file(tec)) continue;
        // Alive (or not ours to signal) means a writer may still be at work: leave it.
        if (pid == self || pid <= 0 || processIsRunning(pid)) continue;
        if (folder ? fs::remove_all(it->path(), tec) > 0 : fs::remove(it->path(), tec)) ++removed;
    }
    return removed;
}

}  // namespace

size_t removeStaleTemporaries(const std::string& dir) { return removeStale(dir, true); }

std::string framePath(const std::string& dir, const std::string& prefix, int frame,
                      const std::string& ext) {
    char num[32];
    std::snprintf(num, sizeof num, "%04d", frame);
    return (fs::path(dir) / (prefix + "." + num + "." + ext)).string();
}

}  // namespace tornado
