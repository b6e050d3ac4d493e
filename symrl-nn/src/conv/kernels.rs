//! The CPU kernels of the convolution: forward and backward passes of a batch (in a chain,
//! one chunk of images) over plain slices, as products whose left operand is gathered in
//! place from the padded input or the dilated output gradient ([`gathered_matmul`]).
//!
//! - Forward: `out = activation(patches · kernel + bias)`, the patches read from the padded
//!   input through the offsets of their corners (one per output pixel) and of their taps.
//! - Kernel gradient: `patchesᵀ · grad`, the same gathered matrix transposed.
//! - Input gradient: the correlation of the dilated output gradient with the flipped kernel
//!   (see [`ConvGeometry::dilate`]), another gathered product, written straight into the
//!   input gradient (no scatter of patch gradients).
//!
//! Wide 3x3 layers of stride 1 with "same" padding take the tiles of Winograd's F(2x2,
//! 3x3) for all three instead ([`winograd`]; where [`winograd::applies`]).

use super::geometry::transpose;
use super::winograd::{self, Maps, Output, Transformed};
use super::{Activation, ConvGeometry};
use crate::buffer::Buffer;
use crate::matmul::{
    add_transposed_matmul, gathered_matmul, gathered_matmul_rows, Gathered, MatMut, MatRef, Packed,
    RowsMut,
};
use crate::simd::{vectorized, KernelPath};
use crate::Float;
use std::ops::Range;
use std::sync::OnceLock;

/// The parameters of a convolution and the input it reads.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ConvData<'a, E: Float> {
    /// The NHWC input batch.
    pub input: &'a [E],
    /// The kernel as the `[patch_len, out_channels]` matrix.
    pub kernel: &'a [E],
    /// One bias per output channel.
    pub bias: &'a [E],
    /// The offset tables of the convolution's geometry.
    pub tables: &'a Tables,
    /// The kernels of the products.
    pub path: KernelPath,
    /// Where the kernel and the flipped kernel are kept packed between products.
    pub packed: [&'a Packed; 2],
    /// The kernel of the pass's product (forward: the kernel; backward: the flipped
    /// kernel) transformed, when the product takes the tiles of F(2x2, 3x3) instead
    /// ([`winograd`]).
    pub tiles: Option<&'a Transformed<E>>,
}

/// Where the backward pass adds the gradients of a convolution's input, kernel and bias.
#[derive(Debug)]
pub(crate) struct ConvGrads<'a, E> {
    /// Of the input batch; `None` when nothing reads it (the input of a network's trunk),
    /// so that its product is skipped.
    pub input: Option<&'a mut [E]>,
    /// Whether `input` holds no gradient yet: its values are overwritten, not added to.
    pub fresh_input: bool,
    /// Of the kernel.
    pub kernel: &'a mut [E],
    /// Of the bias.
    pub bias: &'a mut [E],
}

/// The input with its padding (see [`ConvGeometry::padded`]): the input itself, or a copy.
fn padded<'a, E: Float>(
    g: &ConvGeometry,
    input: &'a [E],
    copy: &'a mut Option<Buffer<E>>,
) -> &'a [E] {
    if g.is_unpadded() {
        return input;
    }
    let padded = copy.insert(Buffer::reused(g.padded().len(g.batch)));
    g.pad(input, padded);
    padded
}

/// Where the values of a gathered matrix lie: the offsets of its rows (corners) and of its
/// columns (taps from a corner); and, when that saves enough work, for each tap of the
/// kernel the rows whose windows read data through it rather than the zeros around the
/// data ([`TapRows`]).
#[derive(Debug)]
struct Offsets {
    corners: Vec<usize>,
    taps: Vec<usize>,
    tap_rows: Option<TapRows>,
}

/// For each tap of a kernel (a run of `channels` consecutive terms of a product), the rows
/// of the product whose windows read data through it: a product over the other rows would
/// add zeros (the padding of small maps: on 3x3 maps, 40% of the taps of a 3x3 kernel).
#[derive(Debug)]
struct TapRows {
    /// The terms of a tap (channels of a cell).
    channels: usize,
    /// Per tap, its rows in increasing order and their corners.
    rows: Vec<(Vec<usize>, Vec<usize>)>,
}

/// The fewest of the terms of a product that [`TapRows`] must leave out to be used (a
/// product per tap adds the partial sums of the others in memory).
const MIN_SAVING: f64 = 0.15;

/// The fewest channels per tap with which [`TapRows`] are used: a product per tap reads
/// and writes its destination once per tap, which costs more than it saves for few terms
/// per tap (the default network's 16-channel layers on 8x8 maps ran twice as slow).
const MIN_TAP_CHANNELS: usize = 64;

