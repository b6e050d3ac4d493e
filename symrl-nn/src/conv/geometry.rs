//! The sizes of a convolution, and where its patches lie: in the padded input (a copy
//! with the zeros of the padding around each map), from which the products read them in
//! place through tables of offsets, and in the dilated output gradient, from which the input
//! gradient is a correlation like the forward pass.

use super::{ConvSpec, Padding};
use crate::buffer::Buffer;
use crate::{Float, MapShape};
use rayon::prelude::*;

/// Every size of one convolution of a batch, resolved from the input and kernel shapes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ConvGeometry {
    /// Images in the batch.
    pub batch: usize,
    /// Input rows.
    pub in_rows: usize,
    /// Input columns.
    pub in_cols: usize,
    /// Input channels.
    pub in_channels: usize,
    /// Kernel rows.
    pub kernel_rows: usize,
    /// Kernel columns.
    pub kernel_cols: usize,
    /// Output channels (number of kernels).
    pub out_channels: usize,
    /// Stride along both axes.
    pub stride: usize,
    /// Zero rows added above the input.
    pub pad_top: usize,
    /// Zero columns added left of the input.
    pub pad_left: usize,
    /// Output rows.
    pub out_rows: usize,
    /// Output columns.
    pub out_cols: usize,
}

/// Output size and padding before the input along one axis.
fn resolve_axis(input: usize, kernel: usize, spec: ConvSpec) -> (usize, usize) {
    match spec.padding {
        Padding::Same => {
            let out = input.div_ceil(spec.stride);
            let total = ((out.max(1) - 1) * spec.stride + kernel).saturating_sub(input);
            (out, total / 2)
        }
        Padding::Valid => {
            assert!(
                input >= kernel,
                "conv2d with valid padding: a kernel of size {kernel} does not fit an input \
                 of size {input}"
            );
            ((input - kernel) / spec.stride + 1, 0)
        }
    }
}

impl ConvGeometry {
    /// The geometry of convolving an NHWC `input` of shape `[batch, rows, cols, channels]`
    /// with a kernel of shape `[kernel_rows, kernel_cols, in_channels, out_channels]`.
    ///
    /// # Panics
    /// When the channels disagree or are 0, the stride is 0, the kernel is empty, or (valid
    /// padding) the kernel is larger than the input.
    pub fn new(input: [usize; 4], kernel: [usize; 4], spec: ConvSpec) -> Self {
        let [batch, in_rows, in_cols, in_channels] = input;
        let [kernel_rows, kernel_cols, kernel_in, out_channels] = kernel;
        assert!(spec.stride > 0, "conv2d: the stride must be at least 1");
        assert!(
            kernel_rows > 0 && kernel_cols > 0,
            "conv2d: the kernel must have at least one row and column, got {kernel_rows}x{kernel_cols}"
        );
        assert_eq!(
            in_channels, kernel_in,
            "conv2d: the input has {in_channels} channels, the kernel expects {kernel_in}"
        );
        assert!(
            in_channels > 0,
            "conv2d: the input needs at least one channel"
        );
        let (out_rows, pad_top) = resolve_axis(in_rows, kernel_rows, spec);
        let (out_cols, pad_left) = resolve_axis(in_cols, kernel_cols, spec);
        ConvGeometry {
            batch,
            in_rows,
            in_cols,
            in_channels,
            kernel_rows,
            kernel_cols,
            out_channels,
            stride: spec.stride,
            pad_top,
            pad_left,
            out_rows,
            out_cols,
        }
    }

    /// Shape of the NHWC output, `[batch, out_rows, out_cols, out_channels]`.
    pub fn output_shape(&self) -> MapShape {
        (self.batch, self.out_rows, self.out_cols, self.out_channels)
    }

    /// Values in one patch, `kernel_rows * kernel_cols * in_channels`: the inner dimension of
    /// the GEMM.
    pub fn patch_len(&self) -> usize {
        self.kernel_rows * self.kernel_cols * self.in_channels
    }

    /// Rows of the GEMM: output pixels of the whole batch.
    pub fn gemm_rows(&self) -> usize {
        self.batch * self.out_pixels()
    }

    /// Output pixels of one image.
    pub(crate) fn out_pixels(&self) -> usize {
        self.out_rows * self.out_cols
    }

