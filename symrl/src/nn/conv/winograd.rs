//! Winograd's minimal filtering F(2x2, 3x3) (Lavin and Gray, "Fast Algorithms for
//! Convolutional Neural Networks", 2016) for 3x3 convolutions of stride 1 with "same"
//! padding: the forward pass, the input gradient (the same convolution by the flipped
//! kernel) and the kernel gradient (the adjoint of the forward pass's transforms).
//!
//! The output is cut into tiles of 2x2 cells. The 4x4 input cells a tile reads become
//! `V = Bᵀ d B` (16 values per channel), the kernel `U = G g Gᵀ` (16 values per pair of
//! channels, transformed once per stage), and the tile's outputs `Y = Aᵀ M A` of the 16
//! products `M[ξ] = V[ξ] · U[ξ]` (`[tiles, in] x [in, out]`): 16 multiply-adds per pair of
//! channels make four outputs where the direct convolution takes 36. The kernel gradient is
//! `Gᵀ (sum over tiles of V[ξ]ᵀ · (A dY Aᵀ)[ξ]) G`, 16 products over the tiles. The
//! transforms are additions (and halvings), so the results are the direct convolution's up
//! to rounding.
//!
//! The tiles go through the transforms and products in blocks of whole rows of tiles, whose
//! transformed values stay in the cache; a block's outputs are contiguous rows of the
//! output. The blocks (and the groups of blocks of a kernel gradient) are fixed by the sizes
//! alone, so every output is the same sum in the same order on any number of threads.

use super::ConvGeometry;
use crate::nn::buffer::Buffer;
use crate::nn::matmul::{gathered_matmul, Gathered, MatMut, MatRef, Packed};
use crate::nn::simd::{vectorized, KernelPath};
use crate::nn::{from_f32, Float};
use rayon::prelude::*;

/// The fewest input and output channels with which the transforms pay: their cost grows
/// with the channels, the products' with their square. Measured on the paper network
/// (layer by layer, and the whole actor): its 24-channel layers on 50x50 maps ran as fast
/// or slower in tiles; with its 48-channel layers on 25x25 maps in tiles too, the actor ran
/// 2 to 9% faster than with only its 96-channel and wider ones, whose layers on 12x12 maps
/// ran 20 to 30% faster.
const MIN_CHANNELS: usize = 48;

/// The smallest map side for any batch: on 3x3 maps, 2x2 tiles compute 16 outputs for 9
/// (and the direct convolution skips the taps that read padding); on maps of 4 to 7 cells
/// a side, the tiles pay only with [`SMALL_MAP_TILES`].
const MIN_SIDE: usize = 8;

/// The fewest tiles with which a convolution on maps smaller than [`MIN_SIDE`] (but of at
/// least 4 cells a side) takes the tiles: the 192-channel layers on 6x6 maps ran 17% slower
/// in tiles at batch 16 (144 tiles), 19% faster at batch 128 (1152).
const SMALL_MAP_TILES: usize = 1024;

/// The transformed values (inputs and outputs of the products) a block of tiles holds, at
/// most, unless a block is one row of tiles.
const BLOCK_VALUES: usize = 48 << 10;

/// The fewest tiles of a block, so that each product reads its transformed kernel for
/// enough rows.
const MIN_BLOCK_TILES: usize = 32;

/// The blocks a convolution is cut into at least (when it has as many rows of tiles), so
/// that the threads share it.
const MIN_BLOCKS: usize = 4;

/// The groups of blocks of a kernel gradient that sum their products apart (the threads
/// share the groups).
const KERNEL_GRAD_GROUPS: usize = 4;

/// The fewest tiles of a block when the transformed kernel holds more than
/// [`BLOCK_VALUES`]: read from memory rather than the cache, it must serve more rows.
const LARGE_KERNEL_TILES: usize = 256;

