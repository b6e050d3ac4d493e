//! The tiles of a block: their transforms, and the 16 products of a block's transformed
//! tiles (by the transformed kernel forward, by the transformed output gradients for the
//! kernel gradient).

use super::{Maps, Output, Transformed};
use crate::buffer::Buffer;
use crate::matmul::{gathered_matmul, Gathered, MatMut, MatRef};
use crate::simd::{vectorized, KernelPath};
use crate::Float;

/// The transformed values of a block of tiles.
pub(super) struct Block<E: Float> {
    maps: Maps,
    /// `V[ξ]`, `[tiles, in]` each, one after the other.
    inputs: Buffer<E>,
    /// `M[ξ]`, `[tiles, out]` each.
    products: Buffer<E>,
    /// The offsets of the rows and columns of `V[ξ]`, for the products.
    rows: Vec<usize>,
    cols: Vec<usize>,
    /// A row of the maps' input channels outside the maps.
    zeros: Vec<E>,
    /// The output channels of a cell outside the maps.
    zeros_out: Vec<E>,
    /// `Bᵀ d` of a row of tiles: 4 rows of `2 * tile_cols + 2` cells (from the column of
    /// padding on the left), one after the other.
    columns: Vec<E>,
    /// `Aᵀ M` of a tile: 2 rows of 4 cells of the output channels.
    sums: Vec<E>,
}

/// `dst[i] = f(a[i], b[i])`.
#[inline(always)]
pub(super) fn zip2<E: Copy>(dst: &mut [E], a: &[E], b: &[E], f: impl Fn(E, E) -> E) {
    for ((d, &a), &b) in dst.iter_mut().zip(a).zip(b) {
        *d = f(a, b);
    }
}

/// `dst[i] = f(dst[i], a[i], b[i], c[i])`.
#[inline(always)]
pub(super) fn zip3<E: Copy>(dst: &mut [E], [a, b, c]: [&[E]; 3], f: impl Fn(E, E, E, E) -> E) {
    for (((d, &a), &b), &c) in dst.iter_mut().zip(a).zip(b).zip(c) {
        *d = f(*d, a, b, c);
    }
}

impl<E: Float> Block<E> {
    /// The buffers of a block of `tiles` tiles.
    pub(super) fn new(maps: Maps, tiles: usize) -> Self {
        let [c, n] = maps.channels;
        let width = 2 * maps.tiles()[1] + 2;
        Block {
            maps,
            inputs: Buffer::reused(16 * tiles * c),
            products: Buffer::reused(16 * tiles * n),
            rows: (0..tiles).map(|t| t * c).collect(),
            cols: (0..c).collect(),
            zeros: vec![E::zero(); maps.cols * c],
            zeros_out: vec![E::zero(); n],
            columns: vec![E::zero(); 4 * width * c],
            sums: vec![E::zero(); 8 * n],
        }
    }

    /// Transforms, multiplies and transforms back the tiles of the rows of tiles `rows`
    /// (the row's index over the batch, and its outputs).
    pub(super) fn run(
        mut self,
        (path, kernel, threads): (KernelPath, &Transformed<E>, usize),
        input: &[E],
        output: Output<'_, E>,
        rows: Vec<(usize, &mut [E])>,
    ) {
        let [c, n] = self.maps.channels;
        let tile_cols = self.maps.tiles()[1];
        let tiles = rows.len() * tile_cols;
        let indices: Vec<usize> = rows.iter().map(|&(row, _)| row).collect();
        self.transform_inputs(input, &indices, |_, _, _| {});
        for xi in 0..16 {
            let a = Gathered::new(&self.inputs[xi * tiles * c..], &self.rows, &self.cols);
            let dst = &mut self.products[xi * tiles * n..][..tiles * n];
            let dst = MatMut::row_major(dst, tiles, n);
            gathered_matmul(path, dst, false, a, kernel.matrix(xi), threads);
        }
        vectorized(
            #[inline(always)]
            || {
                for (r, (_, out)) in rows.into_iter().enumerate() {
                    for tx in 0..tile_cols {
                        self.transform_output(r * tile_cols + tx, tiles);
                        self.write_tile(output, out, tx);
                    }
                }
            },
        );
    }

