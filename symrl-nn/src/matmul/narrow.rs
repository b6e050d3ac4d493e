//! Kernel gradients of narrow layers on the AVX-512 path: `dst += aᵀ · b` for a gathered
//! `a` of many rows (the patches of a batch, the product's terms) and a `b` of few columns
//! (a layer's output channels), computed as the transpose of `bᵀ · a`, whose rows are
//! `b`'s columns and whose columns are `a`'s, a vector of consecutive columns of `a` at a
//! time ([`TRANSPOSED`]).
//!
//! The product of `aᵀ` by the blocked kernels broadcasts a value of `a` per term and row of
//! `aᵀ` and fills each vector with columns of `b`: for 8 columns, half an AVX-512 vector
//! (the AVX2 kernels'), each broadcast feeding one FMA. Here the vectors hold the runs of
//! consecutive columns of `a` (the channels of a patch's kernel row: 24 values in a 3x3
//! convolution of 8 channels, a vector and a half) and each broadcast value of `b` feeds
//! an FMA per vector of the block. Every element is the sum over all terms in order, on any
//! number of threads (the threads share the rows of `bᵀ · a`).

use super::avx512::{Transposed, TRANSPOSED};
use super::{Gathered, MatRef};
use crate::buffer::Buffer;
use rayon::prelude::*;

/// The most columns of `b` with which the kernels apply: beyond, the blocked kernels fill
/// their vectors with `b`'s columns.
pub(super) const MOST_COLUMNS: usize = 32;

/// The rows of `bᵀ · a` of a block, at most (the kernels' rows).
const BLOCK_ROWS: usize = 4;

/// The vectors of a block, at most (the kernels' vectors).
const BLOCK_VECTORS: usize = 6;

/// The vectors of `a`'s columns: their offsets from a row's start and their lanes, and for
/// each column of `a` its place in a row of `bᵀ · a` (16 values per vector).
#[derive(Debug, PartialEq)]
pub(super) struct Vectors {
    offsets: Vec<usize>,
    masks: Vec<u16>,
    places: Vec<usize>,
}

impl Vectors {
    /// The columns `cols` (offsets in `a`'s rows) in runs of consecutive offsets cut into
    /// vectors of 16; `None` when those would leave a quarter of their lanes empty or more.
    pub(super) fn of(cols: &[usize]) -> Option<Self> {
        let mut vectors = Vectors {
            offsets: Vec::new(),
            masks: Vec::new(),
            places: Vec::with_capacity(cols.len()),
        };
        let mut lanes = 16;
        for (j, &col) in cols.iter().enumerate() {
            let continues = j > 0 && col == cols[j - 1] + 1 && lanes < 16;
            if !continues {
                vectors.offsets.push(col);
                vectors.masks.push(0);
                lanes = 0;
            }
            let last = vectors.masks.len() - 1;
            vectors.masks[last] |= 1 << lanes;
            vectors.places.push(16 * last + lanes);
            lanes += 1;
        }
        (4 * cols.len() >= 3 * 16 * vectors.offsets.len()).then_some(vectors)
    }

    /// The values of a row of `bᵀ · a`.
    fn width(&self) -> usize {
        16 * self.offsets.len()
    }

    /// Whether these vectors fill more of their lanes than the blocked kernels would fill
    /// with `n` columns of `b` (half an AVX-512 vector for 8 or fewer: the AVX2 kernels), so
    /// that the kernels here pay. Measured on the default and paper networks' kernel
    /// gradients (one thread, the Zen 5 EPYC of `docs/benchmarks.md`): 8 channels to 8
    /// (runs of 24: 3/4 of the lanes, against half) 0.65 of the FMA peak against 0.37, 24
    /// to 24 (9/10 against 3/4) 0.84 against 0.68; 8 to 16 and 16 to 32 (3/4 and all of
    /// the lanes against all) 0.68 and 0.82 against 0.72 and 0.96.
    pub(super) fn pay_for(&self, n: usize) -> bool {
        // Lanes used out of lanes spent, as `used / spent` compared crosswise.
        let (used, spent) = (self.places.len(), self.width());
        let (b_used, b_spent) = if n <= 8 {
            (n, 16)
        } else {
            (n, n.next_multiple_of(16))
        };
        used * b_spent > b_used * spent
    }
}

