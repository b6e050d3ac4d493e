//! # symrl-nn: the CPU deep-learning engine of symrl
//!
//! Neural-network building blocks on dfdx 0.13: layers, networks for maps and vectors.
//! `symrl` re-exports every item of this crate as `symrl::nn` (`symrl::nn::MapNet` is
//! [`MapNet`]); this crate knows nothing of groups, environments or RL.
//!
//! dfdx 0.13 keeps its convolutions and pooling behind its `nightly` feature, which no longer
//! builds; this crate provides them as custom ops that record their own backward pass on the
//! dfdx tape, with CPU kernels (products that read the patches of a convolution in place),
//! and the layers and networks built from them. The kernels (AVX-512, AVX2 and portable
//! micro-kernels, chosen at run time) are reached through functions of this crate for `f32`
//! and `f64`, so they are compiled and optimised once, here, not again in every crate whose
//! generic code runs a network. All of symrl's `unsafe` code is here, each block with the
//! reason it is sound.
//!
//! - Maps are **NHWC** tensors, `[batch, rows, cols, channels]` ([`MapShape`], all sizes
//!   chosen at run time), laid out like symrl's `Grid`: observations need no transpose.
//! - Ops: [`conv2d`], [`max_pool_2x2`], [`global_max_pool`], [`global_mean_pool`].
//! - Layers (dfdx modules): [`Conv2d`], [`Dense`], [`MaxPool2x2`], [`GlobalPool`], and
//!   [`Layers`] for a list of them whose length is chosen at run time. Their parameters are
//!   visited by dfdx's `TensorCollection`, so that dfdx's optimizers, `alloc_grads` /
//!   `zero_grads`, `num_trainable_params`, `save_safetensors` / `load_safetensors` and
//!   `to_dtype` work on whole models.
//! - Networks: [`MapNet`], the reference actor / critic for map observations, sized by
//!   [`MapNetConfig`] ([`MapNetConfig::paper`] or the CPU-sized default), reading a
//!   [`MapBatch`] (maps plus a feature vector); [`Mlp`] for feature vectors; policies with
//!   [`masked_log_softmax`]. `symrl::model` connects them to observations, and
//!   `symrl::nn::mask_tensor` makes the masks of its action types.
//! - Checkpoints: dfdx's `save_safetensors`, and [`load_checked`], which refuses the weights
//!   of another architecture.
//!
//! The CPU kernels run on the threads of the current rayon pool, like dfdx's own `matmul`:
//! set `RAYON_NUM_THREADS` for the whole program, or run code under [`with_threads`].
//!
//! A training step of an actor, inference, and a checkpoint:
//!
//! ```
//! use dfdx::optim::{Adam, AdamConfig};
//! use dfdx::prelude::*;
//! use symrl_nn::{load_checked, masked_log_softmax, MapBatch, MapNet, MapNetConfig, MapNetIo};
//!
//! let dev = Cpu::seed_from_u64(0);
//! // Four 8x8 maps of 3 channels, and two features per map.
//! let batch = MapBatch::new(
//!     dev.sample_uniform_like(&(4, 8, 8, 3)),
//!     dev.tensor_from_vec(vec![0.5, 1.0].repeat(4), (4, 2)),
//! );
//! let mut actor = MapNet::<f32>::new(&dev, &MapNetConfig::default(), MapNetIo::of(&batch, 5));
//! let mut adam = Adam::new(&actor, AdamConfig { lr: 3e-4, ..Default::default() });
//! let mut grads = actor.alloc_grads();
//!
//! // Training: the log-probabilities of the taken actions under the action masks.
//! let mask = dev.tensor_from_vec(vec![true, true, false, true, true].repeat(4), (4, 5));
//! let taken = dev.tensor_from_vec(vec![0, 1, 3, 4], (4,));
//! let logits = actor.forward((batch.maps().traced(grads), batch.scalars().clone()));
//! let loss = -masked_log_softmax(logits, &mask).select(taken).mean();
//! grads = loss.backward();
//! adam.update(&mut actor, &grads)?;
//! actor.zero_grads(&mut grads);
//!
//! // Inference: without a tape.
//! let logits = actor.forward(batch.into_parts());
//! assert_eq!(*logits.shape(), (4, 5));
//!
//! // Checkpoints: dfdx saves, `load_checked` loads after comparing the architectures.
//! let path = std::env::temp_dir().join(format!("symrl-nn-doc-{}.safetensors", std::process::id()));
//! actor.save_safetensors(&path)?;
//! let mut restored = MapNet::<f32>::new(&dev, actor.config(), actor.io());
//! load_checked(&mut restored, &path)?;
//! # std::fs::remove_file(&path)?;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod buffer;
mod chain;
mod checkpoint;
mod collection;
mod conv;
mod cpu;
mod gaussian;
mod inputs;
mod layers;
mod map_net;
mod map_net_check;
mod matmul;
mod mlp;
mod ops;
mod param;
mod peak;
mod policy;
mod pool;
mod simd;
mod tape;
#[cfg(test)]
mod test_values;

