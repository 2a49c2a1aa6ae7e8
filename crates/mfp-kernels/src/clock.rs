//! This thread's CPU time, for benchmarks on a shared machine (the other processes lengthen a
//! run's wall clock far more than its CPU time). Here because it needs one `unsafe` FFI call,
//! and this crate is where the workspace keeps its `unsafe` code.

/// Seconds of CPU time of the calling thread (`clock_gettime(CLOCK_THREAD_CPUTIME_ID)`, exact
/// to the nanosecond, on Linux); elsewhere the wall clock since the first call.
pub fn thread_cpu_seconds() -> f64 {
    #[cfg(target_os = "linux")]
    {
        #[repr(C)]
        struct Timespec {
            sec: i64,
            nsec: i64,
        }
        extern "C" {
            fn clock_gettime(clock: i32, tp: *mut Timespec) -> i32;
        }
        const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
        let mut t = Timespec { sec: 0, nsec: 0 };
        // SAFETY: `clock_gettime` writes one `struct timespec` (two 64-bit fields on the 64-bit
        // Linux targets this crate builds for) to the valid, writable `t`, and reads nothing.
        if unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut t) } == 0 {
            return t.sec as f64 + t.nsec as f64 * 1e-9;
        }
    }
    static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    START
        .get_or_init(std::time::Instant::now)
        .elapsed()
        .as_secs_f64()
}

#[cfg(test)]
mod tests {
    #[test]
    fn cpu_time_advances_with_work() {
        let t = super::thread_cpu_seconds();
        let mut x = 0u64;
        for i in 0..20_000_000u64 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(i);
        }
        std::hint::black_box(x);
        let d = super::thread_cpu_seconds() - t;
        assert!(d > 0.0 && d < 10.0, "{d}");
    }
}