/// The shape of the windows of a gathered matrix over NHWC maps, as far as [`TapRows`]
/// needs it.
struct Windows {
    /// Images, and rows and columns of windows (of the product's rows) per image.
    batch: usize,
    cells: [usize; 2],
    /// The map cell of the corner of window `(0, 0)`, and the step between windows.
    origin: [usize; 2],
    stride: usize,
    /// Rows and columns of a window, and channels of a cell.
    kernel: [usize; 2],
    channels: usize,
    /// The rows and columns of the maps that hold data (zeros around).
    data: [Range<usize>; 2],
}

impl Windows {
    /// The windows of the patches of `g` in its padded input.
    fn of_patches(g: &ConvGeometry) -> Self {
        let padded = g.padded();
        Windows {
            batch: g.batch,
            cells: [g.out_rows, g.out_cols],
            origin: [0, 0],
            stride: g.stride,
            kernel: [g.kernel_rows, g.kernel_cols],
            channels: g.in_channels,
            data: [
                g.pad_top..(g.pad_top + g.in_rows).min(padded.rows),
                g.pad_left..(g.pad_left + g.in_cols).min(padded.cols),
            ],
        }
    }

    /// Along each axis, for each offset of the kernel, the window positions that read data
    /// through it; or `None` when leaving out the others would spare less than
    /// [`MIN_SAVING`] of the product's terms or the taps have fewer than
    /// [`MIN_TAP_CHANNELS`] channels.
    fn inside(&self) -> Option<[Vec<Vec<usize>>; 2]> {
        if self.channels < MIN_TAP_CHANNELS {
            return None;
        }
        let inside = |axis: usize, offset: usize| -> Vec<usize> {
            (0..self.cells[axis])
                .filter(|p| {
                    let cell = self.origin[axis] + p * self.stride + offset;
                    self.data[axis].contains(&cell)
                })
                .collect()
        };
        let [cells_y, cells_x] = self.cells;
        let [kh, kw] = self.kernel;
        let per_axis: [Vec<Vec<usize>>; 2] = [
            (0..kh).map(|o| inside(0, o)).collect(),
            (0..kw).map(|o| inside(1, o)).collect(),
        ];
        let kept = kept_windows(&per_axis);
        (kept as f64 <= (1.0 - MIN_SAVING) * (kh * kw * cells_y * cells_x) as f64)
            .then_some(per_axis)
    }

    /// The rows of the product (row-major, image by image; `corners` the offsets of their
    /// corners) that read data through each tap, or `None` when the products are better
    /// over all taps (see [`Self::inside`]).
    fn tap_rows(&self, corners: &[usize]) -> Option<TapRows> {
        let per_axis = self.inside()?;
        let [cells_y, cells_x] = self.cells;
        let [kh, kw] = self.kernel;
        let mut rows = Vec::with_capacity(kh * kw);
        for ys in &per_axis[0] {
            for xs in &per_axis[1] {
                // Image by image, in increasing order.
                let mut tap = Vec::with_capacity(self.batch * ys.len() * xs.len());
                for image in 0..self.batch {
                    for &y in ys {
                        tap.extend(xs.iter().map(|&x| (image * cells_y + y) * cells_x + x));
                    }
                }
                let tap_corners = tap.iter().map(|&r| corners[r]).collect();
                rows.push((tap, tap_corners));
            }
        }
        Some(TapRows {
            channels: self.channels,
            rows,
        })
    }
}

/// The windows of an image, summed over the taps, that read data through each tap, for the
/// positions `per_axis` of [`Windows::inside`].
fn kept_windows(per_axis: &[Vec<Vec<usize>>; 2]) -> usize {
    let along = |axis: &Vec<Vec<usize>>| axis.iter().map(Vec::len).sum::<usize>();
    along(&per_axis[0]) * along(&per_axis[1])
}

impl ConvGeometry {
    /// The multiply-adds of one pass of this convolution as the direct convolution counts
    /// them (`gemm_rows * patch_len * out_channels`): its forward pass, and each of its
    /// gradients (input and kernel), takes as many.
    pub fn multiply_adds(&self) -> u64 {
        (self.gemm_rows() * self.patch_len() * self.out_channels) as u64
    }

    /// The multiply-adds that this crate's kernels perform in the forward pass of this
    /// convolution: fewer than [`Self::multiply_adds`] where it takes Winograd's tiles (16
    /// per pair of channels for a tile of 2x2 outputs, against 36) or leaves out the taps
    /// that read the padding of small maps. The gradients perform about as many.
    pub fn performed_multiply_adds(&self) -> u64 {
        let (c, n) = (self.in_channels as u64, self.out_channels as u64);
        if winograd::applies(self) {
            let tiles = (self.batch * self.in_rows.div_ceil(2) * self.in_cols.div_ceil(2)) as u64;
            return 16 * tiles * c * n;
        }
        match Windows::of_patches(self).inside() {
            Some(per_axis) => self.batch as u64 * kept_windows(&per_axis) as u64 * c * n,
            None => self.multiply_adds(),
        }
    }
}