pub use checkpoint::{load_checked, param_infos, ParamInfo, WeightsError};
pub use collection::Layers;
pub use conv::{Activation, ConvGeometry, ConvSpec, Padding};
pub use gaussian::GaussianHead;
pub use inputs::{MapBatch, MapMembers, ShapeError};
pub use layers::{Conv2d, Dense, MaxPool2x2};
pub use map_net::{MapNet, MapNetConfig, MapNetIo};
pub use map_net_check::NetConfigError;
pub use mlp::{Mlp, MlpConfig, MlpIo, Nonlinearity};
pub use ops::{conv2d, global_max_pool, global_mean_pool, max_pool_2x2};
pub use param::{ParamDim, Shape1, Shape2, Shape4};
pub use peak::fma_peak_gflops;
pub use policy::{masked_log_softmax, MASKED_LOGIT};
pub use pool::GlobalPool;

use dfdx::prelude::*;
use rand::distributions::uniform::SampleUniform;

/// The shape of a batch of NHWC maps: `(batch, rows, cols, channels)`.
pub type MapShape = (usize, usize, usize, usize);

/// The threads the kernels of this crate (and dfdx's `matmul`) use when called here: those
/// of the current rayon pool.
pub fn threads() -> usize {
    rayon::current_num_threads()
}

/// The name of the instructions the f32 products of this crate's kernels use:
/// `"avx512"`, `"avx2"` or `"portable"`. The widest this CPU has, unless the environment
/// variable `SYMRL_KERNEL` names one (read once; `auto` is the default).
///
/// # Panics
/// When `SYMRL_KERNEL` names no path, or one this CPU cannot run.
pub fn kernel_path() -> &'static str {
    simd::KernelPath::selected().name()
}

/// The CPU as the kernels see it, in one line for a report: vendor, family and model (as
/// CPUID gives them), the L1 data and L2 caches of a core (which size their blocks), and
/// whether it has AVX-512 and runs it at full width (which decides where Winograd's tiles
/// pay).
pub fn cpu_description() -> String {
    cpu::Cpu::get().describe()
}

/// Runs `f` with the kernels of this crate and dfdx's `matmul` on `threads` threads (a new
/// rayon pool; 0 means one per core).
///
/// # Panics
/// When the operating system refuses to start the threads.
pub fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("starting a thread pool")
        .install(f)
}

/// The floating-point types the ops of this crate run on: `f32` (training) and `f64` (exact
/// gradient checks).
pub trait Float:
    Dtype
    + num_traits::Float
    + SampleUniform
    + dfdx::tensor::safetensors::SafeDtype
    + sealed::Sealed
    + chain::Passes
{
}

impl Float for f32 {}
impl Float for f64 {}

/// `v` as a value of `E` (exact: every `Float` holds every `f32`).
pub(crate) fn from_f32<E: Float>(v: f32) -> E {
    E::from_f32(v).expect("an f32 converts to every Float")
}

mod sealed {
    use super::buffer::Pool;

    /// What the kernels need of their element type, out of reach of other crates.
    pub trait Sealed: Sized + 'static {
        /// The pool of free buffers of this type.
        fn pool() -> &'static Pool<Self>;

        /// `values` as f32 values, when this type is f32 (for kernels of that type alone).
        fn as_f32(values: &[Self]) -> Option<&[f32]>;

        /// `values` as f32 values, when this type is f32.
        fn as_f32_mut(values: &mut [Self]) -> Option<&mut [f32]>;
    }

    impl Sealed for f32 {
        fn pool() -> &'static Pool<f32> {
            static POOL: Pool<f32> = Pool::new();
            &POOL
        }

        fn as_f32(values: &[f32]) -> Option<&[f32]> {
            Some(values)
        }

        fn as_f32_mut(values: &mut [f32]) -> Option<&mut [f32]> {
            Some(values)
        }
    }

    impl Sealed for f64 {
        fn pool() -> &'static Pool<f64> {
            static POOL: Pool<f64> = Pool::new();
            &POOL
        }

        fn as_f32(_: &[f64]) -> Option<&[f32]> {
            None
        }

        fn as_f32_mut(_: &mut [f64]) -> Option<&mut [f32]> {
            None
        }
    }
}
