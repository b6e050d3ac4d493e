//! The blocking of [`gathered_matmul`](super::gathered_matmul)'s f32 products around a
//! family of SIMD micro-kernels ([`super::avx2`], [`super::avx512`]).
//!
//! The products of a convolution have few columns (8 to 32 output channels) or few terms,
//! where `gemm`'s kernels, which vectorise along the rows and keep 4 columns of
//! accumulators, wait on their additions, and they need the patches copied out (im2col).
//! These kernels vectorise along the rows of `b` and `dst` (their columns, a vector of
//! floats at a time), keep a block of `dst` in registers, and broadcast the values of the
//! left operand from wherever its offset tables put them: the left operand is never copied
//! (`b` only for long products, see [`MicroKernels::pack_terms`]).
//!
//! The columns are cut into panels (as wide as the family's widest kernel), the terms into
//! runs whose length depends on the product's sizes and the family alone: every element of
//! `dst` is the same sum in the same order however the columns are shared among threads.
//!
//! Narrow products fill a vector's lanes badly one term at a time (8 columns: half an
//! AVX-512 vector). Where a family has grouped kernels and the terms of the rows come in
//! groups of four consecutive values (the channels of a cell, for 4, 8, 12, ... channels),
//! a product of at most [`GROUPED_WIDTH`] columns takes them instead: four terms at a time,
//! a vector holding 4 columns by 4 terms, `b` packed in that order.

use super::{Gathered, MatRef};
use crate::buffer::Buffer;
use crate::cpu::Cpu;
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
    // SAFETY: the caller keeps this function's contract (its `# Safety` above).
    unsafe {
        if block.dst_rows.is_null() {
            block.dst.add(r * block.dst_row)
        } else {
            block.dst.add(*block.dst_rows.add(r) * block.dst_row)
        }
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
    /// The share of the L1 data cache that a run's part of a panel of `b` fills (see
    /// [`MicroKernels::run_terms`]), as a fraction.
    pub l1_share: (usize, usize),
    /// The terms and rows from which [`matmul`] copies the panels of `b` out, when `b` has
    /// more columns than a panel (a panel's rows are read once per block of rows: a long
    /// panel read in place, a row of `b` apart, overflows the cache sets that its addresses
    /// map to; with few rows, the copy costs more than it saves).
    pub pack_terms: usize,
    pub pack_rows: usize,
    /// The kernels for a panel of `width` columns, by rows (from 1 on): as many as the
    /// kernels take.
    pub kernels: fn(width: usize) -> &'static [Kernel],
    /// The kernels that take four terms at a time, if the family has them.
    pub grouped: Option<Grouped>,
}

impl MicroKernels {
    /// Terms of a run (see [`matmul`]): as many as make a panel's part of `b` fill the
    /// family's share of this CPU's L1 data cache, a multiple of 16.
    pub fn run_terms(&self) -> usize {
        self.run_terms_for(Cpu::get().l1d)
    }

    /// [`Self::run_terms`] for an L1 data cache of `l1d` bytes.
    fn run_terms_for(&self, l1d: usize) -> usize {
        let (part, whole) = self.l1_share;
        let bytes = l1d * part / whole;
        (bytes / (self.panel * std::mem::size_of::<f32>()) / 16 * 16).max(16)
    }
}

/// A family's kernels that take four terms at a time: for products of at most `width`
/// columns whose terms come in groups of four consecutive values of `a` ([`in_groups`]),
/// with `b` packed for them ([`pack_grouped`]).
pub(super) struct Grouped {
    /// The most columns of a product that they take (at most [`GROUPED_WIDTH`]).
    pub width: usize,
    /// The kernels for a panel of `width` columns, by rows (from 1 on).
    pub kernels: fn(width: usize) -> &'static [Kernel],
}

/// The most columns of a product that any family's grouped kernels take (those that
/// [`pack_grouped`] packs).
pub(super) const GROUPED_WIDTH: usize = 32;

