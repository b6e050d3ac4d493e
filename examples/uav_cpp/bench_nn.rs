//! `bench nn`: the cost of the convolution layers and of whole networks on this machine.
//!
//! - [`conv_vs_gemm`]: forward + backward of each convolution layer of the default network
//!   against forward + backward of the plain matrix product of its GEMM's size through
//!   dfdx's `matmul` (the `gemm` crate's kernels, no patches to gather), on one thread and on
//!   all of them.
//! - [`network_costs`]: single-thread against multi-thread GEMM and network passes, the
//!   parameter counts, and the time per sample of inference and of the paper network.
//! - [`batch_scaling`]: the forward + backward time per sample of the default network from
//!   batch 32 to 1024, on one thread and on all of them.
//! - [`against_tensorflow`]: the figures that `../shared/bench/tf_same_nets.py` measures for
//!   TensorFlow, on the same networks and batches, on two threads.
//! - [`profile`]: one of those cases alone, for a profiler to sample.
//!
//! Speeds are also given as fractions of this machine's f32 multiply-add peak on the threads
//! at hand, as `symrl::nn::fma_peak_gflops` measures it: of the work of the direct
//! convolution (the FLOPs that every library's figure can be compared by; over 1 where
//! Winograd's tiles save multiplies) and of the work the kernels perform (how busy they keep
//! the FMA units).
//!
//! Times are the best of repeated runs (see `best_times`). A layer's run sums its output and
//! calls `backward`; the time of that sum and its backward pass alone is measured alongside
//! and subtracted.
//!
//! The figures measured on the development machine, with their discussion, are in
//! `docs/benchmarks.md`.

use dfdx::prelude::*;
use std::hint::black_box;
use std::time::{Duration, Instant};
use symrl::model::tape;
use symrl::nn::{
    conv2d, cpu_description, fma_peak_gflops, kernel_path, threads, with_threads, Activation,
    ConvGeometry, ConvSpec, MapNet, MapNetConfig, MapNetIo,
};

/// Arguments of `bench nn`.
#[derive(clap::Args)]
pub struct Args {
    /// Print only the figures compared with TensorFlow (`against_tensorflow`'s lines).
    #[arg(long)]
    pub tf_only: bool,
    /// Run only this case of the TensorFlow comparison (`paper_fwd_bwd_b16`,
    /// `paper_fwd_bwd_b128`, `paper_fwd_b128`, `default_fwd_bwd_b128` or
    /// `default_fwd_bwd_b512`), alone and again and again, for a profiler to sample it.
    #[arg(long, value_name = "CASE", conflicts_with = "tf_only")]
    pub profile: Option<String>,
    /// How long `--profile` runs its case, in seconds [default: 8].
    #[arg(long, requires = "profile", conflicts_with = "tf_only")]
    pub seconds: Option<f64>,
}

/// Map side of the CPU-sized runs (16x16 maps, as the CPU-scale UAV environment).
const DEFAULT_SIDE: usize = 16;
/// Map side of the paper's runs (maps padded to 50x50).
const PAPER_SIDE: usize = 50;
/// The reference's PPO minibatch.
const BATCH: usize = 128;
/// The batch of the paper network's conv layers in [`conv_vs_gemm`], small enough that their
/// table takes seconds.
const PAPER_CONV_BATCH: usize = 16;
/// The UAV observation: 6 map channels, 2 scalars, 7 actions.
const ACTOR: MapNetIo = MapNetIo {
    map_channels: 6,
    scalars: 2,
    outputs: 7,
};

/// The most rounds of [`best_times`]: enough for a best time, even of the fastest runs.
const MAX_ROUNDS: usize = 200;

/// The best time of each of `runs`, run in turns until `budget` is spent (each at least
/// twice, after a warm-up, and at most [`MAX_ROUNDS`] times). On a shared machine the best
/// time is the one least disturbed by other work, and taking turns exposes every run to the
/// same disturbances.
fn best_times(budget: Duration, runs: &mut [&mut dyn FnMut()]) -> Vec<Duration> {
    best_times_within(budget, MAX_ROUNDS, runs)
}

