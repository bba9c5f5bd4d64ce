#pragma once
/// \file error.h
/// Typed exceptions thrown by library code and the exit codes `main` maps them to.
/// Library code never calls exit(); the CLI catches `tornado::Error` once.

#include <sstream>
#include <stdexcept>
#include <string>

namespace tornado {

/// Documented process exit codes (docs/usage.md, "Exit codes and messages").
enum class ExitCode : int {
    Success = 0,
    Usage = 2,      ///< bad command line: unknown flag, malformed value
    Input = 3,      ///< an input file is missing, unreadable, corrupt or has bad values
    Output = 4,     ///< an output could not be written (permissions, disk full)
    Resource = 5,   ///< refused before starting: the work would exceed a memory budget
    Busy = 6,       ///< refused before starting: another run is writing the same output (run --no-wait)
    Internal = 70,  ///< a bug: an internal invariant failed
};

/// Base of every exception the library throws on purpose.
class Error : public std::runtime_error {
public:
    Error(ExitCode code, const std::string& what) : std::runtime_error(what), code_(code) {}
    ExitCode code() const { return code_; }

private:
    ExitCode code_;
};

/// Bad command-line usage (unknown flag, malformed frame range, ...).
struct UsageError : Error {
    explicit UsageError(const std::string& w) : Error(ExitCode::Usage, w) {}
};
/// A problem with input data: names the file/frame/key, what was found and what was expected.
struct InputError : Error {
    explicit InputError(const std::string& w) : Error(ExitCode::Input, w) {}
};
/// An output could not be written.
struct OutputError : Error {
    explicit OutputError(const std::string& w) : Error(ExitCode::Output, w) {}
};
/// Work refused before it started because it would exceed a budget.
struct ResourceError : Error {
    explicit ResourceError(const std::string& w) : Error(ExitCode::Resource, w) {}
};
/// Work refused before it started because another process is writing the same outputs.
struct BusyError : Error {
    explicit BusyError(const std::string& w) : Error(ExitCode::Busy, w) {}
};
/// "<subject> needs about 1.23 GB<purpose>, over the 4.00 GB budget<advice>": the one wording of
/// every memory refusal (`purpose` and `advice` start with their own separator: " for its film",
/// "; use a smaller resolution").
std::string overBudgetMessage(const std::string& subject, double bytes, double budgetBytes,
                              const std::string& purpose = "", const std::string& advice = "");

/// The exit-code line of every command's --help: each ExitCode and what it means, in one place
/// (the README's exit-code table says the same).
std::string exitCodeHelp();

/// `s` as one word for a POSIX shell: as it is when it holds only characters no shell reads
/// specially, else in single quotes (a quote inside as '\''). For commands a message suggests.
std::string shellQuote(const std::string& s);

/// An internal invariant failed (a bug in tornadovdb).
struct InternalError : Error {
    explicit InternalError(const std::string& w) : Error(ExitCode::Internal, w) {}
};

namespace detail {
[[noreturn]] void checkFailed(const char* file, int line, const std::string& message);
template <class A, class B>
std::string checkMessage(const char* expr, const A& a, const B& b) {
    std::ostringstream os;
    os << expr << " (" << a << " vs " << b << ")";
    return os.str();
}
}  // namespace detail

}  // namespace tornado

/// Internal invariant checks (pbrt style): print both values, throw InternalError.
#define TORNADO_CHECK(cond)                                                                     \
    do {                                                                                        \
        if (!(cond)) ::tornado::detail::checkFailed(__FILE__, __LINE__, "CHECK(" #cond ")");   \
    } while (0)
/// Each operand is evaluated exactly once (copied into a local, as pbrt's CHECK_IMPL does), so a
/// check of `next()` or `i++` does what it says.
#define TORNADO_CHECK_OP(a, op, b)                                                                       \
    do {                                                                                                 \
        const auto tornadoCheckA_ = (a);                                                                 \
        const auto tornadoCheckB_ = (b);                                                                 \
        if (!(tornadoCheckA_ op tornadoCheckB_))                                                         \
            ::tornado::detail::checkFailed(                                                              \
                __FILE__, __LINE__,                                                                      \
                ::tornado::detail::checkMessage(#a " " #op " " #b, tornadoCheckA_, tornadoCheckB_));     \
    } while (0)
#define TORNADO_CHECK_EQ(a, b) TORNADO_CHECK_OP(a, ==, b)
#define TORNADO_CHECK_LT(a, b) TORNADO_CHECK_OP(a, <, b)
#define TORNADO_CHECK_LE(a, b) TORNADO_CHECK_OP(a, <=, b)
#define TORNADO_CHECK_GE(a, b) TORNADO_CHECK_OP(a, >=, b)