impl Offsets {
    /// The offsets of a gathered matrix of windows of shape `windows` with these `corners`
    /// and `taps`.
    fn new(corners: Vec<usize>, taps: Vec<usize>, windows: &Windows) -> Self {
        let tap_rows = windows.tap_rows(&corners);
        Offsets {
            corners,
            taps,
            tap_rows,
        }
    }

    /// The matrix of these offsets in `data`.
    fn matrix<'a, E>(&'a self, data: &'a [E]) -> Gathered<'a, E> {
        Gathered::new(data, &self.corners, &self.taps)
    }

    /// `dst = a · b`, or `dst += a · b` when `accumulate`, for the matrix `a` of these
    /// offsets in `data` and `dst` of `b.cols` columns, by `path` on `threads` threads;
    /// tap by tap over the rows that read data through it where there are [`TapRows`]
    /// (every element is then summed tap after tap, in order).
    fn product<E: Float>(
        &self,
        path: KernelPath,
        (dst, accumulate): (&mut [E], bool),
        data: &[E],
        b: MatRef<'_, E>,
        threads: usize,
    ) {
        let n = b.cols();
        let Some(tap_rows) = &self.tap_rows else {
            let m = self.corners.len();
            let dst = MatMut::row_major(dst, m, n);
            gathered_matmul(path, dst, accumulate, self.matrix(data), b, threads);
            return;
        };
        if !accumulate {
            dst[..self.corners.len() * n].fill(E::zero());
        }
        let c = tap_rows.channels;
        for (tap, (rows, corners)) in tap_rows.rows.iter().enumerate() {
            let terms = tap * c..(tap + 1) * c;
            let a = Gathered::new(data, corners, &self.taps[terms.clone()]);
            let dst = RowsMut::new(&mut *dst, n, rows);
            gathered_matmul_rows(path, dst, true, a, b.row_range(terms), threads);
        }
    }
}

impl Offsets {
    /// `dst = a · flipped`, or `dst += a · flipped` when `accumulate`, for the matrix `a` of
    /// these offsets (the windows of an input gradient, with [`TapRows`]) in the dilated
    /// gradient `data` and the flipped kernel of `kernel` (`[kh, kw, c, n]`, its channels
    /// `[c, n]`), from the kernel itself: for each tap, the product by the flipped kernel's
    /// rows of the tap is the transpose of the product of the kernel's tap (`c x n`, read in
    /// place) by the transpose of the tap's rows of `a` (`n x rows`), so that only the
    /// tap's rows are transposed, there and back, rather than the kernel.
    ///
    /// # Panics
    /// Without [`TapRows`].
    fn product_by_kernel<E: Float>(
        &self,
        path: KernelPath,
        (dst, accumulate): (&mut [E], bool),
        data: &[E],
        (kernel, [c, n]): (&[E], [usize; 2]),
        threads: usize,
    ) {
        let tap_rows = self.tap_rows.as_ref().expect("products tap by tap");
        if !accumulate {
            dst[..self.corners.len() * c].fill(E::zero());
        }
        let taps = tap_rows.rows.len();
        let channel_rows: Vec<usize> = (0..c).map(|ci| ci * n).collect();
        let channel_terms: Vec<usize> = (0..n).collect();
        let most = tap_rows.rows.iter().map(|(rows, _)| rows.len()).max();
        let most = most.unwrap_or(0);
        let mut picked = Buffer::reused(most * n);
        let (mut product, mut back) = (Buffer::reused(most * c), Buffer::reused(most * c));
        for (tap, (rows, corners)) in tap_rows.rows.iter().enumerate() {
            let m = rows.len();
            if m == 0 {
                continue;
            }
            // The tap's rows of `a` transposed: `n x m`.
            let first = self.taps[tap * n];
            let picked = &mut picked[..n * m];
            transpose(|r| &data[corners[r] + first..][..n], [m, n], picked);
            // The kernel's tap that the flipped kernel's rows of `tap` hold, `c x n`.
            let block = &kernel[(taps - 1 - tap) * c * n..][..c * n];
            let product = &mut product[..c * m];
            gathered_matmul(
                path,
                MatMut::row_major(product, c, m),
                false,
                Gathered::new(block, &channel_rows, &channel_terms),
                MatRef::row_major(picked, n, m),
                threads,
            );
            // Back, added to the tap's rows of `dst`.
            let back = &mut back[..m * c];
            transpose(|ci| &product[ci * m..][..m], [c, m], back);
            for (&row, values) in rows.iter().zip(back.chunks_exact(c)) {
                for (d, &v) in dst[row * c..][..c].iter_mut().zip(values) {
                    *d += v;
                }
            }
        }
    }

