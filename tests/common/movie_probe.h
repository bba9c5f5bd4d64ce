#pragma once
/// \file movie_probe.h
/// Reads a movie back for tests, through the ffmpeg tool: its size (ffprobe) and every frame
/// as 8-bit RGB. Header-only.

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace tornado::test {

/// A decoded movie: `frames` of width * height * 3 bytes each (empty when it could not be read).
struct DecodedMovie {
    int width = 0, height = 0;
    std::vector<std::vector<uint8_t>> frames;
};

inline std::string shellQuote(const std::string& s) {
    std::string q = "'";
    for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return q + "'";
}

/// Size by ffprobe, then every frame decoded to rgb24 (BT.709 tags honoured).
inline DecodedMovie decodeMovie(const std::string& path) {
    DecodedMovie m;
    const std::string probe = "ffprobe -v error -select_streams v:0 -show_entries stream=width,height -of csv=p=0 " +
                              shellQuote(path) + " 2>/dev/null";
    if (FILE* p = popen(probe.c_str(), "r")) {
        if (std::fscanf(p, "%d,%d", &m.width, &m.height) != 2) m.width = m.height = 0;
        pclose(p);
    }
    if (m.width <= 0 || m.height <= 0) return m;
    const std::string cmd = "ffmpeg -nostdin -v error -i " + shellQuote(path) +
                            " -vf scale=in_color_matrix=bt709:in_range=tv -f rawvideo -pix_fmt rgb24 - 2>/dev/null";
    FILE* p = popen(cmd.c_str(), "r");
    if (!p) return m;
    const size_t bytes = size_t(m.width) * m.height * 3;
    std::vector<uint8_t> buf(bytes);
    while (std::fread(buf.data(), 1, bytes, p) == bytes) m.frames.push_back(buf);
    pclose(p);
    return m;
}

/// PSNR (dB) of two 8-bit buffers of equal size (inf when identical).
inline double psnr8(const uint8_t* a, const uint8_t* b, size_t n) {
    double se = 0;
    for (size_t i = 0; i < n; ++i) se += (double(a[i]) - double(b[i])) * (double(a[i]) - double(b[i]));
    if (se == 0) return INFINITY;
    return 10 * std::log10(255.0 * 255.0 / (se / double(n)));
}

}  // namespace tornado::test