/// [`best_times`] with at most `max_rounds` rounds.
fn best_times_within(
    budget: Duration,
    max_rounds: usize,
    runs: &mut [&mut dyn FnMut()],
) -> Vec<Duration> {
    runs.iter_mut().for_each(|run| run());
    let mut best = vec![Duration::MAX; runs.len()];
    let (start, mut rounds) = (Instant::now(), 0);
    while rounds < 2 || (start.elapsed() < budget && rounds < max_rounds) {
        for (run, best) in runs.iter_mut().zip(&mut best) {
            let t = Instant::now();
            run();
            *best = (*best).min(t.elapsed());
        }
        rounds += 1;
    }
    best
}

/// A tensor of the given shape filled with values in `[-1, 1)`.
fn random<S: Shape>(dev: &Cpu, shape: S) -> Tensor<S, f32, Cpu> {
    dev.sample_uniform_like(&shape) * 2.0 - 1.0
}

/// One convolution layer: its input and kernel shapes and its activation.
#[derive(Clone, Copy, Debug)]
struct ConvLayer {
    input: [usize; 4],
    kernel: [usize; 4],
    activation: Activation,
}

/// The convolution layers of `config` on `side x side` maps with `batch` images, in order.
fn conv_layers(config: &MapNetConfig, io: MapNetIo, side: usize, batch: usize) -> Vec<ConvLayer> {
    let (k, mut width, mut side) = (config.kernel_size, config.kernels, side);
    let mut layers = vec![ConvLayer {
        input: [batch, side, side, io.map_channels],
        kernel: [1, 1, io.map_channels, width],
        activation: Activation::Linear,
    }];
    for _ in 0..config.blocks {
        layers.push(ConvLayer {
            input: [batch, side, side, width],
            kernel: [k, k, width, width],
            activation: Activation::Relu,
        });
        layers.push(ConvLayer {
            input: [batch, side, side, width],
            kernel: [k, k, width, 2 * width],
            activation: Activation::Relu,
        });
        width *= 2;
        if config.block_pooling {
            side /= 2;
        }
    }
    layers
}

/// Forward + backward of a convolution layer.
fn conv_run(dev: &Cpu, layer: ConvLayer) -> impl FnMut() {
    let [b, h, w, c] = layer.input;
    let x = random(dev, (b, h, w, c));
    let [kh, kw, ci, co] = layer.kernel;
    let kernel = random(dev, (kh, kw, ci, co));
    let bias = random(dev, (co,));
    move || {
        black_box(
            conv2d(
                x.leaky_trace(),
                &kernel,
                &bias,
                ConvSpec::SAME,
                layer.activation,
            )
            .sum()
            .backward(),
        );
    }
}

/// Forward + backward of the product `[m, k] x [k, n]` through dfdx's `matmul`.
fn gemm_run(dev: &Cpu, (m, k, n): (usize, usize, usize)) -> impl FnMut() {
    let a = random(dev, (m, k));
    let b = random(dev, (k, n));
    move || {
        black_box(a.leaky_trace().matmul(b.clone()).sum().backward());
    }
}

/// What timing a layer adds to it: summing an output of `shape` and the backward pass of
/// the sum.
fn overhead_run<S: Shape>(dev: &Cpu, shape: S) -> impl FnMut() {
    let y = random(dev, shape);
    move || {
        black_box(y.leaky_trace().sum().backward());
    }
}

/// The networks of `../shared/bench/tf_same_nets.py`: 6 map channels, 3 scalars, 6
/// outputs.
const TF_ACTOR: MapNetIo = MapNetIo {
    map_channels: 6,
    scalars: 3,
    outputs: 6,
};