    /// `dst += aᵀ · b` for the matrix `a` of these offsets in `data` (see
    /// [`add_transposed_matmul`]), by `path` on `threads`
    /// threads (`b` given with its values); tap by tap where there are [`TapRows`], each
    /// tap's rows of `dst` over the rows of `a` (and `b`) that read data through it.
    fn add_transposed_product<E: Float>(
        &self,
        path: KernelPath,
        dst: MatMut<'_, E>,
        data: &[E],
        (b, b_values): (MatRef<'_, E>, &[E]),
        threads: usize,
    ) {
        let Some(tap_rows) = &self.tap_rows else {
            add_transposed_matmul(path, dst, self.matrix(data), b, threads);
            return;
        };
        let (n, c) = (b.cols(), tap_rows.channels);
        let dst = dst.into_data();
        let most = tap_rows.rows.iter().map(|(rows, _)| rows.len()).max();
        let mut picked = Buffer::reused(most.unwrap_or(0) * n);
        for (tap, (rows, corners)) in tap_rows.rows.iter().enumerate() {
            // The rows of `b` of the tap's rows, one after the other.
            let picked = &mut picked[..rows.len() * n];
            for (p, &row) in picked.chunks_exact_mut(n.max(1)).zip(rows) {
                p.copy_from_slice(&b_values[row * n..(row + 1) * n]);
            }
            let terms = tap * c..(tap + 1) * c;
            let a = Gathered::new(data, corners, &self.taps[terms.clone()]);
            let dst = MatMut::row_major(&mut dst[terms.start * n..terms.end * n], c, n);
            let b = MatRef::row_major(picked, rows.len(), n);
            add_transposed_matmul(path, dst, a, b, threads);
        }
    }
}

/// The offset tables of the gathered matrices of a convolution of one geometry: of its
/// patches in the padded input, and of its windows in the dilated output gradient (made by
/// the first backward pass).
#[derive(Debug)]
pub(crate) struct Tables {
    patches: Offsets,
    windows: OnceLock<Offsets>,
}

impl Tables {
    /// The tables of `g`.
    pub(crate) fn of(g: &ConvGeometry) -> Self {
        let patches = Windows::of_patches(g);
        Tables {
            patches: Offsets::new(
                g.patch_corners(),
                g.padded().taps(g.kernel_rows, g.kernel_cols),
                &patches,
            ),
            windows: OnceLock::new(),
        }
    }

