// Whether a stage's outputs are whole, before `run` trusts its stamp and skips it.
#include "stage_outputs.h"

#include <algorithm>
#include <filesystem>
#include <fstream>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/fit/fit_io.h"
#include "tornado/footage/footage.h"
#include "tornado/render/exr_output.h"
#include "tornado/render/volume_grid.h"

namespace fs = std::filesystem;

namespace tornado {

/// Why the PNG at `path` is not a whole file ("" when it is): its signature and end chunk.
static std::string pngProblem(const std::string& path) {
    static const unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    static const unsigned char kEnd[12] = {0, 0, 0, 0, 'I', 'E', 'N', 'D', 0xae, 0x42, 0x60, 0x82};
    std::ifstream in(path, std::ios::binary);
    unsigned char head[8] = {}, tail[12] = {};
    if (!in.read(reinterpret_cast<char*>(head), 8) || !std::equal(head, head + 8, kSignature))
        return path + ": not a PNG file";
    in.seekg(-12, std::ios::end);
    if (!in.read(reinterpret_cast<char*>(tail), 12) || !std::equal(tail, tail + 12, kEnd))
        return path + ": the PNG has no end chunk (the file was cut short)";
    return "";
}

/// Why the output file at `path` is not whole ("" when it is, or when it is missing, which
/// a run takes as work not done yet): empty, cut short or unreadable, by the cheap test of its
/// format (an EXR's offset tables, a VDB's grid table, a PNG's end chunk).
std::string outputFileProblem(const std::string& path) {
    std::error_code ec;
    if (!fs::exists(path, ec)) return "";
    const auto size = fs::file_size(path, ec);
    if (ec) return path + ": cannot be read: " + ec.message();
    if (size == 0) return path + ": the file is empty";
    const std::string ext = fs::path(path).extension().string();
    if (ext == ".exr") return render::exrFileProblem(path);
    if (ext == ".vdb" || ext == ".nvdb") return render::vdbFileProblem(path);
    if (ext == ".png") return pngProblem(path);
    return "";
}

/// Why a stage's output file is missing or not whole ("" when it is there and whole).
std::string wholeFileProblem(const std::string& path) {
    std::error_code ec;
    if (!fs::exists(path, ec)) return path + " is missing";
    return outputFileProblem(path);
}

/// Why the synthetic footage stage's outputs are not whole ("" when they are): the clip must
/// hold every frame its settings ask for (two runs racing on one folder once left 22 of 48).
std::string footageProblem(const Scene& scene) {
    const std::string& clip = scene.footagePath;
    if (const std::string why = wholeFileProblem(clip); !why.empty()) return why;
    const std::string truth = (fs::path(clip).parent_path() / "truth.json").string();
    if (!fs::exists(truth)) return truth + " is missing";
    try {
        const Footage all(clip, FootageOptions{});
        const size_t found = all.frameNumbers().size(), expected = size_t(scene.synthetic->frames);
        if (found != expected)
            return clip + " has " + std::to_string(found) + " frames, its settings ask for " + std::to_string(expected) +
                   " (footage.synthetic.frames)";
    } catch (const Error& e) {
        return clip + " cannot be read (" + e.what() + ")";
    }
    return "";
}

/// Why the segment stage's outputs are not whole ("" when they are): a whole silhouette for
/// every frame of the selection, the report, the histogram and the clip's look.
std::string segmentProblem(const std::string& dir, const std::vector<int>& frames) {
    for (const char* name : {"segment_report.json", "histogram.png", "look.json"})
        if (const std::string why = wholeFileProblem((fs::path(dir) / name).string()); !why.empty()) return why;
    for (int f : frames)
        if (const std::string why = wholeFileProblem(framePath(dir, "silhouette", f, "png")); !why.empty())
            return why + " (frame " + std::to_string(f) + ")";
    return "";
}

/// Why fit.json is not whole ("" when it is): readable, with every frame of the selection.
std::string fitProblem(const std::string& fitJson, const std::vector<int>& frames) {
    if (const std::string why = wholeFileProblem(fitJson); !why.empty()) return why;
    try {
        const FitSequence seq = readFitJson(fitJson);
        if (seq.frames.size() != frames.size())
            return fitJson + " has " + std::to_string(seq.frames.size()) + " frames, the clip's selection " +
                   std::to_string(frames.size());
    } catch (const Error& e) {
        return std::string(e.what());
    }
    return "";
}

}  // namespace tornado
