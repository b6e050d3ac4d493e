//! The blocking of [`gathered_matmul`](super::gathered_matmul)'s f32 products around a
//! family of SIMD micro-kernels ([`super::avx2`], [`super::avx512`]).
//!
//! The products of a convolution have few columns (8 to 32 output channels) or few terms,
//! where `gemm`'s kernels, which vectorise along the rows and keep 4 columns of
//! accumulators, wait on their additions, and they need the patches copied out (im2col).
//! These kernels vectorise along the rows of `b` and `dst` (their columns, a vector of
//! floats at a time), keep a block of `dst` in registers, and broadcast the values of the
//! left operand from wherever its offset tables put them: the left operand is never copied
//! (`b` only for long products, see [`PACK_TERMS`]).
//!
//! The columns are cut into panels (as wide as the family's widest kernel), the terms into
//! runs whose length depends on the product's sizes and the family alone: every element of
//! `dst` is the same sum in the same order however the columns are shared among threads.

use super::{Gathered, MatRef};
use crate::nn::buffer::Buffer;
use std::ops::Range;

/// One block of rows and columns of a product and where to find its operands.
pub(super) struct Block {
    /// The values of the left operand.
    pub a: *const f32,
    /// The offsets in `a` of the block's rows (one per row of the kernel).
    pub rows: *const usize,
    /// The offsets in `a` of the terms of a row, and their number.
    pub terms: *const usize,
    pub k: usize,
    /// `b`'s first value in the block's columns, the step from a row of `b` to the next, and
    /// from a group of 16 columns to the next.
    pub b: *const f32,
    pub b_row: usize,
    pub b_group: usize,
    /// The block's first value of `dst` and the step from a row to the next; or, when
    /// `dst_rows` is not null, the value of row 0 in the block's first column, and the rows
    /// of the block's rows (one per row of the kernel).
    pub dst: *mut f32,
    pub dst_row: usize,
    pub dst_rows: *const usize,
    /// The block's columns (those of the last vector beyond them are masked).
    pub width: usize,
    /// Whether to add to `dst` rather than overwrite it.
    pub accumulate: bool,
}

/// The first value of `dst` in row `r` of `block` and its first column.
///
/// # Safety
/// The block has at least `r + 1` rows.
#[inline(always)]
pub(super) unsafe fn row_start(block: &Block, r: usize) -> *mut f32 {
    if block.dst_rows.is_null() {
        block.dst.add(r * block.dst_row)
    } else {
        block.dst.add(*block.dst_rows.add(r) * block.dst_row)
    }
}

/// A kernel for blocks of one shape.
///
/// # Safety
/// The CPU has the kernel's instructions; the block's rows, terms and columns lie inside
/// `a`, `b` and `dst`.
pub(super) type Kernel = unsafe fn(&Block);

/// A family of micro-kernels and the blocking that suits it.
pub(super) struct MicroKernels {
    /// Columns of a panel at most (a multiple of 16).
    pub panel: usize,
    /// Terms of a run (see [`matmul`]).
    pub run_terms: usize,
    /// The terms and rows from which [`matmul`] copies the panels of `b` out, when `b` has
    /// more columns than a panel (a panel's rows are read once per block of rows: a long
    /// panel read in place, a row of `b` apart, overflows the cache sets that its addresses
    /// map to; with few rows, the copy costs more than it saves).
    pub pack_terms: usize,
    pub pack_rows: usize,
    /// The kernels for a panel of `width` columns, by rows (from 1 on): as many as the
    /// kernels take.
    pub kernels: fn(width: usize) -> &'static [Kernel],
}

/// Rows of `a` that [`matmul`] takes through all its panels of columns before the next
/// rows, so that their values stay in the cache (a large gathered matrix would otherwise be
/// read from memory once per panel).
const TILE_ROWS: usize = 192;

/// Columns `cols` of `dst = a · b`, or of `dst += a · b` when `accumulate`, where `dst` is
/// the row-major matrix of `a.rows.len()` rows and `b.cols` columns at `dst` (or, with
/// `dst_rows`, its rows `dst_rows` are those of the product), by the kernels of `family`.
///
/// The terms are summed in runs of nearly equal lengths, at most `family.run_terms`, each
/// over all rows before the next (in long products: the kernel gradient's sums over every
/// pixel of a batch), so that the part of a panel of `b` that a run reads stays in the L1
/// cache across the blocks of rows.
///
/// # Safety
/// The CPU has the instructions of `family`'s kernels; `dst` points to the values of the
/// product's rows (those of `dst_rows`), of which no other thread accesses columns `cols`;
/// the shapes match and `cols` lies inside `b`'s columns.
pub(super) unsafe fn matmul(
    family: &MicroKernels,
    (dst, dst_rows): (*mut f32, Option<&[usize]>),
    cols: Range<usize>,
    accumulate: bool,
    a: Gathered<'_, f32>,
    b: MatRef<'_, f32>,
) {
    debug_assert!(a.cols.len() == b.rows && cols.end <= b.cols);
    let (m, n, k) = (a.rows.len(), b.cols, b.rows);
    let panels: Vec<Range<usize>> = cols
        .clone()
        .step_by(family.panel)
        .map(|first| first..(first + family.panel).min(cols.end))
        .collect();
    // `b`'s columns in groups of 16, each group's rows one after the other (16 values per
    // row), when copied out.
    let pack = k > family.pack_terms && m >= family.pack_rows && n > family.panel;
    let packed = pack.then(|| {
        let groups = cols.len().div_ceil(16);
        let mut packed = Buffer::<f32>::reused(groups * k * 16);
        for (g, packed) in packed.chunks_exact_mut(k * 16).enumerate() {
            let group = cols.start + 16 * g..(cols.start + 16 * (g + 1)).min(cols.end);
            for (row, packed) in b.data.chunks_exact(n).zip(packed.chunks_exact_mut(16)) {
                packed[..group.len()].copy_from_slice(&row[group.clone()]);
            }
        }
        packed
    });
    // A panel's first value, and the steps from a row and from a group to the next.
    let panel_values = |panel: &Range<usize>| match &packed {
        Some(packed) => {
            let group = (panel.start - cols.start) / 16;
            (packed[group * k * 16..].as_ptr(), 16, k * 16)
        }
        None => (b.data.as_ptr().add(panel.start), n, 16),
    };
    // Runs of terms of nearly equal sizes (one when `k` is 0).
    let runs = k.div_ceil(family.run_terms).max(1);
    for run in 0..runs {
        let terms = run * k / runs..(run + 1) * k / runs;
        let accumulate = accumulate || run > 0;
        for first_row in (0..m).step_by(TILE_ROWS) {
            let tile_rows = (m - first_row).min(TILE_ROWS);
            for panel in &panels {
                let kernels = (family.kernels)(panel.len());
                let (values, b_row, b_group) = panel_values(panel);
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
                        b: values.add(terms.start * b_row),
                        b_row,
                        b_group,
                        dst: match dst_rows {
                            Some(_) => dst.add(panel.start),
                            None => dst.add(row * n + panel.start),
                        },
                        dst_row: n,
                        dst_rows: dst_rows.map_or(std::ptr::null(), |r| r.as_ptr().add(row)),
                        width: panel.len(),
                        accumulate,
                    };
                    // SAFETY: the CPU has the kernels' instructions (the caller's promise);
                    // the block's rows, terms and columns lie inside the matrices, whose
                    // views checked that their elements lie inside their slices.
                    kernels[rows - 1](&block);
                    row += rows;
                }
            }
        }
    }
}