    /// The tables of the windows of `g` (the geometry of these tables).
    fn windows(&self, g: &ConvGeometry) -> &Offsets {
        self.windows.get_or_init(|| {
            let extent = |out: usize| out.checked_sub(1).map_or(0, |o| o * g.stride + 1);
            let windows = Windows {
                batch: g.batch,
                cells: [g.in_rows, g.in_cols],
                origin: [g.pad_top, g.pad_left],
                stride: 1,
                kernel: [g.kernel_rows, g.kernel_cols],
                channels: g.out_channels,
                data: [
                    g.kernel_rows - 1..g.kernel_rows - 1 + extent(g.out_rows),
                    g.kernel_cols - 1..g.kernel_cols - 1 + extent(g.out_cols),
                ],
            };
            let taps = g.dilated().taps(g.kernel_rows, g.kernel_cols);
            Offsets::new(g.window_corners(), taps, &windows)
        })
    }
}

/// `out = activation(conv(input, kernel) + bias)`, NHWC, with the products on `threads`
/// threads.
pub(crate) fn forward<E: Float>(
    g: &ConvGeometry,
    data: ConvData<'_, E>,
    activation: Activation,
    out: &mut [E],
    threads: usize,
) {
    if let Some(kernel) = data.tiles {
        let output = Output::Activated {
            bias: data.bias,
            activation,
        };
        let maps = Maps::forward(g);
        winograd::convolve(data.path, maps, data.input, kernel, output, out, threads);
        return;
    }
    let (m, n, len) = (g.gemm_rows(), g.out_channels, g.patch_len());
    let mut copy = None;
    let input = padded(g, data.input, &mut copy);
    let kernel = MatRef::row_major(data.kernel, len, n).with_packed(data.packed[0]);
    let patches = &data.tables.patches;
    patches.product(
        data.path,
        (&mut out[..m * n], false),
        input,
        kernel,
        threads,
    );
    let bias = repeated(data.bias, run_len(n));
    vectorized(
        #[inline(always)]
        || {
            let mut runs = out[..m * n].chunks_exact_mut(bias.len());
            for run in &mut runs {
                for (o, b) in run.iter_mut().zip(bias.iter()) {
                    *o = activation.apply(*o + *b);
                }
            }
            for (o, b) in runs.into_remainder().iter_mut().zip(bias.iter()) {
                *o = activation.apply(*o + *b);
            }
        },
    );
}

/// The values of a run of whole rows of `n` values over which an element-wise loop
/// vectorises whatever `n` (the output channels, 4 in the small networks): a multiple of 16
/// and of `n`, at least 64.
fn run_len(n: usize) -> usize {
    let gcd = |mut a: usize, mut b: usize| {
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a
    };
    let lcm = n / gcd(n, 16) * 16;
    lcm * 64usize.div_ceil(lcm)
}

/// `row` repeated over `len` values (a whole number of rows).
fn repeated<E: Float>(row: &[E], len: usize) -> Buffer<E> {
    let mut values = Buffer::reused(len);
    for (v, r) in values.iter_mut().zip(row.iter().cycle()) {
        *v = *r;
    }
    values
}

/// Adds the gradients of the input, kernel and bias of [`forward`] for the gradient
/// `grad_out` of its output, with the products on `threads` threads; `flipped` is the
/// kernel of the input gradient's correlation (see [`super::geometry::flip`]) unless
/// [`input_grad_by_kernel`] (then `None`), `relu_out` the output when the activation is a
/// relu. The kernel gradient takes the tiles wherever [`winograd::applies`], the input
/// gradient when `data.tiles` holds the transformed flipped kernel.
pub(crate) fn backward<E: Float>(
    g: &ConvGeometry,
    data: ConvData<'_, E>,
    flipped: Option<&[E]>,
    relu_out: Option<&[E]>,
    grad_out: &[E],
    grads: ConvGrads<'_, E>,
    threads: usize,
) {
    let (m, n, len) = (g.gemm_rows(), g.out_channels, g.patch_len());
    if m == 0 || n == 0 {
        return;
    }
    let mut masked = None;
    let grad_out = match relu_out {
        Some(out) => {
            let masked = masked.insert(Buffer::reused(grad_out.len()));
            vectorized(
                #[inline(always)]
                || {
                    for ((m, &g), &o) in masked.iter_mut().zip(grad_out).zip(out) {
                        *m = if o > E::zero() { g } else { E::zero() };
                    }
                },
            );
            &masked[..]
        }
        None => grad_out,
    };
    // The bias gradient: sums over runs of whole rows (each lane of a run a channel), so
    // that the sums vectorise and wait little on one another, then over the runs' lanes.
    let mut sums = Buffer::zeros(run_len(n));
    vectorized(
        #[inline(always)]
        || {
            let mut runs = grad_out[..m * n].chunks_exact(sums.len());
            for run in &mut runs {
                for (s, g) in sums.iter_mut().zip(run) {
                    *s += *g;
                }
            }
            for (s, g) in sums.iter_mut().zip(runs.remainder()) {
                *s += *g;
            }
        },
    );
    for (lanes, b) in (0..n)
        .map(|j| sums.iter().skip(j).step_by(n))
        .zip(&mut *grads.bias)
    {
        *b += lanes.fold(E::zero(), |sum, s| sum + *s);
    }
    if winograd::applies(g) {
        let maps = Maps::forward(g);
        winograd::add_kernel_grad(data.path, maps, data.input, grad_out, grads.kernel, threads);
    } else {
        let mut copy = None;
        let input = padded(g, data.input, &mut copy);
        let kernel_grad = MatMut::row_major(grads.kernel, len, n);
        let grad = MatRef::row_major(grad_out, m, n);
        let patches = &data.tables.patches;
        patches.add_transposed_product(data.path, kernel_grad, input, (grad, grad_out), threads);
    }
    let Some(grad_input) = grads.input else {
        return;
    };
    if let Some(kernel) = data.tiles {
        let output = Output::Plain {
            accumulate: !grads.fresh_input,
        };
        let maps = Maps::input_grad(g);
        winograd::convolve(
            data.path, maps, grad_out, kernel, output, grad_input, threads,
        );
        return;
    }
    let mut dilated = None;
    let dilated: &[E] = if g.is_pointwise() {
        grad_out
    } else {
        let dilated = dilated.insert(Buffer::reused(g.dilated().len(g.batch)));
        g.dilate(grad_out, dilated);
        dilated
    };
    let windows = data.tables.windows(g);
    let c = g.in_channels;
    let grad_input = &mut grad_input[..g.batch * g.in_rows * g.in_cols * c];
    let dst = (grad_input, !grads.fresh_input);
    match flipped {
        Some(flipped) => {
            let flipped = MatRef::row_major(flipped, windows.taps.len(), c);
            let flipped = flipped.with_packed(data.packed[1]);
            windows.product(data.path, dst, dilated, flipped, threads);
        }
        None => {
            let kernel = (data.kernel, [c, g.out_channels]);
            windows.product_by_kernel(data.path, dst, dilated, kernel, threads);
        }
    }
}

/// Whether the input gradient of geometry `g` (with `tables`) is better made from the
/// kernel itself than from the flipped kernel (see [`Offsets::product_by_kernel`]): on
/// small maps, whose products run tap by tap, when the output gradient's rows that the taps
/// read, transposed there and back, are fewer values than the kernel (the paper network's
/// 3x3 maps at batch 16: 784 rows of 768 and 384 values against 2.65 million).
pub(crate) fn input_grad_by_kernel(g: &ConvGeometry, tables: &Tables) -> bool {
    let Some(tap_rows) = &tables.windows(g).tap_rows else {
        return false;
    };
    let rows: usize = tap_rows.rows.iter().map(|(rows, _)| rows.len()).sum();
    let (c, n) = (g.in_channels, g.out_channels);
    rows * (c + n) < g.kernel_rows * g.kernel_cols * c * n
}

#[cfg(test)]
pub(super) mod tests {
    use super::super::geometry::flip;
    use super::*;
    use crate::simd::available_paths;
    use crate::test_values::values;
    use crate::{ConvSpec, Padding};
    use KernelPath::Portable;

