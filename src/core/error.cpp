#include "tornado/core/error.h"

#include <cstdio>

namespace tornado {

std::string exitCodeHelp() {
    return "Exit codes: 0 success, 2 usage, 3 bad input, 4 output not writable, 5 refused (budget), "
           "6 another run holds the output folder (run --no-wait), 70 internal error, 130/143 interrupted "
           "(SIGINT/SIGTERM; unfinished files removed).";
}

std::string shellQuote(const std::string& s) {
    const bool plain = !s.empty() && s.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ"
                                                         "0123456789_./-+=:,@%") == std::string::npos;
    if (plain) return s;
    std::string out = "'";
    for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
    return out + "'";
}

std::string overBudgetMessage(const std::string& subject, double bytes, double budgetBytes, const std::string& purpose,
                              const std::string& advice) {
    char gb[2][32];
    std::snprintf(gb[0], sizeof gb[0], "%.2f", bytes / 1e9);
    std::snprintf(gb[1], sizeof gb[1], "%.2f", budgetBytes / 1e9);
    return subject + " needs about " + gb[0] + " GB" + purpose + ", over the " + gb[1] + " GB budget" + advice;
}

}  // namespace tornado

namespace tornado::detail {

void checkFailed(const char* file, int line, const std::string& message) {
    std::ostringstream os;
    os << file << ":" << line << ": " << message;
    throw InternalError(os.str());
}

}  // namespace tornado::detail