    /// Values of one input image.
    pub(crate) fn image_len(&self) -> usize {
        self.in_rows * self.in_cols * self.in_channels
    }

    /// Whether the patches are the input pixels themselves (a 1x1 kernel, stride 1, no
    /// padding): then the dilated output gradient is the gradient itself.
    pub(super) fn is_pointwise(&self) -> bool {
        self.patch_len() == self.in_channels
            && self.stride == 1
            && (self.out_rows, self.out_cols) == (self.in_rows, self.in_cols)
    }

    /// Values an image needs in the forward pass: input, padded input and output.
    pub(crate) fn values_per_image(&self) -> usize {
        let padded = self.padded();
        self.image_len() + padded.rows * padded.cols * padded.channels + self.out_len()
    }

    /// Values of one output image.
    fn out_len(&self) -> usize {
        self.out_pixels() * self.out_channels
    }

    /// The layout of the input with its padding: the rows and columns the kernel reads
    /// (zeros outside the input; input rows and columns it never reads are left out).
    pub(super) fn padded(&self) -> Layout {
        let extent =
            |out: usize, kernel: usize| out.checked_sub(1).map_or(0, |o| o * self.stride + kernel);
        Layout {
            rows: extent(self.out_rows, self.kernel_rows),
            cols: extent(self.out_cols, self.kernel_cols),
            channels: self.in_channels,
        }
    }

    /// Whether the padded input is the input itself.
    pub(super) fn is_unpadded(&self) -> bool {
        let padded = self.padded();
        (padded.rows, padded.cols, self.pad_top, self.pad_left)
            == (self.in_rows, self.in_cols, 0, 0)
    }

    /// Writes the padded batch of `input` into `padded` (see [`Self::padded`]).
    pub(super) fn pad<E: Float>(&self, input: &[E], padded: &mut [E]) {
        let cells = [self.in_rows, self.in_cols];
        let corner = [self.pad_top, self.pad_left];
        place(input, cells, (padded, self.padded()), corner, 1);
    }

    /// The layout of the dilated gradient of the output (see [`Self::dilate`]).
    pub(super) fn dilated(&self) -> Layout {
        Layout {
            rows: self.pad_top + self.in_rows + self.kernel_rows - 1,
            cols: self.pad_left + self.in_cols + self.kernel_cols - 1,
            channels: self.out_channels,
        }
    }

    /// Writes the gradient `grad_out` of the output into `dilated`, each output pixel
    /// `(y, x)` at `(y * stride + kernel_rows - 1, x * stride + kernel_cols - 1)` and zeros
    /// between: the input gradient is the correlation of that map with the flipped kernel
    /// (see [`flip`]).
    pub(super) fn dilate<E: Float>(&self, grad_out: &[E], dilated: &mut [E]) {
        let cells = [self.out_rows, self.out_cols];
        let corner = [self.kernel_rows - 1, self.kernel_cols - 1];
        place(
            grad_out,
            cells,
            (dilated, self.dilated()),
            corner,
            self.stride,
        );
    }

    /// The offsets, in the padded input, of the top left corner of the patch of each output
    /// pixel.
    pub(super) fn patch_corners(&self) -> Vec<usize> {
        let cells = [self.out_rows, self.out_cols];
        corners(self.padded(), self.batch, cells, self.stride, [0, 0])
    }

    /// The offsets, in the dilated gradient, of the top left corner of the window of each
    /// input pixel.
    pub(super) fn window_corners(&self) -> Vec<usize> {
        let cells = [self.in_rows, self.in_cols];
        corners(
            self.dilated(),
            self.batch,
            cells,
            1,
            [self.pad_top, self.pad_left],
        )
    }
}

/// The layout of a batch of NHWC maps in memory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct Layout {
    /// Rows of a map.
    pub rows: usize,
    /// Columns of a map.
    pub cols: usize,
    /// Channels of a cell.
    pub channels: usize,
}

impl Layout {
    /// The offset of the first value of cell `(y, x)` of image `image`.
    fn offset(&self, image: usize, y: usize, x: usize) -> usize {
        ((image * self.rows + y) * self.cols + x) * self.channels
    }

    /// Values of a batch of `batch` maps.
    pub(super) fn len(&self, batch: usize) -> usize {
        batch * self.rows * self.cols * self.channels
    }

