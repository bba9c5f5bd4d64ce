// Every example the user is shown runs (issue 28: examples in --help and the README failed when
// copied): the command lines of each subcommand's --help ("Examples:"), every `--set PATH=VALUE`
// its flags' help gives, and the `tornadovdb ...` lines of the ```sh/```bash blocks of README.md
// and docs/*.md. Each is run with `tornadovdb --check`, which parses the command line and
// validates the scene it names with its --set values, running and writing nothing. Names that
// stand for the user's own files are replaced by real ones: a clip that does not exist by a
// synthetic clip, a scene that does not exist by scenes/default.json, relative paths of the
// checkout by absolute ones.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "../common/run_tool.h"
#include "../common/scratch_dir.h"

namespace fs = std::filesystem;
using tornado::test::contains;
using tornado::test::runTool;
using tornado::test::ToolRun;

namespace {

/// The checkout's top folder (tests/data/../..).
fs::path sourceRoot() { return fs::weakly_canonical(fs::path(TORNADO_TEST_DATA_DIR) / ".." / ".."); }

/// One example: its words as a shell would split them, and where it was found.
struct Example {
    std::vector<std::string> words;  ///< without the leading "tornadovdb"
    std::string where;
    std::string text;
};

/// Splits a command line as sh does for the forms examples use: blanks, '...' and "..." quotes,
/// a backslash before a character; a word starting with '#' ends the line (a comment).
std::vector<std::string> shellWords(const std::string& line) {
    std::vector<std::string> words;
    std::string word;
    bool inWord = false;
    for (size_t i = 0; i < line.size(); ++i) {
        const char c = line[i];
        if (c == ' ' || c == '\t') {
            if (inWord) words.push_back(word), word.clear(), inWord = false;
            continue;
        }
        if (c == '#' && !inWord) break;
        inWord = true;
        if (c == '\'') {
            const size_t end = line.find('\'', i + 1);
            word += line.substr(i + 1, end - i - 1);
            i = end == std::string::npos ? line.size() : end;
        } else if (c == '"') {
            size_t j = i + 1;
            for (; j < line.size() && line[j] != '"'; ++j) word += line[j] == '\\' && j + 1 < line.size() ? line[++j] : line[j];
            i = j;
        } else if (c == '\\' && i + 1 < line.size()) {
            word += line[++i];
        } else {
            word += c;
        }
    }
    if (inWord) words.push_back(word);
    return words;
}

/// `s` single-quoted for the shell.
std::string quoted(const std::string& s) {
    std::string out = "'";
    for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return out + "'";
}

/// The subcommands `tornadovdb --help` lists.
std::vector<std::string> subcommands() {
    const ToolRun r = runTool("--help");
    std::vector<std::string> out;
    std::istringstream in(r.out);
    std::string line;
    bool listing = false;
    while (std::getline(in, line)) {
        if (line.rfind("SUBCOMMANDS", 0) == 0 || line.rfind("Subcommands", 0) == 0) {
            listing = true;
            continue;
        }
        if (!listing) continue;
        if (line.empty() || line[0] != ' ') {
            if (!out.empty()) break;
            continue;
        }
        const std::vector<std::string> w = shellWords(line);
        if (!w.empty()) out.push_back(w.front());
    }
    return out;
}

/// The `tornadovdb ...` lines of `text` (a --help text, or the shell blocks of a Markdown file),
/// with a backslash at a line's end joining the next.
void commandLines(const std::string& text, const std::string& where, std::vector<Example>& out) {
    std::istringstream in(text);
    std::string line;
    int number = 0;
    while (std::getline(in, line)) {
        ++number;
        while (!line.empty() && line.back() == '\\') {
            std::string next;
            if (!std::getline(in, next)) break;
            ++number;
            line = line.substr(0, line.size() - 1) + " " + next;
        }
        const size_t start = line.find_first_not_of(" \t$");
        if (start == std::string::npos || line.compare(start, 11, "tornadovdb ") != 0) continue;
        Example e;
        e.text = line.substr(start);
        e.words = shellWords(e.text);
        e.words.erase(e.words.begin());
        e.where = where + ":" + std::to_string(number);
        out.push_back(e);
    }
}

/// The shell blocks (```sh, ```bash, ```console) of a Markdown file, other lines blanked so line
/// numbers stay the file's.
std::string shellBlocks(const fs::path& md) {
    std::ifstream in(md);
    std::string line, out;
    bool inShell = false, inFence = false;
    while (std::getline(in, line)) {
        const size_t s = line.find_first_not_of(' ');
        const bool fence = s != std::string::npos && line.compare(s, 3, "```") == 0;
        if (fence && !inFence) {
            const std::string lang = line.substr(s + 3);
            inFence = true;
            inShell = lang == "sh" || lang == "bash" || lang == "shell" || lang == "console";
            out += "\n";
            continue;
        }
        if (fence && inFence) {
            inFence = inShell = false;
            out += "\n";
            continue;
        }
        out += (inShell ? line : std::string()) + "\n";
    }
    return out;
}

/// The `PATH=VALUE` examples of a --help text (dotted scene keys: render.samples=64), each as
/// the --set it stands for; an upper-case placeholder value (shape.shot=N) as a number.
std::vector<std::string> setExamples(const std::string& help) {
    static const std::regex assignment(R"(\b([a-z_]+(?:\.[a-z_]+)+)=(\[[^\]\s]*\]|[^\s,;)]+))");
    std::vector<std::string> out;
    for (std::sregex_iterator it(help.begin(), help.end(), assignment), end; it != end; ++it) {
        std::string value = (*it)[2];
        while (!value.empty() && (value.back() == '.' || value.back() == '\'')) value.pop_back();
        if (std::regex_match(value, std::regex("[A-Z]+"))) value = "1";
        out.push_back((*it)[1].str() + "=" + value);
    }
    return out;
}

class DocExamples : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        dir_ = new tornado::test::ScratchDir("tornado_doc_examples");
        const ToolRun r = runTool("-q synth --out " + quoted(clipDir().string()) + " --size 64 --height 48 --frames 48");
        ASSERT_EQ(r.code, 0) << r.both;
    }
    static void TearDownTestSuite() {
        delete dir_;
        dir_ = nullptr;
    }
    static fs::path clipDir() { return fs::path(dir_->path()) / "clip"; }

    /// The example's words with the user's own files replaced (see the file comment).
    static std::vector<std::string> substituted(std::vector<std::string> words) {
        static const std::set<std::string> movies{".mp4", ".mov", ".avi", ".gif", ".mkv", ".m4v"};
        static const std::set<std::string> sceneCommands{"run", "cache", "render", "preview", "init"};
        size_t command = 0;
        while (command < words.size() && words[command].rfind("-", 0) == 0) command += words[command] == "--threads" ? 2 : 1;
        for (size_t i = 0; i < words.size(); ++i) {
            std::string& w = words[i];
            if (w.rfind("-", 0) == 0 || i == command) continue;
            const fs::path inTree = sourceRoot() / w;
            std::error_code ec;
            if (fs::path(w).is_relative() && fs::exists(inTree, ec)) {
                w = inTree.string();
                continue;
            }
            // The positional input right after the command: the user's clip or scene.
            const bool input = i == command + 1 && command < words.size() && sceneCommands.count(words[command]) +
                                                                                 (words[command] == "segment") +
                                                                                 (words[command] == "fit");
            std::string ext = fs::path(w).extension().string();
            for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
            if (!input || fs::exists(w, ec)) continue;
            if (movies.count(ext) || w.find('#') != std::string::npos) w = (clipDir() / "clip.mp4").string();
            else if (ext == ".json") w = (sourceRoot() / "scenes" / "default.json").string();
        }
        return words;
    }

    /// Runs every example with --check; a failure names the example, where it is and what it said.
    static void expectAllValid(const std::vector<Example>& examples) {
        for (const Example& e : examples) {
            std::string args = "--check";
            for (const std::string& w : substituted(e.words)) args += " " + quoted(w);
            const ToolRun r = runTool(args);
            EXPECT_EQ(r.code, 0) << e.where << ": `" << e.text << "` does not run as shown (exit " << r.code
                                 << ", checked as tornadovdb " << args << "):\n"
                                 << r.both;
        }
    }

    static tornado::test::ScratchDir* dir_;
};
tornado::test::ScratchDir* DocExamples::dir_ = nullptr;

}  // namespace

