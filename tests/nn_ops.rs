//! The custom ops of `symrl::nn` against reference loops (forward) and against central finite
//! differences or the reference adjoint loops (backward), in f64.

mod nn_support;

use dfdx::prelude::*;
use nn_support::{assert_close, numeric_grad, random_values, ConvCase};
use symrl::nn::{
    conv2d, global_max_pool, global_mean_pool, max_pool_2x2, with_threads, Activation,
    ConvGeometry, ConvSpec, MapShape, Padding,
};

type Map = Tensor<MapShape, f64, Cpu>;

fn map(dev: &Cpu, data: &[f64], shape: MapShape) -> Map {
    dev.tensor_from_vec(data.to_vec(), shape)
}

fn activation(case: &ConvCase) -> Activation {
    if case.relu {
        Activation::Relu
    } else {
        Activation::Linear
    }
}

fn spec(case: &ConvCase) -> ConvSpec {
    ConvSpec {
        stride: case.stride,
        padding: if case.same {
            Padding::Same
        } else {
            Padding::Valid
        },
    }
}

/// The convolution of `case` on the given data, through the op (no tape).
fn conv(dev: &Cpu, case: &ConvCase, x: &[f64], k: &[f64], b: &[f64]) -> Vec<f64> {
    let input = map(dev, x, (case.batch, case.rows, case.cols, case.cin));
    let kernel = dev.tensor_from_vec(
        k.to_vec(),
        (case.kernel.0, case.kernel.1, case.cin, case.cout),
    );
    let bias = dev.tensor_from_vec(b.to_vec(), (case.cout,));
    conv2d(input, &kernel, &bias, spec(case), activation(case)).as_vec()
}

/// Gradients `(input, kernel, bias)` of `sum(conv(x) * weights)` through the op's backward.
fn conv_grads(
    dev: &Cpu,
    case: &ConvCase,
    x: &[f64],
    k: &[f64],
    b: &[f64],
    weights: &[f64],
) -> [Vec<f64>; 3] {
    let input = map(dev, x, (case.batch, case.rows, case.cols, case.cin));
    let kernel = dev.tensor_from_vec(
        k.to_vec(),
        (case.kernel.0, case.kernel.1, case.cin, case.cout),
    );
    let bias = dev.tensor_from_vec(b.to_vec(), (case.cout,));
    let out = conv2d(
        input.leaky_trace(),
        &kernel,
        &bias,
        spec(case),
        activation(case),
    );
    let weights = dev.tensor_from_vec(weights.to_vec(), *out.shape());
    let grads = (out * weights).sum().backward();
    [
        grads.get(&input).as_vec(),
        grads.get(&kernel).as_vec(),
        grads.get(&bias).as_vec(),
    ]
}

fn case(
    batch: usize,
    (rows, cols): (usize, usize),
    (cin, cout): (usize, usize),
    kernel: (usize, usize),
    stride: usize,
    same: bool,
) -> ConvCase {
    ConvCase {
        batch,
        rows,
        cols,
        cin,
        cout,
        kernel,
        stride,
        same,
        relu: false,
    }
}

/// Each case, without and with a relu.
fn with_and_without_relu(cases: Vec<ConvCase>) -> Vec<ConvCase> {
    cases
        .into_iter()
        .flat_map(|c| [c, ConvCase { relu: true, ..c }])
        .collect()
}

/// Small cases: odd and even sizes, batch 1 and more, strides 1 and 2, both paddings, odd,
/// even, 1x1 and rectangular kernels, with and without a relu.
fn small_cases() -> Vec<ConvCase> {
    with_and_without_relu(vec![
        case(1, (5, 5), (2, 3), (3, 3), 1, true),
        case(2, (4, 6), (3, 2), (3, 3), 1, true),
        case(3, (5, 4), (2, 2), (3, 3), 2, true),
        case(1, (6, 6), (2, 3), (3, 3), 2, true),
        case(2, (5, 7), (1, 2), (3, 3), 1, false),
        case(1, (7, 6), (2, 2), (3, 3), 2, false),
        case(2, (4, 5), (3, 4), (1, 1), 1, true),
        case(1, (5, 5), (2, 2), (1, 1), 2, true),
        case(2, (5, 4), (2, 3), (2, 2), 1, true),
        case(1, (6, 5), (2, 2), (3, 2), 2, true),
    ])
}

