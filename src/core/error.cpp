#include "tornado/core/error.h"

#include <cstdio>

namespace tornado {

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