/// Forward pass of a whole network without a tape (inference) on a batch of `side x side`
/// maps.
fn inference_run(dev: &Cpu, config: &MapNetConfig, side: usize, batch: usize) -> impl FnMut() {
    inference_run_of(dev, config, ACTOR, (side, batch))
}

/// [`inference_run`] of a network of inputs and outputs `io`.
fn inference_run_of(
    dev: &Cpu,
    config: &MapNetConfig,
    io: MapNetIo,
    (side, batch): (usize, usize),
) -> impl FnMut() {
    let net = MapNet::<f32>::new(dev, config, io);
    let maps = random(dev, (batch, side, side, io.map_channels));
    let scalars = random(dev, (batch, io.scalars));
    move || {
        black_box(net.forward((maps.clone(), scalars.clone())));
    }
}

/// Forward + backward of a whole network on a batch of `side x side` maps.
fn network_run(dev: &Cpu, config: &MapNetConfig, side: usize, batch: usize) -> impl FnMut() {
    network_run_of(dev, config, ACTOR, (side, batch))
}

/// [`network_run`] of a network of inputs and outputs `io`: the gradients of the parameters,
/// as training computes them (the maps are data: no gradient of theirs, as in
/// `tf_same_nets.py`).
fn network_run_of(
    dev: &Cpu,
    config: &MapNetConfig,
    io: MapNetIo,
    (side, batch): (usize, usize),
) -> impl FnMut() {
    let net = MapNet::<f32>::new(dev, config, io);
    let maps = random(dev, (batch, side, side, io.map_channels));
    let scalars = random(dev, (batch, io.scalars));
    let mut grads = Some(net.alloc_grads());
    let dev = dev.clone();
    move || {
        let g = grads
            .take()
            .expect("the gradients are put back after each run");
        let out = net.forward_data(maps.clone(), scalars.clone(), tape(&dev, g));
        let mut g = out.sum().backward();
        net.zero_grads(&mut g);
        grads = Some(g);
    }
}

/// The floating-point operations (two per multiply-add) of a pass: those of the direct
/// convolution, and those that the kernels perform.
#[derive(Clone, Copy, Debug, Default)]
struct Flops {
    direct: f64,
    performed: f64,
}

impl Flops {
    /// The work of a convolution layer `layer`: its forward pass, plus its kernel gradient
    /// when `backward`, plus its input gradient when `input_grad` too.
    fn of_conv(layer: ConvLayer, backward: bool, input_grad: bool) -> Self {
        let g = ConvGeometry::new(layer.input, layer.kernel, ConvSpec::SAME);
        let passes = 1.0 + f64::from(u8::from(backward)) * (1.0 + f64::from(u8::from(input_grad)));
        Flops {
            direct: 2.0 * passes * g.multiply_adds() as f64,
            performed: 2.0 * passes * g.performed_multiply_adds() as f64,
        }
    }

    /// The work of a network `config` with inputs and outputs `io` on a batch of `batch`
    /// maps of `side x side`: its forward pass, and when `backward` the gradients of its
    /// parameters (the maps get none: the embedding has no input gradient).
    fn of_network(
        config: &MapNetConfig,
        io: MapNetIo,
        (side, batch): (usize, usize),
        backward: bool,
    ) -> Self {
        let layers = conv_layers(config, io, side, batch);
        let mut total = Flops::default();
        for (i, &layer) in layers.iter().enumerate() {
            total = total.plus(Flops::of_conv(layer, backward, i > 0));
        }
        let features = layers.last().map_or(io.map_channels, |l| l.kernel[3]) + io.scalars;
        let widths: Vec<usize> = std::iter::once(features)
            .chain(std::iter::repeat_n(
                config.hidden_size,
                config.hidden_layers,
            ))
            .chain([io.outputs])
            .collect();
        let passes = if backward { 3.0 } else { 1.0 };
        for pair in widths.windows(2) {
            let dense = 2.0 * passes * (batch * pair[0] * pair[1]) as f64;
            total = total.plus(Flops {
                direct: dense,
                performed: dense,
            });
        }
        total
    }