#[test]
fn geometry_follows_keras_padding_rules() {
    let same = |n, k, s| {
        let g = ConvGeometry::new(
            [1, n, n, 1],
            [k, k, 1, 1],
            ConvSpec {
                stride: s,
                padding: Padding::Same,
            },
        );
        (g.out_rows, g.pad_top)
    };
    assert_eq!(same(16, 3, 1), (16, 1));
    assert_eq!(same(5, 2, 1), (5, 0)); // even kernel: the extra padding goes below
    assert_eq!(same(5, 3, 2), (3, 1));
    assert_eq!(same(6, 3, 2), (3, 0));
    let valid = ConvGeometry::new(
        [2, 7, 6, 3],
        [3, 3, 3, 4],
        ConvSpec {
            stride: 2,
            padding: Padding::Valid,
        },
    );
    assert_eq!(valid.output_shape(), (2, 3, 2, 4));
    assert_eq!((valid.patch_len(), valid.gemm_rows()), (27, 12));
}

#[test]
#[should_panic(expected = "the input has 3 channels, the kernel expects 2")]
fn conv_rejects_mismatched_channels() {
    ConvGeometry::new([1, 4, 4, 3], [3, 3, 2, 1], ConvSpec::SAME);
}

#[test]
fn conv_forward_matches_the_reference_loop() {
    let dev = Cpu::default();
    for (i, c) in small_cases().into_iter().enumerate() {
        let seed = 10 * i as u64;
        let x = random_values(c.input_len(), seed);
        let k = random_values(c.kernel_len(), seed + 1);
        let b = random_values(c.cout, seed + 2);
        let got = conv(&dev, &c, &x, &k, &b);
        assert_close(&format!("{c:?}"), &got, &c.naive_forward(&x, &k, &b), 1e-12);
    }
}

#[test]
fn conv_gradients_match_finite_differences() {
    let dev = Cpu::default();
    for (i, c) in small_cases().into_iter().enumerate() {
        let seed = 100 + 10 * i as u64;
        let [x, k, b, w] = c.random_operands(seed);
        let loss = |x: &[f64], k: &[f64], b: &[f64]| -> f64 {
            conv(&dev, &c, x, k, b)
                .iter()
                .zip(&w)
                .map(|(o, w)| o * w)
                .sum()
        };
        let [gx, gk, gb] = conv_grads(&dev, &c, &x, &k, &b, &w);
        let what = format!("{c:?}");
        assert_close(
            &format!("{what} input"),
            &gx,
            &numeric_grad(&x, |x| loss(x, &k, &b)),
            1e-7,
        );
        assert_close(
            &format!("{what} kernel"),
            &gk,
            &numeric_grad(&k, |k| loss(&x, k, &b)),
            1e-7,
        );
        assert_close(
            &format!("{what} bias"),
            &gb,
            &numeric_grad(&b, |b| loss(&x, &k, b)),
            1e-7,
        );
    }
}

/// Checks `run`, the output and the gradients `[output, input, kernel, bias]` of
/// `sum(conv(x) * weights)` for the operands `[x, kernel, bias, weights]`, against the
/// reference loops on each case's random operands (seeds from `first_seed`), on one and two
/// threads, to `tolerance` per quantity.
fn check_against_reference_loops(
    cases: &[ConvCase],
    first_seed: u64,
    tolerance: [f64; 4],
    run: impl Fn(&ConvCase, &[Vec<f64>; 4]) -> [Vec<f64>; 4] + Sync,
) {
    for threads in [1, 2] {
        for (i, c) in cases.iter().enumerate() {
            let operands = c.random_operands(first_seed + 10 * i as u64);
            let got = with_threads(threads, || run(c, &operands));
            let [x, k, b, w] = &operands;
            let [gx, gk, gb] = c.naive_backward(x, k, b, w);
            let want = [c.naive_forward(x, k, b), gx, gk, gb];
            for (name, ((got, want), tol)) in ["output", "input", "kernel", "bias"]
                .iter()
                .zip(got.iter().zip(&want).zip(tolerance))
            {
                assert_close(
                    &format!("{c:?} on {threads} threads: {name}"),
                    got,
                    want,
                    tol,
                );
            }
        }
    }
}

/// Shapes that cut the batch into several chunks (of one image each for the larger maps), or
/// leave it one chunk whose products use every thread, and a layer wide enough to run in
/// the tiles of Winograd's F(2x2, 3x3); on one and two threads.
#[test]
fn conv_on_large_shapes_matches_the_reference_loops_on_any_thread_count() {
    let dev = Cpu::default();
    let cases = with_and_without_relu(vec![
        case(5, (24, 20), (4, 6), (3, 3), 1, true),
        case(2, (45, 40), (4, 3), (3, 3), 1, true),
        case(1, (40, 33), (3, 5), (3, 3), 2, true),
        case(3, (30, 30), (8, 4), (1, 1), 1, true),
        case(2, (9, 8), (64, 66), (3, 3), 1, true),
    ]);
    check_against_reference_loops(
        &cases,
        1000,
        [1e-12, 1e-11, 1e-11, 1e-11],
        |c, [x, k, b, w]| {
            let [gx, gk, gb] = conv_grads(&dev, c, x, k, b, w);
            [conv(&dev, c, x, k, b), gx, gk, gb]
        },
    );
}

