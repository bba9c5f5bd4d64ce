// tornado_tree_compare REF OUT [--exclude REL]...: do two output folders of `tornadovdb run` hold
// the same results? Used by the kill-and-resume and SLURM farm tests.
//
// Both folders must hold the same files (stage stamps included). Any other hidden file is a
// temporary left behind and fails the comparison. Contents are compared by what they mean, not
// their bytes where the bytes legitimately differ between two runs:
//   .vdb   file and grid metadata, transforms, and every active value (OpenVDB writes a random
//          UUID into each file's header, so the bytes always differ)
//   images every subimage's spec and pixels in the file's own format, and every header
//          attribute except the timings (DateTime, names containing "seconds")
//   .json  parsed, timing keys (names containing "seconds" or "speedup") left out
//   .md    lines, with the numbers of table columns that hold times ("render s", "speed-up")
//          masked
//   stamps (.stage.json) present in both; their contents name absolute paths and mtimes, which
//          differ between folders by design
//   others bytes
// Exit 0 when equal, 1 when not (each difference printed), 2 on usage errors.
#include <OpenImageIO/imageio.h>

#include <openvdb/openvdb.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

int differences = 0;

void report(const std::string& what) {
    ++differences;
    if (differences <= 40) std::cout << "tree_compare: " << what << "\n";
}

std::string readBytes(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::ostringstream os;
    os << in.rdbuf();
    return os.str();
}

bool isTiming(const std::string& name) {
    std::string n = name;
    std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return n.find("seconds") != std::string::npos || n.find("speedup") != std::string::npos || n == "datetime";
}

// ---- JSON -----------------------------------------------------------------------------------
json withoutTimings(const json& j) {
    if (j.is_object()) {
        json o = json::object();
        for (auto it = j.begin(); it != j.end(); ++it)
            if (!isTiming(it.key())) o[it.key()] = withoutTimings(it.value());
        return o;
    }
    if (j.is_array()) {
        json a = json::array();
        for (const auto& v : j) a.push_back(withoutTimings(v));
        return a;
    }
    return j;
}

void compareJson(const std::string& rel, const fs::path& a, const fs::path& b) {
    json ja, jb;
    try {
        ja = json::parse(readBytes(a));
        jb = json::parse(readBytes(b));
    } catch (const std::exception& e) {
        report(rel + ": not valid JSON: " + e.what());
        return;
    }
    const json pa = withoutTimings(ja), pb = withoutTimings(jb);
    if (pa != pb) {
        const json patch = json::diff(pa, pb);
        report(rel + ": JSON differs: " + patch.dump().substr(0, 400));
    }
}

// ---- Markdown (compare summary): mask the numbers in columns whose header names a time ------
std::vector<std::string> maskedMarkdown(const std::string& text) {
    std::vector<std::string> lines;
    std::istringstream in(text);
    std::string line;
    std::vector<bool> timingColumn;
    static const std::regex number("[-+]?[0-9]*\\.?[0-9]+([eE][-+]?[0-9]+)?");
    while (std::getline(in, line)) {
        if (line.rfind('|', 0) != 0) {
            timingColumn.clear();
            lines.push_back(line);
            continue;
        }
        std::vector<std::string> cells;
        std::stringstream ss(line.substr(1));
        std::string cell;
        while (std::getline(ss, cell, '|')) cells.push_back(cell);
        if (timingColumn.empty()) {  // a table's header row: "preview s", "speed-up", ...
            for (std::string c : cells) {
                while (!c.empty() && c.back() == ' ') c.pop_back();
                const bool unit = c.size() >= 2 && c.compare(c.size() - 2, 2, " s") == 0;
                timingColumn.push_back(unit || c.find("(s)") != std::string::npos || c.find("speed") != std::string::npos ||
                                       c.find("seconds") != std::string::npos || c.find("time") != std::string::npos ||
                                       c.find("fps") != std::string::npos);
            }
        }
        std::string out = "|";
        for (size_t i = 0; i < cells.size(); ++i)
            out += (i < timingColumn.size() && timingColumn[i] ? std::regex_replace(cells[i], number, "#") : cells[i]) +
                   "|";
        lines.push_back(out);
    }
    return lines;
}

void compareMarkdown(const std::string& rel, const fs::path& a, const fs::path& b) {
    const auto la = maskedMarkdown(readBytes(a)), lb = maskedMarkdown(readBytes(b));
    if (la.size() != lb.size()) {
        report(rel + ": " + std::to_string(la.size()) + " vs " + std::to_string(lb.size()) + " lines");
        return;
    }
    for (size_t i = 0; i < la.size(); ++i)
        if (la[i] != lb[i]) {
            report(rel + ": line " + std::to_string(i + 1) + " differs:\n  " + la[i] + "\n  " + lb[i]);
            return;
        }
}