    /// The reference loops: output, and gradients of input, kernel and bias for `grad_out`
    /// (of the output before the activation).
    pub(in crate::conv) fn naive(
        g: &ConvGeometry,
        x: &[f64],
        k: &[f64],
        grad_out: &[f64],
    ) -> [Vec<f64>; 4] {
        let (c, n) = (g.in_channels, g.out_channels);
        let mut out = vec![0.0; g.gemm_rows() * n];
        let (mut gi, mut gk, mut gb) = (vec![0.0; x.len()], vec![0.0; k.len()], vec![0.0; n]);
        for p in 0..g.gemm_rows() {
            let (image, y, xx) = (
                p / g.out_pixels(),
                p / g.out_cols % g.out_rows,
                p % g.out_cols,
            );
            for o in 0..n {
                gb[o] += grad_out[p * n + o];
            }
            for ky in 0..g.kernel_rows {
                for kx in 0..g.kernel_cols {
                    let iy = (y * g.stride + ky) as isize - g.pad_top as isize;
                    let ix = (xx * g.stride + kx) as isize - g.pad_left as isize;
                    if iy < 0 || ix < 0 || iy as usize >= g.in_rows || ix as usize >= g.in_cols {
                        continue;
                    }
                    let at = ((image * g.in_rows + iy as usize) * g.in_cols + ix as usize) * c;
                    for ci in 0..c {
                        for o in 0..n {
                            let ki = ((ky * g.kernel_cols + kx) * c + ci) * n + o;
                            out[p * n + o] += x[at + ci] * k[ki];
                            gk[ki] += x[at + ci] * grad_out[p * n + o];
                            gi[at + ci] += k[ki] * grad_out[p * n + o];
                        }
                    }
                }
            }
        }
        [out, gi, gk, gb]
    }

    /// Strides 1 to 3, both paddings, odd and even, square and rectangular, 1x1 kernels.
    fn geometries() -> Vec<ConvGeometry> {
        let spec = |stride, padding| ConvSpec { stride, padding };
        vec![
            ConvGeometry::new([3, 6, 7, 3], [3, 3, 3, 4], ConvSpec::SAME),
            ConvGeometry::new([2, 5, 5, 2], [1, 1, 2, 3], ConvSpec::SAME),
            ConvGeometry::new([2, 5, 5, 2], [1, 1, 2, 3], spec(2, Padding::Same)),
            ConvGeometry::new([3, 7, 6, 2], [3, 2, 2, 9], spec(2, Padding::Valid)),
            ConvGeometry::new([2, 6, 5, 3], [2, 2, 3, 17], spec(1, Padding::Same)),
            ConvGeometry::new([1, 8, 9, 5], [3, 3, 5, 2], spec(3, Padding::Same)),
            ConvGeometry::new([2, 4, 6, 1], [4, 3, 1, 3], spec(1, Padding::Valid)),
            // A last input row that the kernel never reads.
            ConvGeometry::new([2, 6, 7, 2], [3, 3, 2, 3], spec(2, Padding::Valid)),
            // Wide and long: products of several panels and runs, `b` copied out, tap by
            // tap (3x3 maps, 64 channels and more).
            ConvGeometry::new([2, 3, 3, 64], [3, 3, 64, 70], ConvSpec::SAME),
            ConvGeometry::new([1, 4, 3, 70], [3, 3, 70, 64], spec(2, Padding::Same)),
            // Channels in fours: the grouped kernels of the AVX-512 path (forward 8 and 24
            // columns, input gradient 4 and 8).
            ConvGeometry::new([2, 5, 6, 4], [3, 3, 4, 8], ConvSpec::SAME),
            ConvGeometry::new([3, 4, 5, 8], [3, 3, 8, 24], ConvSpec::SAME),
            ConvGeometry::new([2, 6, 6, 8], [1, 1, 8, 4], ConvSpec::SAME),
        ]
    }