// Every subcommand shows examples, and each of them, and each --set its flags' help shows,
// parses and validates.
TEST_F(DocExamples, EveryHelpExampleAndSetValueIsValid) {
    const std::vector<std::string> commands = subcommands();
    ASSERT_GE(commands.size(), 10u) << runTool("--help").out;
    std::vector<Example> lines, sets;
    for (const std::string& cmd : commands) {
        const ToolRun help = runTool(cmd + " --help");
        ASSERT_EQ(help.code, 0) << help.both;
        const size_t before = lines.size();
        commandLines(help.out, cmd + " --help", lines);
        EXPECT_GT(lines.size(), before) << cmd << " --help shows no example command line";
        for (size_t i = before; i < lines.size(); ++i)
            EXPECT_TRUE(!lines[i].words.empty() && lines[i].words.front() == cmd)
                << lines[i].where << ": an example of another command: " << lines[i].text;
        for (const std::string& s : setExamples(help.out))
            sets.push_back({{"run", "scenes/default.json", "--set", s}, cmd + " --help", "--set " + s});
    }
    EXPECT_FALSE(sets.empty()) << "no --set example found in any --help";
    expectAllValid(lines);
    expectAllValid(sets);
}

// The shell examples of the README and of every page under docs/.
TEST_F(DocExamples, EveryReadmeAndDocsShellExampleIsValid) {
    std::vector<fs::path> pages{sourceRoot() / "README.md"};
    std::error_code ec;
    for (fs::directory_iterator it(sourceRoot() / "docs", ec), end; !ec && it != end; it.increment(ec))
        if (it->path().extension() == ".md") pages.push_back(it->path());
    std::vector<Example> lines;
    for (const fs::path& page : pages)
        commandLines(shellBlocks(page), fs::relative(page, sourceRoot()).string(), lines);
    ASSERT_FALSE(lines.empty()) << "no `tornadovdb ...` line in a shell block of README.md or docs/*.md";
    expectAllValid(lines);
}

