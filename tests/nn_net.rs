//! `MapNet` and its companions: sizes, gradients through the whole network, dfdx's
//! optimizers and conversions, checkpoints, inputs from observations, masked policies.

mod nn_support;

use dfdx::nn::tensor_collection::{
    RecursiveWalker, TensorCollection, TensorOptions, TensorVisitor, ViewTensorRef,
};
use dfdx::optim::{Adam, AdamConfig, Sgd, SgdConfig};
use dfdx::prelude::*;
use nn_support::{assert_close, numeric_grad, random_values};
use proptest::prelude::*;
use rand::SeedableRng;
use symrl::model::InputError;
use symrl::nn::{
    load_checked, mask_tensor, masked_log_softmax, param_infos, GlobalPool, MapBatch, MapNet,
    MapNetConfig, MapNetIo, MapShape, WeightsError, MASKED_LOGIT,
};
use symrl::prelude::*;

#[derive(Clone, Debug, Observation)]
struct Obs {
    #[input(map)]
    map: Grid<f32>,
    scalars: Vec<f32>,
}

fn observation(rows: usize, cols: usize, channels: usize, seed: u64) -> Obs {
    let values = random_values(rows * cols * channels + 2, seed);
    let data = values[..rows * cols * channels]
        .iter()
        .map(|&v| v as f32)
        .collect();
    Obs {
        map: Grid::from_vec(GridShape::new(rows, cols), channels, data).unwrap(),
        scalars: vec![
            values[values.len() - 2] as f32,
            values[values.len() - 1] as f32,
        ],
    }
}

fn batch<E: symrl::nn::Float>(
    dev: &Cpu,
    n: usize,
    (rows, cols, channels): (usize, usize, usize),
) -> MapBatch<E>
where
    f32: num_traits::AsPrimitive<E>,
{
    let obs: Vec<Obs> = (0..n)
        .map(|i| observation(rows, cols, channels, 40 + i as u64))
        .collect();
    Obs::batch(dev, &obs).unwrap().to_dtype()
}

const ACTOR: MapNetIo = MapNetIo {
    map_channels: 6,
    scalars: 2,
    outputs: 7,
};

/// The parameter count of the reference architecture, from its description.
fn reference_param_count(c: &MapNetConfig, io: MapNetIo) -> usize {
    let conv = |cin: usize, cout: usize, k: usize| k * k * cin * cout + cout;
    let dense = |i: usize, o: usize| i * o + o;
    let mut count = conv(io.map_channels, c.kernels, 1);
    let mut width = c.kernels;
    for _ in 0..c.blocks {
        count += conv(width, width, c.kernel_size) + conv(width, 2 * width, c.kernel_size);
        width *= 2;
    }
    let mut inputs = width + io.scalars;
    for _ in 0..c.hidden_layers {
        count += dense(inputs, c.hidden_size);
        inputs = c.hidden_size;
    }
    count + dense(inputs, io.outputs)
}

#[test]
fn paper_networks_have_the_reference_sizes() {
    let dev = Cpu::seed_from_u64(0);
    let config = MapNetConfig::paper();
    let critic_io = MapNetIo {
        outputs: 1,
        ..ACTOR
    };
    let actor = MapNet::<f32>::new(&dev, &config, ACTOR);
    let critic = MapNet::<f32>::new(&dev, &config, critic_io);
    assert_eq!(actor.num_trainable_params(), 5_636_391);
    assert_eq!(critic.num_trainable_params(), 5_634_849);
    assert_eq!(
        actor.num_trainable_params(),
        reference_param_count(&config, ACTOR)
    );
    assert_eq!(config.min_map_side(), 32);

    let inputs = batch::<f32>(&dev, 2, (32, 33, 6));
    let logits = actor.forward((inputs.maps(), inputs.scalars().clone()));
    assert_eq!(*logits.shape(), (2, 7));
    let values = critic.forward(inputs.into_parts());
    assert_eq!(*values.shape(), (2, 1));
}