    fn plus(self, other: Flops) -> Flops {
        Flops {
            direct: self.direct + other.direct,
            performed: self.performed + other.performed,
        }
    }

    /// The fractions of `peak` GFLOP/s that this work in `seconds` reaches: direct work,
    /// performed work.
    fn of_peak(self, seconds: f64, peak: f64) -> (f64, f64) {
        let rate = |flops: f64| flops / seconds.max(f64::MIN_POSITIVE) / 1e9 / peak;
        (rate(self.direct), rate(self.performed))
    }
}

/// The geometric mean.
fn geomean(values: &[f64]) -> f64 {
    (values.iter().map(|v| v.ln()).sum::<f64>() / values.len() as f64).exp()
}

/// The forward + backward times of a convolution layer and of the plain GEMM of its size, on
/// `threads` threads, less the cost of the loss each run is timed with.
fn conv_and_gemm_times(dev: &Cpu, layer: ConvLayer, threads: usize) -> (f64, f64) {
    let g = ConvGeometry::new(layer.input, layer.kernel, ConvSpec::SAME);
    let mkn = (g.gemm_rows(), g.patch_len(), g.out_channels);
    with_threads(threads, || {
        let (mut conv, mut gemm) = (conv_run(dev, layer), gemm_run(dev, mkn));
        let mut conv_loss = overhead_run(dev, g.output_shape());
        let mut gemm_loss = overhead_run(dev, (mkn.0, mkn.2));
        let best = best_times(
            Duration::from_millis(300),
            &mut [&mut conv, &mut gemm, &mut conv_loss, &mut gemm_loss],
        );
        let secs = |run: Duration, loss: Duration| run.saturating_sub(loss).as_secs_f64();
        (secs(best[0], best[2]), secs(best[1], best[3]))
    })
}

/// Per thread count (1, then all), of a table of layers: total conv time, total GEMM time,
/// per-layer ratios.
type Totals = [(f64, f64, Vec<f64>); 2];

/// Prints the forward + backward times of `layers` and of their GEMMs on one thread and on
/// every thread, a line per layer and a line of totals per thread count, and returns the
/// totals.
fn conv_table(title: &str, layers: &[ConvLayer]) -> Totals {
    let dev = Cpu::seed_from_u64(0);
    let counts = [1, threads()];
    let peaks = counts.map(|threads| with_threads(threads, fma_peak_gflops));
    println!(
        "FMA peak: {:.1} GFLOP/s on 1 thread, {:.1} on {}; conv figures: GFLOP/s of the direct \
         convolution, and fractions of the peak of the direct / performed work",
        peaks[0], peaks[1], counts[1]
    );
    println!("{title}, forward + backward; GEMM = dfdx matmul [M,K]x[K,N] forward + backward");
    println!(
        "{:>22} {:>22} {:>13} | {:>52} | {:>52}",
        "input",
        "kernel",
        "GEMM MxKxN",
        "1 thread: conv / GEMM",
        format!("{} threads: conv / GEMM", counts[1])
    );
    let mut totals: Totals = Default::default();
    for &layer in layers {
        let g = ConvGeometry::new(layer.input, layer.kernel, ConvSpec::SAME);
        let mut cells = Vec::new();
        for ((threads, total), peak) in counts.into_iter().zip(&mut totals).zip(peaks) {
            let (conv, gemm) = conv_and_gemm_times(&dev, layer, threads);
            let flops = Flops::of_conv(layer, true, true);
            let (direct, performed) = flops.of_peak(conv, peak);
            cells.push(format!(
                "{:7.2} / {:7.2} ms {:4.2}x ({:5.1} GFLOP/s, {direct:4.2} / {performed:4.2})",
                conv * 1e3,
                gemm * 1e3,
                gemm / conv,
                flops.direct / conv / 1e9
            ));
            total.0 += conv;
            total.1 += gemm;
            total.2.push(gemm / conv);
        }
        println!(
            "{:>22} {:>22} {:>13} | {} | {}",
            format!("{:?}", layer.input),
            format!("{:?}", layer.kernel),
            format!("{}x{}x{}", g.gemm_rows(), g.patch_len(), g.out_channels),
            cells[0],
            cells[1]
        );
    }
    for (threads, (conv, gemm, ratios)) in counts.iter().zip(&totals) {
        println!(
            "  {threads} thread(s): conv stack {:.2} ms, its GEMMs {:.2} ms: {:.3}x; geometric \
             mean of the layer ratios {:.3}",
            conv * 1e3,
            gemm * 1e3,
            gemm / conv,
            geomean(ratios)
        );
    }
    totals
}