/// Whether the convolution of geometry `g` runs as F(2x2, 3x3): a 3x3 kernel, stride 1,
/// "same" padding, and enough channels and cells for the transforms to pay.
pub(super) fn applies(g: &ConvGeometry) -> bool {
    [
        g.kernel_rows,
        g.kernel_cols,
        g.stride,
        g.pad_top,
        g.pad_left,
    ] == [3, 3, 1, 1, 1]
        && (g.out_rows, g.out_cols) == (g.in_rows, g.in_cols)
        && g.in_channels.min(g.out_channels) >= MIN_CHANNELS
        && match g.in_rows.min(g.in_cols) {
            side if side >= MIN_SIDE => true,
            side if side >= 4 => {
                g.batch * g.in_rows.div_ceil(2) * g.in_cols.div_ceil(2) >= SMALL_MAP_TILES
            }
            _ => false,
        }
}

/// A 3x3 kernel transformed, `U[ξ] = (G g Gᵀ)[ξ]`: 16 `[in, out]` matrices, and where the
/// products keep them packed.
#[derive(Debug)]
pub(super) struct Transformed<E: Float> {
    values: Buffer<E>,
    channels: [usize; 2],
    packed: [Packed; 16],
}

impl<E: Float> Transformed<E> {
    /// The transform of `kernel`, of sizes `[3, 3, in, out]` (the Keras layout).
    ///
    /// # Panics
    /// When the kernel is not 3x3 or has another number of values.
    pub(super) fn new(kernel: &[E], [kh, kw, c, n]: [usize; 4]) -> Self {
        assert_eq!([kh, kw], [3, 3], "F(2x2, 3x3) takes 3x3 kernels");
        assert_eq!(kernel.len(), 9 * c * n, "a kernel of the given sizes");
        let half = from_f32::<E>(0.5);
        let len = c * n;
        // Row `i` of G applied to three matrices: G's rows are `[1, 0, 0]`, `[1, 1, 1] / 2`,
        // `[1, -1, 1] / 2` and `[0, 0, 1]`.
        let combine = |i: usize, dst: &mut [E], [a, b, e]: [&[E]; 3]| match i {
            0 => dst.copy_from_slice(a),
            1 => zip3(dst, [a, b, e], |_, a, b, e| (a + b + e) * half),
            2 => zip3(dst, [a, b, e], |_, a, b, e| (a - b + e) * half),
            _ => dst.copy_from_slice(e),
        };
        let tap = |y: usize, x: usize| &kernel[(y * 3 + x) * len..][..len];
        // G g: row `i` of G over the kernel's rows, for each column `x`; then (G g) Gᵀ: row
        // `j` of G over the columns of each row `i`. Not on the threads: this runs in a
        // chunk's pass, where the other threads wait for it.
        let mut rows = vec![E::zero(); 12 * len];
        let mut values = Buffer::reused(16 * len);
        vectorized(
            #[inline(always)]
            || {
                for (ix, row) in rows.chunks_exact_mut(len).enumerate() {
                    let (i, x) = (ix / 3, ix % 3);
                    combine(i, row, [tap(0, x), tap(1, x), tap(2, x)]);
                }
                for (xi, u) in values.chunks_exact_mut(len).enumerate() {
                    let (i, j) = (xi / 4, xi % 4);
                    let row = |x: usize| &rows[(3 * i + x) * len..][..len];
                    combine(j, u, [row(0), row(1), row(2)]);
                }
            },
        );
        Transformed {
            values,
            channels: [c, n],
            packed: Default::default(),
        }
    }

    /// The product's right operand of element `xi`.
    fn matrix(&self, xi: usize) -> MatRef<'_, E> {
        let [c, n] = self.channels;
        MatRef::row_major(&self.values[xi * c * n..][..c * n], c, n).with_packed(&self.packed[xi])
    }
}

/// What the tiles' outputs become.
#[derive(Clone, Copy)]
pub(super) enum Output<'a, E> {
    /// `activation(y + bias)`, overwriting (the forward pass).
    Activated {
        /// One per output channel.
        bias: &'a [E],
        /// Applied last.
        activation: super::Activation,
    },
    /// `y`, added to the destination when `accumulate` (an input gradient).
    Plain { accumulate: bool },
}

