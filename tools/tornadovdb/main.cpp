// tornadovdb: one executable, one subcommand per pipeline stage.
#include <tbb/global_control.h>

#include <csignal>

#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <memory>

#include "commands.h"
#include "tornado/core/error.h"
#include "tornado/core/log.h"

namespace tornado::cli {

Runner& selectedRunner() {
    static Runner runner;
    return runner;
}

void registerCommand(CLI::App& root, const std::string& name, const std::string& description,
                     const std::function<Runner(CLI::App&)>& add) {
    CLI::App* sub = root.add_subcommand(name, description);
    auto runner = std::make_shared<Runner>(add(*sub));
    sub->callback([runner] { selectedRunner() = *runner; });
}

std::string frameSpecHelp() { return "frames to use: 1-241, 1-90x2 (every 2nd), 5,7,9, 10- or all"; }

}  // namespace tornado::cli

int main(int argc, char** argv) {
    using namespace tornado;
    // Past a file-size limit (ulimit -f, a batch system's RLIMIT_FSIZE) the kernel would kill us
    // with SIGXFSZ mid-write; ignored, the write fails with EFBIG instead, so the writer reports
    // the file, removes its temporary and the process exits 4 like on a full disk.
    std::signal(SIGXFSZ, SIG_IGN);
    CLI::App app{"tornadovdb: tornado motion synthesis from video footage.\n"
                 "Footage -> silhouettes -> fitted revolute funnel -> 3D shape and motion -> VDB caches\n"
                 "(fBm dust density, vortex wind) -> volume renders and sprite previews (EXR).",
                 "tornadovdb"};
    app.set_version_flag("--version", std::string("tornadovdb ") + TORNADO_VERSION);
    int threads = 0;
    app.add_option("--threads", threads, "worker threads (0 = all cores)")->check(CLI::NonNegativeNumber);
    app.add_flag("--quiet,-q", LogConfig::quiet(), "only warnings and errors on stderr");
    app.add_flag("--verbose,-v", LogConfig::verbose(), "debug logging on stderr");
    app.require_subcommand(1);
    app.fallthrough();
    app.footer("Exit codes: 0 success, 2 usage, 3 bad input, 4 output not writable, "
               "5 refused (budget), 70 internal error.");

    cli::addRunCommand(app);
    cli::addSynthCommand(app);
    cli::addSegmentCommand(app);
    cli::addFitCommand(app);
    cli::addShapeCommand(app);
    cli::addExtendCommand(app);
    cli::addCacheCommand(app);
    cli::addRenderCommand(app);
    cli::addPreviewCommand(app);
    cli::addCompareCommand(app);

    std::string command = "tornadovdb";
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e) == 0 ? 0 : int(ExitCode::Usage);
    }
    for (CLI::App* sub : app.get_subcommands()) command += " " + sub->get_name();

    std::unique_ptr<tbb::global_control> threadLimit;
    if (threads > 0)
        threadLimit = std::make_unique<tbb::global_control>(
            tbb::global_control::max_allowed_parallelism, size_t(threads));
    try {
        const int rc = cli::selectedRunner() ? cli::selectedRunner()() : int(ExitCode::Usage);
        // Every output is complete and renamed by now: skip tearing down the process's libraries
        // and thread pools (OpenVDB, TBB, OpenEXR, Embree), which only frees memory the kernel
        // frees anyway. Sanitizer builds exit normally so the leak checker runs.
#if !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
        std::fflush(nullptr);
        std::_Exit(rc);
#endif
        return rc;
    } catch (const Error& e) {
        std::fprintf(stderr, "%s: error: %s\n", command.c_str(), e.what());
        return int(e.code());
    } catch (const std::bad_alloc&) {
        std::fprintf(stderr, "%s: error: out of memory\n", command.c_str());
        return int(ExitCode::Resource);
    } catch (const std::exception& e) {
        std::fprintf(stderr, "%s: internal error: %s\n", command.c_str(), e.what());
        return int(ExitCode::Internal);
    }
}
