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
//! The kernel's transform and its adjoint are in [`kernel`], the tiles' in [`tiles`]. The
//! tiles go through the transforms and products in blocks of whole rows of tiles, whose
//! transformed values stay in the cache; a block's outputs are contiguous rows of the
//! output. The blocks (and the groups of blocks of a kernel gradient) are fixed by the sizes
//! alone, so every output is the same sum in the same order on any number of threads.

mod kernel;
mod tiles;

pub(super) use kernel::Transformed;

use super::ConvGeometry;
use crate::buffer::Buffer;
use crate::cpu::Cpu;
use crate::simd::KernelPath;
use crate::Float;
use kernel::add_untransformed;
use rayon::prelude::*;
use tiles::Block;

/// The fewest input and output channels with which the transforms pay: their cost grows
/// with the channels, the products' with their square. Measured on the paper network
/// (layer by layer, and the whole actor): its 24-channel layers on 50x50 maps ran as fast
/// or slower in tiles; with its 48-channel layers on 25x25 maps in tiles too, the actor ran
/// 2 to 9% faster than with only its 96-channel and wider ones, whose layers on 12x12 maps
/// ran 20 to 30% faster.
const MIN_CHANNELS: usize = 48;

/// The smallest map side for any batch: on 3x3 maps, 2x2 tiles compute 16 outputs for 9
/// (and the direct convolution skips the taps that read padding); on maps of 4 to 7 cells
/// a side, the tiles pay only with enough of them ([`small_map_tiles`]).
const MIN_SIDE: usize = 8;

/// The fewest tiles with which a convolution on maps smaller than [`MIN_SIDE`] (but of at
/// least 4 cells a side) takes the tiles, unless [`FULL_WIDTH_SMALL_MAP_TILES`] applies:
/// on the Zen 2 EPYC (AVX2) of `docs/benchmarks.md`, the 192-channel layers on 6x6 maps
/// ran 17% slower in tiles at batch 16 (144 tiles), 19% faster at batch 128 (1152).
const SMALL_MAP_TILES: usize = 1024;

/// [`SMALL_MAP_TILES`] on CPUs with full-width 512-bit FMA units (see
/// [`Cpu::full_width_512`]), for maps of even sides (which the tiles cover exactly): on the
/// Zen 5 EPYC of `docs/benchmarks.md` (one thread, forward and both gradients), the 96- and
/// 192-channel layers on 6x6 maps took 0.67 to 0.79 of the direct convolution's time in
/// tiles at 72 tiles and more, a 96-channel layer on 4x4 maps 0.91 at 64 tiles and 1.06 at
/// 32; on 5x5 and 7x7 maps (a third of the tiles' outputs outside) they paid at no batch
/// up to 512 tiles.
const FULL_WIDTH_SMALL_MAP_TILES: usize = 64;

/// The fewest tiles with which a convolution on maps of `sides` (the smaller of 4 to 7
/// cells) takes the tiles on `cpu`.
fn small_map_tiles(sides: [usize; 2], cpu: &Cpu) -> usize {
    if cpu.full_width_512() && sides.iter().all(|side| side.is_multiple_of(2)) {
        FULL_WIDTH_SMALL_MAP_TILES
    } else {
        SMALL_MAP_TILES
    }
}

/// The transformed values (inputs and outputs of the products) a block of tiles holds, at
/// most, unless a block is one row of tiles: 3/8 of the L2 cache of a core (48K values in
/// the 512 KiB of the Zen 2 EPYC, on which it was measured).
fn block_values() -> usize {
    Cpu::get().l2 * 3 / 8 / std::mem::size_of::<f32>()
}

/// The fewest tiles of a block, so that each product reads its transformed kernel for
/// enough rows.
const MIN_BLOCK_TILES: usize = 32;

/// The blocks a convolution is cut into at least (when it has as many rows of tiles), so
/// that the threads share it.
const MIN_BLOCKS: usize = 4;

/// The groups of blocks of a kernel gradient that sum their products apart (the threads
/// share the groups), at most.
const KERNEL_GRAD_GROUPS: usize = 4;

/// The fewest tiles of a group of a kernel gradient: each group sums its products into 16
/// `[in, out]` matrices of its own, which cost as much as the products of few tiles (on the
/// paper network's 6x6 maps at batch 16, four groups of 36 tiles made its kernel gradients
/// twice as slow as one group).
const MIN_GROUP_TILES: usize = 256;

/// The fewest tiles of a block when the transformed kernel holds more than
/// [`block_values`] (read from memory rather than the cache, it must serve more rows), for
/// the products of each tile by the kernel (the forward pass and the input gradient). More
/// tiles than that spill the block's values out of the caches: on the paper network at
/// batch 128 (layer by layer, 2 threads, the AMD EPYC of `docs/benchmarks.md`), its 96- and
/// 192-channel layers on 12x12 and 6x6 maps ran 8 to 19% faster with blocks of 96 tiles
/// than of 256, its 192 -> 384 layer 2 to 4%.
const LARGE_KERNEL_TILES: usize = 96;

