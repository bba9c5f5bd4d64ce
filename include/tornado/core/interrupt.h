#pragma once
/// \file interrupt.h
/// SIGINT and SIGTERM stop a command cleanly. The handler only records the signal (the one thing
/// a handler may safely do besides write(2)); long loops poll interrupted() and throw Interrupted
/// at a safe point (a frame, a tile, a leaf), so the stack unwinds and every temporary file and
/// the run's claim are removed by their owners. `main` maps it to exit 128 + N (130 for SIGINT,
/// 143 for SIGTERM). A second signal while stopping ends the process at once.

#include <string>

#include "tornado/core/error.h"

namespace tornado {

/// Thrown at a safe point once SIGINT or SIGTERM arrived; code() is 128 + the signal.
struct Interrupted : Error {
    explicit Interrupted(int signal);
    int signal;
};

/// Installs the SIGINT and SIGTERM handlers (main, before any work).
void installInterruptHandlers();
/// The signal received (SIGINT, SIGTERM), or 0.
int interruptSignal();
inline bool interrupted() { return interruptSignal() != 0; }
/// Throws Interrupted when a signal arrived; cheap enough for every tile or leaf of a loop.
void throwIfInterrupted();
/// "SIGINT", "SIGTERM", or "signal N".
std::string signalName(int signal);

}  // namespace tornado
