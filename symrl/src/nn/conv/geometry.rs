//! The sizes of a convolution, and the walk over its patches (im2col and its adjoint).

use super::{ConvSpec, Padding};
use crate::nn::{Float, MapShape};
use std::ops::Range;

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
    /// padding), so that the input is the GEMM's left matrix without copying.
    pub(super) fn is_pointwise(&self) -> bool {
        self.patch_len() == self.in_channels
            && self.stride == 1
            && (self.out_rows, self.out_cols) == (self.in_rows, self.in_cols)
    }

    /// The default GEMM rows per tile: as many as make about 256 KiB of patches, which stay
    /// in the L2 cache, but at least 256 so that wide layers amortise the GEMM's packing of
    /// the kernel.
    pub(crate) fn tile_rows<E>(&self) -> usize {
        const TILE_BYTES: usize = 256 * 1024;
        (TILE_BYTES / (self.patch_len() * std::mem::size_of::<E>())).max(256)
    }

    /// The GEMM rows of the batch in tiles of `rows` rows (at least 1).
    pub(super) fn tiles(&self, rows: usize) -> impl Iterator<Item = Range<usize>> {
        let (end, step) = (self.gemm_rows(), rows.max(1));
        (0..end)
            .step_by(step)
            .map(move |first| first..(first + step).min(end))
    }

    /// Values an image needs in the forward pass: input, output and patches (its share of
    /// a tile's).
    pub(crate) fn values_per_image(&self) -> usize {
        let patches = if self.is_pointwise() {
            0
        } else {
            self.out_pixels() * self.patch_len()
        };
        self.image_len() + self.out_pixels() * self.out_channels + patches
    }

    /// The output pixel of GEMM row `row`.
    fn out_pixel(&self, row: usize) -> OutPixel {
        let (image, pixel) = (row / self.out_pixels(), row % self.out_pixels());
        OutPixel {
            image,
            y: pixel / self.out_cols,
            x: pixel % self.out_cols,
        }
    }

    /// The output pixel of the GEMM row after that of `p`.
    fn next_pixel(&self, p: OutPixel) -> OutPixel {
        if p.x + 1 < self.out_cols {
            OutPixel { x: p.x + 1, ..p }
        } else if p.y + 1 < self.out_rows {
            OutPixel {
                y: p.y + 1,
                x: 0,
                ..p
            }
        } else {
            OutPixel {
                image: p.image + 1,
                y: 0,
                x: 0,
            }
        }
    }

    /// The input row and column of the top left value of the patch of `p` (negative in the
    /// padding), and whether the whole patch lies inside the input.
    fn patch_corner(&self, p: OutPixel) -> (isize, isize, bool) {
        let top = (p.y * self.stride) as isize - self.pad_top as isize;
        let left = (p.x * self.stride) as isize - self.pad_left as isize;
        let inside = top >= 0
            && left >= 0
            && top as usize + self.kernel_rows <= self.in_rows
            && left as usize + self.kernel_cols <= self.in_cols;
        (top, left, inside)
    }

    /// Calls `run(col, pixel, len)` for each run of values that the patch of `p` copies
    /// from the input: patch values `col..col + len` are the input values
    /// `pixel..pixel + len` (offsets into the batch's NHWC data), one run per kernel row that
    /// meets the input. Patch values outside every run are padding.
    fn patch_runs(&self, p: OutPixel, mut run: impl FnMut(usize, usize, usize)) {
        let c = self.in_channels;
        let (kh, kw) = (self.kernel_rows, self.kernel_cols);
        let (top, left, inside) = self.patch_corner(p);
        let row_len = self.in_cols * c;
        if inside {
            let mut pixel =
                ((p.image * self.in_rows + top as usize) * self.in_cols + left as usize) * c;
            for ky in 0..kh {
                run(ky * kw * c, pixel, kw * c);
                pixel += row_len;
            }
            return;
        }
        let kx_lo = (-left).clamp(0, kw as isize) as usize;
        let kx_hi = (self.in_cols as isize - left).clamp(0, kw as isize) as usize;
        if kx_lo >= kx_hi {
            return;
        }
        let x = (left + kx_lo as isize) as usize;
        for ky in 0..kh {
            let y = top + ky as isize;
            if (0..self.in_rows as isize).contains(&y) {
                run(
                    (ky * kw + kx_lo) * c,
                    ((p.image * self.in_rows + y as usize) * self.in_cols + x) * c,
                    (kx_hi - kx_lo) * c,
                );
            }
        }
    }

    /// The patches of GEMM rows `rows`, one row of `patch_len` values each: for a pointwise
    /// convolution the input itself, otherwise built at the start of `scratch` (im2col),
    /// which holds at least that many values.
    pub(super) fn patches<'a, E: Float>(
        &self,
        input: &'a [E],
        rows: Range<usize>,
        scratch: &'a mut [E],
    ) -> &'a [E] {
        let len = self.patch_len();
        if self.is_pointwise() {
            return &input[rows.start * len..rows.end * len];
        }
        let scratch = &mut scratch[..rows.len() * len];
        let mut p = self.out_pixel(rows.start);
        for patch in scratch.chunks_exact_mut(len) {
            if !self.patch_corner(p).2 {
                patch.fill(E::zero());
            }
            self.patch_runs(p, |col, pixel, n| {
                patch[col..col + n].copy_from_slice(&input[pixel..pixel + n]);
            });
            p = self.next_pixel(p);
        }
        scratch
    }

    /// Adds the gradients of the patches of GEMM rows `rows` to the gradient of the input
    /// (col2im).
    pub(super) fn add_patch_grads<E: Float>(
        &self,
        patch_grads: &[E],
        rows: Range<usize>,
        input_grad: &mut [E],
    ) {
        let len = self.patch_len();
        let mut p = self.out_pixel(rows.start);
        for patch in patch_grads.chunks_exact(len) {
            self.patch_runs(p, |col, pixel, n| {
                let dst = &mut input_grad[pixel..pixel + n];
                for (d, s) in dst.iter_mut().zip(&patch[col..col + n]) {
                    *d += *s;
                }
            });
            p = self.next_pixel(p);
        }
    }
}

/// An output pixel: the image and the row and column in it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct OutPixel {
    image: usize,
    y: usize,
    x: usize,
}
