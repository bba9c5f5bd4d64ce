// tornadovdb: one executable, one subcommand per pipeline stage.
#include <tbb/global_control.h>

#include <malloc.h>

#include <csignal>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>

#include "commands.h"
#include "tornado/core/error.h"
#include "tornado/core/interrupt.h"
#include "tornado/core/json_fields.h"
#include "tornado/core/log.h"
#include "tornado/scene/scene.h"

namespace tornado::cli {

Runner& selectedRunner() {
    static Runner runner;
    return runner;
}

void registerCommand(CLI::App& root, const std::string& name, const std::string& description,
                     const std::function<Runner(CLI::App&)>& add) {
    CLI::App* sub = root.add_subcommand(name, description);
    sub->footer(exitCodeHelp());
    auto runner = std::make_shared<Runner>(add(*sub));
    sub->callback([runner] { selectedRunner() = *runner; });
}

bool& checkOnly() {
    static bool check = false;
    return check;
}

int reportChecked(const std::string& command) {
    std::printf("tornadovdb %s: valid (--check: nothing was run or written)\n", command.c_str());
    return 0;
}

std::string helpFooter(const std::vector<std::string>& examples) {
    std::string text = "Examples:\n";
    for (const std::string& e : examples) text += "  " + e + "\n";
    return text + "\n" + exitCodeHelp();
}

std::string frameSpecHelp() { return "frames to use: 1-241, 1-90x2 (every 2nd), 5,7,9, 10- or all"; }

namespace {

std::vector<CLI::App*> commandsOf(CLI::App& app) {
    return app.get_subcommands([](CLI::App*) { return true; });
}

std::string commandList(CLI::App& app) {
    std::string list;
    for (CLI::App* c : commandsOf(app)) list += (list.empty() ? "" : ", ") + c->get_name();
    return list;
}

/// The arguments that are not flags (nor --threads' value): the command is one of them.
std::vector<std::string> positionals(int argc, char** argv) {
    std::vector<std::string> out;
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "--threads") {
            ++i;  // its value
            continue;
        }
        if (a.empty() || a[0] != '-') out.push_back(a);
    }
    return out;
}

bool asksForHelpOrVersion(int argc, char** argv) {
    for (int i = 1; i < argc; ++i) {
        const std::string a = argv[i];
        if (a == "-h" || a == "--help" || a == "--version") return true;
    }
    return false;
}

/// " (did you mean --spp?)" for an unknown flag, from the flags of `apps`.
std::string flagSuggestion(const std::string& arg, const std::vector<const CLI::App*>& apps) {
    const std::string flag = arg.substr(0, arg.find('='));
    std::vector<std::string> names;
    for (const CLI::App* a : apps)
        for (const CLI::Option* o : a->get_options()) {
            for (const std::string& l : o->get_lnames()) names.push_back("--" + l);
            for (const std::string& n : o->get_snames()) names.push_back("-" + n);
        }
    const std::string near = closestMatch(flag, names);
    return near.empty() ? "" : " (did you mean " + near + "?)";
}

}  // namespace

/// Before parsing: an unknown or missing command, named with the list of commands. Returns the
/// exit code, or -1 to go on.
int checkCommand(CLI::App& app, int argc, char** argv) {
    const std::vector<std::string> args = positionals(argc, argv);
    if (args.empty()) {
        if (asksForHelpOrVersion(argc, argv)) return -1;
        std::fprintf(stderr, "tornadovdb: error: no command given; the commands are: %s (tornadovdb --help)\n",
                     commandList(app).c_str());
        return int(ExitCode::Usage);
    }
    std::vector<std::string> names;
    for (CLI::App* c : commandsOf(app)) names.push_back(c->get_name());
    // A command among them: anything else wrong (a mistyped global flag with a value) is for the
    // parser to name.
    for (const std::string& a : args)
        if (std::find(names.begin(), names.end(), a) != names.end()) return -1;
    const std::string& cmd = args.front();
    const std::string near = closestMatch(cmd, names);
    std::fprintf(stderr, "tornadovdb: error: unknown command '%s'%s; the commands are: %s (tornadovdb --help)\n",
                 cmd.c_str(), near.empty() ? "" : (" (did you mean '" + near + "'?)").c_str(), commandList(app).c_str());
    return int(ExitCode::Usage);
}

/// A CLI11 parse error as `tornadovdb <command>: error: ...`, with a "did you mean" for unknown
/// flags; help and version requests print and return 0.
int reportParseError(CLI::App& app, const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);
    std::string command = "tornadovdb";
    std::vector<const CLI::App*> scopes{&app};
    for (CLI::App* sub : app.get_subcommands()) {
        command += " " + sub->get_name();
        scopes.push_back(sub);
    }
    std::string message = e.what();
    if (dynamic_cast<const CLI::ExtrasError*>(&e)) {
        message.clear();
        const std::vector<std::string> rest = app.remaining(true);
        const CLI::App* last = scopes.back();
        const bool takesSet = last != &app && last->get_option_no_throw("--set") != nullptr;
        for (size_t i = 0; i < rest.size(); ++i) {
            const std::string& arg = rest[i];
            const bool isFlag = arg.size() > 1 && arg[0] == '-';
            std::string hint = isFlag ? flagSuggestion(arg, scopes) : "";
            // Another stage's flag given to a command that takes scene values: its --set.
            const std::string flag = arg.substr(0, arg.find('='));
            const std::string key = isFlag && takesSet ? sceneKeyOfFlag(flag) : "";
            if (!key.empty()) {
                std::string value = "VALUE";
                if (arg.find('=') != std::string::npos) value = arg.substr(arg.find('=') + 1);
                else if (i + 1 < rest.size() && rest[i + 1].rfind("-", 0) != 0) value = rest[++i];
                hint = " (a scene value: --set " + shellQuote(key + "=" + value) + ")";
            }
            message += (message.empty() ? "" : "; ") + std::string(isFlag ? "unknown flag " : "unexpected argument ") +
                       arg + hint;
        }
        if (message.empty()) message = e.what();
    }
    std::fprintf(stderr, "%s: error: %s\nRun '%s --help' for the flags.\n", command.c_str(), message.c_str(),
                 command.c_str());
    return int(ExitCode::Usage);
}

}  // namespace tornado::cli

