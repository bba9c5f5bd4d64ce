// tornadovdb_fit_compare REF NEW [--min-iou 0.995]: did a change keep the analysis' results?
// REF and NEW are output folders of `tornadovdb fit CLIP --out DIR` (silhouettes in
// DIR/silhouettes/, fit in DIR/fit.json) or of `tornadovdb segment` (silhouettes in DIR/).
// Prints, for the frames both hold: how many silhouettes are identical, the IoU of each pair
// (lowest, and every frame below --min-iou), and, when both have a fit.json, how many frames'
// parameters are identical and the largest parameter and model-IoU differences.
// Exit 0 when every frame's silhouette IoU is at least --min-iou, 1 otherwise, 2 on usage errors.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <regex>
#include <string>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/core/image_io.h"
#include "tornado/fit/fit_io.h"

namespace fs = std::filesystem;
using namespace tornado;

namespace {

std::string silhouetteDir(const std::string& dir) {
    return fs::is_directory(fs::path(dir) / "silhouettes") ? (fs::path(dir) / "silhouettes").string() : dir;
}

std::map<int, std::string> silhouettes(const std::string& dir) {
    std::map<int, std::string> out;
    const std::regex name(R"(silhouette\.(\d+)\.png)");
    for (const auto& e : fs::directory_iterator(dir)) {
        std::smatch m;
        const std::string file = e.path().filename().string();
        if (std::regex_match(file, m, name)) out[std::stoi(m[1].str())] = e.path().string();
    }
    return out;
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: %s REF NEW [--min-iou 0.995]\n", argv[0]);
        return 2;
    }
    double minIoU = 0.995;
    for (int i = 3; i + 1 < argc; i += 2)
        if (std::string(argv[i]) == "--min-iou") minIoU = std::atof(argv[i + 1]);
    try {
        const auto ref = silhouettes(silhouetteDir(argv[1])), now = silhouettes(silhouetteDir(argv[2]));
        int both = 0, identical = 0, below = 0;
        double lowest = 1;
        int lowestFrame = 0;
        for (const auto& [frame, path] : ref) {
            const auto it = now.find(frame);
            if (it == now.end()) continue;
            const Mask a = readMask(path), b = readMask(it->second);
            ++both;
            if (a == b) {
                ++identical;
                continue;
            }
            const double iou = maskIoU(a, b);
            if (iou < lowest) lowest = iou, lowestFrame = frame;
            if (iou < minIoU) {
                ++below;
                std::printf("fit_compare: frame %d silhouette IoU %.4f < %.4f\n", frame, iou, minIoU);
            }
        }
        std::printf("fit_compare: silhouettes: %d frames in both (%zu in ref, %zu in new), %d identical, lowest IoU %.4f",
                    both, ref.size(), now.size(), identical, lowest);
        if (lowestFrame) std::printf(" (frame %d)", lowestFrame);
        std::printf(", %d below %.3f\n", below, minIoU);
        const fs::path fa = fs::path(argv[1]) / "fit.json", fb = fs::path(argv[2]) / "fit.json";
        if (fs::exists(fa) && fs::exists(fb)) {
            const FitSequence sa = readFitJson(fa.string()), sb = readFitJson(fb.string());
            std::map<int, const FitFrame*> byFrame;
            for (const FitFrame& f : sb.frames) byFrame[f.frame] = &f;
            int common = 0, same = 0;
            double maxParam = 0, maxIoU = 0;
            for (const FitFrame& f : sa.frames) {
                const auto it = byFrame.find(f.frame);
                if (it == byFrame.end()) continue;
                ++common;
                const std::vector<double> pa = f.params.pack(), pb = it->second->params.pack();
                double d = pa.size() == pb.size() ? 0 : INFINITY;
                for (size_t k = 0; k < pa.size() && k < pb.size(); ++k) d = std::max(d, std::abs(pa[k] - pb[k]));
                same += d == 0 && f.iou == it->second->iou && f.cost == it->second->cost;
                maxParam = std::max(maxParam, d);
                maxIoU = std::max(maxIoU, std::abs(f.iou - it->second->iou));
            }
            std::printf("fit_compare: fit.json: %d frames in both, %d identical (parameters, cost, IoU), largest "
                        "parameter difference %.3f px, largest model-IoU difference %.4f\n",
                        common, same, maxParam, maxIoU);
        }
        return below == 0 && both > 0 ? 0 : 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "fit_compare: %s\n", e.what());
        return 2;
    }
}
