//! The f32 multiply-add peak of this machine, measured: [`fma_peak_gflops`].
//!
//! A loop of independent fused multiply-adds on the widest vectors the CPU has (AVX-512,
//! else AVX2 and FMA, else what the compiler makes of plain arrays), on every thread of the
//! current rayon pool at once (see [`fma_peak_gflops`]). Enough independent sums keep every FMA unit busy (two units
//! of latency 4 need 8; the loop keeps 16), so the rate is the CPU's own limit at the clock
//! it runs at under that load: what a kernel's FLOP/s can be compared with.

use std::hint::black_box;
use std::time::{Duration, Instant};

/// Independent sums of the loop.
const SUMS: usize = 16;

/// Iterations of the loop per measurement (16 FMAs each; about half a millisecond).
const ITERATIONS: usize = 1 << 18;

/// Measurements on each thread, of which the best is taken.
const ROUNDS: usize = 64;

/// The f32 floating-point operations per second (a multiply-add counts two) that this
/// machine's FMA units reach on every thread of the current rayon pool at once, in GFLOP/s.
///
/// Each thread runs a loop of independent multiply-adds on the widest vectors the CPU has,
/// many short times while the others run theirs, and keeps its best rate; the peak is the
/// sum of the threads' rates. A thread that the system interrupts loses a round, not the
/// measurement (about 30 ms in all).
pub fn fma_peak_gflops() -> f64 {
    let lanes = widest_lanes();
    let flops = (2 * ITERATIONS * SUMS * lanes) as f64;
    let rates = rayon::broadcast(|_| {
        black_box(fma_loop(black_box(ITERATIONS)));
        let best = (0..ROUNDS)
            .map(|_| {
                let start = Instant::now();
                black_box(fma_loop(black_box(ITERATIONS)));
                start.elapsed()
            })
            .min()
            .unwrap_or(Duration::MAX);
        flops / best.as_secs_f64().max(f64::MIN_POSITIVE)
    });
    rates.iter().sum::<f64>() / 1e9
}

/// The f32 lanes of the widest vectors this CPU has (16, 8, or the 16 values of a sum of
/// the portable loop).
fn widest_lanes() -> usize {
    #[cfg(target_arch = "x86_64")]
    if crate::simd::has_avx2_fma() && !is_x86_feature_detected!("avx512f") {
        return 8;
    }
    16
}

/// `iterations` of [`SUMS`] independent multiply-adds on the widest vectors; returns a
/// value of the sums, so that none is optimised away.
fn fma_loop(iterations: usize) -> f32 {
    #[cfg(target_arch = "x86_64")]
    {
        if is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has AVX-512F.
            return unsafe { x86::avx512(iterations) };
        }
        if crate::simd::has_avx2_fma() {
            // SAFETY: the CPU has AVX2 and FMA.
            return unsafe { x86::avx2(iterations) };
        }
    }
    portable(iterations)
}

/// The loop on plain arrays of 16 values, as the compiler vectorises them (a multiply and
/// an add: a fused multiply-add not compiled for the CPU's instructions is a library call).
fn portable(iterations: usize) -> f32 {
    let (x, y) = (black_box(0.999_999_f32), black_box(1e-7_f32));
    let mut sums = [[1.0f32; 16]; SUMS];
    for _ in 0..iterations {
        for sum in &mut sums {
            for s in sum.iter_mut() {
                *s = *s * x + y;
            }
        }
    }
    sums.iter().flatten().sum()
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::SUMS;
    use std::arch::x86_64::*;
    use std::hint::black_box;

    /// `iterations` of one multiply-add on each of 16 sums, kept in named registers (an
    /// array of sums is compiled with moves between registers in the loop).
    macro_rules! fma_loop {
        ($iterations:expr, $fmadd:ident, $x:expr, $y:expr, $one:expr) => {{
            let (x, y) = ($x, $y);
            let [mut s0, mut s1, mut s2, mut s3, mut s4, mut s5, mut s6, mut s7] = [$one; 8];
            let [mut s8, mut s9, mut s10, mut s11, mut s12, mut s13, mut s14, mut s15] = [$one; 8];
            for _ in 0..$iterations {
                s0 = $fmadd(s0, x, y);
                s1 = $fmadd(s1, x, y);
                s2 = $fmadd(s2, x, y);
                s3 = $fmadd(s3, x, y);
                s4 = $fmadd(s4, x, y);
                s5 = $fmadd(s5, x, y);
                s6 = $fmadd(s6, x, y);
                s7 = $fmadd(s7, x, y);
                s8 = $fmadd(s8, x, y);
                s9 = $fmadd(s9, x, y);
                s10 = $fmadd(s10, x, y);
                s11 = $fmadd(s11, x, y);
                s12 = $fmadd(s12, x, y);
                s13 = $fmadd(s13, x, y);
                s14 = $fmadd(s14, x, y);
                s15 = $fmadd(s15, x, y);
            }
            [
                s0, s1, s2, s3, s4, s5, s6, s7, s8, s9, s10, s11, s12, s13, s14, s15,
            ]
        }};
    }

    /// The loop on AVX-512 vectors.
    ///
    /// # Safety
    /// The CPU has AVX-512F.
    #[target_feature(enable = "avx512f")]
    pub(super) unsafe fn avx512(iterations: usize) -> f32 {
        let one = _mm512_set1_ps(1.0);
        let [x, y] = [0.999_999, 1e-7].map(|v| _mm512_set1_ps(black_box(v)));
        let sums: [__m512; SUMS] = fma_loop!(iterations, _mm512_fmadd_ps, x, y, one);
        sums.iter().map(|&s| _mm512_reduce_add_ps(s)).sum()
    }

    /// The loop on AVX2 vectors.
    ///
    /// # Safety
    /// The CPU has AVX2 and FMA.
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn avx2(iterations: usize) -> f32 {
        let one = _mm256_set1_ps(1.0);
        let [x, y] = [0.999_999, 1e-7].map(|v| _mm256_set1_ps(black_box(v)));
        let sums: [__m256; SUMS] = fma_loop!(iterations, _mm256_fmadd_ps, x, y, one);
        let total = sums
            .iter()
            .fold(_mm256_setzero_ps(), |t, &s| _mm256_add_ps(t, s));
        let mut lanes = [0.0f32; 8];
        // SAFETY: `lanes` holds 8 values.
        unsafe { _mm256_storeu_ps(lanes.as_mut_ptr(), total) };
        lanes.iter().sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sums converge to the fixed point `y / (1 - x)` = 0.1 from 1, whatever loop runs.
    #[test]
    fn the_loops_compute_their_sums() {
        let want = 0.1 + 0.9 * 0.999_999_f64.powi(1000);
        let got = f64::from(fma_loop(1000)) / (SUMS * widest_lanes()) as f64;
        assert!((got - want).abs() < 1e-3, "{got} vs {want}");
        let portable = f64::from(portable(1000)) / (SUMS * 16) as f64;
        assert!((portable - want).abs() < 1e-3, "{portable} vs {want}");
    }

    #[test]
    fn the_peak_is_a_positive_rate() {
        let peak = crate::with_threads(1, fma_peak_gflops);
        assert!(peak.is_finite() && peak > 0.1, "{peak}");
    }
}