int main(int argc, char** argv) {
    using namespace tornado;
    // Past a file-size limit (ulimit -f, a batch system's RLIMIT_FSIZE) the kernel would kill us
    // with SIGXFSZ mid-write; ignored, the write fails with EFBIG instead, so the writer reports
    // the file, removes its temporary and the process exits 4 like on a full disk.
    std::signal(SIGXFSZ, SIG_IGN);
    // Ctrl-C, kill, a batch system's time limit: stop at the next safe point and unwind, so the
    // outputs being written and the run's claim are removed (interrupt.h).
    installInterruptHandlers();
    // Every frame allocates and frees its grids (tens of MB of 2 KB leaf nodes and multi-MB
    // tables): glibc would give the freed pages back to the kernel and fault them in again for the
    // next frame (~10 % of a cache's CPU time in page faults). Freed memory is kept for reuse
    // instead (it never exceeds the largest frame's, which the memory budget bounds).
    mallopt(M_MMAP_THRESHOLD, 256 << 20);
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
    CLI::App app{"tornadovdb: tornado motion synthesis from video footage.\n"
                 "Footage -> silhouettes -> fitted revolute funnel -> 3D shape and motion -> VDB caches\n"
                 "(fBm dust density, vortex wind) -> volume renders and sprite previews (EXR).",
                 "tornadovdb"};
    app.set_version_flag("--version", std::string("tornadovdb ") + TORNADO_VERSION);
    int threads = 0;
    app.add_option("--threads", threads, "worker threads (0 = all cores)")->check(CLI::NonNegativeNumber);
    app.add_flag("--quiet,-q", LogConfig::quiet(), "only warnings and errors on stderr");
    app.add_flag("--verbose,-v", LogConfig::verbose(), "debug logging on stderr");
    app.add_flag("--check", cli::checkOnly(),
                 "parse the command line and validate the scene it names with its --set values (run, init, and "
                 "cache/render/preview SCENE), then exit: nothing runs, nothing is written");
    app.require_subcommand(1);
    app.fallthrough();
    app.footer(exitCodeHelp());

    cli::addRunCommand(app);
    cli::addInitCommand(app);
    cli::addSynthCommand(app);
    cli::addSegmentCommand(app);
    cli::addFitCommand(app);
    cli::addShapeCommand(app);
    cli::addExtendCommand(app);
    cli::addPlateCommand(app);
    cli::addCacheCommand(app);
    cli::addRenderCommand(app);
    cli::addPreviewCommand(app);
    cli::addCompareCommand(app);
    cli::addExportCommand(app);
    cli::addKeysCommand(app);

    std::string command = "tornadovdb";
    if (const int rc = cli::checkCommand(app, argc, argv); rc >= 0) return rc;
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return cli::reportParseError(app, e);
    }
    for (CLI::App* sub : app.get_subcommands()) command += " " + sub->get_name();
    // The commands that read a scene validate it themselves under --check; the others have
    // nothing to validate past their flags.
    if (cli::checkOnly() && !app.get_subcommands().empty()) {
        const std::string name = app.get_subcommands().front()->get_name();
        if (name != "run" && name != "init" && name != "cache" && name != "render" && name != "preview")
            return cli::reportChecked(name);
    }

    std::unique_ptr<tbb::global_control> threadLimit;
    if (threads > 0)
        threadLimit = std::make_unique<tbb::global_control>(
            tbb::global_control::max_allowed_parallelism, size_t(threads));
    // Whatever failed once a signal arrived failed because of it (an encoder killed with the
    // process group, a stage stopped half-way): said as the interruption it is.
    const auto interruptedExit = [&] {
        std::fflush(stdout);
        std::fprintf(stderr,
                     "%s: interrupted by %s: stopped; its unfinished files are removed (run it again to "
                     "finish the work)\n",
                     command.c_str(), signalName(interruptSignal()).c_str());
        return 128 + interruptSignal();
    };
    try {
        int rc = cli::selectedRunner() ? cli::selectedRunner()() : int(ExitCode::Usage);
        if (interrupted()) rc = interruptedExit();
            // Every output is complete and renamed by now: skip tearing down the process's libraries
            // and thread pools (OpenVDB, TBB, OpenEXR, Embree), which only frees memory the kernel
            // frees anyway. Sanitizer builds exit normally so the leak checker runs.
#if !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
        std::fflush(nullptr);
        std::_Exit(rc);
#endif
        return rc;
    } catch (const Error& e) {
        if (interrupted()) return interruptedExit();
        std::fprintf(stderr, "%s: error: %s\n", command.c_str(), e.what());
        return int(e.code());
    } catch (const std::bad_alloc&) {
        if (interrupted()) return interruptedExit();
        std::fprintf(stderr, "%s: error: out of memory\n", command.c_str());
        return int(ExitCode::Resource);
    } catch (const std::exception& e) {
        if (interrupted()) return interruptedExit();
        std::fprintf(stderr, "%s: internal error: %s\n", command.c_str(), e.what());
        return int(ExitCode::Internal);
    }
}
