#include "tornado/core/error.h"

namespace tornado::detail {

void checkFailed(const char* file, int line, const std::string& message) {
    std::ostringstream os;
    os << file << ":" << line << ": " << message;
    throw InternalError(os.str());
}

}  // namespace tornado::detail