#[test]
fn configs_round_trip_through_json() {
    let paper = MapNetConfig::paper();
    let json = serde_json::to_string(&paper).unwrap();
    assert_eq!(
        json,
        r#"{"kernels":24,"blocks":5,"kernel_size":3,"block_pooling":true,"global_pool":"max","hidden_size":256,"hidden_layers":3}"#
    );
    assert_eq!(serde_json::from_str::<MapNetConfig>(&json).unwrap(), paper);
    let mean: MapNetConfig = serde_json::from_str(&json.replace("max", "mean")).unwrap();
    assert_eq!(mean.global_pool, GlobalPool::Mean);
    assert_ne!(MapNetConfig::default(), paper);
}

#[test]
fn parameter_names_and_shapes_follow_the_layers() {
    let dev = Cpu::seed_from_u64(0);
    let net = MapNet::<f32>::new(&dev, &MapNetConfig::default(), ACTOR);
    let infos = param_infos(&net);
    let shape = |name: &str| infos[name].shape.clone();
    assert_eq!(shape("embed.kernel"), vec![1, 1, 6, 8]);
    assert_eq!(shape("blocks.0.conv1.kernel"), vec![3, 3, 8, 8]);
    assert_eq!(shape("blocks.1.conv2.kernel"), vec![3, 3, 16, 32]);
    assert_eq!(shape("blocks.1.conv2.bias"), vec![32]);
    assert_eq!(shape("hidden.0.weight"), vec![34, 64]);
    assert_eq!(shape("hidden.1.weight"), vec![64, 64]);
    assert_eq!(shape("head.weight"), vec![64, 7]);
    assert_eq!(infos.len(), 2 * (1 + 2 * 2 + 2 + 1));
    let total: usize = infos
        .values()
        .map(|i| i.shape.iter().product::<usize>())
        .sum();
    assert_eq!(total, net.num_trainable_params());
    assert_eq!(
        total,
        reference_param_count(&MapNetConfig::default(), ACTOR)
    );
}

#[test]
fn the_tape_does_not_change_the_output() {
    let dev = Cpu::seed_from_u64(3);
    let net = MapNet::<f32>::new(&dev, &MapNetConfig::default(), ACTOR);
    let inputs = batch::<f32>(&dev, 3, (9, 12, 6));
    let plain = net.forward((inputs.maps(), inputs.scalars().clone()));
    let traced = net.forward((inputs.maps().leaky_trace(), inputs.scalars().clone()));
    assert_eq!(plain.as_vec(), traced.as_vec());
    assert!(plain.as_vec().iter().any(|&v| v != 0.0));
}

#[test]
fn inputs_that_do_not_fit_are_errors_of_run() {
    let dev = Cpu::default();
    let net = MapNet::<f32>::new(&dev, &MapNetConfig::default(), ACTOR);
    let small = batch::<f32>(&dev, 1, (3, 12, 6));
    let err = net.run(small, NoneTape).unwrap_err();
    assert_eq!(
        err.to_string(),
        "3x12 maps are too small for the network's 2 pooled blocks (at least 4x4)"
    );
    let other_channels = batch::<f32>(&dev, 2, (8, 8, 5));
    assert_eq!(
        net.run(other_channels, NoneTape).unwrap_err().to_string(),
        "the network reads maps of 6 channels, the input's have 5"
    );
}

#[test]
#[should_panic(
    expected = "3x12 maps are too small for the network's 2 pooled blocks (at least 4x4)"
)]
fn the_dfdx_module_call_panics_with_the_same_message() {
    let dev = Cpu::default();
    let net = MapNet::<f32>::new(&dev, &MapNetConfig::default(), ACTOR);
    let inputs = batch::<f32>(&dev, 1, (3, 12, 6));
    net.forward(inputs.into_parts());
}

/// The inputs and outputs of the tiny f64 networks of the gradient checks.
const TINY_IO: MapNetIo = MapNetIo {
    map_channels: 3,
    scalars: 2,
    outputs: 4,
};