/// The sizes of a convolution as the tiles see them: images, rows and columns of the maps
/// (the same in and out), and channels in and out.
#[derive(Clone, Copy, Debug)]
pub(super) struct Maps {
    batch: usize,
    rows: usize,
    cols: usize,
    channels: [usize; 2],
}

impl Maps {
    /// The sizes of the forward pass of `g`.
    pub(super) fn forward(g: &ConvGeometry) -> Self {
        Maps {
            batch: g.batch,
            rows: g.in_rows,
            cols: g.in_cols,
            channels: [g.in_channels, g.out_channels],
        }
    }

    /// The sizes of the input gradient of `g` (the output gradient in, the input's out).
    pub(super) fn input_grad(g: &ConvGeometry) -> Self {
        Maps {
            channels: [g.out_channels, g.in_channels],
            ..Maps::forward(g)
        }
    }

    /// Rows and columns of tiles of an image.
    fn tiles(&self) -> [usize; 2] {
        [self.rows.div_ceil(2), self.cols.div_ceil(2)]
    }

    /// The rows of tiles of a block (the last block of the batch may have fewer): as many
    /// as [`BLOCK_VALUES`] allow, and enough for a large kernel to be read for many tiles
    /// at a time, but at most a [`MIN_BLOCKS`]th of the batch's.
    fn rows_per_block(&self) -> usize {
        let [c, n] = self.channels;
        let [tile_rows, tile_cols] = self.tiles();
        let fewest = if 16 * c * n > BLOCK_VALUES {
            LARGE_KERNEL_TILES
        } else {
            MIN_BLOCK_TILES
        };
        (BLOCK_VALUES / (16 * (c + n)))
            .max(fewest)
            .div_ceil(tile_cols)
            .min((self.batch * tile_rows).div_ceil(MIN_BLOCKS))
            .max(1)
    }
}

/// Writes (or adds, as `output` says) the convolution of `input` (NHWC, `maps`) by the
/// transformed kernel into `out`, with the blocks of tiles on up to `threads` threads.
///
/// # Panics
/// When the slices or the kernel do not have the sizes of `maps`.
pub(super) fn convolve<E: Float>(
    path: KernelPath,
    maps: Maps,
    input: &[E],
    kernel: &Transformed<E>,
    output: Output<'_, E>,
    out: &mut [E],
    threads: usize,
) {
    let [c, n] = maps.channels;
    assert_eq!(
        kernel.channels, maps.channels,
        "a kernel of the maps' channels"
    );
    let cells = maps.batch * maps.rows * maps.cols;
    let (input, out) = (&input[..cells * c], &mut out[..cells * n]);
    let [tile_rows, tile_cols] = maps.tiles();
    let per_block = maps.rows_per_block();
    let mut rows_out: Vec<(usize, &mut [E])> = Vec::new();
    let mut rest = out;
    for image in 0..maps.batch {
        for ty in 0..tile_rows {
            let len = (maps.rows - 2 * ty).min(2) * maps.cols * n;
            let (head, tail) = std::mem::take(&mut rest).split_at_mut(len);
            rows_out.push((image * tile_rows + ty, head));
            rest = tail;
        }
    }
    let mut blocks: Vec<Vec<(usize, &mut [E])>> = Vec::new();
    for row in rows_out {
        match blocks.last_mut() {
            Some(block) if block.len() < per_block => block.push(row),
            _ => blocks.push(vec![row]),
        }
    }
    // The blocks on the threads when there are enough of them, otherwise each product.
    let parallel = threads > 1 && blocks.len() >= threads;
    let product_threads = if parallel { 1 } else { threads };
    let run = |block: Vec<(usize, &mut [E])>| {
        let tiles = block.len() * tile_cols;
        let products = (path, kernel, product_threads);
        Block::new(maps, tiles).run(products, input, output, block)
    };
    if parallel {
        blocks.into_par_iter().for_each(run);
    } else {
        blocks.into_iter().for_each(run);
    }
}