/// Prints, for each convolution layer of the default network (16x16 maps, batch 128) and of
/// the paper network (50x50 maps, batch 16), the forward + backward time of the layer and of
/// the plain GEMM of its size, on one thread and on every thread of the current pool, then
/// the machine-readable line `conv_vs_gemm: R`: the default network's conv layers'
/// throughput relative to their GEMMs' on one thread, as total GEMM time over total conv
/// time (its whole conv stack). One thread, because that figure measures the kernels alone
/// and is steady on a shared machine; the all-thread figures and the geometric means of the
/// per-layer ratios are printed too. Returns `R`.
pub fn conv_vs_gemm() -> f64 {
    let default = conv_layers(&MapNetConfig::default(), ACTOR, DEFAULT_SIDE, BATCH);
    let totals = conv_table(
        &format!("conv layers of the default network ({DEFAULT_SIDE}x{DEFAULT_SIDE} maps, batch {BATCH})"),
        &default,
    );
    let paper = conv_layers(&MapNetConfig::paper(), ACTOR, PAPER_SIDE, PAPER_CONV_BATCH);
    conv_table(
        &format!(
            "conv layers of the paper network ({PAPER_SIDE}x{PAPER_SIDE} maps, batch \
             {PAPER_CONV_BATCH})"
        ),
        &paper,
    );
    let ratio = totals[0].1 / totals[0].0;
    println!("conv_vs_gemm: {ratio:.3}");
    ratio
}

/// The batches of the paper network's figures in [`network_costs`].
const PAPER_BATCHES: [usize; 2] = [16, 128];

