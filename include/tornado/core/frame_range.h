#pragma once
/// \file frame_range.h
/// Frame selections as users type them: "1-241", "1-90x2", "5,7,9", "10-" (to the end), "all".

#include <string>
#include <vector>

namespace tornado {

/// Parses a frame spec into sorted unique frame numbers within [firstFrame, lastFrame] (clips
/// count from 1; image sequences may start elsewhere, e.g. 1001). An open range "10-" runs to
/// lastFrame. Throws UsageError for malformed specs and InputError
/// (naming `what`, e.g. the clip) when a requested frame lies outside [1, lastFrame].
std::vector<int> parseFrameSpec(const std::string& spec, int lastFrame,
                                const std::string& what = "the clip", int firstFrame = 1);

/// Frame numbers (ascending) as ranges, runs of consecutive frames as one: "3, 7-9, 12" (with
/// separator "," a frame spec: "3,7-9,12").
std::string frameRangesText(const std::vector<int>& frames, const std::string& separator = ", ");

}  // namespace tornado