/// [`LARGE_KERNEL_TILES`] for a kernel gradient, whose products sum over the tiles: each
/// block adds its 16 `[in, out]` products to the sums, so that fewer, longer blocks pay.
const LARGE_KERNEL_GRAD_TILES: usize = 256;

/// Whether the convolution of geometry `g` runs as F(2x2, 3x3): a 3x3 kernel, stride 1,
/// "same" padding, and enough channels and cells for the transforms to pay on this CPU.
pub(super) fn applies(g: &ConvGeometry) -> bool {
    applies_on(g, Cpu::get())
}

/// [`applies`] on `cpu`.
fn applies_on(g: &ConvGeometry, cpu: &Cpu) -> bool {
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
            MIN_SIDE.. => true,
            4.. => {
                g.batch * g.in_rows.div_ceil(2) * g.in_cols.div_ceil(2)
                    >= small_map_tiles([g.in_rows, g.in_cols], cpu)
            }
            _ => false,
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

    /// The rows of tiles of the batch.
    fn tile_rows(&self) -> usize {
        self.batch * self.tiles()[0]
    }

    /// The rows of tiles of a block as the caches have them (the last block of the batch
    /// may have fewer): as many as [`block_values`] allow, and, when the transformed kernel
    /// holds more, enough for it to be read for `large_kernel_tiles` tiles at a time.
    fn cached_rows(&self, large_kernel_tiles: usize) -> usize {
        let [c, n] = self.channels;
        let block_values = block_values();
        let fewest = if 16 * c * n > block_values {
            large_kernel_tiles
        } else {
            MIN_BLOCK_TILES
        };
        (block_values / (16 * (c + n)))
            .max(fewest)
            .div_ceil(self.tiles()[1])
            .max(1)
    }

    /// The rows of tiles of a block of the products by the kernel: [`Self::cached_rows`],
    /// but at most a [`MIN_BLOCKS`]th of the batch's.
    fn rows_per_block(&self) -> usize {
        self.cached_rows(LARGE_KERNEL_TILES)
            .min(self.tile_rows().div_ceil(MIN_BLOCKS))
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
        kernel.channels(),
        maps.channels,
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
/// The blocks go in up to [`KERNEL_GRAD_GROUPS`] groups of at least [`MIN_GROUP_TILES`]
/// tiles (one when there are fewer) that sum their products apart, the groups' sums added
/// in order, on any number of threads.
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
    let rows: Vec<usize> = (0..maps.tile_rows()).collect();
    let tiles = rows.len() * maps.tiles()[1];
    let groups = (tiles / MIN_GROUP_TILES).clamp(1, KERNEL_GRAD_GROUPS);
    let groups: Vec<&[usize]> = rows.chunks(rows.len().div_ceil(groups).max(1)).collect();
    let per_block = maps.cached_rows(LARGE_KERNEL_GRAD_TILES);
    let parallel = threads > 1 && groups.len() > 1;
    let product_threads = if parallel { 1 } else { threads };
    let group_sum = |rows: &[usize]| {
        let mut sums = Buffer::reused(16 * c * n);
        for (block, rows) in rows.chunks(per_block).enumerate() {
            let tiles = rows.len() * maps.tiles()[1];
            let products = (path, product_threads, block > 0);
            Block::new(maps, tiles).add_products(products, input, grad_out, rows, &mut sums);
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

#[cfg(test)]
mod tests {
    use super::super::geometry::flip;
    use super::super::kernels::tests::naive;
    use super::super::Activation;
    use super::*;
    use crate::simd::available_paths;
    use crate::test_values::values;
    use crate::ConvSpec;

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

    /// Input, kernel and output gradient of geometry `g`, and the reference loops' output
    /// and gradients `[out, input, kernel, bias]` for them.
    struct Reference {
        x: Vec<f64>,
        k: Vec<f64>,
        grad_out: Vec<f64>,
        want: [Vec<f64>; 4],
    }

    impl Reference {
        fn of(g: &ConvGeometry) -> Self {
            let (c, n) = (g.in_channels, g.out_channels);
            let x = values(g.batch * g.in_rows * g.in_cols * c, 1);
            let k = values(9 * c * n, 2);
            let grad_out = values(g.gemm_rows() * n, 4);
            let want = naive(g, &x, &k, &grad_out);
            Reference {
                x,
                k,
                grad_out,
                want,
            }
        }
    }

    /// The forward pass (bias and relu) and the input gradient (written and added) match
    /// the reference loops: to 1e-12 of the largest value in f64, 1e-5 in f32, on every
    /// kernel path; and are the same on 1 and 3 threads.
    #[test]
    fn tiles_match_the_reference_loops() {
        for g in geometries() {
            let (c, n) = (g.in_channels, g.out_channels);
            let Reference {
                x,
                k,
                grad_out,
                want,
            } = Reference::of(&g);
            let [out, grad_in, _, _] = want;
            let bias = values(n, 3);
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

    /// The flipped kernel's transform made from the kernel's is the transform of the flipped
    /// kernel, to rounding (f64 and f32), for every shape of channels.
    #[test]
    fn flipped_transforms_are_the_transforms_of_flipped_kernels() {
        for [c, n] in [[16, 16], [17, 16], [24, 48], [5, 3]] {
            let k = values(9 * c * n, 2);
            let of_flipped = Transformed::new(&flip(&k, [3, 3, c, n]), [3, 3, n, c]);
            let flipped = Transformed::new(&k, [3, 3, c, n]).flipped();
            assert_eq!(flipped.channels(), [n, c]);
            assert!(
                relative_error(flipped.values(), of_flipped.values()) < 1e-14,
                "{c} {n}"
            );
            let k32 = cast::<f32>(&k);
            let of_flipped = Transformed::new(&flip(&k32, [3, 3, c, n]), [3, 3, n, c]);
            let flipped = Transformed::new(&k32, [3, 3, c, n]).flipped();
            let error = relative_error(&uncast(flipped.values()), &uncast(of_flipped.values()));
            assert!(error < 1e-6, "{c} {n}: {error}");
        }
    }

    /// The kernel gradient from the tiles matches the reference loops' (added to values
    /// there before): to 1e-12 of the largest value in f64, 1e-5 in f32, on every kernel
    /// path; and is the same on 1 and 3 threads.
    #[test]
    fn kernel_gradients_from_tiles_match_the_reference_loops() {
        for g in geometries() {
            let Reference {
                x, grad_out, want, ..
            } = Reference::of(&g);
            let [_, _, grad_k, _] = want;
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
    /// out, on maps of at least 8x8 (or of 4x4 to 7x7 in batches of at least 1024 tiles; of
    /// even sides, 64 tiles on a CPU with full-width 512-bit FMA units), take the tiles.
    #[test]
    fn only_same_3x3_convolutions_of_enough_channels_and_cells_apply() {
        let same = |input: [usize; 4], kernel| ConvGeometry::new(input, kernel, ConvSpec::SAME);
        let split = Cpu::unknown();
        let full = Cpu {
            vendor: crate::cpu::Vendor::Amd,
            family: 0x1a,
            model: 0x02,
            avx512: true,
            ..Cpu::unknown()
        };
        assert!(full.full_width_512() && !split.full_width_512());
        for cpu in [&split, &full] {
            let applies = |g: &ConvGeometry| applies_on(g, cpu);
            assert!(applies(&same([1, 8, 9, 48], [3, 3, 48, 48])));
            assert!(!applies(&same([1, 8, 8, 47], [3, 3, 47, 64])));
            assert!(!applies(&same([1, 8, 8, 64], [3, 3, 64, 47])));
            assert!(applies(&same([114, 6, 6, 64], [3, 3, 64, 64])));
            assert!(!applies(&same([1000, 3, 3, 64], [3, 3, 64, 64])));
            assert!(!applies(&same([1, 8, 8, 64], [1, 1, 64, 64])));
            assert!(!applies(&same([1, 8, 8, 64], [5, 5, 64, 64])));
            // 5x5 and 5x6 maps: 9 tiles an image, the last row (and column) half outside.
            assert!(!applies(&same([113, 5, 5, 64], [3, 3, 64, 64])));
            assert!(!applies(&same([113, 6, 5, 64], [3, 3, 64, 64])));
            assert!(applies(&same([114, 5, 6, 64], [3, 3, 64, 64])));
            let spec = |stride, padding| crate::ConvSpec { stride, padding };
            let strided = spec(2, crate::Padding::Same);
            let valid = spec(1, crate::Padding::Valid);
            for other in [strided, valid] {
                let g = ConvGeometry::new([1, 8, 8, 64], [3, 3, 64, 64], other);
                assert!(!applies(&g));
            }
        }
        // 6x6 maps: 9 tiles an image.
        for (batch, on_split, on_full) in [(7, false, false), (8, false, true), (113, false, true)]
        {
            let g = same([batch, 6, 6, 64], [3, 3, 64, 64]);
            assert_eq!(applies_on(&g, &split), on_split, "batch {batch}");
            assert_eq!(applies_on(&g, &full), on_full, "batch {batch}");
        }
    }
}