fn tiny_config(global_pool: GlobalPool) -> MapNetConfig {
    MapNetConfig {
        kernels: 3,
        blocks: 1,
        kernel_size: 3,
        block_pooling: true,
        global_pool,
        hidden_size: 16,
        hidden_layers: 1,
    }
}

#[test]
fn the_input_gradient_of_the_whole_network_matches_finite_differences() {
    let dev = Cpu::seed_from_u64(5);
    let unpooled = MapNetConfig {
        block_pooling: false,
        ..tiny_config(GlobalPool::Max)
    };
    let configs = [
        tiny_config(GlobalPool::Max),
        tiny_config(GlobalPool::Mean),
        unpooled,
    ];
    // Odd rows leave a row out of the 2x2 pooling; even sides give it every cell (its
    // backward pass then writes the gradient rather than adding to zeros).
    for (config, (rows, cols)) in configs.iter().flat_map(|c| [(c, (5, 4)), (c, (4, 6))]) {
        let net = MapNet::<f64>::new(&dev, config, TINY_IO);
        let inputs = batch::<f64>(&dev, 2, (rows, cols, 3));
        let shape: MapShape = *inputs.maps().shape();
        let weights = random_values(8, 9);
        let loss = |maps: &[f64]| -> f64 {
            let maps = dev.tensor_from_vec(maps.to_vec(), shape);
            let out = net.forward((maps, inputs.scalars().clone())).as_vec();
            out.iter().zip(&weights).map(|(o, w)| o * w).sum()
        };
        let out = net.forward((inputs.maps().leaky_trace(), inputs.scalars().clone()));
        let w = dev.tensor_from_vec(weights.clone(), (2, 4));
        let grads = (out * w).sum().backward();
        let analytic = grads.get(&inputs.maps()).as_vec();
        assert!(analytic.iter().any(|&g| g != 0.0));
        assert_close(
            &format!("{config:?} on {rows}x{cols} maps"),
            &analytic,
            &numeric_grad(&inputs.maps().as_vec(), loss),
            1e-6,
        );
    }
}

/// Collects the gradients of every parameter, in the network's order (panicking if one has
/// none).
struct ParamGrads<'a>(&'a Gradients<f64, Cpu>, Vec<Vec<f64>>);

impl TensorVisitor<f64, Cpu> for ParamGrads<'_> {
    type Viewer = ViewTensorRef;
    type Err = CpuError;
    type E2 = f64;
    type D2 = Cpu;

    fn visit<S: Shape>(
        &mut self,
        _: TensorOptions<S, f64, Cpu>,
        t: &Tensor<S, f64, Cpu>,
    ) -> Result<Option<Tensor<S, f64, Cpu>>, CpuError> {
        self.1.push(self.0.get(t).as_vec());
        Ok(None)
    }
}

/// The gradients in `grads` of every parameter of `net`, in the network's order.
fn param_grads(net: &MapNet<f64>, grads: &Gradients<f64, Cpu>) -> Vec<Vec<f64>> {
    let mut collected = ParamGrads(grads, Vec::new());
    MapNet::iter_tensors(&mut RecursiveWalker {
        m: net,
        f: &mut collected,
    })
    .unwrap();
    collected.1
}