// The check itself refuses what a run would: a bad --set, an unknown flag, a bad --out.
TEST_F(DocExamples, CheckRefusesWhatARunWould) {
    const std::string scene = quoted((sourceRoot() / "scenes" / "default.json").string());
    ToolRun r = runTool("--check run " + scene + " --set density.octaves=5");
    EXPECT_EQ(r.code, 3) << r.both;
    EXPECT_TRUE(contains(r.err, "did you mean \"density.fbm.octaves\"")) << r.err;
    r = runTool("--check run " + scene + " --frames 49-50");
    EXPECT_EQ(r.code, 3) << r.both;
    r = runTool("--check render --vdb x.vdb --out x.tif");
    EXPECT_EQ(r.code, 2) << r.both;
    r = runTool("--check cache --fit f.json --out o --voxel-sise 2");
    EXPECT_EQ(r.code, 2) << r.both;
    const fs::path out = fs::path(dir_->path()) / "checked";
    r = runTool("--check run " + scene + " --set render.samples=16 --out " + quoted(out.string()));
    EXPECT_EQ(r.code, 0) << r.both;
    EXPECT_FALSE(fs::exists(out)) << "--check wrote its output folder";
    r = runTool("--check init " + quoted((clipDir() / "clip.mp4").string()) + " --out " + quoted(out.string()));
    EXPECT_EQ(r.code, 0) << r.both;
    EXPECT_FALSE(fs::exists(out)) << "--check init wrote the scene";
}
