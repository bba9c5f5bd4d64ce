#pragma once
/// \file atomic_file.h
/// Write-to-temporary-then-rename, so a failure never leaves a file that looks finished.

#include <cstddef>
#include <string>

namespace tornado {

/// Holds a temporary path beside `finalPath`; `commit()` renames it into place. If the object is
/// destroyed without commit (an exception, a failed write) the temporary is removed.
class AtomicFile {
public:
    explicit AtomicFile(std::string finalPath);
    ~AtomicFile();
    AtomicFile(const AtomicFile&) = delete;
    AtomicFile& operator=(const AtomicFile&) = delete;

    /// Where to write. Same folder as the final path, hidden name
    /// (`.<stem>.tmp<pid>@<host><ext>`), keeps the extension so format-by-extension writers
    /// (OIIO) still pick the right format.
    const std::string& tempPath() const { return temp_; }
    const std::string& finalPath() const { return final_; }
    /// Renames the temporary onto the final path; throws OutputError on failure.
    void commit();

private:
    std::string final_, temp_;
    bool committed_ = false;
};

/// Writes `text` to `path` atomically; throws OutputError naming the path.
void writeTextFileAtomic(const std::string& path, const std::string& text);
/// Reads a whole text file; throws InputError naming the path when missing or unreadable.
std::string readTextFile(const std::string& path);
/// Creates `dir` (and parents) and checks that it is writable; throws OutputError otherwise. The
/// stale temporaries among its own files (removeStaleTemporaries, not recursive) are removed.
void ensureOutputDir(const std::string& dir);
/// Removes, anywhere under `dir`, the hidden temporaries (AtomicFile, temporary folders named
/// with temporaryOwnerTag()) and write probes left by processes of this machine that are no
/// longer running (a killed run); those of live processes and of other hosts (a farm on a
/// shared folder) are left alone. Returns how many.
size_t removeStaleTemporaries(const std::string& dir);
/// This machine's short host name, reduced to [A-Za-z0-9_-] (as it appears in temporaries' names).
const std::string& hostTag();
/// "tmp<pid>@<host>": the owner tag of this process's temporaries. A hidden file or folder named
/// `.<name>.<tag>[.<ext>]` is removed by removeStaleTemporaries once its process is gone.
std::string temporaryOwnerTag();
/// True when process `pid` of this machine is running (or exists and is not ours to signal).
bool processIsRunning(long pid);
/// `<dir>/<prefix>.<frame:04d>.<ext>`: the one helper for every per-frame output name.
std::string framePath(const std::string& dir, const std::string& prefix, int frame,
                      const std::string& ext);

}  // namespace tornado
