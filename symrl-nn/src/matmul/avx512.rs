//! The micro-kernels of [`gathered_matmul`](super::gathered_matmul) for CPUs with AVX-512F:
//! blocks of up to 8 rows by one to three vectors of 16 columns, or 6 rows by four (24 of
//! the 32 vector registers accumulate, and each value of `a` broadcast feeds up to four
//! FMAs), in panels of 64 columns (see [`super::blocked`]). Panels of at most 8 columns
//! take the AVX2 kernels, whose vectors they fill; products of at most 32 columns whose
//! rows' terms come in runs of four consecutive values take the grouped kernels
//! ([`grouped`]) instead.
//!
//! The AVX-512 intrinsics and `#[target_feature(enable = "avx512f")]` are stable since Rust
//! 1.89, the workspace's declared `rust-version`.

use super::blocked::{row_start, Block, Grouped, Kernel, MicroKernels, GROUPED_WIDTH};
use std::arch::x86_64::*;

/// `dst` for `R` rows and `V` vectors of 16 columns, the lanes of the last vector beyond
/// `block.width` masked when `MASKED`.
///
/// # Safety
/// The CPU has AVX-512F; the block's rows, terms and columns lie inside `a`, `b` and `dst`.
#[target_feature(enable = "avx512f")]
unsafe fn kernel<const R: usize, const V: usize, const MASKED: bool>(block: &Block) {
    // SAFETY: the caller keeps this function's contract (its `# Safety` above).
    unsafe {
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

/// `dst` for `R` rows of at most `4 * V` columns, four terms at a time: a vector holds 4
/// columns by 4 terms, lane `4q + i` the product of term `4g + i` of the row (four
/// consecutive values of `a`, broadcast as one 128-bit block) and of `b` in column
/// `4v + q`, whose values for the four terms `b` holds packed in that order (see
/// [`super::blocked`]). The four partial sums of a column are added at the end.
///
/// For narrow products this fills every lane of every FMA with few loads: 8 columns (the
/// default network's layers) take two vectors where the one-term kernels fill half of
/// one AVX2 vector per FMA; 24 columns (the paper network's first layers) take six where
/// they leave a quarter of their lanes empty.
///
/// # Safety
/// The CPU has AVX-512F; the block's rows, terms (a multiple of 4, each group's four in
/// consecutive values of `a`) and columns (at most `4 * V`) lie inside `a`, `b` (packed)
/// and `dst`.
#[target_feature(enable = "avx512f")]
unsafe fn grouped<const R: usize, const V: usize>(block: &Block) {
    // SAFETY: the caller keeps this function's contract (its `# Safety` above).
    unsafe {
        let rows: [*const f32; R] = std::array::from_fn(|r| block.a.add(*block.rows.add(r)));
        let mut acc = [[_mm512_setzero_ps(); V]; R];
        let mut b = block.b;
        for g in 0..block.k / 4 {
            let offset = *block.terms.add(4 * g);
            let mut bv = [_mm512_setzero_ps(); V];
            for (v, bv) in bv.iter_mut().enumerate() {
                *bv = _mm512_loadu_ps(b.add(v * block.b_group));
            }
            for (row, acc) in rows.iter().zip(&mut acc) {
                let x = _mm512_broadcast_f32x4(_mm_loadu_ps(row.add(offset)));
                for (acc, &bv) in acc.iter_mut().zip(&bv) {
                    *acc = _mm512_fmadd_ps(x, bv, *acc);
                }
            }
            b = b.add(block.b_row);
        }
        // The sums of vectors `v` and `v + 1` of a row (`v` again past the last): within each
        // 128-bit block [x0 + x2, x1 + x3, y0 + y2, y1 + y3], then [X, X, Y, Y].
        let pair = |acc: &[__m512; V], v: usize| {
            let (x, y) = (acc[v], acc[(v + 1).min(V - 1)]);
            let low = _mm512_shuffle_ps::<0b01_00_01_00>(x, y);
            let high = _mm512_shuffle_ps::<0b11_10_11_10>(x, y);
            let halves = _mm512_add_ps(low, high);
            _mm512_add_ps(halves, _mm512_permute_ps::<0b10_11_00_01>(halves))
        };
        // The sums of four vectors (16 columns) in column order, from two pairs.
        let order = _mm512_setr_epi32(0, 4, 8, 12, 2, 6, 10, 14, 16, 20, 24, 28, 18, 22, 26, 30);
        for (r, acc) in acc.iter().enumerate() {
            for first in (0..V).step_by(4) {
                let low = pair(acc, first);
                let high = if first + 2 < V {
                    pair(acc, first + 2)
                } else {
                    low
                };
                let sums = _mm512_permutex2var_ps(low, order, high);
                let cols = (block.width - 4 * first).min(16);
                let mask = (u32::MAX >> (32 - cols)) as __mmask16;
                let at = row_start(block, r).add(4 * first);
                let sums = if block.accumulate {
                    _mm512_add_ps(sums, _mm512_maskz_loadu_ps(mask, at))
                } else {
                    sums
                };
                _mm512_mask_storeu_ps(at, mask, sums);
            }
        }
    }
}

/// The grouped kernels of `R` rows, for `R` from 1 on.
macro_rules! grouped {
    ($v:literal; $($r:literal),*) => {
        &[$(grouped::<$r, $v> as Kernel),*]
    };
}

/// The grouped kernels of `4 * (v + 1)` columns, by rows: up to 24 accumulators, and up
/// to 10 rows (each row's offset takes a general register).
const GROUPED: [&[Kernel]; 8] = [
    grouped!(1; 1, 2, 3, 4, 5, 6, 7, 8, 9, 10),
    grouped!(2; 1, 2, 3, 4, 5, 6, 7, 8, 9, 10),
    grouped!(3; 1, 2, 3, 4, 5, 6, 7, 8),
    grouped!(4; 1, 2, 3, 4, 5, 6),
    grouped!(5; 1, 2, 3, 4),
    grouped!(6; 1, 2, 3, 4),
    grouped!(7; 1, 2, 3),
    grouped!(8; 1, 2, 3),
];

/// The grouped kernels of a panel of `width` columns (1 to 32), by rows.
pub(super) fn grouped_kernels(width: usize) -> &'static [Kernel] {
    GROUPED[width.div_ceil(4) - 1]
}

/// The AVX-512 family: panels of 64 columns, runs of terms whose part of a panel fills 2/3
/// of the L1 data cache (128 terms, 32 KiB, in the 48 KiB of Sapphire Rapids and Zen 5, on
/// which it was measured); `b` copied out from 32 terms (a panel's row is four cache
/// lines, which a row of `b` apart share few cache sets) but only for products of 2048 rows
/// or more (measured on the paper network's 3x3 convolutions: at 144 to 1152 rows reading
/// `b` in place is 10 to 30% faster, at 4608 rows copying it 45%).
pub(super) const FAMILY: MicroKernels = MicroKernels {
    panel: 64,
    l1_share: (2, 3),
    pack_terms: 32,
    pack_rows: 2048,
    kernels,
    grouped: Some(Grouped {
        width: GROUPED_WIDTH,
        kernels: grouped_kernels,
    }),
};

/// A block of `dstᵀ = bᵀ · a` for [`super::narrow`]: `R` columns of `b` (rows of `dstᵀ`) by
/// `V` vectors of 16 columns of the gathered `a`, each vector a run of consecutive values
/// of a row of `a` (its lanes beyond the run masked).
pub(super) struct Transposed {
    /// The values of `a`, the offsets of its rows (the terms), and their number.
    pub a: *const f32,
    pub rows: *const usize,
    pub m: usize,
    /// The offset from a row's start of each of the block's vectors, and its lanes.
    pub vectors: *const usize,
    pub masks: *const u16,
    /// `b`'s value of the block's first column in row 0, and the step from a row to the
    /// next.
    pub b: *const f32,
    pub b_row: usize,
    /// The block's first value of `dstᵀ` (written, not added to), and the step from a row
    /// to the next.
    pub dst: *mut f32,
    pub dst_row: usize,
}

/// A kernel for blocks of [`Transposed`] of one shape.
///
/// # Safety
/// The CPU has AVX-512F; the block's rows, vectors (their unmasked lanes) and columns lie
/// inside `a`, `b` and `dstᵀ` (`V` vectors of 16 values for each of `R` rows).
pub(super) type TransposedKernel = unsafe fn(&Transposed);

/// `dstᵀ` of a block of `R` columns of `b` by `V` vectors of `a`: for each term, the block's
/// vectors of the term's row of `a` and `R` broadcast values of `b` (consecutive in its
/// row), `R * V` FMAs into as many sums.
///
/// For products of few columns whose terms are many (a kernel gradient `patchesᵀ · grad`
/// of a narrow layer), this fills the lanes with the patches' runs of channels where the
/// one-term kernels would fill them with the few columns of `b`.
///
/// # Safety
/// As [`TransposedKernel`]'s.
#[target_feature(enable = "avx512f")]
unsafe fn transposed<const R: usize, const V: usize>(block: &Transposed) {
    // SAFETY: the caller keeps this function's contract (its `# Safety` above).
    unsafe {
        let offsets: [usize; V] = std::array::from_fn(|v| *block.vectors.add(v));
        let masks: [__mmask16; V] = std::array::from_fn(|v| *block.masks.add(v));
        let mut acc = [[_mm512_setzero_ps(); V]; R];
        for t in 0..block.m {
            let row = block.a.add(*block.rows.add(t));
            let x: [__m512; V] =
                std::array::from_fn(|v| _mm512_maskz_loadu_ps(masks[v], row.add(offsets[v])));
            let b = block.b.add(t * block.b_row);
            for (r, acc) in acc.iter_mut().enumerate() {
                let g = _mm512_set1_ps(*b.add(r));
                for (acc, &x) in acc.iter_mut().zip(&x) {
                    *acc = _mm512_fmadd_ps(g, x, *acc);
                }
            }
        }
        for (r, acc) in acc.iter().enumerate() {
            for (v, &sum) in acc.iter().enumerate() {
                _mm512_storeu_ps(block.dst.add(r * block.dst_row + 16 * v), sum);
            }
        }
    }
}

/// The kernels of `V` vectors, by rows (1 to 4).
macro_rules! transposed {
    ($v:literal) => {
        [
            transposed::<1, $v> as TransposedKernel,
            transposed::<2, $v>,
            transposed::<3, $v>,
            transposed::<4, $v>,
        ]
    };
}

/// The [`Transposed`] kernels of 1 to 6 vectors by 1 to 4 rows (24 sums at most).
pub(super) const TRANSPOSED: [[TransposedKernel; 4]; 6] = [
    transposed!(1),
    transposed!(2),
    transposed!(3),
    transposed!(4),
    transposed!(5),
    transposed!(6),
];