    /// The offsets of the values of a `rows x cols` window from its top left corner, in
    /// row-major order (the rows of a kernel in the Keras layout).
    pub(super) fn taps(&self, rows: usize, cols: usize) -> Vec<usize> {
        let row = |y| (0..cols * self.channels).map(move |i| y * self.cols * self.channels + i);
        (0..rows).flat_map(row).collect()
    }
}

/// Writes the maps `src` (`cells` rows and columns, `layout.channels` values per cell) into
/// `dst` (maps of `layout`), cell `(y, x)` of an image at `corner + stride * (y, x)` of the
/// same image, zeros everywhere else; cells that fall outside `dst` are left out.
fn place<E: Float>(
    src: &[E],
    [rows, cols]: [usize; 2],
    (dst, layout): (&mut [E], Layout),
    [top, left]: [usize; 2],
    stride: usize,
) {
    let c = layout.channels;
    if layout.cols * c == 0 || cols * c == 0 {
        dst.fill(E::zero());
        return;
    }
    // The source columns that fall inside `dst`.
    let inside = (0..cols)
        .take_while(|&x| left + x * stride < layout.cols)
        .count();
    let row_len = layout.cols * c;
    debug_assert!(left < layout.cols, "the first column lies inside `dst`");
    let whole = dst.len() / row_len * row_len;
    let dst = &mut dst[..whole];
    // The values of `dst` from `zeros` on are not written yet: the zeros between two rows'
    // cells (a row's right padding, the rows between, the next row's left padding) are one
    // fill (small maps have short rows, where the calls cost more than the values).
    let mut zeros = 0;
    for i in 0..dst.len() / row_len {
        let (image, y) = (i / layout.rows, i % layout.rows);
        let source = y
            .checked_sub(top)
            .filter(|d| d % stride == 0 && d / stride < rows);
        let Some(d) = source else {
            continue;
        };
        let src_row = &src[(image * rows + d / stride) * cols * c..][..inside * c];
        let start = i * row_len + left * c;
        if stride == 1 {
            dst[zeros..start].fill(E::zero());
            dst[start..][..inside * c].copy_from_slice(src_row);
            zeros = start + inside * c;
        } else {
            let end = (i + 1) * row_len;
            dst[zeros..end].fill(E::zero());
            let cells = dst[start..end].chunks_mut(stride * c);
            for (cell, value) in cells.zip(src_row.chunks_exact(c)) {
                cell[..c].copy_from_slice(value);
            }
            zeros = end;
        }
    }
    dst[zeros..].fill(E::zero());
}

/// The offsets in maps of `layout` of the cells `(origin + stride * (y, x))` for each of
/// the `cells` rows and columns `(y, x)` of each of `batch` images, in row-major order.
fn corners(
    layout: Layout,
    batch: usize,
    [rows, cols]: [usize; 2],
    stride: usize,
    [top, left]: [usize; 2],
) -> Vec<usize> {
    let mut corners = Vec::with_capacity(batch * rows * cols);
    for image in 0..batch {
        for y in 0..rows {
            let first = layout.offset(image, top + y * stride, left);
            let step = stride * layout.channels;
            corners.extend((0..cols).map(|x| first + x * step));
        }
    }
    corners
}

/// The kernel of the input gradient's correlation: `[kh, kw, c, n]` (Keras layout) flipped
/// along rows and columns and with its channels swapped, `[kh, kw, n, c]`.
///
/// A backward pass makes it for each of its convolutions (their kernels change with every
/// optimiser step), so it runs at the speed of a copy: bands of [`TILE`] rows of each
/// flipped tap on the threads, each band a [`transpose`].
pub(super) fn flip<E: Float>(kernel: &[E], [kh, kw, c, n]: [usize; 4]) -> Buffer<E> {
    assert_eq!(kernel.len(), kh * kw * c * n, "a kernel of the given sizes");
    let mut flipped = Buffer::reused(kernel.len());
    if kernel.is_empty() {
        return flipped;
    }
    let taps = kh * kw;
    // Each band: rows `TILE * band..` of the flipped tap `taps - 1 - tap`, which are
    // columns of tap `tap` of the kernel.
    let mut parts: Vec<(usize, usize, &mut [E])> = Vec::with_capacity(taps * n.div_ceil(TILE));
    for (flipped_tap, values) in flipped.chunks_exact_mut(c * n).enumerate() {
        let tap = taps - 1 - flipped_tap;
        for (band, rows) in values.chunks_mut(TILE * c).enumerate() {
            parts.push((tap, band, rows));
        }
    }
    parts.into_par_iter().for_each(|(tap, band, rows)| {
        let block = &kernel[tap * c * n..(tap + 1) * c * n];
        let height = rows.len() / c;
        let first = band * TILE;
        transpose(|ci| &block[ci * n + first..][..height], [c, height], rows);
    });
    flipped
}