/// Adds to `kernel_grad` (`[3, 3, in, out]`) the kernel gradient of the convolution of
/// `input` (sizes `maps`, those of the forward pass) for the gradient `grad_out` of its
/// output, with the groups of blocks of tiles on up to `threads` threads: the adjoint of
/// the forward pass's transforms, `Gᵀ (sum over tiles of V[ξ]ᵀ · (A dY Aᵀ)[ξ]) G`.
///
/// The blocks go in [`KERNEL_GRAD_GROUPS`] groups that sum their products apart, the
/// groups' sums added in order, on any number of threads.
///
/// # Panics
/// When the slices do not have the sizes of `maps`.
pub(super) fn add_kernel_grad<E: Float>(
    path: KernelPath,
    maps: Maps,
    input: &[E],
    grad_out: &[E],
    kernel_grad: &mut [E],
    threads: usize,
) {
    let [c, n] = maps.channels;
    let cells = maps.batch * maps.rows * maps.cols;
    let (input, grad_out) = (&input[..cells * c], &grad_out[..cells * n]);
    let rows: Vec<usize> = (0..maps.batch * maps.tiles()[0]).collect();
    let blocks: Vec<&[usize]> = rows.chunks(maps.rows_per_block()).collect();
    let groups: Vec<&[&[usize]]> = blocks
        .chunks(blocks.len().div_ceil(KERNEL_GRAD_GROUPS).max(1))
        .collect();
    let parallel = threads > 1 && groups.len() > 1;
    let product_threads = if parallel { 1 } else { threads };
    let group_sum = |blocks: &[&[usize]]| {
        let mut sums = Buffer::zeros(16 * c * n);
        for rows in blocks {
            let tiles = rows.len() * maps.tiles()[1];
            let block = Block::new(maps, tiles);
            block.add_products((path, product_threads), input, grad_out, rows, &mut sums);
        }
        sums
    };
    let sums: Vec<Buffer<E>> = if parallel {
        groups.into_par_iter().map(group_sum).collect()
    } else {
        groups.into_iter().map(group_sum).collect()
    };
    let mut sums = sums.into_iter();
    let Some(mut total) = sums.next() else {
        return;
    };
    for sum in sums {
        total.iter_mut().zip(sum.iter()).for_each(|(t, s)| *t += *s);
    }
    add_untransformed(&total, [c, n], kernel_grad);
}

/// Adds `Gᵀ dU G` of the 16 `[in, out]` matrices `du` to the `[3, 3, in, out]` kernel
/// gradient `kernel_grad`: the adjoint of [`Transformed::new`].
fn add_untransformed<E: Float>(du: &[E], [c, n]: [usize; 2], kernel_grad: &mut [E]) {
    let half = from_f32::<E>(0.5);
    // Column `y` of G: its entries in rows 0 to 3.
    let column = |y: usize| -> [E; 4] {
        let (one, zero) = (E::one(), E::zero());
        match y {
            0 => [one, half, half, zero],
            1 => [zero, half, -half, zero],
            _ => [zero, half, half, one],
        }
    };
    let matrices: Vec<&[E]> = du.chunks_exact(c * n).collect();
    for (tap, grad) in kernel_grad.chunks_exact_mut(c * n).enumerate().take(9) {
        let (gy, gx) = (column(tap / 3), column(tap % 3));
        for xi in 0..16 {
            let weight = gy[xi / 4] * gx[xi % 4];
            if weight != E::zero() {
                for (g, &u) in grad.iter_mut().zip(matrices[xi]) {
                    *g += weight * u;
                }
            }
        }
    }
}