    /// Writes `V = Bᵀ d B` of the tiles of the rows of tiles `rows` (over the batch), in
    /// order, calling `each(self, [row, tx], t)` after that of tile `tx` of row `row` (tile
    /// `t` of the block).
    #[inline(always)]
    fn transform_inputs(
        &mut self,
        input: &[E],
        rows: &[usize],
        mut each: impl FnMut(&mut Self, [usize; 2], usize),
    ) {
        let tile_cols = self.maps.tiles()[1];
        let tiles = rows.len() * tile_cols;
        vectorized(
            #[inline(always)]
            || {
                for (r, &row) in rows.iter().enumerate() {
                    self.transform_columns(input, row);
                    for tx in 0..tile_cols {
                        let t = r * tile_cols + tx;
                        self.transform_rows(tx, t, tiles);
                        each(self, [row, tx], t);
                    }
                }
            },
        );
    }

    /// Adds the products `V[ξ]ᵀ · (A dY Aᵀ)[ξ]` of the rows of tiles `rows` (over the batch)
    /// to the 16 `[in, out]` matrices `sums` (writes them over `sums` unless `accumulate`),
    /// the products on `threads` threads.
    pub(super) fn add_products(
        mut self,
        (path, threads, accumulate): (KernelPath, usize, bool),
        input: &[E],
        grad_out: &[E],
        rows: &[usize],
        sums: &mut [E],
    ) {
        let [c, n] = self.maps.channels;
        let tiles = rows.len() * self.maps.tiles()[1];
        self.transform_inputs(
            input,
            rows,
            #[inline(always)]
            |block, at, t| block.transform_grad(grad_out, at, t, tiles),
        );
        // `V[ξ]ᵀ`: the channels of a tile are its rows, the tiles its terms.
        let (channels, terms): (Vec<usize>, Vec<usize>) =
            ((0..c).collect(), (0..tiles).map(|t| t * c).collect());
        for xi in 0..16 {
            let a = Gathered::new(&self.inputs[xi * tiles * c..], &channels, &terms);
            let b = MatRef::row_major(&self.products[xi * tiles * n..][..tiles * n], tiles, n);
            let dst = MatMut::row_major(&mut sums[xi * c * n..][..c * n], c, n);
            gathered_matmul(path, dst, accumulate, a, b, threads);
        }
    }

    /// Writes `A dY Aᵀ` of the output gradient of tile `tx` of row of tiles `row` (over the
    /// batch) as tile `t` of the block's `tiles` of [`Block::products`]: the adjoint of
    /// [`Block::transform_output`] (zeros for the cells outside the maps).
    #[inline(always)]
    fn transform_grad(&mut self, grad_out: &[E], [row, tx]: [usize; 2], t: usize, tiles: usize) {
        let Maps { rows, cols, .. } = self.maps;
        let n = self.maps.channels[1];
        let tile_rows = self.maps.tiles()[0];
        let (image, ty) = (row / tile_rows, row % tile_rows);
        let zeros = &self.zeros_out[..n];
        let cell = |dy: usize, dx: usize| -> &[E] {
            let (y, x) = (2 * ty + dy, 2 * tx + dx);
            if y < rows && x < cols {
                &grad_out[((image * rows + y) * cols + x) * n..][..n]
            } else {
                zeros
            }
        };
        let [p, q, r, s] = [cell(0, 0), cell(0, 1), cell(1, 0), cell(1, 1)];
        let (u, v) = self.sums.split_at_mut(4 * n);
        // A dY: rows p q, p + r q + s, p - r q - s, -r -s (u the first column, v the
        // second); then the same on the columns of each row: u, u + v, u - v, -v.
        let (u, v) = (&mut u[..4 * n], &mut v[..4 * n]);
        for (i, (u, v)) in u.chunks_exact_mut(n).zip(v.chunks_exact_mut(n)).enumerate() {
            match i {
                0 => {
                    u.copy_from_slice(p);
                    v.copy_from_slice(q);
                }
                1 => {
                    zip2(u, p, r, |a, b| a + b);
                    zip2(v, q, s, |a, b| a + b);
                }
                2 => {
                    zip2(u, p, r, |a, b| a - b);
                    zip2(v, q, s, |a, b| a - b);
                }
                _ => {
                    zip2(u, r, r, |a, _| -a);
                    zip2(v, s, s, |a, _| -a);
                }
            }
        }
        let (u, v) = (&u[..], &v[..]);
        for i in 0..4 {
            let (u, v) = (&u[i * n..][..n], &v[i * n..][..n]);
            let at = |j: usize| ((4 * i + j) * tiles + t) * n;
            let products = &mut self.products;
            products[at(0)..][..n].copy_from_slice(u);
            zip2(&mut products[at(1)..][..n], u, v, |a, b| a + b);
            zip2(&mut products[at(2)..][..n], u, v, |a, b| a - b);
            zip2(&mut products[at(3)..][..n], v, v, |a, _| -a);
        }
    }