/// Whether the offsets of a row's terms come in groups of four consecutive values (the
/// channels of a cell, for 4, 8, 12, ... channels): `terms[4g + i] = terms[4g] + i`.
fn in_groups(terms: &[usize]) -> bool {
    !terms.is_empty()
        && terms.len().is_multiple_of(4)
        && terms
            .chunks_exact(4)
            .all(|g| (1..4).all(|i| g[i] == g[0] + i))
}

/// Columns `cols` (at most [`GROUPED_WIDTH`]) of `b` packed for the grouped kernels: for
/// each group of four terms, `ceil(cols / 4)` vectors of 16 values, lane `4q + i` of
/// vector `v` the value of term `4g + i` in column `cols.start + 4v + q` (0 beyond `cols`).
fn pack_grouped(b: MatRef<'_, f32>, cols: &Range<usize>) -> Buffer<f32> {
    let vectors = cols.len().div_ceil(4);
    let mut packed = Buffer::<f32>::reused(b.rows / 4 * vectors * 16);
    if !cols.len().is_multiple_of(4) {
        packed.fill(0.0);
    }
    let rows = b.data[..b.rows * b.cols].chunks_exact(b.cols);
    for (term, row) in rows.enumerate() {
        let group = &mut packed[term / 4 * vectors * 16..(term / 4 + 1) * vectors * 16];
        for (c, &value) in row[cols.clone()].iter().enumerate() {
            group[c * 4 + term % 4] = value;
        }
    }
    packed
}

/// Rows of `a` that [`matmul`] takes through all its panels of columns before the next
/// rows, so that their values stay in the cache (a large gathered matrix would otherwise be
/// read from memory once per panel).
const TILE_ROWS: usize = 192;

/// Columns `cols` of `dst = a · b`, or of `dst += a · b` when `accumulate`, where `dst` is
/// the row-major matrix of `a.rows.len()` rows and `b.cols` columns at `dst` (or, with
/// `dst_rows`, its rows `dst_rows` are those of the product), by the kernels of `family`.
///
/// The terms are summed in runs of nearly equal lengths, at most `family.run_terms()`, each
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
    if let Some(grouped) = &family.grouped {
        // On the product's width, not the columns of this call: a product takes the same
        // kernels however its columns are shared among threads.
        if n <= grouped.width && in_groups(a.cols) {
            // Every product of `b` packs all of its columns (too few to share by columns).
            debug_assert_eq!(cols, 0..n);
            let owned;
            let packed: &[f32] = match b.packed {
                Some(kept) => kept.0.get_or_init(|| pack_grouped(b, &cols)),
                None => {
                    owned = pack_grouped(b, &cols);
                    &owned
                }
            };
            let vectors = cols.len().div_ceil(4);
            let panel = Panel {
                cols,
                kernels: (grouped.kernels)(vectors * 4),
                values: packed.as_ptr(),
                b_row: vectors * 16,
                b_group: 16,
            };
            // A group of terms holds as many values of `b` as a term of a 64-column panel.
            let runs = Runs::new(k / 4, family.run_terms(), 4);
            // SAFETY: as this function's contract, for the packed values of `b`.
            unsafe { blocks(&[panel], runs, (dst, dst_rows), accumulate, a, n) };
            return;
        }
    }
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
    let panels: Vec<Panel> = panels
        .into_iter()
        .map(|panel| {
            // The panel's first value, and the steps from a row and from a group to the next.
            let (values, b_row, b_group) = match &packed {
                Some(packed) => {
                    let group = (panel.start - cols.start) / 16;
                    (packed[group * k * 16..].as_ptr(), 16, k * 16)
                }
                // SAFETY: `cols`, and so the panel's first column, lies inside `b`'s columns.
                None => (unsafe { b.data.as_ptr().add(panel.start) }, n, 16),
            };
            Panel {
                kernels: (family.kernels)(panel.len()),
                cols: panel,
                values,
                b_row,
                b_group,
            }
        })
        .collect();
    // SAFETY: as this function's contract, for the panels of `cols` (their values those of
    // `b` or of its packed copy).
    unsafe {
        blocks(
            &panels,
            Runs::new(k, family.run_terms(), 1),
            (dst, dst_rows),
            accumulate,
            a,
            n,
        )
    };
}