// ---- images ---------------------------------------------------------------------------------
void compareImage(const std::string& rel, const fs::path& a, const fs::path& b) {
    auto ia = OIIO::ImageInput::open(a.string());
    auto ib = OIIO::ImageInput::open(b.string());
    if (!ia || !ib) {
        report(rel + ": cannot open as an image: " + OIIO::geterror());
        return;
    }
    for (int sub = 0;; ++sub) {
        const bool ha = ia->seek_subimage(sub, 0), hb = ib->seek_subimage(sub, 0);
        if (ha != hb) { report(rel + ": different numbers of subimages"); return; }
        if (!ha) break;
        const OIIO::ImageSpec sa = ia->spec(), sb = ib->spec();
        if (sa.width != sb.width || sa.height != sb.height || sa.nchannels != sb.nchannels ||
            sa.channelnames != sb.channelnames || sa.format != sb.format || sa.channelformats != sb.channelformats) {
            report(rel + ": subimage " + std::to_string(sub) + " has a different size, channels or format");
            return;
        }
        // Header attributes, timings aside.
        std::set<std::string> names;
        for (const auto& p : sa.extra_attribs) names.insert(p.name().string());
        for (const auto& p : sb.extra_attribs) names.insert(p.name().string());
        for (const auto& n : names) {
            if (isTiming(n)) continue;
            const OIIO::ParamValue* xa = sa.find_attribute(n);
            const OIIO::ParamValue* xb = sb.find_attribute(n);
            const std::string va = xa ? xa->get_string(1 << 20) : "<absent>";
            const std::string vb = xb ? xb->get_string(1 << 20) : "<absent>";
            if (va != vb) report(rel + ": header attribute " + n + ": " + va.substr(0, 200) + " vs " + vb.substr(0, 200));
        }
        // Pixels in the file's own formats (per-channel formats packed as stored).
        std::vector<unsigned char> pa(sa.image_bytes(true)), pb(sb.image_bytes(true));
        if (!ia->read_image(sub, 0, 0, sa.nchannels, OIIO::TypeDesc::UNKNOWN, pa.data()) ||
            !ib->read_image(sub, 0, 0, sb.nchannels, OIIO::TypeDesc::UNKNOWN, pb.data())) {
            report(rel + ": cannot read the pixels: " + ia->geterror() + ib->geterror());
            return;
        }
        if (pa != pb) {
            size_t first = 0;
            while (first < pa.size() && pa[first] == pb[first]) ++first;
            const size_t pixel = first / std::max<size_t>(1, sa.pixel_bytes(true));
            report(rel + ": subimage " + std::to_string(sub) + ": pixels differ (first at pixel " +
                   std::to_string(pixel % size_t(sa.width)) + "," + std::to_string(pixel / size_t(sa.width)) + ")");
        }
    }
}

// ---- VDB ------------------------------------------------------------------------------------
std::string metaString(const openvdb::MetaMap& m) {
    std::string s;
    for (auto it = m.beginMeta(); it != m.endMeta(); ++it) s += it->first + "=" + it->second->str() + "\n";
    return s;
}

template <class GridT>
bool compareTrees(const std::string& rel, const GridT& a, const GridT& b) {
    const auto& ta = a.tree();
    const auto& tb = b.tree();
    if (!(ta.background() == tb.background())) { report(rel + ": " + a.getName() + ": backgrounds differ"); return false; }
    if (ta.activeVoxelCount() != tb.activeVoxelCount() || ta.leafCount() != tb.leafCount() ||
        !ta.hasSameTopology(tb)) {
        report(rel + ": " + a.getName() + ": active voxels differ (" + std::to_string(ta.activeVoxelCount()) + " vs " +
               std::to_string(tb.activeVoxelCount()) + ")");
        return false;
    }
    auto acc = b.getConstAccessor();
    for (auto it = a.cbeginValueOn(); it; ++it) {
        if (!(acc.getValue(it.getCoord()) == *it)) {
            std::ostringstream os;
            os << rel << ": " << a.getName() << ": value at " << it.getCoord() << " differs (" << *it << " vs "
               << acc.getValue(it.getCoord()) << ")";
            report(os.str());
            return false;
        }
    }
    return true;
}

