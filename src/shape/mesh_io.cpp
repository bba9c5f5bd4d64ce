// OBJ and ASCII PLY for the lofted funnel mesh, written atomically.
#include <array>
#include <cctype>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>

#include "tornado/core/atomic_file.h"
#include "tornado/core/error.h"
#include "tornado/shape/funnel_shape.h"

namespace tornado {

namespace {

std::string lowerExtension(const std::string& path) {
    std::string ext = std::filesystem::path(path).extension().string();
    for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
    return ext;
}

// Micrometre precision in metres: plenty for a funnel hundreds of metres tall.
void appendVertex(std::string& out, const char* prefix, const Vec3& v) {
    char buf[128];
    std::snprintf(buf, sizeof buf, "%s%.6f %.6f %.6f\n", prefix, v.x, v.y, v.z);
    out += buf;
}

std::string objText(const TriangleMesh& mesh, const std::string& comment) {
    std::string out = "# tornadovdb funnel mesh (metres, Y up)\n";
    if (!comment.empty()) out += "# " + comment + "\n";
    for (const Vec3& v : mesh.vertices) appendVertex(out, "v ", v);
    char buf[96];
    for (const auto& t : mesh.triangles) {
        std::snprintf(buf, sizeof buf, "f %d %d %d\n", t[0] + 1, t[1] + 1, t[2] + 1);
        out += buf;
    }
    return out;
}

std::string plyText(const TriangleMesh& mesh, const std::string& comment) {
    std::string out = "ply\nformat ascii 1.0\ncomment tornadovdb funnel mesh (metres, Y up)\n";
    if (!comment.empty()) out += "comment " + comment + "\n";
    out += "element vertex " + std::to_string(mesh.vertices.size()) +
           "\nproperty float x\nproperty float y\nproperty float z\n";
    out += "element face " + std::to_string(mesh.triangles.size()) +
           "\nproperty list uchar int vertex_indices\nend_header\n";
    for (const Vec3& v : mesh.vertices) appendVertex(out, "", v);
    char buf[96];
    for (const auto& t : mesh.triangles) {
        std::snprintf(buf, sizeof buf, "3 %d %d %d\n", t[0], t[1], t[2]);
        out += buf;
    }
    return out;
}

[[noreturn]] void badLine(const std::string& path, int line, const std::string& found,
                          const std::string& expected) {
    throw InputError(path + ":" + std::to_string(line) + ": found " + found + ", expected " + expected);
}

void checkFace(const std::string& path, int line, const std::array<int, 3>& t, size_t vertexCount) {
    for (int i : t)
        if (i < 0 || size_t(i) >= vertexCount)
            badLine(path, line, "vertex index " + std::to_string(i),
                    "an index of one of the " + std::to_string(vertexCount) + " vertices");
}

TriangleMesh parseObj(const std::string& path, const std::string& text) {
    TriangleMesh mesh;
    std::istringstream in(text);
    std::string line;
    for (int n = 1; std::getline(in, line); ++n) {
        std::istringstream ls(line);
        std::string tag;
        ls >> tag;
        if (tag == "v") {
            Vec3 v;
            if (!(ls >> v.x >> v.y >> v.z)) badLine(path, n, "\"" + line + "\"", "v x y z");
            mesh.vertices.push_back(v);
        } else if (tag == "f") {
            std::array<int, 3> t{};
            if (!(ls >> t[0] >> t[1] >> t[2])) badLine(path, n, "\"" + line + "\"", "f a b c (triangles)");
            for (int& i : t) --i;
            checkFace(path, n, t, mesh.vertices.size());
            mesh.triangles.push_back(t);
        }
    }
    return mesh;
}

TriangleMesh parsePly(const std::string& path, const std::string& text) {
    std::istringstream in(text);
    std::string line, word;
    size_t vertices = 0, faces = 0;
    int n = 0;
    while (std::getline(in, line)) {
        ++n;
        std::istringstream ls(line);
        ls >> word;
        if (n == 1 && word != "ply") badLine(path, n, "\"" + line + "\"", "\"ply\"");
        if (word == "format" && line.find("ascii") == std::string::npos)
            badLine(path, n, "\"" + line + "\"", "format ascii 1.0");
        if (word == "element") {
            std::string kind;
            size_t count = 0;
            ls >> kind >> count;
            (kind == "vertex" ? vertices : faces) = count;
        }
        if (word == "end_header") break;
    }
    TriangleMesh mesh;
    for (size_t i = 0; i < vertices; ++i, ++n) {
        Vec3 v;
        if (!(in >> v.x >> v.y >> v.z)) badLine(path, n + 1, "a short vertex list", "x y z");
        mesh.vertices.push_back(v);
    }
    for (size_t i = 0; i < faces; ++i, ++n) {
        int count = 0;
        std::array<int, 3> t{};
        if (!(in >> count >> t[0] >> t[1] >> t[2]) || count != 3)
            badLine(path, n + 1, "a short or non-triangle face list", "3 a b c");
        checkFace(path, n + 1, t, mesh.vertices.size());
        mesh.triangles.push_back(t);
    }
    return mesh;
}

}  // namespace

void writeMesh(const std::string& path, const TriangleMesh& mesh, const std::string& comment) {
    const std::string ext = lowerExtension(path);
    if (ext != ".obj" && ext != ".ply")
        throw OutputError(path + ": found extension \"" + ext + "\", expected .obj or .ply");
    writeTextFileAtomic(path, ext == ".obj" ? objText(mesh, comment) : plyText(mesh, comment));
}

TriangleMesh readMesh(const std::string& path) {
    const std::string ext = lowerExtension(path);
    if (ext != ".obj" && ext != ".ply")
        throw InputError(path + ": found extension \"" + ext + "\", expected .obj or .ply");
    const std::string text = readTextFile(path);
    return ext == ".obj" ? parseObj(path, text) : parsePly(path, text);
}

}  // namespace tornado