/// `dst += aᵀ · b` for `dst` the row-major `a.cols.len() x b.cols` matrix at `dst`, `a`'s
/// columns in `vectors` ([`Vectors::of`] of `a.cols`) and `b` of at most [`MOST_COLUMNS`]
/// columns, with the rows of `bᵀ · a` on up to `threads` threads.
///
/// # Safety
/// The CPU has AVX-512F; the shapes match (`a.rows.len() == b.rows`) and `dst` holds
/// `a.cols.len() * b.cols` values that no other thread accesses.
pub(super) unsafe fn add_transposed(
    dst: &mut [f32],
    a: Gathered<'_, f32>,
    b: MatRef<'_, f32>,
    vectors: &Vectors,
    threads: usize,
) {
    let (m, n, width) = (a.rows.len(), b.cols, vectors.width());
    debug_assert!(m == b.rows && n <= MOST_COLUMNS && dst.len() >= a.cols.len() * n);
    let mut product = Buffer::<f32>::reused(n * width);
    let block_rows = |(block, rows): (usize, &mut [f32])| {
        let first = block * BLOCK_ROWS;
        let height = rows.len() / width;
        for first_vector in (0..vectors.offsets.len()).step_by(BLOCK_VECTORS) {
            let count = (vectors.offsets.len() - first_vector).min(BLOCK_VECTORS);
            // SAFETY: the block's terms are `a`'s rows, its vectors' unmasked lanes the
            // runs of `a`'s columns (inside `a`, whose view checked them), its columns of
            // `b` columns `first..first + height` of `b`'s `m` rows, and its part of the
            // product `height` rows of `count` vectors of `rows`.
            unsafe {
                let block = Transposed {
                    a: a.data.as_ptr(),
                    rows: a.rows.as_ptr(),
                    m,
                    vectors: vectors.offsets.as_ptr().add(first_vector),
                    masks: vectors.masks.as_ptr().add(first_vector),
                    b: b.data.as_ptr().add(first),
                    b_row: n,
                    dst: rows.as_mut_ptr().add(16 * first_vector),
                    dst_row: width,
                };
                TRANSPOSED[count - 1][height - 1](&block);
            }
        }
    };
    let blocks = product.chunks_mut(BLOCK_ROWS * width).enumerate();
    if threads > 1 {
        let blocks: Vec<(usize, &mut [f32])> = blocks.collect();
        blocks.into_par_iter().for_each(block_rows);
    } else {
        blocks.for_each(block_rows);
    }
    for (dst, &place) in dst.chunks_exact_mut(n).zip(&vectors.places) {
        for (o, d) in dst.iter_mut().enumerate() {
            *d += product[o * width + place];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_of_columns_fill_vectors_or_are_refused() {
        // Three runs of 24 (the patches of a 3x3 kernel over 8 channels): 6 vectors, 3/4 of
        // their lanes used.
        let cols: Vec<usize> = (0..72).map(|j| j / 24 * 100 + j % 24).collect();
        let vectors = Vectors::of(&cols).expect("3/4 of the lanes");
        assert_eq!(vectors.offsets, [0, 16, 100, 116, 200, 216]);
        assert_eq!(vectors.masks, [0xffff, 0xff, 0xffff, 0xff, 0xffff, 0xff]);
        assert_eq!(&vectors.places[..26], {
            let mut p: Vec<usize> = (0..24).collect();
            p.extend([32, 33]);
            p
        });
        // Runs of 6 (a 1x1 kernel over 6 channels) leave most lanes empty.
        let sparse: Vec<usize> = (0..12).map(|j| j / 6 * 50 + j % 6).collect();
        assert!(Vectors::of(&sparse).is_none());
        let whole = Vectors::of(&(0..64).collect::<Vec<_>>()).expect("whole vectors");
        // Runs of 24 pay against 8 columns (half a vector) and 24 (3/4 of two), not against
        // 16; whole vectors against none of 16 and 32.
        assert!(vectors.pay_for(8) && vectors.pay_for(4) && !vectors.pay_for(16));
        assert!(whole.pay_for(24) && !whole.pay_for(16) && !whole.pay_for(32));
    }
}