/// The output and gradients `(input, kernel, bias)` of `sum(conv(x) * weights)` in f32.
fn conv_f32(case: &ConvCase, x: &[f64], k: &[f64], b: &[f64], w: &[f64]) -> [Vec<f64>; 4] {
    let dev = Cpu::default();
    let f32s = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
    let input = dev.tensor_from_vec(f32s(x), (case.batch, case.rows, case.cols, case.cin));
    let (kr, kc) = case.kernel;
    let kernel = dev.tensor_from_vec(f32s(k), (kr, kc, case.cin, case.cout));
    let bias = dev.tensor_from_vec(f32s(b), (case.cout,));
    let out = conv2d(
        input.leaky_trace(),
        &kernel,
        &bias,
        spec(case),
        activation(case),
    );
    let values = out.as_vec();
    let weights = dev.tensor_from_vec(f32s(w), *out.shape());
    let grads = (out * weights).sum().backward();
    [
        values,
        grads.get(&input).as_vec(),
        grads.get(&kernel).as_vec(),
        grads.get(&bias).as_vec(),
    ]
    .map(|v| v.iter().map(|&x| f64::from(x)).collect())
}

/// The f32 kernels (AVX2 and FMA where the CPU has them) against the reference loops in f64,
/// on batches cut into chunks that do not divide them, into chunks of one image, and of one
/// image in all, and in the tiles of F(2x2, 3x3); on one and two threads.
#[test]
fn f32_convolutions_match_the_reference_loops_on_chunked_batches() {
    let cases = with_and_without_relu(vec![
        case(7, (6, 5), (3, 8), (3, 3), 1, true),
        case(5, (40, 36), (4, 8), (3, 3), 1, true),
        case(9, (7, 6), (5, 16), (3, 2), 2, false),
        case(1, (9, 9), (6, 8), (1, 1), 1, true),
        case(3, (8, 11), (64, 64), (3, 3), 1, true),
    ]);
    check_against_reference_loops(&cases, 2000, [1e-4; 4], |c, [x, k, b, w]| {
        conv_f32(c, x, k, b, w)
    });
}

#[test]
fn conv_of_a_permuted_tensor_reads_it_in_logical_order() {
    let dev = Cpu::default();
    let c = case(2, (4, 5), (3, 2), (3, 3), 1, true);
    let x = random_values(c.input_len(), 7);
    let k = random_values(c.kernel_len(), 8);
    let b = random_values(c.cout, 9);
    let w = random_values(c.output_len(), 10);
    // The same input stored channels-first, viewed as NHWC by a permutation.
    let nhwc = map(&dev, &x, (2, 4, 5, 3));
    let nchw: Tensor<(usize, usize, usize, usize), f64, Cpu> =
        nhwc.clone().permute::<_, Axes4<0, 3, 1, 2>>().contiguous();
    let kernel = dev.tensor_from_vec(k.clone(), (3, 3, 3, 2));
    let bias = dev.tensor_from_vec(b.clone(), (2,));
    let view = nchw.leaky_trace().permute::<_, Axes4<0, 2, 3, 1>>();
    let out = conv2d(view, &kernel, &bias, ConvSpec::SAME, Activation::Linear);
    assert_close(
        "forward",
        &out.as_vec(),
        &c.naive_forward(&x, &k, &b),
        1e-12,
    );
    let weights = dev.tensor_from_vec(w.clone(), *out.shape());
    let grads = (out * weights).sum().backward();
    let grad_nchw = grads.get(&nchw);
    let grad_nhwc = grad_nchw.permute::<_, Axes4<0, 2, 3, 1>>().as_vec();
    assert_close(
        "input grad",
        &grad_nhwc,
        &c.naive_backward(&x, &k, &b, &w)[0],
        1e-12,
    );
}

/// The reference 2x2 max pooling: `[B, H, W, C] -> [B, H/2, W/2, C]`.
fn naive_max_pool(x: &[f64], (b, h, w, c): MapShape) -> Vec<f64> {
    let mut out = Vec::new();
    for i in 0..b {
        for y in 0..h / 2 {
            for xx in 0..w / 2 {
                for ch in 0..c {
                    let at =
                        |dy: usize, dx: usize| x[((i * h + 2 * y + dy) * w + 2 * xx + dx) * c + ch];
                    out.push(at(0, 0).max(at(0, 1)).max(at(1, 0)).max(at(1, 1)));
                }
            }
        }
    }
    out
}