/// Prints single- against multi-thread times of the dominant GEMM and of the default network,
/// the parameter counts, the forward-only time per sample of the default network (16x16
/// maps) at batches 128 and 512, and the forward + backward and forward-only times per
/// sample of the paper network (50x50 maps) at the batches of [`PAPER_BATCHES`] (all
/// threads) with their fractions of the FMA peak (direct / performed work).
/// [`batch_scaling`] gives the default network's forward + backward figures.
pub fn network_costs() {
    let dev = Cpu::seed_from_u64(1);
    let budget = Duration::from_millis(500);
    let all = threads();
    let default = MapNetConfig::default();
    let paper = MapNetConfig::paper();

    let dominant = conv_layers(&default, ACTOR, DEFAULT_SIDE, BATCH)
        .into_iter()
        .map(|l| ConvGeometry::new(l.input, l.kernel, ConvSpec::SAME))
        .max_by_key(|g| g.gemm_rows() * g.patch_len() * g.out_channels)
        .expect("the network has conv layers");
    let mkn = (
        dominant.gemm_rows(),
        dominant.patch_len(),
        dominant.out_channels,
    );
    println!("threads (forward + backward, best times):");
    for threads in [1, all] {
        let (gemm, net) = with_threads(threads, || {
            let mut gemm = gemm_run(&dev, mkn);
            let mut net = network_run(&dev, &default, DEFAULT_SIDE, BATCH);
            let best = best_times(budget, &mut [&mut gemm, &mut net]);
            (best[0], best[1])
        });
        println!(
            "  {threads} thread(s): GEMM {}x{}x{} {:.2} ms; default network, batch {BATCH}: {:.2} ms",
            mkn.0,
            mkn.1,
            mkn.2,
            gemm.as_secs_f64() * 1e3,
            net.as_secs_f64() * 1e3
        );
    }

    let critic = MapNetIo {
        outputs: 1,
        ..ACTOR
    };
    for (name, config) in [("default", &default), ("paper", &paper)] {
        let params = MapNet::<f32>::new(&dev, config, ACTOR).num_trainable_params();
        let critic_params = MapNet::<f32>::new(&dev, config, critic).num_trainable_params();
        println!(
            "{name} network: actor {params} + critic {critic_params} = {} parameters",
            params + critic_params
        );
    }
    let per_sample = |t: Duration, batch: usize| t.as_secs_f64() * 1e3 / batch as f64;
    for batch in [128, 512] {
        let mut inference = inference_run(&dev, &default, DEFAULT_SIDE, batch);
        let best = best_times(budget, &mut [&mut inference]);
        println!(
            "  default actor, {DEFAULT_SIDE}x{DEFAULT_SIDE} maps, batch {batch} ({all} threads): \
             forward alone {:.4} ms per sample",
            per_sample(best[0], batch)
        );
    }
    let peak = fma_peak_gflops();
    for batch in PAPER_BATCHES {
        let mut training = network_run(&dev, &paper, PAPER_SIDE, batch);
        let mut inference = inference_run(&dev, &paper, PAPER_SIDE, batch);
        let best = best_times(budget, &mut [&mut training, &mut inference]);
        let fractions = |backward: bool, time: Duration| {
            let flops = Flops::of_network(&paper, ACTOR, (PAPER_SIDE, batch), backward);
            flops.of_peak(time.as_secs_f64(), peak)
        };
        let (train, infer) = (fractions(true, best[0]), fractions(false, best[1]));
        println!(
            "  paper actor, {PAPER_SIDE}x{PAPER_SIDE} maps, batch {batch} ({all} threads): forward \
             + backward {:.2} ms per sample ({:.2} / {:.2} of the peak); forward alone {:.2} ms \
             per sample ({:.2} / {:.2})",
            per_sample(best[0], batch),
            train.0,
            train.1,
            per_sample(best[1], batch),
            infer.0,
            infer.1
        );
    }
}

/// The batches of [`batch_scaling`].
const SCALING_BATCHES: [usize; 4] = [32, 128, 512, 1024];

/// Prints the forward + backward time per sample of the default network (16x16 maps) at the
/// batches of [`SCALING_BATCHES`], on one thread and on all of them, then the
/// machine-readable line `batch_scaling: R`: the time per sample at batch 512 over that at
/// batch 128 on all threads (at most 1 when a C4 ensemble's `4 * B` observations in one pass
/// cost at most four times `B` plain ones). Returns `R`.
pub fn batch_scaling() -> f64 {
    let dev = Cpu::seed_from_u64(2);
    let default = MapNetConfig::default();
    println!(
        "default network ({DEFAULT_SIDE}x{DEFAULT_SIDE} maps), forward + backward per sample \
         (best times):"
    );
    let mut per_sample = Vec::new();
    for threads in [1, threads()] {
        let times = with_threads(threads, || {
            let mut runs: Vec<_> = SCALING_BATCHES
                .iter()
                .map(|&batch| network_run(&dev, &default, DEFAULT_SIDE, batch))
                .collect();
            let mut runs: Vec<&mut dyn FnMut()> =
                runs.iter_mut().map(|r| r as &mut dyn FnMut()).collect();
            best_times(Duration::from_secs(3), &mut runs)
        });
        per_sample = SCALING_BATCHES
            .iter()
            .zip(times)
            .map(|(&batch, t)| t.as_secs_f64() * 1e3 / batch as f64)
            .collect();
        let cells: Vec<String> = SCALING_BATCHES
            .iter()
            .zip(&per_sample)
            .map(|(batch, ms)| format!("batch {batch:>4} {ms:.4} ms"))
            .collect();
        println!("  {threads} thread(s): {}", cells.join(", "));
    }
    let at = |batch| {
        let i = SCALING_BATCHES.iter().position(|&b| b == batch);
        per_sample[i.expect("a batch of SCALING_BATCHES")]
    };
    let ratio = at(512) / at(128);
    println!("batch_scaling: {ratio:.3}");
    ratio
}