/// `forward_data` (what `Network::run` calls) gives the outputs and the parameter
/// gradients of the dfdx module call with the maps on the tape, to rounding (the maps'
/// gradient is not computed, which changes no parameter's), and no gradient of the maps.
#[test]
fn the_maps_as_data_give_the_same_parameter_gradients_and_none_of_their_own() {
    let dev = Cpu::seed_from_u64(7);
    for config in [tiny_config(GlobalPool::Max), MapNetConfig::default()] {
        let net = MapNet::<f64>::new(&dev, &config, TINY_IO);
        let inputs = batch::<f64>(&dev, 3, (16, 16, 3));
        let weights = dev.tensor_from_vec(random_values(12, 13), (3, 4));
        let traced = net.forward((inputs.maps().leaky_trace(), inputs.scalars().clone()));
        let traced_out = traced.as_vec();
        let traced_grads = (traced * weights.clone()).sum().backward();
        assert!(traced_grads
            .get(&inputs.maps())
            .as_vec()
            .iter()
            .any(|&g| g != 0.0));
        let anchor: Tensor<Rank0, f64, Cpu> = dev.zeros();
        let (_, tape) = anchor.traced(net.alloc_grads()).split_tape();
        let data = net.forward_data(inputs.maps(), inputs.scalars().clone(), tape);
        assert_eq!(data.as_vec(), traced_out);
        let data_grads = (data * weights.clone()).sum().backward();
        let (want, got) = (
            param_grads(&net, &traced_grads),
            param_grads(&net, &data_grads),
        );
        assert_eq!(want.len(), got.len());
        for (want, got) in want.iter().zip(&got) {
            assert!(got.iter().any(|&g| g != 0.0));
            assert_close(&format!("{config:?}"), got, want, 1e-12);
        }
        let maps_grad = std::panic::catch_unwind(|| data_grads.get(&inputs.maps()));
        assert!(maps_grad.is_err(), "the maps have no gradient");
    }
}

/// An observation whose map turns as a grid, with features that turn (a wind) and do not.
#[derive(Clone, Debug, PartialEq, GroupAction, Observation)]
struct Turning {
    #[rotate(grid)]
    #[input(map)]
    map: Grid<f32>,
    #[rotate(vector)]
    wind: Vec2,
    level: f32,
}

fn turning(rows: usize, cols: usize, seed: u64) -> Turning {
    let Obs { map, scalars } = observation(rows, cols, 3, seed);
    Turning {
        map,
        wind: Vec2::new((seed % 3) as i32 - 1, 1),
        level: scalars[0],
    }
}

proptest! {
    #![proptest_config(symrl::testing::config("nn_net", 96))]

    /// For random observations, maps of any shape (the last one wider, sometimes), any
    /// subset of D4 as the members and random networks: the members' batch holds each map
    /// once exactly when it can (several members, all keeping the maps' shape), reads as the
    /// batch of the transformed observations (the same maps and features, or the same error),
    /// and a network gives it the outputs of that
    /// batch and its parameter gradients (f64, to 1e-12 relative: the embedding's gradient sums
    /// the members in another order).
    #[test]
    fn a_batch_holding_each_map_once_reads_as_every_members_maps(
        seed in any::<u64>(),
        rows in 2usize..7,
        cols in 2usize..7,
        n in 1usize..4,
        k in 1usize..9,
        mean_pool in any::<bool>(),
        wider_last in any::<bool>(),
    ) {
        let dev = Cpu::seed_from_u64(seed);
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        let elements = symrl::ensemble::Ensemble::<D4>::random_subset(k, &mut rng).elements().to_vec();
        // The last map one column wider, when asked: an error either way.
        let shape = |i| if wider_last && i == n - 1 { (rows, cols + 1) } else { (rows, cols) };
        let obs: Vec<Turning> =
            (0..n).map(|i| turning(shape(i).0, shape(i).1, seed ^ i as u64)).collect();
        let members: Vec<Turning> =
            obs.iter().flat_map(|o| elements.iter().map(|&g| o.act(g))).collect();
        let (got, want) = match (
            Turning::batch_members(&dev, &obs, &elements),
            Turning::batch(&dev, &members),
        ) {
            (Ok(got), Ok(want)) => (got, want),
            (got, want) => {
                prop_assert_eq!(got.err(), want.err());
                return Ok(());
            }
        };
        let (rows, cols) = shape(0);
        let shares = elements.len() > 1
            && (rows == cols || elements.iter().all(|g| !g.swaps_axes()));
        prop_assert_eq!(got.members().is_some(), shares);
        prop_assert_eq!(got.len(), want.len());
        prop_assert_eq!(got.maps().as_vec(), want.maps().as_vec());
        prop_assert_eq!(got.scalars().as_vec(), want.scalars().as_vec());
        let pool = if mean_pool { GlobalPool::Mean } else { GlobalPool::Max };
        let io = MapNetIo { map_channels: 3, scalars: 3, outputs: 4 };
        let net = MapNet::<f64>::new(&dev, &tiny_config(pool), io);
        let weights = dev.tensor_from_vec(random_values(want.len() * 4, seed), (want.len(), 4));
        let run = |batch: MapBatch| {
            let anchor: Tensor<Rank0, f64, Cpu> = dev.zeros();
            let (_, tape) = anchor.traced(net.alloc_grads()).split_tape();
            let out = net.forward_batch(batch.to_dtype::<f64>(), tape);
            let values = out.as_vec();
            let grads = (out * weights.clone()).sum().backward();
            (values, param_grads(&net, &grads))
        };
        let ((got_out, got_grads), (want_out, want_grads)) = (run(got), run(want));
        assert_close("outputs", &got_out, &want_out, 1e-12);
        for (i, (got, want)) in got_grads.iter().zip(&want_grads).enumerate() {
            assert_close(&format!("gradient of parameter {i}"), got, want, 1e-12);
        }
    }
}