/// The reference global pooling: `reduce` over each image's cells, per channel.
fn naive_global(x: &[f64], (b, h, w, c): MapShape, reduce: fn(&[f64]) -> f64) -> Vec<f64> {
    let mut out = Vec::new();
    for i in 0..b {
        for ch in 0..c {
            let values: Vec<f64> = (0..h * w).map(|p| x[(i * h * w + p) * c + ch]).collect();
            out.push(reduce(&values));
        }
    }
    out
}

/// Checks a pooling op against its reference loop and its gradient against finite
/// differences of `sum(pool(x) * weights)`.
fn check_pool<S: Shape>(
    name: &str,
    op: impl Fn(
        Tensor<MapShape, f64, Cpu, OwnedTape<f64, Cpu>>,
    ) -> Tensor<S, f64, Cpu, OwnedTape<f64, Cpu>>,
    op_plain: impl Fn(Map) -> Tensor<S, f64, Cpu>,
    reference: impl Fn(&[f64], MapShape) -> Vec<f64>,
) {
    let dev = Cpu::default();
    // Channels of every width the kernels copy at a time (1, 2, 4, 8) and several arrays of
    // a width per cell (12, 16).
    let shapes = [
        (1, 4, 4, 2),
        (2, 5, 6, 3),
        (1, 7, 5, 1),
        (3, 3, 2, 2),
        (1, 4, 6, 8),
        (2, 5, 4, 12),
        (1, 2, 3, 16),
        (1, 3, 3, 4),
    ];
    for (i, shape) in shapes.into_iter().enumerate() {
        let what = format!("{name} {shape:?}");
        let n = shape.0 * shape.1 * shape.2 * shape.3;
        let x = random_values(n, 500 + i as u64);
        let out = op_plain(map(&dev, &x, shape)).as_vec();
        assert_close(&what, &out, &reference(&x, shape), 1e-14);
        let w = random_values(out.len(), 600 + i as u64);
        let loss = |x: &[f64]| -> f64 {
            op_plain(map(&dev, x, shape))
                .as_vec()
                .iter()
                .zip(&w)
                .map(|(o, w)| o * w)
                .sum()
        };
        let input = map(&dev, &x, shape);
        let pooled = op(input.leaky_trace());
        let weights = dev.tensor_from_vec(w.clone(), *pooled.shape());
        let grads = (pooled * weights).sum().backward();
        assert_close(
            &format!("{what} grad"),
            &grads.get(&input).as_vec(),
            &numeric_grad(&x, loss),
            1e-8,
        );
    }
}

#[test]
fn max_pool_matches_the_reference_and_finite_differences() {
    check_pool("max_pool_2x2", max_pool_2x2, max_pool_2x2, naive_max_pool);
}

#[test]
fn global_max_pool_matches_the_reference_and_finite_differences() {
    let max = |v: &[f64]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    check_pool(
        "global_max_pool",
        global_max_pool,
        global_max_pool,
        |x, s| naive_global(x, s, max),
    );
}

#[test]
fn global_mean_pool_matches_the_reference_and_finite_differences() {
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    check_pool(
        "global_mean_pool",
        global_mean_pool,
        global_mean_pool,
        |x, s| naive_global(x, s, mean),
    );
}

/// Over 8 channels (the vectorised path): every channel's tie goes to its first maximum,
/// and a channel whose maximum is in the last cell gets it there.
#[test]
fn global_max_pool_routes_the_gradient_of_a_tie_to_the_first_maximum() {
    let dev = Cpu::default();
    let cell = |cell: usize, ch: usize| match ch {
        7 => [0.0, 1.0, 2.0, 5.0][cell],
        _ => [1.0, 3.0, 3.0, 2.0][cell],
    };
    let values: Vec<f64> = (0..4)
        .flat_map(|c| (0..8).map(move |ch| cell(c, ch)))
        .collect();
    let x = map(&dev, &values, (1, 2, 2, 8));
    let grads = global_max_pool(x.leaky_trace()).sum().backward();
    let want: Vec<f64> = (0..4)
        .flat_map(|c| (0..8).map(move |ch| f64::from(c == if ch == 7 { 3 } else { 1 })))
        .collect();
    assert_eq!(grads.get(&x).as_vec(), want);
}

#[test]
fn max_pool_routes_the_gradient_of_a_tie_to_the_first_maximum() {
    let dev = Cpu::default();
    let x = map(&dev, &[1.0, 3.0, 3.0, 2.0], (1, 2, 2, 1));
    let grads = max_pool_2x2(x.leaky_trace()).sum().backward();
    assert_eq!(grads.get(&x).as_vec(), vec![0.0, 1.0, 0.0, 0.0]);
}