/// The side of the squares that [`transpose`] moves at a time (16 f32 values: a cache
/// line).
const TILE: usize = 16;

/// Writes the transpose of the `rows x cols` matrix whose row `i` is `row(i)` (`cols`
/// values) into `dst` (`cols x rows`, row-major): a square of [`TILE`] x [`TILE`] values at
/// a time through a local array, so that rows are read and written whole.
pub(super) fn transpose<'a, E: Float>(
    row: impl Fn(usize) -> &'a [E],
    [rows, cols]: [usize; 2],
    dst: &mut [E],
) {
    let mut tile = [[E::zero(); TILE]; TILE];
    for first_col in (0..cols).step_by(TILE) {
        let height = (cols - first_col).min(TILE);
        let out = &mut dst[first_col * rows..(first_col + height) * rows];
        for first_row in (0..rows).step_by(TILE) {
            let width = (rows - first_row).min(TILE);
            if width == TILE && height == TILE {
                // Whole squares: sizes the compiler knows.
                for (i, line) in tile.iter_mut().enumerate() {
                    line.copy_from_slice(&row(first_row + i)[first_col..first_col + TILE]);
                }
                for (j, out) in out.chunks_exact_mut(rows).enumerate() {
                    let out: &mut [E; TILE] = (&mut out[first_row..first_row + TILE])
                        .try_into()
                        .expect("a whole square");
                    for (o, line) in out.iter_mut().zip(&tile) {
                        *o = line[j];
                    }
                }
            } else {
                for (i, line) in tile.iter_mut().take(width).enumerate() {
                    line[..height].copy_from_slice(&row(first_row + i)[first_col..][..height]);
                }
                for (j, out) in out.chunks_exact_mut(rows).enumerate() {
                    let out = &mut out[first_row..first_row + width];
                    for (o, line) in out.iter_mut().zip(&tile) {
                        *o = line[j];
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The transpose of matrices of whole squares, edges and fewer values than a square.
    #[test]
    fn transposes_swap_rows_and_columns() {
        for [rows, cols] in [[16, 16], [33, 50], [5, 3], [1, 17], [48, 1], [0, 4]] {
            let values: Vec<f64> = (0..rows * cols).map(|v| v as f64).collect();
            let mut got = vec![f64::NAN; rows * cols];
            transpose(
                |i| &values[i * cols..(i + 1) * cols],
                [rows, cols],
                &mut got,
            );
            for i in 0..rows {
                for j in 0..cols {
                    assert_eq!(got[j * rows + i], values[i * cols + j], "{rows}x{cols}");
                }
            }
        }
    }

    /// The flipped kernel of every shape of squares and their edges: value `[y, x, o, i]` is
    /// the kernel's `[kh - 1 - y, kw - 1 - x, i, o]`.
    #[test]
    fn flipped_kernels_turn_the_taps_and_swap_the_channels() {
        for [kh, kw, c, n] in [
            [3, 3, 16, 16],
            [3, 3, 33, 50],
            [1, 1, 6, 24],
            [2, 3, 5, 17],
            [3, 1, 48, 7],
            [1, 2, 1, 1],
        ] {
            let kernel: Vec<f64> = (0..kh * kw * c * n).map(|v| v as f64).collect();
            let flipped = flip(&kernel, [kh, kw, c, n]);
            for y in 0..kh {
                for x in 0..kw {
                    for o in 0..n {
                        for i in 0..c {
                            let got = flipped[((y * kw + x) * n + o) * c + i];
                            let tap = (kh - 1 - y) * kw + (kw - 1 - x);
                            let want = kernel[(tap * c + i) * n + o];
                            assert_eq!(got, want, "{kh}x{kw}, {c} -> {n}: [{y}, {x}, {o}, {i}]");
                        }
                    }
                }
            }
        }
    }
}