/// A panel of columns of a product: its kernels and where its values of `b` lie.
struct Panel {
    cols: Range<usize>,
    kernels: &'static [Kernel],
    /// The panel's value of term 0 in its first column, and the steps from a term (a
    /// group of terms, for the grouped kernels) to the next and from a vector to the next.
    values: *const f32,
    b_row: usize,
    b_group: usize,
}

/// Runs of terms of nearly equal sizes: `units` units of `per_unit` terms (one, or four
/// for the grouped kernels) in runs of at most `most` units (one run when there are none).
#[derive(Clone, Copy)]
struct Runs {
    units: usize,
    runs: usize,
    per_unit: usize,
}

impl Runs {
    fn new(units: usize, most: usize, per_unit: usize) -> Self {
        Runs {
            units,
            runs: units.div_ceil(most.max(1)).max(1),
            per_unit,
        }
    }

    /// The units of run `run`.
    fn units(&self, run: usize) -> Range<usize> {
        run * self.units / self.runs..(run + 1) * self.units / self.runs
    }
}

/// The blocks of `dst (+)= a · b` over `panels`, the terms in `runs` (see [`matmul`]).
///
/// # Safety
/// As [`matmul`]'s, for the panels' columns, whose values and kernels are those of `b`.
unsafe fn blocks(
    panels: &[Panel],
    runs: Runs,
    (dst, dst_rows): (*mut f32, Option<&[usize]>),
    accumulate: bool,
    a: Gathered<'_, f32>,
    n: usize,
) {
    let m = a.rows.len();
    for run in 0..runs.runs {
        let units = runs.units(run);
        let terms = units.start * runs.per_unit..units.end * runs.per_unit;
        let accumulate = accumulate || run > 0;
        for first_row in (0..m).step_by(TILE_ROWS) {
            let tile_rows = (m - first_row).min(TILE_ROWS);
            for panel in panels {
                let kernels = panel.kernels;
                // Blocks of nearly equal sizes, as large as the kernels take.
                let blocks = tile_rows.div_ceil(kernels.len());
                let mut row = first_row;
                for block in 0..blocks {
                    let rows = (first_row + tile_rows - row) / (blocks - block);
                    // SAFETY: the block's rows, terms and columns lie inside the matrices
                    // (the caller's promise), so do the pointers to their first values.
                    let block = unsafe {
                        Block {
                            a: a.data.as_ptr(),
                            rows: a.rows.as_ptr().add(row),
                            terms: a.cols.as_ptr().add(terms.start),
                            k: terms.len(),
                            b: panel.values.add(units.start * panel.b_row),
                            b_row: panel.b_row,
                            b_group: panel.b_group,
                            dst: match dst_rows {
                                Some(_) => dst.add(panel.cols.start),
                                None => dst.add(row * n + panel.cols.start),
                            },
                            dst_row: n,
                            dst_rows: dst_rows.map_or(std::ptr::null(), |r| r.as_ptr().add(row)),
                            width: panel.cols.len(),
                            accumulate,
                        }
                    };
                    // SAFETY: the CPU has the kernels' instructions (the caller's promise);
                    // the block's rows, terms and columns lie inside the matrices, whose
                    // views checked that their elements lie inside their slices.
                    unsafe { kernels[rows - 1](&block) };
                    row += rows;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::KernelPath;

    /// The runs of terms of the measured machines' caches: 128 terms of AVX-512 panels in
    /// 48 KiB, 512 of AVX2 panels in 32 KiB; 80 of AVX-512 panels in 32 KiB (Zen 4).
    #[test]
    fn runs_of_terms_fill_their_share_of_the_l1_cache() {
        let (avx512, avx2) = (&super::super::avx512::FAMILY, &super::super::avx2::FAMILY);
        assert_eq!(avx512.run_terms_for(48 << 10), 128);
        assert_eq!(avx512.run_terms_for(32 << 10), 80);
        assert_eq!(avx2.run_terms_for(32 << 10), 512);
        assert_eq!(avx2.run_terms_for(48 << 10), 768);
        assert_eq!(avx512.run_terms_for(1 << 10), 16);
    }

    #[test]
    fn terms_in_groups_are_runs_of_four_consecutive_offsets() {
        assert!(in_groups(&[0, 1, 2, 3]));
        assert!(in_groups(&[8, 9, 10, 11, 20, 21, 22, 23]));
        assert!(!in_groups(&[]));
        assert!(!in_groups(&[0, 1, 2]));
        assert!(!in_groups(&[0, 1, 2, 4]));
        assert!(!in_groups(&[0, 2, 4, 6]));
        assert!(!in_groups(&[0, 1, 2, 3, 4, 5]));
    }

    #[test]
    fn packed_values_lie_where_the_grouped_kernels_read_them() {
        // 8 terms by 7 columns, value 10 * term + column; columns 1..6 packed.
        let b: Vec<f32> = (0..8 * 7).map(|i| (10 * (i / 7) + i % 7) as f32).collect();
        let packed = pack_grouped(MatRef::row_major(&b, 8, 7), &(1..6));
        assert_eq!(packed.len(), 2 * 2 * 16);
        for g in 0..2 {
            for v in 0..2 {
                for lane in 0..16 {
                    let (q, i) = (lane / 4, lane % 4);
                    let column = 1 + 4 * v + q;
                    let want = if column < 6 {
                        (10 * (4 * g + i) + column) as f32
                    } else {
                        0.0
                    };
                    assert_eq!(packed[(g * 2 + v) * 16 + lane], want, "{g} {v} {lane}");
                }
            }
        }
    }

    /// The AVX2 and AVX-512 families' products of terms in groups: the grouped kernels give
    /// the sums of the one-term kernels (the same family without them) to rounding, and
    /// differ from them in the last bits somewhere, so that they are the kernels that ran.
    #[test]
    fn the_families_run_their_grouped_kernels() {
        let families = [
            (
                KernelPath::Avx2,
                &super::super::avx2::FAMILY,
                &[1, 3, 4][..],
            ),
            (
                KernelPath::Avx512,
                &super::super::avx512::FAMILY,
                &[4, 8, 16, 24, 32][..],
            ),
        ];
        for (path, family, widths) in families {
            if !path.is_available() {
                println!("skipping the {path:?} family: this CPU lacks its instructions");
                continue;
            }
            grouped_kernels_ran(family, widths);
        }
    }

    /// The check of [`the_families_run_their_grouped_kernels`] for `family`, on products of
    /// `widths` columns.
    fn grouped_kernels_ran(family: &MicroKernels, widths: &[usize]) {
        let one_term = MicroKernels {
            grouped: None,
            ..*family
        };
        let (m, k) = (37, 72);
        let data: Vec<f32> = (0..m * k)
            .map(|i| ((i * 7919) % 2001) as f32 / 1000.0 - 1.0)
            .collect();
        let rows: Vec<usize> = (0..m).map(|i| i * k).collect();
        let terms: Vec<usize> = (0..k).collect();
        let a = Gathered::new(&data, &rows, &terms);
        for &n in widths {
            let b: Vec<f32> = (0..k * n)
                .map(|i| ((i * 104_729) % 2001) as f32 / 1000.0 - 1.0)
                .collect();
            let b = MatRef::row_major(&b, k, n);
            let run = |family: &MicroKernels| {
                let mut dst = vec![f32::NAN; m * n];
                // SAFETY: the CPU has the family's instructions (checked by the caller); the
                // matrices' views hold their elements and `dst` holds the product.
                unsafe { matmul(family, (dst.as_mut_ptr(), None), 0..n, false, a, b) };
                dst
            };
            let (grouped, plain) = (run(family), run(&one_term));
            for (g, p) in grouped.iter().zip(&plain) {
                assert!(
                    (g - p).abs() < 1e-4 * p.abs().max(1.0),
                    "{n} columns: {g} vs {p}"
                );
            }
            assert_ne!(
                grouped, plain,
                "{n} columns: the same sums in the same order"
            );
        }
    }
}
