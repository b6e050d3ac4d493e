//! The f32 kernel of [`gathered_matmul`](super::gathered_matmul) for CPUs with AVX2 and FMA.
//!
//! The products of a convolution have few columns (8 to 32 output channels) or few terms,
//! where `gemm`'s kernels, which vectorise along the rows and keep 4 columns of
//! accumulators, wait on their additions, and they need the patches copied out (im2col).
//! This kernel vectorises along the rows of `b` and `dst` (their columns, 8 floats at a
//! time), keeps a block of up to 12 vectors of `dst` in registers, and broadcasts the values
//! of the left operand from wherever its offset tables put them: the left operand is never
//! copied (`b` only for long products, see [`PACK_TERMS`]).

use super::{Gathered, MatRef};
use crate::nn::buffer::Buffer;
use std::arch::x86_64::*;
use std::ops::Range;

/// One block of rows and columns of a product and where to find its operands.
struct Block {
    /// The values of the left operand.
    a: *const f32,
    /// The offsets in `a` of the block's rows (one per row of the kernel).
    rows: *const usize,
    /// The offsets in `a` of the terms of a row, and their number.
    terms: *const usize,
    k: usize,
    /// `b`'s first value in the block's columns, and the step from a row of `b` to the next.
    b: *const f32,
    b_row: usize,
    /// The block's first value of `dst`, and the step from a row to the next.
    dst: *mut f32,
    dst_row: usize,
    /// The lanes of the block's last vector of columns inside the matrix.
    mask: __m256i,
    /// Whether to add to `dst` rather than overwrite it.
    accumulate: bool,
}

/// A kernel for blocks of one shape.
type Kernel = unsafe fn(&Block);

