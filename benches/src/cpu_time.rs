//! This thread's CPU time, what the benchmarks time on a shared machine: the other processes
//! lengthen the wall clock of a run far more than its CPU time.

/// Seconds of CPU time of the calling thread (`/proc/thread-self/schedstat`, nanoseconds; Linux),
/// or of the wall clock since the first call where that file is missing.
pub fn thread_seconds() -> f64 {
    static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .map_or_else(
            || {
                START
                    .get_or_init(std::time::Instant::now)
                    .elapsed()
                    .as_secs_f64()
            },
            |ns| ns as f64 * 1e-9,
        )
}
