//! The micro-kernels of [`gathered_matmul`](super::gathered_matmul) for CPUs with AVX2 and
//! FMA: blocks of up to 8 rows by one vector of 8 columns, or 6 rows by two (as many
//! independent sums as keep both FMA units busy), in panels of 16 columns (see
//! [`super::blocked`]).

use super::blocked::{row_start, Block, Kernel, MicroKernels};
use std::arch::x86_64::*;

/// `dst` for `R` rows and `V` vectors of 8 columns, the lanes of the last vector beyond
/// `block.width` masked when `MASKED`.
///
/// # Safety
/// The CPU has AVX2 and FMA; the block's rows, terms and columns lie inside `a`, `b` and
/// `dst`, and its columns in one group of 16 of `b`.
#[target_feature(enable = "avx2,fma")]
unsafe fn kernel<const R: usize, const V: usize, const MASKED: bool>(block: &Block) {
    let lanes = (block.width - 8 * (V - 1)) as i32;
    let mask = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let mask = _mm256_cmpgt_epi32(_mm256_set1_epi32(lanes), mask);
    let masked = |v: usize| MASKED && v == V - 1;
    let load = |at: *const f32, v: usize| {
        if masked(v) {
            _mm256_maskload_ps(at, mask)
        } else {
            _mm256_loadu_ps(at)
        }
    };
    let rows: [*const f32; R] = std::array::from_fn(|r| block.a.add(*block.rows.add(r)));
    let mut acc = [[_mm256_setzero_ps(); V]; R];
    let mut b = block.b;
    for t in 0..block.k {
        let offset = *block.terms.add(t);
        let mut bv = [_mm256_setzero_ps(); V];
        for (v, bv) in bv.iter_mut().enumerate() {
            *bv = load(b.add(8 * v), v);
        }
        for (row, acc) in rows.iter().zip(&mut acc) {
            let x = _mm256_broadcast_ss(&*row.add(offset));
            for (acc, &bv) in acc.iter_mut().zip(&bv) {
                *acc = _mm256_fmadd_ps(x, bv, *acc);
            }
        }
        b = b.add(block.b_row);
    }
    for (r, acc) in acc.iter().enumerate() {
        for (v, &sum) in acc.iter().enumerate() {
            let at = row_start(block, r).add(8 * v);
            let sum = if block.accumulate {
                _mm256_add_ps(sum, load(at, v))
            } else {
                sum
            };
            if masked(v) {
                _mm256_maskstore_ps(at, mask, sum);
            } else {
                _mm256_storeu_ps(at, sum);
            }
        }
    }
}

/// The kernels of `R` rows, for `R` from 1 on.
macro_rules! kernels {
    ($v:literal, $masked:literal; $($r:literal),*) => {
        [$(kernel::<$r, $v, $masked> as Kernel),*]
    };
}

/// Kernels of one vector of columns by 1 to 8 rows, unmasked and masked.
const ONE_VECTOR: [[Kernel; 8]; 2] = [
    kernels!(1, false; 1, 2, 3, 4, 5, 6, 7, 8),
    kernels!(1, true; 1, 2, 3, 4, 5, 6, 7, 8),
];

/// Kernels of two vectors of columns by 1 to 6 rows, unmasked and masked.
const TWO_VECTORS: [[Kernel; 6]; 2] = [
    kernels!(2, false; 1, 2, 3, 4, 5, 6),
    kernels!(2, true; 1, 2, 3, 4, 5, 6),
];

/// The kernels of a panel of `width` columns (1 to 16), by rows.
pub(super) fn kernels(width: usize) -> &'static [Kernel] {
    match width {
        16 => &TWO_VECTORS[0],
        9..=15 => &TWO_VECTORS[1],
        8 => &ONE_VECTOR[0],
        _ => &ONE_VECTOR[1],
    }
}

/// The AVX2 family: panels of 16 columns, runs of 512 terms (the 32 KiB of a panel's part
/// of `b` in the L1 cache), `b` copied out from 256 terms (a panel's row is one cache line).
pub(super) const FAMILY: MicroKernels = MicroKernels {
    panel: 16,
    run_terms: 512,
    pack_terms: 256,
    pack_rows: 0,
    kernels,
    grouped: None,
};