/// The threads of [`against_tensorflow`]'s figures: the machine's two cores.
const TF_THREADS: usize = 2;

/// Prints the time per sample, in milliseconds, of the networks and batches that
/// `../shared/bench/tf_same_nets.py` measures for TensorFlow (same architectures, 6 map
/// channels, 3 scalars, 6 outputs), on [`TF_THREADS`] threads, best of the rounds of runs
/// taken in turns (the paper network's, then the default network's), as the
/// machine-readable lines `paper_fwd_bwd_ms_per_sample_b16:`,
/// `paper_fwd_bwd_ms_per_sample_b128:`, `paper_fwd_ms_per_sample_b128:` (the paper network
/// on 50x50 maps), `default_fwd_bwd_ms_per_sample_b128:` and
/// `default_fwd_bwd_ms_per_sample_b512:` (the default network on 16x16 maps). Forward +
/// backward is the gradient of the sum of the outputs for every parameter (the maps are
/// data, without a gradient; no optimizer step), as the script's.
///
/// Before them, the CPU as the kernels see it (`symrl::nn::cpu_description`) and
/// `fma_peak_gflops: X`, this machine's f32 multiply-add peak on
/// [`TF_THREADS`] threads; after them, each case's fractions of that peak (of the direct
/// convolution's work and of the work performed), and `paper_fwd_bwd_peak_fraction_b128:
/// Y`, the paper network's forward + backward at batch 128 as direct work over the peak.
pub fn against_tensorflow() {
    let dev = Cpu::seed_from_u64(3);
    println!("cpu: {}", cpu_description());
    let peak = with_threads(TF_THREADS, fma_peak_gflops);
    println!("fma_peak_gflops: {peak:.1}");
    let cases = tf_cases();
    println!(
        "the networks of tf_same_nets.py, {TF_THREADS} threads, {} kernels (best times):",
        kernel_path()
    );
    // The paper network's cases apart from the default network's: run in turns, the paper
    // network's large buffers would crowd the small ones out of the buffer pool.
    let mut best = Vec::new();
    for group in [&cases[..3], &cases[3..]] {
        best.extend(with_threads(TF_THREADS, || {
            let mut runs: Vec<Box<dyn FnMut()>> = group.iter().map(|case| case.run(&dev)).collect();
            let mut runs: Vec<&mut dyn FnMut()> =
                runs.iter_mut().map(|r| r as &mut dyn FnMut()).collect();
            best_times(Duration::from_secs(10), &mut runs)
        }));
    }
    for (case, time) in cases.iter().zip(&best) {
        println!("{}: {:.4}", case.line(), case.ms_per_sample(*time));
    }
    println!("  fractions of the FMA peak ({peak:.1} GFLOP/s): direct work / performed work");
    let mut paper_fraction = 0.0;
    for (case, time) in cases.iter().zip(&best) {
        let flops = Flops::of_network(
            &case.config,
            TF_ACTOR,
            (case.side, case.batch),
            case.backward,
        );
        let (direct, performed) = flops.of_peak(time.as_secs_f64(), peak);
        println!(
            "  {:<36} {:6.1} GFLOP/s direct: {direct:.3} / {performed:.3}",
            case.name,
            flops.direct / time.as_secs_f64() / 1e9
        );
        if case.name == "paper_fwd_bwd_b128" {
            paper_fraction = direct;
        }
    }
    println!("paper_fwd_bwd_peak_fraction_b128: {paper_fraction:.3}");
}