    /// Output and gradients `[out, input, kernel, bias]` through the kernels, in `E`, the
    /// gradients added to halves (the input gradient written over NaNs when `fresh`), the
    /// input gradient from the kernel itself when `by_kernel` and
    /// [`input_grad_by_kernel`] allows it, from the flipped kernel otherwise.
    fn run<E: Float>(
        g: &ConvGeometry,
        path: KernelPath,
        (relu, by_kernel): (bool, bool),
        (threads, fresh): (usize, bool),
    ) -> [Vec<f64>; 4] {
        let dims = [g.kernel_rows, g.kernel_cols, g.in_channels, g.out_channels];
        let cast = |v: Vec<f64>| {
            v.into_iter()
                .map(|x| E::from_f64(x).unwrap())
                .collect::<Vec<E>>()
        };
        let x = cast(values(g.batch * g.image_len(), 1));
        let k = cast(values(g.patch_len() * g.out_channels, 2));
        let b = cast(values(g.out_channels, 3));
        let flipped = flip(&k, dims);
        let tables = Tables::of(g);
        let packed = [Packed::default(), Packed::default()];
        let data = ConvData {
            input: &x,
            kernel: &k,
            bias: &b,
            tables: &tables,
            path,
            packed: [&packed[0], &packed[1]],
            tiles: None,
        };
        let activation = if relu {
            Activation::Relu
        } else {
            Activation::Linear
        };
        let mut out = vec![E::zero(); g.gemm_rows() * g.out_channels];
        forward(g, data, activation, &mut out, threads);
        let grad_out = cast(values(out.len(), 4));
        let half = E::from_f64(0.5).unwrap();
        let (mut gi, mut gk, mut gb) = (
            vec![if fresh { E::nan() } else { half }; x.len()],
            vec![half; k.len()],
            vec![half; b.len()],
        );
        let grads = ConvGrads {
            input: Some(&mut gi),
            fresh_input: fresh,
            kernel: &mut gk,
            bias: &mut gb,
        };
        backward(
            g,
            data,
            (!by_kernel || !input_grad_by_kernel(g, &tables)).then_some(&flipped[..]),
            relu.then_some(&out[..]),
            &grad_out,
            grads,
            threads,
        );
        [out, gi, gk, gb].map(|v| v.iter().map(|x| x.to_f64().unwrap()).collect())
    }

    /// The kernels against the reference loops, in f64 (through `gemm`) and in f32 on every
    /// kernel path this CPU has, on one and two threads, with and without relu.
    #[test]
    fn the_kernels_match_the_reference_loops() {
        let paths = available_paths();
        for g in &geometries() {
            for relu in [false, true] {
                let x = values(g.batch * g.image_len(), 1);
                let k = values(g.patch_len() * g.out_channels, 2);
                let b = values(g.out_channels, 3);
                let [mut out, ..] = naive(g, &x, &k, &vec![0.0; g.gemm_rows() * g.out_channels]);
                for (o, b) in out.iter_mut().zip(b.iter().cycle()) {
                    *o += b;
                }
                let relu_mask: Vec<f64> = out
                    .iter()
                    .map(|&o| if relu && o <= 0.0 { 0.0 } else { 1.0 })
                    .collect();
                let grad_out: Vec<f64> = values(out.len(), 4)
                    .iter()
                    .zip(&relu_mask)
                    .map(|(g, m)| g * m)
                    .collect();
                let [_, gi, gk, gb] = naive(g, &x, &k, &grad_out);
                let out: Vec<f64> = out.iter().zip(&relu_mask).map(|(o, m)| o * m).collect();
                let want = [out, gi, gk, gb].map(|v| v.iter().map(|x| x + 0.0).collect::<Vec<_>>());
                // The input gradient from the kernel itself and from the flipped kernel, where
                // both apply.
                let by_kernel = input_grad_by_kernel(g, &Tables::of(g));
                for ((threads, fresh), by_kernel) in [(1, false), (2, true)]
                    .into_iter()
                    .flat_map(|cut| [(cut, false), (cut, true)])
                    .filter(|&(_, take)| by_kernel || !take)
                {
                    let cut = (threads, fresh);
                    let how = (relu, by_kernel);
                    let mut results = vec![(Portable, 1e-12, run::<f64>(g, Portable, how, cut))];
                    for &path in &paths {
                        results.push((path, 1e-4, run::<f32>(g, path, how, cut)));
                    }
                    for (path, tolerance, got) in results {
                        for (what, (got, want)) in ["output", "input", "kernel", "bias"]
                            .iter()
                            .zip(got.iter().zip(&want))
                        {
                            let offset = match *what {
                                "output" => 0.0,
                                "input" if fresh => 0.0,
                                _ => 0.5,
                            };
                            for (i, (a, w)) in got.iter().zip(want).enumerate() {
                                assert!(
                                    (a - w - offset).abs() < tolerance * w.abs().max(1.0),
                                    "{g:?}, {path:?}, relu {relu}, {threads} threads: \
                                     {what}[{i}] {a} vs {}",
                                    w + offset
                                );
                            }
                        }
                    }
                }
            }
        }
    }

