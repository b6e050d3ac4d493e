//! The micro-kernels of [`gathered_matmul`](super::gathered_matmul) for CPUs with AVX-512F:
//! blocks of up to 8 rows by one to three vectors of 16 columns, or 6 rows by four (24 of
//! the 32 vector registers accumulate, and each value of `a` broadcast feeds up to four
//! FMAs), in panels of 64 columns (see [`super::blocked`]). Panels of at most 8 columns
//! take the AVX2 kernels, whose vectors they fill.
//!
//! The AVX-512 intrinsics and `#[target_feature(enable = "avx512f")]` are stable since Rust
//! 1.89, the workspace's declared `rust-version`.

use super::blocked::{row_start, Block, Kernel, MicroKernels};
use std::arch::x86_64::*;

/// `dst` for `R` rows and `V` vectors of 16 columns, the lanes of the last vector beyond
/// `block.width` masked when `MASKED`.
///
/// # Safety
/// The CPU has AVX-512F; the block's rows, terms and columns lie inside `a`, `b` and `dst`.
#[target_feature(enable = "avx512f")]
unsafe fn kernel<const R: usize, const V: usize, const MASKED: bool>(block: &Block) {
    let lanes = block.width - 16 * (V - 1);
    let mask: __mmask16 = if MASKED { (1 << lanes) - 1 } else { !0 };
    let masked = |v: usize| MASKED && v == V - 1;
    let load = |at: *const f32, v: usize| {
        if masked(v) {
            _mm512_maskz_loadu_ps(mask, at)
        } else {
            _mm512_loadu_ps(at)
        }
    };
    let rows: [*const f32; R] = std::array::from_fn(|r| block.a.add(*block.rows.add(r)));
    let mut acc = [[_mm512_setzero_ps(); V]; R];
    let mut b = block.b;
    for t in 0..block.k {
        let offset = *block.terms.add(t);
        let mut bv = [_mm512_setzero_ps(); V];
        for (v, bv) in bv.iter_mut().enumerate() {
            *bv = load(b.add(v * block.b_group), v);
        }
        for (row, acc) in rows.iter().zip(&mut acc) {
            let x = _mm512_set1_ps(*row.add(offset));
            for (acc, &bv) in acc.iter_mut().zip(&bv) {
                *acc = _mm512_fmadd_ps(x, bv, *acc);
            }
        }
        b = b.add(block.b_row);
    }
    for (r, acc) in acc.iter().enumerate() {
        for (v, &sum) in acc.iter().enumerate() {
            let at = row_start(block, r).add(16 * v);
            let sum = if block.accumulate {
                _mm512_add_ps(sum, load(at, v))
            } else {
                sum
            };
            if masked(v) {
                _mm512_mask_storeu_ps(at, mask, sum);
            } else {
                _mm512_storeu_ps(at, sum);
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

/// Kernels of one to three vectors of columns by 1 to 8 rows, unmasked and masked.
const EIGHT_ROWS: [[[Kernel; 8]; 2]; 3] = [
    [
        kernels!(1, false; 1, 2, 3, 4, 5, 6, 7, 8),
        kernels!(1, true; 1, 2, 3, 4, 5, 6, 7, 8),
    ],
    [
        kernels!(2, false; 1, 2, 3, 4, 5, 6, 7, 8),
        kernels!(2, true; 1, 2, 3, 4, 5, 6, 7, 8),
    ],
    [
        kernels!(3, false; 1, 2, 3, 4, 5, 6, 7, 8),
        kernels!(3, true; 1, 2, 3, 4, 5, 6, 7, 8),
    ],
];

/// Kernels of four vectors of columns by 1 to 6 rows, unmasked and masked.
const FOUR_VECTORS: [[Kernel; 6]; 2] = [
    kernels!(4, false; 1, 2, 3, 4, 5, 6),
    kernels!(4, true; 1, 2, 3, 4, 5, 6),
];

/// The kernels of a panel of `width` columns (1 to 64), by rows.
pub(super) fn kernels(width: usize) -> &'static [Kernel] {
    let masked = usize::from(!width.is_multiple_of(16));
    match width {
        0..=8 => super::avx2::kernels(width),
        9..=48 => &EIGHT_ROWS[width.div_ceil(16) - 1][masked],
        _ => &FOUR_VECTORS[masked],
    }
}

/// The AVX-512 family: panels of 64 columns, runs of 128 terms (the 32 KiB of a panel's
/// part of `b` in the L1 cache); `b` copied out from 32 terms (a panel's row is four cache
/// lines, which a row of `b` apart share few cache sets) but only for products of 2048 rows
/// or more (measured on the paper network's 3x3 convolutions: at 144 to 1152 rows reading
/// `b` in place is 10 to 30% faster, at 4608 rows copying it 45%).
pub(super) const FAMILY: MicroKernels = MicroKernels {
    panel: 64,
    run_terms: 128,
    pack_terms: 32,
    pack_rows: 2048,
    kernels,
};
