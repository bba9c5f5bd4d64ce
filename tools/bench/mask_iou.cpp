// Compares a silhouette with a hand-checked mask (tools/bench/segment_eval.sh): prints
//   iou=<IoU> ours_top=<row> ours_foot=<row> truth_top=<row> truth_foot=<row>
// (rows 0-based from the top; -1 for an empty mask). Exit 0, 2 usage, 3 unreadable or
// differently sized masks.
// usage: mask_iou OURS.png TRUTH.png
#include <cstdio>
#include <exception>

#include "tornado/core/error.h"
#include "tornado/core/image_io.h"
#include "tornado/core/mask_rows.h"

int main(int argc, char** argv) {
    if (argc != 3) {
        std::fprintf(stderr, "usage: mask_iou OURS.png TRUTH.png\n");
        return 2;
    }
    try {
        const tornado::Mask ours = tornado::readMask(argv[1]), truth = tornado::readMask(argv[2]);
        if (ours.width() != truth.width() || ours.height() != truth.height()) {
            std::fprintf(stderr, "mask_iou: %s is %dx%d but %s is %dx%d; expected the same working size\n", argv[1],
                         ours.width(), ours.height(), argv[2], truth.width(), truth.height());
            return 3;
        }
        const tornado::MaskRows o = tornado::maskRows(ours), t = tornado::maskRows(truth);
        std::printf("iou=%.4f ours_top=%d ours_foot=%d truth_top=%d truth_foot=%d\n", tornado::maskIoU(ours, truth),
                    o.top, o.foot, t.top, t.foot);
        return 0;
    } catch (const tornado::InputError& e) {
        std::fprintf(stderr, "mask_iou: %s\n", e.what());
        return 3;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "mask_iou: internal error: %s\n", e.what());
        return 70;
    }
}