    /// On small maps the products run tap by tap over the rows that read data through each
    /// tap (both the forward pass's and the input gradient's), each tap with as many rows
    /// as the reference loops find; on large maps, over all taps.
    #[test]
    fn small_maps_skip_the_taps_that_read_padding() {
        let g = ConvGeometry::new([2, 3, 4, 64], [3, 3, 64, 70], ConvSpec::SAME);
        let tables = Tables::of(&g);
        let forward = tables
            .patches
            .tap_rows
            .as_ref()
            .expect("tap rows on 3x4 maps");
        let backward = tables
            .windows(&g)
            .tap_rows
            .as_ref()
            .expect("and for the gradient");
        // Stride 1: the input pixels of the gradient see the data as the output pixels do.
        for (tap_rows, channels) in [(forward, 64), (backward, 70)] {
            assert_eq!((tap_rows.rows.len(), tap_rows.channels), (9, channels));
            for (tap, (rows, corners)) in tap_rows.rows.iter().enumerate() {
                let (ky, kx) = (tap / 3, tap % 3);
                // Output pixels whose tap `(ky, kx)` lands inside the 3x4 input.
                let inside = (0..2 * 3 * 4).filter(|p| {
                    let (y, x) = (p / 4 % 3 + ky, p % 4 + kx);
                    (1..4).contains(&y) && (1..5).contains(&x)
                });
                assert_eq!(rows, &inside.collect::<Vec<_>>(), "tap {tap}");
                assert_eq!(corners.len(), rows.len());
            }
        }
        let large = ConvGeometry::new([1, 20, 20, 64], [3, 3, 64, 2], ConvSpec::SAME);
        let narrow = ConvGeometry::new([1, 3, 3, 63], [3, 3, 63, 2], ConvSpec::SAME);
        for g in [large, narrow] {
            assert!(Tables::of(&g).patches.tap_rows.is_none(), "{g:?}");
        }
        // The input gradient from the kernel itself on small maps of few images (98 rows of
        // 64 + 70 values against a kernel of 40320), from the flipped kernel on many.
        assert!(input_grad_by_kernel(&g, &tables));
        let many = ConvGeometry::new([8, 3, 4, 64], [3, 3, 64, 70], ConvSpec::SAME);
        assert!(!input_grad_by_kernel(&many, &Tables::of(&many)));
        assert!(!input_grad_by_kernel(&large, &Tables::of(&large)));
    }

    /// The kernels' multiply-adds: the direct convolution's on large maps, those of the
    /// rows that each tap's product runs over on small maps, 16 per pair of channels and
    /// tile where the tiles apply.
    #[test]
    fn performed_multiply_adds_count_the_products_that_run() {
        let large = ConvGeometry::new([2, 20, 20, 64], [3, 3, 64, 2], ConvSpec::SAME);
        assert_eq!(large.multiply_adds(), 2 * 400 * 9 * 64 * 2);
        assert_eq!(large.performed_multiply_adds(), large.multiply_adds());
        let small = ConvGeometry::new([2, 3, 4, 64], [3, 3, 64, 70], ConvSpec::SAME);
        let tables = Tables::of(&small);
        let tap_rows = tables.patches.tap_rows.as_ref().expect("tap rows");
        let kept: usize = tap_rows.rows.iter().map(|(rows, _)| rows.len()).sum();
        assert_eq!(small.performed_multiply_adds(), (kept * 64 * 70) as u64);
        assert!(small.performed_multiply_adds() < small.multiply_adds());
        let tiled = ConvGeometry::new([3, 9, 8, 48], [3, 3, 48, 96], ConvSpec::SAME);
        assert!(winograd::applies(&tiled));
        assert_eq!(tiled.performed_multiply_adds(), 16 * 3 * 5 * 4 * 48 * 96);
    }

    #[test]
    fn results_do_not_depend_on_the_threads() {
        let paths = available_paths();
        for g in &geometries() {
            for &path in &paths {
                let f32s = run::<f32>(g, path, (true, true), (1, false));
                assert_eq!(
                    f32s,
                    run::<f32>(g, path, (true, true), (2, false)),
                    "{g:?}, {path:?}"
                );
            }
            assert_eq!(
                run::<f64>(g, Portable, (true, true), (1, false)),
                run::<f64>(g, Portable, (true, true), (3, false)),
                "{g:?}"
            );
        }
    }
}
