#pragma once
/// \file run_lock.h
/// Many `run`s, one output folder. Each run records a *claim* in the folder
/// (`.tornadovdb-run.<pid>@<host>.json`: pid, host, start, command, frames, a hash of its
/// settings), kept fresh by a heartbeat while it lives and removed when it ends. Two runs
/// conflict unless both run the same settings over disjoint output frames (a farm's chunks); a
/// run without `--frames` or with `--prepare` claims the whole folder. On top of that,
/// whole-folder work (the analysis stages, resetting a per-frame stage, compare) is done by one
/// run at a time (FolderSection). A claim whose process is gone never blocks: on this host its
/// pid is checked (with its start time, against pid reuse), from another host its heartbeat
/// must be younger than lockStaleSeconds().

#include <memory>
#include <string>
#include <vector>

namespace tornado {

/// What a run is about to write in its output folder.
struct RunClaim {
    bool allFrames = true;    ///< the folder to itself (no --frames, or --prepare)
    std::vector<int> frames;  ///< else the output frames it writes, ascending
    std::string frameSpec;    ///< the frames as given, for messages ("all" with allFrames)
    std::string sceneKey;     ///< a hash of the resolved scene: other settings never share a folder
};

/// A run's claim on its output folder, held while the object lives.
class RunLock {
public:
    /// Claims `claim` in `dir` (an existing, writable folder). While another live run holds a
    /// conflicting claim it waits, saying once whom for (a warning), unless `wait` is false: then
    /// it throws BusyError naming the folder, the other run (pid, host, start, command, frames)
    /// and what to do. Claims of dead processes are taken over with a warning.
    RunLock(std::string dir, RunClaim claim, bool wait);
    ~RunLock();
    RunLock(const RunLock&) = delete;
    RunLock& operator=(const RunLock&) = delete;

    /// Whole-folder work, one run at a time: entered (waiting as the constructor does) when the
    /// first section opens, left when the last one closes; sections nest.
    class FolderSection {
    public:
        explicit FolderSection(RunLock* lock);  ///< a null lock: no-op
        ~FolderSection();
        FolderSection(const FolderSection&) = delete;
        FolderSection& operator=(const FolderSection&) = delete;

    private:
        RunLock* lock_;
    };

    /// The claim file of this run.
    std::string claimPath() const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

/// Seconds without a heartbeat after which a claim of another host counts as dead: the
/// environment variable TORNADO_LOCK_STALE_S, else 60. Heartbeats come every quarter of it.
double lockStaleSeconds();

}  // namespace tornado
