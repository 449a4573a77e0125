#pragma once
// Scheduling of the calling thread for semmapd's pipeline threads (labelling, map writer,
// source feeder): what IngestConfig's worker_policy, worker_nice and worker_slice_ms ask for.
// Linux-specific; each call returns false when the kernel refuses, and the caller logs it.

namespace semmap::daemon {

/// Asks the fair scheduler (EEVDF, Linux ≥ 6.12, sched_setattr's sched_runtime) for time
/// slices of `slice_ms` for the calling thread, keeping its policy and nice value. A slice of
/// 0 or less leaves the kernel's default and returns true.
bool setThisThreadSlice(double slice_ms);

/// Moves the calling thread to SCHED_IDLE: it runs only on CPU time no normal thread wants,
/// and a normal thread that wakes preempts it at once (instead of waiting for the next
/// scheduler tick, 4 ms at HZ=250, or the end of a slice). Needs no privilege (a thread may
/// always lower its own priority).
bool setThisThreadIdle();

/// The calling thread's policy is SCHED_IDLE (for tests and log lines).
bool thisThreadIsIdle();

}  // namespace semmap::daemon