void compareVdb(const std::string& rel, const fs::path& a, const fs::path& b) {
    try {
        openvdb::io::File fa(a.string()), fb(b.string());
        fa.open(false);
        fb.open(false);
        if (metaString(*fa.getMetadata()) != metaString(*fb.getMetadata()))
            report(rel + ": file metadata differs:\n" + metaString(*fa.getMetadata()) + "vs\n" +
                   metaString(*fb.getMetadata()));
        const auto ga = fa.getGrids(), gb = fb.getGrids();
        if (ga->size() != gb->size()) { report(rel + ": different numbers of grids"); return; }
        for (size_t i = 0; i < ga->size(); ++i) {
            const openvdb::GridBase& x = *(*ga)[i];
            const openvdb::GridBase& y = *(*gb)[i];
            if (x.getName() != y.getName() || x.type() != y.type()) {
                report(rel + ": grid " + std::to_string(i) + ": " + x.getName() + "/" + x.type() + " vs " + y.getName() +
                       "/" + y.type());
                continue;
            }
            if (metaString(x) != metaString(y)) report(rel + ": grid " + x.getName() + ": metadata differs");
            if (!(x.constTransform() == y.constTransform())) report(rel + ": grid " + x.getName() + ": transforms differ");
            if (const auto fx = openvdb::GridBase::constGrid<openvdb::FloatGrid>((*ga)[i]))
                compareTrees(rel, *fx, *openvdb::GridBase::constGrid<openvdb::FloatGrid>((*gb)[i]));
            else if (const auto vx = openvdb::GridBase::constGrid<openvdb::Vec3SGrid>((*ga)[i]))
                compareTrees(rel, *vx, *openvdb::GridBase::constGrid<openvdb::Vec3SGrid>((*gb)[i]));
            else
                report(rel + ": grid " + x.getName() + " of type " + x.type() + " is not compared (add it)");
        }
    } catch (const std::exception& e) {
        report(rel + ": cannot read as a VDB: " + e.what());
    }
}

// ---- the trees ------------------------------------------------------------------------------
std::set<std::string> listFiles(const fs::path& root, const std::vector<std::string>& excludes) {
    std::set<std::string> files;
    for (auto it = fs::recursive_directory_iterator(root); it != fs::recursive_directory_iterator(); ++it) {
        const std::string rel = fs::relative(it->path(), root).generic_string();
        const bool excluded = std::any_of(excludes.begin(), excludes.end(), [&](const std::string& e) {
            return rel == e || rel.rfind(e + "/", 0) == 0;
        });
        if (excluded) {
            if (it->is_directory()) it.disable_recursion_pending();
            continue;
        }
        const std::string name = it->path().filename().string();
        if (name[0] == '.' && name != ".stage.json") {
            report(root.string() + ": hidden leftover (an unfinished temporary?): " + rel);
            if (it->is_directory()) it.disable_recursion_pending();
            continue;
        }
        if (it->is_regular_file()) files.insert(rel);
    }
    return files;
}

}  // namespace

int main(int argc, char** argv) {
    std::vector<std::string> args(argv + 1, argv + argc), excludes, roots;
    for (size_t i = 0; i < args.size(); ++i) {
        if (args[i] == "--exclude" && i + 1 < args.size()) excludes.push_back(args[++i]);
        else roots.push_back(args[i]);
    }
    if (roots.size() != 2 || !fs::is_directory(roots[0]) || !fs::is_directory(roots[1])) {
        std::cerr << "usage: tornado_tree_compare REF_DIR OUT_DIR [--exclude RELPATH]...\n";
        return 2;
    }
    openvdb::initialize();
    const fs::path ra(roots[0]), rb(roots[1]);
    const auto fa = listFiles(ra, excludes), fb = listFiles(rb, excludes);
    for (const auto& f : fa)
        if (!fb.count(f)) report("only in " + ra.string() + ": " + f);
    for (const auto& f : fb)
        if (!fa.count(f)) report("only in " + rb.string() + ": " + f);
    size_t compared = 0;
    for (const auto& rel : fa) {
        if (!fb.count(rel)) continue;
        const fs::path a = ra / rel, b = rb / rel;
        const std::string ext = a.extension().string();
        ++compared;
        if (a.filename() == ".stage.json") continue;
        if (ext == ".vdb") compareVdb(rel, a, b);
        else if (ext == ".exr" || ext == ".png" || ext == ".jpg" || ext == ".tif") compareImage(rel, a, b);
        else if (ext == ".json") compareJson(rel, a, b);
        else if (ext == ".md") compareMarkdown(rel, a, b);
        else if (readBytes(a) != readBytes(b)) report(rel + ": bytes differ");
    }
    if (differences) {
        std::cout << "tree_compare: " << differences << " difference(s) between " << ra.string() << " and "
                  << rb.string() << "\n";
        return 1;
    }
    std::cout << "tree_compare: " << compared << " files equal\n";
    return 0;
}