/// A gradient step of size `lr` lowers the loss by `lr * |g|^2` to first order: checks the
/// gradients of all parameters at once, and that dfdx's optimizers reach every one.
#[test]
fn parameter_gradients_predict_the_effect_of_a_gradient_step() {
    let dev = Cpu::seed_from_u64(6);
    let mut net = MapNet::<f64>::new(&dev, &tiny_config(GlobalPool::Max), TINY_IO);
    let inputs = batch::<f64>(&dev, 3, (6, 7, 3));
    let target = dev.tensor_from_vec(random_values(12, 11), (3, 4));
    let loss_of = |net: &MapNet<f64>, grads: Gradients<f64, Cpu>| {
        let out = net.forward((inputs.maps().traced(grads), inputs.scalars().clone()));
        (out - target.clone()).square().sum()
    };
    let grads = net.alloc_grads();
    let loss = loss_of(&net, grads);
    let before = loss.array();
    let grads = loss.backward();
    let squares: f64 = param_grads(&net, &grads)
        .iter()
        .flatten()
        .map(|g| g * g)
        .sum();
    let lr = 1e-7;
    let mut sgd = Sgd::new(
        &net,
        SgdConfig {
            lr,
            momentum: None,
            weight_decay: None,
        },
    );
    sgd.update(&mut net, &grads).unwrap();
    let after = loss_of(&net, net.alloc_grads()).array();
    let predicted = lr * squares;
    assert!(squares > 0.0);
    assert!(
        ((before - after) - predicted).abs() < 1e-3 * predicted,
        "loss fell by {}, the gradients predict {predicted}",
        before - after
    );
}

#[test]
fn adam_trains_the_network_on_a_fixed_batch() {
    let dev = Cpu::seed_from_u64(7);
    let mut net = MapNet::<f32>::new(&dev, &MapNetConfig::default(), ACTOR);
    let inputs = batch::<f32>(&dev, 8, (8, 8, 6));
    let target = dev.tensor_from_vec(
        random_values(8 * 7, 12).iter().map(|&v| v as f32).collect(),
        (8, 7),
    );
    let mut adam = Adam::new(
        &net,
        AdamConfig {
            lr: 1e-2,
            ..Default::default()
        },
    );
    let mut grads = net.alloc_grads();
    let mut losses = Vec::new();
    for _ in 0..30 {
        let out = net.forward((inputs.maps().traced(grads), inputs.scalars().clone()));
        let loss = (out - target.clone()).square().mean();
        losses.push(loss.array());
        grads = loss.backward();
        adam.update(&mut net, &grads).unwrap();
        net.zero_grads(&mut grads);
    }
    assert!(
        losses[29] < 0.2 * losses[0],
        "the loss went from {} to {}",
        losses[0],
        losses[29]
    );
}

