//! Thread scheduling: latency-critical threads (capture, tracking and the
//! datagram send) can run under SCHED_FIFO, background ones (recording,
//! the live view) are made nicer.
//!
//! Why: on a machine with few cores, a frame whose tracking thread is
//! woken while the recorder is compressing waits for the scheduler's next
//! decision, and those waits, not the tracking work, make the latency
//! tail (the daemon bench measured single waits of 6–70 ms under plain
//! CFS/EEVDF). A SCHED_FIFO thread preempts every normal thread as soon
//! as its frame arrives. It needs CAP_SYS_NICE (or root, or an rtprio
//! limit in /etc/security/limits.conf); without it the thread stays a
//! normal one and a warning says so. The kernel's RT throttling
//! (`/proc/sys/kernel/sched_rt_runtime_us`, 95 % by default) keeps a
//! runaway real-time thread from locking the machine up.

/// Niceness added to sink threads: recording and the live view yield the
/// CPU to capture, tracking and broadcast (they drop frames instead).
pub const SINK_THREAD_NICENESS: i32 = 10;

/// A SCHED_FIFO priority that suits a tracking daemon: above every normal
/// thread, below the kernel's threaded interrupt handlers (50 on
/// PREEMPT_RT kernels), so the camera's and network's interrupts still run.
pub const SUGGESTED_REALTIME_PRIORITY: u8 = 40;

/// Highest SCHED_FIFO priority Linux accepts.
pub const MAX_REALTIME_PRIORITY: u8 = 99;

/// Puts the calling thread under SCHED_FIFO at `priority` (1–99).
pub fn make_current_thread_realtime(priority: u8) -> Result<(), String> {
    use thread_priority::{
        RealtimeThreadSchedulePolicy, ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
    };
    if !(1..=MAX_REALTIME_PRIORITY).contains(&priority) {
        return Err(format!(
            "real-time priority {priority} is outside 1–{MAX_REALTIME_PRIORITY}"
        ));
    }
    let value = ThreadPriorityValue::try_from(priority).map_err(|e| e.to_string())?;
    thread_priority::set_thread_priority_and_policy(
        thread_priority::thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| format!("cannot set SCHED_FIFO priority {priority}: {e:?}"))
}

/// Like [`make_current_thread_realtime`], logging instead of failing: the
/// daemon runs either way, only its latency tail differs.
pub fn try_make_current_thread_realtime(priority: Option<u8>, role: &str) {
    let Some(priority) = priority else { return };
    match make_current_thread_realtime(priority) {
        Ok(()) => tracing::debug!("{role} thread runs SCHED_FIFO priority {priority}"),
        Err(e) => tracing::warn!(
            "{role} thread stays a normal thread: {e} (needs CAP_SYS_NICE or an rtprio limit)"
        ),
    }
}

/// What a latency-critical thread does first: pin itself to `cpu` and
/// turn real-time, each when asked, logging what the system refused.
pub fn apply_latency_settings(priority: Option<u8>, cpu: Option<usize>, role: &str) {
    if let Some(cpu) = cpu {
        match pin_current_thread(&[cpu]) {
            Ok(()) => tracing::debug!("{role} thread pinned to CPU {cpu}"),
            Err(e) => tracing::warn!("{role} thread not pinned: {e}"),
        }
    }
    try_make_current_thread_realtime(priority, role);
}

/// Restricts the calling thread to the CPUs in `cpus`.
pub fn pin_current_thread(cpus: &[usize]) -> Result<(), String> {
    #[cfg(target_os = "linux")]
    {
        use rustix::thread::CpuSet;
        let mut set = CpuSet::new();
        for &cpu in cpus {
            if cpu >= CpuSet::MAX_CPU {
                return Err(format!(
                    "CPU {cpu} is beyond the {} a CPU set holds",
                    CpuSet::MAX_CPU
                ));
            }
            set.set(cpu);
        }
        rustix::thread::sched_setaffinity(None, &set)
            .map_err(|e| format!("cannot pin to CPUs {cpus:?}: {e}"))
    }
    #[cfg(not(target_os = "linux"))]
    {
        let _ = cpus;
        Err("CPU pinning is only supported on Linux".into())
    }
}

/// The CPUs this process may run on.
pub fn allowed_cpus() -> Vec<usize> {
    #[cfg(target_os = "linux")]
    {
        use rustix::thread::CpuSet;
        if let Ok(set) = rustix::thread::sched_getaffinity(None) {
            return (0..CpuSet::MAX_CPU).filter(|&c| set.is_set(c)).collect();
        }
    }
    Vec::new()
}

/// Makes the calling thread nicer by [`SINK_THREAD_NICENESS`] (Linux: the
/// niceness of a thread id applies to that thread alone).
pub fn lower_current_thread_priority() {
    #[cfg(target_os = "linux")]
    {
        let tid = rustix::thread::gettid();
        let current = rustix::process::getpriority_process(Some(tid)).unwrap_or(0);
        if let Err(e) =
            rustix::process::setpriority_process(Some(tid), current + SINK_THREAD_NICENESS)
        {
            tracing::debug!("cannot lower a sink thread's priority: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_priorities_are_refused() {
        for p in [0, 100, 255] {
            let err = make_current_thread_realtime(p).unwrap_err();
            assert!(err.contains("outside"), "{err}");
        }
    }

    #[test]
    fn a_thread_becomes_realtime_or_says_why() {
        // Privileged or not, the call answers (and never panics); checked on
        // a thread of its own so the test runner's thread stays normal.
        let outcome = std::thread::spawn(|| make_current_thread_realtime(1))
            .join()
            .map_err(|_| "thread panicked");
        match outcome {
            Ok(Ok(())) => {}
            Ok(Err(e)) => assert!(e.contains("SCHED_FIFO"), "{e}"),
            Err(e) => panic!("{e}"),
        }
    }
}