/// `dst` for `R` rows and `V` vectors of 8 columns, the last vector under `block.mask`
/// when `MASKED`.
///
/// # Safety
/// The CPU has AVX2 and FMA; the block's rows, terms and columns (its masked lanes excepted)
/// lie inside `a`, `b` and `dst`.
#[target_feature(enable = "avx2,fma")]
unsafe fn kernel<const R: usize, const V: usize, const MASKED: bool>(block: &Block) {
    let masked = |v: usize| MASKED && v == V - 1;
    let load = |at: *const f32, v: usize| {
        if masked(v) {
            _mm256_maskload_ps(at, block.mask)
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
            let at = block.dst.add(r * block.dst_row + 8 * v);
            let sum = if block.accumulate {
                _mm256_add_ps(sum, load(at, v))
            } else {
                sum
            };
            if masked(v) {
                _mm256_maskstore_ps(at, block.mask, sum);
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

/// Kernels of one vector of columns by 1 to 8 rows, unmasked and masked (8 rows: as many
/// independent sums as keep both FMA units busy).
const ONE_VECTOR: [[Kernel; 8]; 2] = [
    kernels!(1, false; 1, 2, 3, 4, 5, 6, 7, 8),
    kernels!(1, true; 1, 2, 3, 4, 5, 6, 7, 8),
];

/// Kernels of two vectors of columns by 1 to 6 rows, unmasked and masked.
const TWO_VECTORS: [[Kernel; 6]; 2] = [
    kernels!(2, false; 1, 2, 3, 4, 5, 6),
    kernels!(2, true; 1, 2, 3, 4, 5, 6),
];

/// Terms from which [`matmul`] copies the panels of `b` out (a panel's rows are read once
/// per block of rows: a long panel read in place, a row of `b` apart, overflows the cache
/// sets that its addresses map to).
const PACK_TERMS: usize = 256;

/// Rows of `a` that [`matmul`] takes through all its panels of columns before the next
/// rows, so that their values stay in the cache (a large gathered matrix would otherwise be
/// read from memory once per panel).
const TILE_ROWS: usize = 192;

/// Terms that [`matmul`] sums over all its rows before the next terms (in long products:
/// the kernel gradient's sums over every pixel of a batch), so that the part of a panel of
/// `b` that they read (32 KiB) stays in the L1 cache across the blocks of rows.
const TILE_TERMS: usize = 512;

/// Columns `cols` of `dst = a · b`, or of `dst += a · b` when `accumulate`, where `dst` is
/// the row-major matrix of `a.rows.len()` rows and `b.cols` columns at `dst`.
///
/// # Safety
/// The CPU has AVX2 and FMA; `dst` points to that many values, of which no other thread
/// accesses columns `cols`; the shapes match and `cols` lies inside `b`'s columns.
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn matmul(
    dst: *mut f32,
    cols: Range<usize>,
    accumulate: bool,
    a: Gathered<'_, f32>,
    b: MatRef<'_, f32>,
) {
    debug_assert!(a.cols.len() == b.rows && cols.end <= b.cols);
    let (m, n, k) = (a.rows.len(), b.cols, b.rows);
    // The panels of 16 columns (two vectors; the last of 8 or fewer in one vector), each
    // with its values: in place, or copied out (16 values per row).
    let panels: Vec<Range<usize>> = cols
        .clone()
        .step_by(16)
        .map(|first| first..(first + 16).min(cols.end))
        .collect();
    let packed = (k > PACK_TERMS && n > 16).then(|| {
        let mut packed = Buffer::<f32>::reused(panels.len() * k * 16);
        for (panel, packed) in panels.iter().zip(packed.chunks_exact_mut(k * 16)) {
            for (row, packed) in b.data.chunks_exact(n).zip(packed.chunks_exact_mut(16)) {
                packed[..panel.len()].copy_from_slice(&row[panel.clone()]);
            }
        }
        packed
    });
    let panel_values = |p: usize, panel: &Range<usize>| match &packed {
        Some(packed) => (packed[p * k * 16..].as_ptr(), 16),
        None => (b.data.as_ptr().add(panel.start), n),
    };
    // Runs of terms of nearly equal sizes, at most `TILE_TERMS` long (one when `k` is 0).
    let runs = k.div_ceil(TILE_TERMS).max(1);
    for run in 0..runs {
        let terms = run * k / runs..(run + 1) * k / runs;
        let accumulate = accumulate || run > 0;
        for first_row in (0..m).step_by(TILE_ROWS) {
            let tile_rows = (m - first_row).min(TILE_ROWS);
            for (p, panel) in panels.iter().enumerate() {
                let width = panel.len();
                let (kernels, vectors): (&[Kernel], usize) = match width {
                    16 => (&TWO_VECTORS[0], 2),
                    9..=15 => (&TWO_VECTORS[1], 2),
                    8 => (&ONE_VECTOR[0], 1),
                    _ => (&ONE_VECTOR[1], 1),
                };
                let lanes = (width - 8 * (vectors - 1)) as i32;
                let mask = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
                let mask = _mm256_cmpgt_epi32(_mm256_set1_epi32(lanes), mask);
                let (values, row_step) = panel_values(p, panel);
                // Blocks of nearly equal sizes, as large as the kernels take.
                let blocks = tile_rows.div_ceil(kernels.len());
                let mut row = first_row;
                for block in 0..blocks {
                    let rows = (first_row + tile_rows - row) / (blocks - block);
                    let block = Block {
                        a: a.data.as_ptr(),
                        rows: a.rows.as_ptr().add(row),
                        terms: a.cols.as_ptr().add(terms.start),
                        k: terms.len(),
                        b: values.add(terms.start * row_step),
                        b_row: row_step,
                        dst: dst.add(row * n + panel.start),
                        dst_row: n,
                        mask,
                        accumulate,
                    };
                    // SAFETY: the block's rows, terms and columns lie inside the matrices,
                    // whose views checked that their elements lie inside their slices; the
                    // lanes beyond the last column are masked.
                    kernels[rows - 1](&block);
                    row += rows;
                }
            }
        }
    }
}