#[test]
fn converting_the_dtype_keeps_the_network() {
    let dev = Cpu::seed_from_u64(8);
    let config = MapNetConfig {
        global_pool: GlobalPool::Mean,
        ..MapNetConfig::default()
    };
    let net = MapNet::<f32>::new(&dev, &config, ACTOR);
    let wide: MapNet<f64> = net.to_dtype::<f64>();
    assert_eq!((wide.config(), wide.io()), (&config, ACTOR));
    let narrow = batch::<f32>(&dev, 2, (8, 9, 6));
    let inputs = batch::<f64>(&dev, 2, (8, 9, 6));
    let got = wide.forward(inputs.into_parts()).as_vec();
    let want: Vec<f64> = net
        .forward(narrow.into_parts())
        .as_vec()
        .iter()
        .map(|&v| v as f64)
        .collect();
    assert_close("f64 vs f32", &got, &want, 1e-5);
}

fn temp_path(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!(
        "symrl-nn-{}-{name}.safetensors",
        std::process::id()
    ))
}

#[test]
fn checkpoints_round_trip_and_refuse_other_architectures() {
    let dev = Cpu::seed_from_u64(9);
    let config = MapNetConfig::default();
    let saved = MapNet::<f32>::new(&dev, &config, ACTOR);
    let path = temp_path("round-trip");
    saved.save_safetensors(&path).unwrap();

    let inputs = batch::<f32>(&dev, 2, (8, 8, 6));
    let run = |net: &MapNet<f32>| {
        net.forward((inputs.maps(), inputs.scalars().clone()))
            .as_vec()
    };
    let mut loaded = MapNet::<f32>::new(&dev, &config, ACTOR);
    assert_ne!(run(&loaded), run(&saved));
    load_checked(&mut loaded, &path).unwrap();
    assert_eq!(run(&loaded), run(&saved));
    // dfdx's own loader reads the same file.
    let mut plain = MapNet::<f32>::new(&dev, &config, ACTOR);
    plain.load_safetensors(&path).unwrap();
    assert_eq!(run(&plain), run(&saved));

    let shallower = MapNetConfig {
        blocks: 1,
        ..config.clone()
    };
    let mut other = MapNet::<f32>::new(&dev, &shallower, ACTOR);
    let before = run(&other);
    let err = load_checked(&mut other, &path).unwrap_err();
    assert_eq!(run(&other), before, "nothing may be loaded");
    match &err {
        WeightsError::Architecture {
            missing,
            unexpected,
            mismatched,
        } => {
            assert!(missing.is_empty());
            let names: Vec<&str> = unexpected.iter().map(|(n, _)| n.as_str()).collect();
            assert_eq!(
                names,
                [
                    "blocks.1.conv1.bias",
                    "blocks.1.conv1.kernel",
                    "blocks.1.conv2.bias",
                    "blocks.1.conv2.kernel"
                ]
            );
            let (name, model, file) = &mismatched[0];
            assert_eq!(
                (name.as_str(), &model.shape, &file.shape),
                ("hidden.0.weight", &vec![18, 64], &vec![34, 64])
            );
        }
        other => panic!("expected an architecture error, got {other}"),
    }
    let message = err.to_string();
    assert!(
        message.contains("not in the model: blocks.1.conv1.kernel (F32 [3, 3, 16, 16])"),
        "{message}"
    );
    assert!(
        message.contains("hidden.0.weight: the model has F32 [18, 64], the file F32 [34, 64]"),
        "{message}"
    );

    let mut wide = MapNet::<f64>::new(&dev, &config, ACTOR);
    match load_checked(&mut wide, &path) {
        Err(WeightsError::Architecture { mismatched, .. }) => {
            assert_eq!(mismatched.len(), 16, "every tensor differs in dtype");
        }
        other => panic!("expected a dtype mismatch, got {other:?}"),
    }
    std::fs::remove_file(&path).unwrap();
    assert!(matches!(
        load_checked(&mut other, &path),
        Err(WeightsError::Io(_))
    ));
}

