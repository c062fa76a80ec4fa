//! The clocks and medians every figure is measured with.

use anyhow::Result;
use std::time::Instant;

/// The median of `reps` timings (seconds) of `f`, in the calling thread's CPU time where the
/// system reports it (Linux), so that other work on a shared machine distorts single-threaded
/// figures less; wall time elsewhere.
pub(super) fn median_seconds(reps: usize, f: impl FnMut()) -> f64 {
    median_timed(reps, f, || {
        thread_cpu_seconds().unwrap_or_else(wall_seconds)
    })
}

/// [`median_seconds`] in wall time, for work spread over several threads.
pub(super) fn median_wall_seconds(reps: usize, f: impl FnMut()) -> f64 {
    median_timed(reps, f, wall_seconds)
}

pub(super) fn median_timed(reps: usize, mut f: impl FnMut(), clock: impl Fn() -> f64) -> f64 {
    let mut times: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            let start = clock();
            f();
            clock() - start
        })
        .collect();
    median(&mut times)
}

/// Seconds since the first call, on a monotonic clock.
pub(super) fn wall_seconds() -> f64 {
    static EPOCH: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    EPOCH.get_or_init(Instant::now).elapsed().as_secs_f64()
}

/// CPU time of the calling thread, from `/proc/thread-self/schedstat` (nanoseconds on the CPU
/// come first).
pub(super) fn thread_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let nanos: u64 = stat.split_whitespace().next()?.parse().ok()?;
    Some(nanos as f64 * 1e-9)
}

pub(super) fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        values[n / 2]
    } else {
        (values[n / 2 - 1] + values[n / 2]) / 2.0
    }
}

/// The `p`-quantile (0 < p ≤ 1) of `values` by the nearest rank: the smallest value that at
/// least a share `p` of them do not exceed (so a reported p95 is a latency someone had).
pub(super) fn percentile(values: &mut [f64], p: f64) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    if n == 0 {
        return f64::NAN;
    }
    let rank = (p * n as f64).ceil() as usize;
    values[rank.clamp(1, n) - 1]
}

/// Seconds per call of `f`: the median over `reps` repetitions of enough calls to fill about
/// [`MICRO_REP_SECONDS`] each (the kernel's CPU-time counter is only as fine as a scheduler tick).
pub(super) fn median_per_call(reps: usize, mut f: impl FnMut()) -> f64 {
    let calibration = Instant::now();
    let mut calls = 0usize;
    while calibration.elapsed().as_secs_f64() < MICRO_REP_SECONDS / 4.0 {
        f();
        calls += 1;
    }
    let per_rep = calls * 4;
    median_seconds(reps, || {
        for _ in 0..per_rep {
            f();
        }
    }) / per_rep as f64
}

/// Length of one repetition of a micro-benchmark.
const MICRO_REP_SECONDS: f64 = 0.2;

pub(super) fn timed(reps: usize, mut f: impl FnMut() -> Result<()>) -> Result<f64> {
    let mut failure = None;
    let seconds = median_seconds(reps, || {
        if let Err(e) = f() {
            failure = Some(e);
        }
    });
    match failure {
        Some(e) => Err(e),
        None => Ok(seconds),
    }
}

/// The medians of `reps` timings of `f` in the calling thread's CPU time and in wall time,
/// measured on the same repetitions (for comparisons whose other side reports both).
pub(super) fn median_cpu_and_wall(reps: usize, mut f: impl FnMut()) -> (f64, f64) {
    let (mut cpu, mut wall) = (Vec::new(), Vec::new());
    for _ in 0..reps.max(1) {
        let (cpu_start, wall_start) = (
            thread_cpu_seconds().unwrap_or_else(wall_seconds),
            wall_seconds(),
        );
        f();
        cpu.push(thread_cpu_seconds().unwrap_or_else(wall_seconds) - cpu_start);
        wall.push(wall_seconds() - wall_start);
    }
    (median(&mut cpu), median(&mut wall))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_and_even_counts() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(&mut []).is_nan());
    }

    #[test]
    fn percentiles_by_the_nearest_rank() {
        let mut values: Vec<f64> = (1..=20).rev().map(f64::from).collect();
        assert_eq!(percentile(&mut values, 0.95), 19.0);
        assert_eq!(percentile(&mut values, 1.0), 20.0);
        assert_eq!(percentile(&mut values, 0.5), 10.0);
        assert_eq!(percentile(&mut [7.0], 0.95), 7.0);
        assert!(percentile(&mut [], 0.95).is_nan());
    }
}
