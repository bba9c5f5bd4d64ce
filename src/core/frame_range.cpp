#include "tornado/core/frame_range.h"

#include <algorithm>
#include <cctype>
#include <sstream>

#include "tornado/core/error.h"

namespace tornado {

namespace {

std::string trim(const std::string& s) {
    size_t a = 0, b = s.size();
    while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
    while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
    return s.substr(a, b - a);
}

int parseInt(const std::string& text, const std::string& spec) {
    if (text.empty() || !std::all_of(text.begin(), text.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); }))
        throw UsageError("frame spec '" + spec + "': '" + text +
                         "' is not a frame number (expected e.g. 1-241, 1-90x2, 5,7,9, 10- or all)");
    if (text.size() > 9) throw UsageError("frame spec '" + spec + "': frame number " + text + " is too large");
    return std::stoi(text);
}

}  // namespace

std::vector<int> parseFrameSpec(const std::string& specIn, int lastFrame, const std::string& what, int firstFrame) {
    const std::string spec = trim(specIn);
    std::vector<int> frames;
    if (spec.empty() || spec == "all") {
        for (int f = firstFrame; f <= lastFrame; ++f) frames.push_back(f);
        return frames;
    }
    std::stringstream ss(spec);
    std::string part;
    while (std::getline(ss, part, ',')) {
        part = trim(part);
        if (part.empty()) throw UsageError("frame spec '" + spec + "' has an empty item");
        int step = 1;
        const size_t xPos = part.find('x');
        std::string range = part;
        if (xPos != std::string::npos) {
            step = parseInt(part.substr(xPos + 1), spec);
            if (step < 1) throw UsageError("frame spec '" + spec + "': step must be >= 1");
            range = part.substr(0, xPos);
        }
        const size_t dash = range.find('-');
        int first, last;
        if (dash == std::string::npos) {
            first = last = parseInt(range, spec);
        } else {
            first = parseInt(range.substr(0, dash), spec);
            const std::string tail = range.substr(dash + 1);
            last = tail.empty() ? lastFrame : parseInt(tail, spec);
        }
        if (first < firstFrame)
            throw InputError("frame spec '" + spec + "' asks for frame " + std::to_string(first) + " but " +
                             what + " has frames " + std::to_string(firstFrame) + "-" + std::to_string(lastFrame));
        if (last < first)
            throw UsageError("frame spec '" + spec + "': range " + range + " ends before it starts");
        // The first frame of the range past the end is the one named (of 49-50 over 1-48: 49);
        // a stepped range whose frames all fall inside is fine.
        const int firstPast = first > lastFrame ? first : first + ((lastFrame - first) / step + 1) * step;
        if (last > lastFrame && firstPast <= last)
            throw InputError("frame spec '" + spec + "' asks for frame " + std::to_string(firstPast) + " but " +
                             what + " has frames " + std::to_string(firstFrame) + "-" + std::to_string(lastFrame));
        for (int f = first; f <= last; f += step) frames.push_back(f);
    }
    std::sort(frames.begin(), frames.end());
    frames.erase(std::unique(frames.begin(), frames.end()), frames.end());
    return frames;
}

std::string frameRangesText(const std::vector<int>& frames, const std::string& separator) {
    std::string out;
    for (size_t i = 0; i < frames.size();) {
        size_t j = i;
        while (j + 1 < frames.size() && frames[j + 1] == frames[j] + 1) ++j;
        out += (out.empty() ? "" : separator) + std::to_string(frames[i]) + (j > i ? "-" + std::to_string(frames[j]) : "");
        i = j + 1;
    }
    return out;
}

}  // namespace tornado