#[test]
fn batches_keep_the_grid_layout_and_refuse_mixed_shapes() {
    let dev = Cpu::default();
    let a = observation(3, 4, 2, 1);
    let b = observation(3, 4, 2, 2);
    let batch = Obs::batch(&dev, &[a.clone(), b.clone()]).unwrap();
    assert_eq!((batch.len(), *batch.maps().shape()), (2, (2, 3, 4, 2)));
    let want: Vec<f32> = [a.map.as_slice(), b.map.as_slice()].concat();
    assert_eq!(batch.maps().as_vec(), want);
    assert_eq!(
        batch.scalars().as_vec(),
        [a.scalars.clone(), b.scalars.clone()].concat()
    );

    let turned = observation(4, 3, 2, 3);
    assert_eq!(
        Obs::batch(&dev, &[a.clone(), turned]).unwrap_err(),
        InputError::MapShape {
            index: 1,
            expected: (3, 4, 2),
            found: (4, 3, 2)
        }
    );
    let mut fewer = b.clone();
    fewer.scalars.pop();
    let err = Obs::batch(&dev, &[a, fewer]).unwrap_err();
    assert_eq!(
        err.to_string(),
        "observation 1 has 1 features, the batch's have 2"
    );
    assert_eq!(Obs::batch(&dev, &[]).unwrap_err(), InputError::Empty);
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Move {
    Left,
    Right,
    Stay,
}

impl DiscreteAction for Move {
    fn count() -> usize {
        3
    }
    fn index(self) -> usize {
        self as usize
    }
    fn from_index(index: usize) -> Option<Self> {
        [Move::Left, Move::Right, Move::Stay].get(index).copied()
    }
    fn names() -> &'static [&'static str] {
        &["left", "right", "stay"]
    }
}

#[test]
fn masked_log_softmax_gives_masked_actions_no_probability_and_no_gradient() {
    let dev = Cpu::default();
    let masks = [
        ActionMask::<Move>::from_flags(&[true, false, true]),
        ActionMask::from_flags(&[false, false, false]),
        ActionMask::all_allowed(),
    ];
    let mask = mask_tensor(&dev, &masks);
    assert_eq!(*mask.shape(), (3, 3));
    let logits: Tensor<(usize, usize), f64, Cpu> =
        dev.tensor_from_vec(vec![1.0, 5.0, -1.0, 0.5, 2.0, 3.0, 0.0, 1.0, 2.0], (3, 3));
    let log_probs = masked_log_softmax(logits.leaky_trace(), &mask);
    let lp = log_probs.as_vec();
    // Row 0: a softmax over the allowed actions only.
    let z = (1.0f64.exp() + (-1.0f64).exp()).ln();
    assert_close("row 0", &[lp[0], lp[2]], &[1.0 - z, -1.0 - z], 1e-12);
    assert!(lp[1] < MASKED_LOGIT as f64 / 2.0 && lp[1].is_finite());
    // Row 1: every action masked, a uniform distribution.
    assert_close("row 1", &lp[3..6], &[-(3.0f64).ln(); 3], 1e-9);
    // Row 2: nothing masked, the plain log-softmax.
    let z = (1.0f64 + 1.0f64.exp() + 2.0f64.exp()).ln();
    assert_close("row 2", &lp[6..9], &[-z, 1.0 - z, 2.0 - z], 1e-12);

    // The log-probabilities of taken actions, and their gradients.
    let taken = dev.tensor_from_vec(vec![Move::Stay.index(), 0, Move::Right.index()], (3,));
    let grads = log_probs.select(taken).sum().backward();
    let g = grads.get(&logits).as_vec();
    assert_eq!(g[1], 0.0, "a masked logit gets no gradient");
    assert_eq!(&g[3..6], &[0.0; 3]);
    assert!(g[2] > 0.0 && g[0] < 0.0);
}
