//! The micro-kernels of [`gathered_matmul`](super::gathered_matmul) for CPUs with AVX2 and
//! FMA: blocks of up to 8 rows by one vector of 8 columns, or 6 rows by two (as many
//! independent sums as keep both FMA units busy), in panels of 16 columns (see
//! [`super::blocked`]).

use super::blocked::{row_start, Block, Grouped, Kernel, MicroKernels};
use std::arch::x86_64::*;

/// `dst` for `R` rows and `V` vectors of 8 columns, the lanes of the last vector beyond
/// `block.width` masked when `MASKED` (a last vector of 4 lanes read and written as a
/// 128-bit vector instead: masked loads and stores are slow on some CPUs, and 4 columns
/// are the small networks' 4-channel layers).
///
/// # Safety
/// The CPU has AVX2 and FMA; the block's rows, terms and columns lie inside `a`, `b` and
/// `dst`, and its columns in one group of 16 of `b`.
#[target_feature(enable = "avx2,fma")]
unsafe fn kernel<const R: usize, const V: usize, const MASKED: bool>(block: &Block) {
    // SAFETY: the caller keeps this function's contract (its `# Safety` above).
    unsafe {
        let lanes = (block.width - 8 * (V - 1)) as i32;
        let mask = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let mask = _mm256_cmpgt_epi32(_mm256_set1_epi32(lanes), mask);
        let masked = |v: usize| MASKED && v == V - 1;
        let half = lanes == 4;
        let load = |at: *const f32, v: usize| match (masked(v), half) {
            (false, _) => _mm256_loadu_ps(at),
            (true, true) => _mm256_zextps128_ps256(_mm_loadu_ps(at)),
            (true, false) => _mm256_maskload_ps(at, mask),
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
                match (masked(v), half) {
                    (false, _) => _mm256_storeu_ps(at, sum),
                    (true, true) => _mm_storeu_ps(at, _mm256_castps256_ps128(sum)),
                    (true, false) => _mm256_maskstore_ps(at, mask, sum),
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

/// `dst` for `R` rows of at most 4 columns, four terms at a time, from `b` packed for the
/// grouped kernels (see [`super::blocked`]): lane `4q + i` of the vector of half `h` the
/// product of term `4g + i` of the row (four consecutive values of `a`, broadcast as one
/// 128-bit block) and of `b` in column `2h + q`. The four partial sums of a column are
/// added at the end, and stored unmasked when the block has 4 columns (a masked store is
/// slow on some CPUs).
///
/// A product of 4 columns (the small networks' 4-channel layers) fills every lane of its
/// FMAs, where the one-term kernels fill half of each.
///
/// # Safety
/// The CPU has AVX2 and FMA; the block's rows, terms (a multiple of 4, each group's four
/// in consecutive values of `a`) and columns (at most 4) lie inside `a`, `b` (packed) and
/// `dst`.
#[target_feature(enable = "avx2,fma")]
unsafe fn grouped<const R: usize>(block: &Block) {
    // SAFETY: the caller keeps this function's contract (its `# Safety` above).
    unsafe {
        let rows: [*const f32; R] = std::array::from_fn(|r| block.a.add(*block.rows.add(r)));
        let mut acc = [[_mm256_setzero_ps(); 2]; R];
        let mut b = block.b;
        for g in 0..block.k / 4 {
            let offset = *block.terms.add(4 * g);
            let bv = [_mm256_loadu_ps(b), _mm256_loadu_ps(b.add(8))];
            for (row, acc) in rows.iter().zip(&mut acc) {
                // Loaded first: the four values need not be 16-byte aligned, a `&__m128` must.
                let x = _mm256_broadcast_ps(&_mm_loadu_ps(row.add(offset)));
                for (acc, &bv) in acc.iter_mut().zip(&bv) {
                    *acc = _mm256_fmadd_ps(x, bv, *acc);
                }
            }
            b = b.add(block.b_row);
        }
        let full = block.width >= 4;
        let lanes = _mm_setr_epi32(0, 1, 2, 3);
        let mask = _mm_cmpgt_epi32(_mm_set1_epi32(block.width.min(4) as i32), lanes);
        // Columns 0 and 1 in the first vector, 2 and 3 in the second: pairwise sums give, per
        // 128-bit half, [c0, c2, c0, c2] and [c1, c3, c1, c3]; then [c0, c1, c2, c3].
        let order = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
        for (r, [low, high]) in acc.iter().enumerate() {
            let pairs = _mm256_hadd_ps(*low, *high);
            let sums = _mm256_permutevar8x32_ps(_mm256_hadd_ps(pairs, pairs), order);
            let sums = _mm256_castps256_ps128(sums);
            let at = row_start(block, r);
            match (full, block.accumulate) {
                (true, false) => _mm_storeu_ps(at, sums),
                (true, true) => _mm_storeu_ps(at, _mm_add_ps(sums, _mm_loadu_ps(at))),
                (false, false) => _mm_maskstore_ps(at, mask, sums),
                (false, true) => {
                    _mm_maskstore_ps(at, mask, _mm_add_ps(sums, _mm_maskload_ps(at, mask)))
                }
            }
        }
    }
}

/// The grouped kernels of 1 to 6 rows (12 accumulators).
const GROUPED: [Kernel; 6] = [
    grouped::<1>,
    grouped::<2>,
    grouped::<3>,
    grouped::<4>,
    grouped::<5>,
    grouped::<6>,
];

/// The grouped kernels of a panel of `width` columns (1 to 4), by rows.
fn grouped_kernels(width: usize) -> &'static [Kernel] {
    debug_assert!(width <= 4);
    &GROUPED
}

/// The AVX2 family: panels of 16 columns, runs of terms whose part of a panel fills the L1
/// data cache (512 terms, 32 KiB, on the Zen 2 EPYC on which it was measured), `b` copied
/// out from 256 terms (a panel's row is one cache line).
pub(super) const FAMILY: MicroKernels = MicroKernels {
    panel: 16,
    l1_share: (1, 1),
    pack_terms: 256,
    pack_rows: 0,
    kernels,
    grouped: Some(Grouped {
        width: 4,
        kernels: grouped_kernels,
    }),
};