/// A case of the TensorFlow comparison: a network, its map side and batch, and whether the
/// backward pass is timed with the forward one.
struct TfCase {
    name: &'static str,
    config: MapNetConfig,
    side: usize,
    batch: usize,
    backward: bool,
}

impl TfCase {
    /// The name of the machine-readable line of the case's time per sample.
    fn line(&self) -> String {
        let (network, pass) = self.name.split_once('_').expect("names are network_pass");
        let (pass, batch) = pass.rsplit_once('_').expect("names end in the batch");
        format!("{network}_{pass}_ms_per_sample_{batch}")
    }

    /// One run of the case on the networks of `tf_same_nets.py`.
    fn run(&self, dev: &Cpu) -> Box<dyn FnMut()> {
        let shape = (self.side, self.batch);
        if self.backward {
            Box::new(network_run_of(dev, &self.config, TF_ACTOR, shape))
        } else {
            Box::new(inference_run_of(dev, &self.config, TF_ACTOR, shape))
        }
    }

    /// The time per sample, in milliseconds, of a run that took `time`.
    fn ms_per_sample(&self, time: Duration) -> f64 {
        time.as_secs_f64() * 1e3 / self.batch as f64
    }
}

/// The cases of [`against_tensorflow`], in its order: the paper network's, then the default
/// network's.
fn tf_cases() -> [TfCase; 5] {
    let (paper, default) = (MapNetConfig::paper(), MapNetConfig::default());
    let case = |name, config: &MapNetConfig, side, batch, backward| TfCase {
        name,
        config: config.clone(),
        side,
        batch,
        backward,
    };
    [
        case("paper_fwd_bwd_b16", &paper, PAPER_SIDE, 16, true),
        case("paper_fwd_bwd_b128", &paper, PAPER_SIDE, 128, true),
        case("paper_fwd_b128", &paper, PAPER_SIDE, 128, false),
        case("default_fwd_bwd_b128", &default, DEFAULT_SIDE, 128, true),
        case("default_fwd_bwd_b512", &default, DEFAULT_SIDE, 512, true),
    ]
}

/// How long [`profile`] runs its case when `--seconds` is not given.
pub const PROFILE_SECONDS: f64 = 8.0;

/// Runs the case `name` of [`against_tensorflow`] alone, again and again for `seconds`, on
/// [`TF_THREADS`] threads (for a profiler such as `perf record` to sample it), then prints
/// its best time per sample as `NAME_ms_per_sample_bN: T`.
///
/// # Errors
/// When `name` is no case's (the message lists them), or `seconds` is not positive.
pub fn profile(name: &str, seconds: f64) -> Result<(), String> {
    let cases = tf_cases();
    let Some(case) = cases.iter().find(|c| c.name == name) else {
        let names: Vec<&str> = cases.iter().map(|c| c.name).collect();
        return Err(format!(
            "--profile {name}: no such case (the cases: {})",
            names.join(", ")
        ));
    };
    if !(seconds > 0.0 && seconds.is_finite()) {
        return Err(format!(
            "--seconds {seconds}: must be a positive number of seconds"
        ));
    }
    let dev = Cpu::seed_from_u64(3);
    let best = with_threads(TF_THREADS, || {
        let mut run = case.run(&dev);
        let budget = Duration::from_secs_f64(seconds);
        best_times_within(budget, usize::MAX, &mut [&mut *run])[0]
    });
    println!(
        "{} on {TF_THREADS} threads, {} kernels, {seconds} s (best time):",
        case.name,
        kernel_path()
    );
    println!("{}: {:.4}", case.line(), case.ms_per_sample(best));
    Ok(())
}