    /// `Bᵀ d` of the input rows that row of tiles `row` (over the batch) reads, into
    /// [`Block::columns`]: rows 0 - 2, 1 + 2, 2 - 1 and 1 - 3 of its four.
    #[inline(always)]
    fn transform_columns(&mut self, input: &[E], row: usize) {
        let Maps { rows, cols, .. } = self.maps;
        let c = self.maps.channels[0];
        let tile_rows = self.maps.tiles()[0];
        let (image, ty) = (row / tile_rows, row % tile_rows);
        let zeros = &self.zeros[..cols * c];
        let d: [&[E]; 4] = std::array::from_fn(|i| {
            let y = (2 * ty + i).wrapping_sub(1);
            if y < rows {
                &input[(image * rows + y) * cols * c..][..cols * c]
            } else {
                zeros
            }
        });
        let width = self.columns.len() / 4;
        for (i, t) in self.columns.chunks_exact_mut(width).enumerate() {
            // The cells of the maps, after the column of padding on the left; the padding
            // stays zero.
            let t = &mut t[c..][..cols * c];
            match i {
                0 => zip2(t, d[0], d[2], |a, b| a - b),
                1 => zip2(t, d[1], d[2], |a, b| a + b),
                2 => zip2(t, d[2], d[1], |a, b| a - b),
                _ => zip2(t, d[1], d[3], |a, b| a - b),
            }
        }
    }

    /// `V = (Bᵀ d) B` of tile column `tx` from [`Block::columns`], as tile `t` of the
    /// block's `tiles`: columns 0 - 2, 1 + 2, 2 - 1 and 1 - 3 of each row.
    #[inline(always)]
    fn transform_rows(&mut self, tx: usize, t: usize, tiles: usize) {
        let c = self.maps.channels[0];
        let width = self.columns.len() / 4;
        let mut matrices = self.inputs.chunks_exact_mut(tiles * c);
        for row in self.columns.chunks_exact(width) {
            let u = |j: usize| &row[(2 * tx + j) * c..][..c];
            let mut v = || &mut matrices.next().expect("16 matrices")[t * c..][..c];
            zip2(v(), u(0), u(2), |a, b| a - b);
            zip2(v(), u(1), u(2), |a, b| a + b);
            zip2(v(), u(2), u(1), |a, b| a - b);
            zip2(v(), u(1), u(3), |a, b| a - b);
        }
    }

    /// `Aᵀ M` of tile `t` of the block's `tiles` into [`Block::sums`]: rows 0 + 1 + 2 and
    /// 1 - 2 - 3 of each column.
    #[inline(always)]
    fn transform_output(&mut self, t: usize, tiles: usize) {
        let n = self.maps.channels[1];
        let m = |xi: usize| &self.products[(xi * tiles + t) * n..][..n];
        let (top, bottom) = self.sums.split_at_mut(4 * n);
        for (j, (s0, s1)) in top
            .chunks_exact_mut(n)
            .zip(bottom.chunks_exact_mut(n))
            .enumerate()
        {
            zip3(s0, [m(j), m(4 + j), m(8 + j)], |_, a, b, c| a + b + c);
            zip3(s1, [m(4 + j), m(8 + j), m(12 + j)], |_, a, b, c| a - b - c);
        }
    }

    /// `(Aᵀ M) A` from [`Block::sums`] (columns 0 + 1 + 2 and 1 - 2 - 3 of each row),
    /// written (or added) to the cells of tile column `tx` of the output rows `out` that
    /// are in the maps.
    #[inline(always)]
    fn write_tile(&self, output: Output<'_, E>, out: &mut [E], tx: usize) {
        let (n, cols) = (self.maps.channels[1], self.maps.cols);
        let rows = out.len() / (cols * n);
        for (r, row) in out.chunks_exact_mut(cols * n).take(rows).enumerate() {
            let s = |j: usize| &self.sums[(4 * r + j) * n..][..n];
            for dx in 0..2 {
                let x = 2 * tx + dx;
                if x >= cols {
                    continue;
                }
                let o = &mut row[x * n..][..n];
                let accumulate = matches!(output, Output::Plain { accumulate: true });
                let sum = |o: E, y: E| if accumulate { o + y } else { y };
                if dx == 0 {
                    zip3(o, [s(0), s(1), s(2)], |o, a, b, c| sum(o, a + b + c));
                } else {
                    zip3(o, [s(1), s(2), s(3)], |o, a, b, c| sum(o, a - b - c));
                }
                if let Output::Activated { bias, activation } = output {
                    for (o, &b) in o.iter_mut().zip(bias) {
                        *o = activation.apply(*o + b);
                    }
                }
            }
        }
    }
}