/// The transformed values of a block of tiles.
struct Block<E: Float> {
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
fn zip2<E: Copy>(dst: &mut [E], a: &[E], b: &[E], f: impl Fn(E, E) -> E) {
    for ((d, &a), &b) in dst.iter_mut().zip(a).zip(b) {
        *d = f(a, b);
    }
}

/// `dst[i] = f(dst[i], a[i], b[i], c[i])`.
#[inline(always)]
fn zip3<E: Copy>(dst: &mut [E], [a, b, c]: [&[E]; 3], f: impl Fn(E, E, E, E) -> E) {
    for (((d, &a), &b), &c) in dst.iter_mut().zip(a).zip(b).zip(c) {
        *d = f(*d, a, b, c);
    }
}

impl<E: Float> Block<E> {
    /// The buffers of a block of `tiles` tiles.
    fn new(maps: Maps, tiles: usize) -> Self {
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
    fn run(
        mut self,
        (path, kernel, threads): (KernelPath, &Transformed<E>, usize),
        input: &[E],
        output: Output<'_, E>,
        rows: Vec<(usize, &mut [E])>,
    ) {
        let [c, n] = self.maps.channels;
        let tile_cols = self.maps.tiles()[1];
        let tiles = rows.len() * tile_cols;
        vectorized(
            #[inline(always)]
            || {
                for (r, &(row, _)) in rows.iter().enumerate() {
                    self.transform_columns(input, row);
                    for tx in 0..tile_cols {
                        self.transform_rows(tx, r * tile_cols + tx, tiles);
                    }
                }
            },
        );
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

    /// Adds the products `V[ξ]ᵀ · (A dY Aᵀ)[ξ]` of the rows of tiles `rows` (over the batch)
    /// to the 16 `[in, out]` matrices `sums`, the products on `threads` threads.
    fn add_products(
        mut self,
        (path, threads): (KernelPath, usize),
        input: &[E],
        grad_out: &[E],
        rows: &[usize],
        sums: &mut [E],
    ) {
        let [c, n] = self.maps.channels;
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
                        self.transform_grad(grad_out, [row, tx], t, tiles);
                    }
                }
            },
        );
        // `V[ξ]ᵀ`: the channels of a tile are its rows, the tiles its terms.
        let (channels, terms): (Vec<usize>, Vec<usize>) =
            ((0..c).collect(), (0..tiles).map(|t| t * c).collect());
        for xi in 0..16 {
            let a = Gathered::new(&self.inputs[xi * tiles * c..], &channels, &terms);
            let b = MatRef::row_major(&self.products[xi * tiles * n..][..tiles * n], tiles, n);
            let dst = MatMut::row_major(&mut sums[xi * c * n..][..c * n], c, n);
            gathered_matmul(path, dst, true, a, b, threads);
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

#[cfg(test)]
mod tests {
    use super::super::geometry::flip;
    use super::super::kernels::tests::naive;
    use super::super::Activation;
    use super::*;
    use crate::nn::simd::available_paths;
    use crate::nn::test_values::values;
    use crate::nn::ConvSpec;

    /// Square and not, odd and even sides (a last row and column of tiles half outside),
    /// channels in and out from 16, batches of one image and more, and a block of tiles
    /// ending inside an image (the 33 columns: 17 tiles a row).
    fn geometries() -> Vec<ConvGeometry> {
        [
            [1, 4, 4, 16, 16],
            [2, 5, 7, 16, 20],
            [3, 6, 6, 17, 16],
            [1, 9, 4, 24, 48],
            [2, 7, 33, 16, 16],
        ]
        .into_iter()
        .map(|[b, h, w, c, n]| ConvGeometry::new([b, h, w, c], [3, 3, c, n], ConvSpec::SAME))
        .collect()
    }

    /// The largest distance of `got` from `want`, over the largest magnitude of `want`
    /// (infinite where a value of `got` is NaN).
    fn relative_error(got: &[f64], want: &[f64]) -> f64 {
        assert_eq!(got.len(), want.len());
        let scale = want.iter().fold(1.0f64, |m, w| m.max(w.abs()));
        let distance = |(g, w): (&f64, &f64)| (g - w).abs();
        let far = got.iter().zip(want).map(distance).fold(0.0f64, |m, d| {
            if d.is_nan() {
                f64::INFINITY
            } else {
                m.max(d)
            }
        });
        far / scale
    }

    /// `values` in `E`.
    fn cast<E: Float>(values: &[f64]) -> Vec<E> {
        values.iter().map(|&x| E::from_f64(x).unwrap()).collect()
    }

    /// `values` back in f64.
    fn uncast<E: Float>(values: &[E]) -> Vec<f64> {
        values.iter().map(|v| v.to_f64().unwrap()).collect()
    }

    /// The convolution of `input` by `kernel` through the tiles, in `E` on `threads`
    /// threads, by `path`, written over (or added to) `out`.
    fn convolve_in<E: Float>(
        path: KernelPath,
        (maps, input, kernel): (Maps, &[f64], &[f64]),
        output: Output<'_, f64>,
        out: &[f64],
        threads: usize,
    ) -> Vec<f64> {
        let [c, n] = maps.channels;
        let transformed = Transformed::new(&cast::<E>(kernel), [3, 3, c, n]);
        let bias;
        let output = match output {
            Output::Activated {
                bias: b,
                activation,
            } => {
                bias = cast::<E>(b);
                Output::Activated {
                    bias: &bias,
                    activation,
                }
            }
            Output::Plain { accumulate } => Output::Plain { accumulate },
        };
        let mut got = cast::<E>(out);
        let input = cast::<E>(input);
        convolve(path, maps, &input, &transformed, output, &mut got, threads);
        uncast(&got)
    }

    /// The kernel gradient of the convolution of `input` for `grad_out` through the tiles,
    /// in `E` on `threads` threads, by `path`, added to `before`.
    fn kernel_grad_in<E: Float>(
        path: KernelPath,
        (maps, input, grad_out): (Maps, &[f64], &[f64]),
        before: &[f64],
        threads: usize,
    ) -> Vec<f64> {
        let mut grad = cast::<E>(before);
        let (input, grad_out) = (cast::<E>(input), cast::<E>(grad_out));
        add_kernel_grad(path, maps, &input, &grad_out, &mut grad, threads);
        uncast(&grad)
    }

    /// The forward pass (bias and relu) and the input gradient (written and added) match
    /// the reference loops: to 1e-12 of the largest value in f64, 1e-5 in f32, on every
    /// kernel path; and are the same on 1 and 3 threads.
    #[test]
    fn tiles_match_the_reference_loops() {
        for g in geometries() {
            let (c, n) = (g.in_channels, g.out_channels);
            let x = values(g.batch * g.in_rows * g.in_cols * c, 1);
            let k = values(9 * c * n, 2);
            let bias = values(n, 3);
            let grad_out = values(g.gemm_rows() * n, 4);
            let [out, grad_in, _, _] = naive(&g, &x, &k, &grad_out);
            let relu: Vec<f64> = out
                .chunks_exact(n)
                .flat_map(|o| o.iter().zip(&bias).map(|(o, b)| (o + b).max(0.0)))
                .collect();
            let flipped = flip(&k, [3, 3, c, n]);
            let halves = values(grad_in.len(), 5);
            let added: Vec<f64> = grad_in.iter().zip(&halves).map(|(g, h)| g + h).collect();
            let activated = Output::Activated {
                bias: &bias,
                activation: Activation::Relu,
            };
            let cases = [
                (
                    Maps::forward(&g),
                    &x[..],
                    &k[..],
                    activated,
                    &out[..],
                    &relu,
                ),
                (
                    Maps::input_grad(&g),
                    &grad_out[..],
                    &flipped[..],
                    Output::Plain { accumulate: false },
                    &out[..0],
                    &grad_in,
                ),
                (
                    Maps::input_grad(&g),
                    &grad_out[..],
                    &flipped[..],
                    Output::Plain { accumulate: true },
                    &halves[..],
                    &added,
                ),
            ];
            for (case, (maps, input, kernel, output, start, want)) in cases.into_iter().enumerate()
            {
                let start = if start.is_empty() {
                    vec![f64::NAN; want.len()]
                } else {
                    start.to_vec()
                };
                let what = format!("{g:?}, case {case}");
                let args = (maps, input, kernel);
                let exact = convolve_in::<f64>(KernelPath::Portable, args, output, &start, 1);
                assert!(relative_error(&exact, want) < 1e-12, "{what}");
                for path in available_paths() {
                    let one = convolve_in::<f32>(path, args, output, &start, 1);
                    assert!(relative_error(&one, want) < 1e-5, "{what}, {path:?}");
                    let three = convolve_in::<f32>(path, args, output, &start, 3);
                    assert_eq!(one, three, "{what}, {path:?}: threads");
                }
            }
        }
    }

    /// The kernel gradient from the tiles matches the reference loops' (added to values
    /// there before): to 1e-12 of the largest value in f64, 1e-5 in f32, on every kernel
    /// path; and is the same on 1 and 3 threads.
    #[test]
    fn kernel_gradients_from_tiles_match_the_reference_loops() {
        for g in geometries() {
            let (c, n) = (g.in_channels, g.out_channels);
            let x = values(g.batch * g.in_rows * g.in_cols * c, 1);
            let k = values(9 * c * n, 2);
            let grad_out = values(g.gemm_rows() * n, 4);
            let [_, _, grad_k, _] = naive(&g, &x, &k, &grad_out);
            let before = values(grad_k.len(), 6);
            let want: Vec<f64> = grad_k.iter().zip(&before).map(|(g, b)| g + b).collect();
            let args = (Maps::forward(&g), &x[..], &grad_out[..]);
            let run = |path, threads| match path {
                None => kernel_grad_in::<f64>(KernelPath::Portable, args, &before, threads),
                Some(path) => kernel_grad_in::<f32>(path, args, &before, threads),
            };
            let what = format!("{g:?}");
            assert!(relative_error(&run(None, 1), &want) < 1e-12, "{what}");
            for path in available_paths() {
                let one = run(Some(path), 1);
                assert!(relative_error(&one, &want) < 1e-5, "{what}, {path:?}");
                assert_eq!(one, run(Some(path), 3), "{what}, {path:?}: threads");
            }
        }
    }

    /// Only 3x3 kernels of stride 1 with "same" padding, with at least 48 channels in and
    /// out, on maps of at least 8x8 (or of 4x4 to 7x7 in batches of at least 1024 tiles),
    /// take the tiles.
    #[test]
    fn only_same_3x3_convolutions_of_enough_channels_and_cells_apply() {
        let same = |input: [usize; 4], kernel| ConvGeometry::new(input, kernel, ConvSpec::SAME);
        assert!(applies(&same([1, 8, 9, 48], [3, 3, 48, 48])));
        assert!(!applies(&same([1, 8, 8, 47], [3, 3, 47, 64])));
        assert!(!applies(&same([1, 8, 8, 64], [3, 3, 64, 47])));
        // 6x6 maps: 9 tiles an image.
        assert!(!applies(&same([113, 6, 6, 64], [3, 3, 64, 64])));
        assert!(applies(&same([114, 6, 6, 64], [3, 3, 64, 64])));
        assert!(!applies(&same([1000, 3, 3, 64], [3, 3, 64, 64])));
        assert!(!applies(&same([1, 8, 8, 64], [1, 1, 64, 64])));
        assert!(!applies(&same([1, 8, 8, 64], [5, 5, 64, 64])));
        let spec = |stride, padding| crate::nn::ConvSpec { stride, padding };
        let strided = spec(2, crate::nn::Padding::Same);
        assert!(!applies(&ConvGeometry::new(
            [1, 8, 8, 64],
            [3, 3, 64, 64],
            strided
        )));
        let valid = spec(1, crate::nn::Padding::Valid);
        assert!(!applies(&ConvGeometry::new(
            [1, 8, 8, 64],
            [3, 3, 64, 64],
            valid
        )));
    }
}
