//! 2-D convolution of NHWC maps: the shape arithmetic ([`ConvGeometry`]), the kernels and
//! the stage that records its backward pass on the dfdx tape (the op is
//! [`conv2d`](super::conv2d)).
//!
//! With the channels of a cell contiguous, the patch of an output pixel is a few runs of
//! contiguous input values (one per kernel row), and the convolution of a batch is the GEMM
//! `[B*Ho*Wo, Kh*Kw*Cin] x [Kh*Kw*Cin, Cout] -> [B*Ho*Wo, Cout]`, whose result is the NHWC
//! output itself. The kernel is stored as `[Kh, Kw, Cin, Cout]` (the Keras layout), which is
//! that `[Kh*Kw*Cin, Cout]` matrix. The patches are never copied out: the products read
//! them in place from the padded input (see [`kernels`]). A convolution runs as a stage of a
//! chain ([`ConvStage`]), which spreads the images of a batch over the threads and passes
//! the output to the next stage without a dfdx tensor in between. The members of an
//! ensemble batch whose maps are turned or flipped copies of one map run as one
//! convolution of that map by their turned kernels side by side ([`StackedConv`]).

mod geometry;
mod kernels;
mod stacked;
mod winograd;

pub use geometry::ConvGeometry;

use super::buffer::Buffer;
use super::matmul::Packed;
use super::simd::{add_in_parallel, KernelPath};
use super::tape::{grad_slot, grad_values, to_buffer, to_vec, GradSlot};
use super::Float;
use dfdx::prelude::*;
pub(crate) use kernels::ConvGrads;
use kernels::{ConvData, Tables};
use serde::{Deserialize, Serialize};
pub(crate) use stacked::{Motion, StackedConv};
use std::sync::{Arc, OnceLock, RwLock};
use winograd::Transformed;

/// How a convolution treats the border of its input.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Padding {
    /// Zero padding as Keras' `padding="same"`: the output has `ceil(input / stride)` rows
    /// and columns (the input's size for stride 1); when the padding of an axis is odd, the
    /// extra row or column goes to the bottom or right.
    #[default]
    Same,
    /// No padding, as Keras' `padding="valid"`: `(input - kernel) / stride + 1` rows and
    /// columns, rounded down.
    Valid,
}

/// The stride and padding of a convolution.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConvSpec {
    /// Step between two output pixels, in input pixels, along both axes (at least 1).
    pub stride: usize,
    /// Border handling.
    pub padding: Padding,
}

impl ConvSpec {
    /// Stride 1 with "same" padding: the output has the size of the input.
    pub const SAME: ConvSpec = ConvSpec {
        stride: 1,
        padding: Padding::Same,
    };
}

/// The function a convolution applies to its output (after the bias).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Activation {
    /// None: the identity.
    #[default]
    Linear,
    /// `max(0, x)`, with derivative 0 at 0 (as dfdx's `relu`).
    Relu,
}

impl Activation {
    /// The activation of `x`.
    pub(super) fn apply<E: Float>(self, x: E) -> E {
        match self {
            Activation::Linear => x,
            Activation::Relu => x.max(E::zero()),
        }
    }
}

/// The sizes of a tensor of rank 4.
fn dims4<S: Shape>(shape: &S, what: &str) -> [usize; 4] {
    let concrete = shape.concrete();
    <[usize; 4]>::try_from(concrete.as_ref()).unwrap_or_else(|_| {
        panic!("conv2d: the {what} must have 4 dimensions, its shape is {shape:?}")
    })
}

/// A convolution with its parameters, as a stage of a [`chain`](super::chain): the kernel
/// and bias values, and where their gradients go.
pub(crate) struct ConvStage<E: Float> {
    kernel_dims: [usize; 4],
    spec: ConvSpec,
    activation: Activation,
    kernel: Buffer<E>,
    /// The kernel of the input gradient, made by the first backward pass that needs it.
    flipped: OnceLock<Buffer<E>>,
    /// The kernel and the flipped kernel packed for the products that pack them, made by
    /// the first chunk's products and read by the others'.
    packed: [Packed; 2],
    /// The kernel and the flipped kernel transformed for [`winograd`], made by the first
    /// pass that needs them.
    transformed: [OnceLock<Transformed<E>>; 2],
    /// The offset tables of each size of chunk seen (by images), made as needed (read by
    /// every chunk of every pass, written once per size).
    tables: RwLock<Vec<(usize, Arc<Tables>)>>,
    bias: Vec<E>,
    /// Where the gradients of the kernel and of the bias go; `None` for a convolution made
    /// from another's parameters ([`StackedConv`]), whose gradients its maker folds
    /// into its own.
    grads: Option<[GradSlot<E>; 2]>,
}

impl<E: Float> ConvStage<E>
where
    Cpu: Device<E>,
{
    /// The convolution by `kernel` (sizes `[kernel_rows, kernel_cols, in_channels,
    /// out_channels]`) plus `bias` (`out_channels` values), then `activation`.
    ///
    /// # Panics
    /// When the kernel does not have 4 dimensions or the bias has another size.
    pub(crate) fn new<K: Shape, B: Shape>(
        kernel: &Tensor<K, E, Cpu>,
        bias: &Tensor<B, E, Cpu>,
        spec: ConvSpec,
        activation: Activation,
    ) -> Self {
        let kernel_dims = dims4(kernel.shape(), "kernel");
        assert_eq!(
            bias.shape().num_elements(),
            kernel_dims[3],
            "conv2d: {} kernels need as many biases, got {}",
            kernel_dims[3],
            bias.shape().num_elements()
        );
        ConvStage::of_values(
            to_buffer(kernel),
            kernel_dims,
            to_vec(bias),
            (spec, activation),
            Some([grad_slot(kernel), grad_slot(bias)]),
        )
    }
}

impl<E: Float> ConvStage<E> {
    /// The convolution by the values `kernel` (sizes `kernel_dims`) and `bias`, its
    /// parameters' gradients going to `grads`.
    fn of_values(
        kernel: Buffer<E>,
        kernel_dims: [usize; 4],
        bias: Vec<E>,
        (spec, activation): (ConvSpec, Activation),
        grads: Option<[GradSlot<E>; 2]>,
    ) -> Self {
        ConvStage {
            kernel_dims,
            spec,
            activation,
            kernel,
            flipped: OnceLock::new(),
            packed: Default::default(),
            transformed: Default::default(),
            tables: RwLock::new(Vec::new()),
            bias,
            grads,
        }
    }
}

impl<E: Float> ConvStage<E> {
    /// The geometry of this convolution of an input of sizes `input`.
    ///
    /// # Panics
    /// When the shapes do not fit together (see [`ConvGeometry::new`]).
    pub(crate) fn geometry(&self, input: [usize; 4]) -> ConvGeometry {
        ConvGeometry::new(input, self.kernel_dims, self.spec)
    }

    /// Whether it is pointwise and linear (a 1x1 kernel at stride 1 without activation), so
    /// that it commutes with any moving of the cells.
    pub(crate) fn is_pointwise(&self) -> bool {
        let [kh, kw, _, _] = self.kernel_dims;
        (kh, kw, self.spec.stride, self.activation) == (1, 1, 1, Activation::Linear)
    }

    /// The function it applies to its output.
    pub(crate) fn activation(&self) -> Activation {
        self.activation
    }

    /// Whether the backward pass reads the output (that of a relu).
    pub(crate) fn reads_output(&self) -> bool {
        self.activation == Activation::Relu
    }

    /// The number of parameter values (kernel then bias, the layout of the flat gradients
    /// of [`Self::grads`] and [`Self::add_param_grads`]).
    pub(crate) fn param_len(&self) -> usize {
        self.kernel.len() + self.bias.len()
    }

    /// Where a backward pass puts its gradients: that of the input in `input` (written when
    /// `fresh_input`, skipped without it), those of the parameters in `params` (flat, as
    /// [`Self::param_len`] counts them).
    pub(crate) fn grads<'a>(
        &self,
        (input, fresh_input): (Option<&'a mut [E]>, bool),
        params: &'a mut [E],
    ) -> ConvGrads<'a, E> {
        let (kernel, bias) = params.split_at_mut(self.kernel.len());
        ConvGrads {
            input,
            fresh_input,
            kernel,
            bias,
        }
    }

    /// The offset tables of geometry `g` (a batch of this stage's input).
    fn tables(&self, g: &ConvGeometry) -> Arc<Tables> {
        let find = |tables: &[(usize, Arc<Tables>)]| {
            let found = tables.iter().find(|(images, _)| *images == g.batch);
            found.map(|(_, t)| t.clone())
        };
        let seen = self.tables.read().unwrap_or_else(|e| e.into_inner());
        if let Some(t) = find(&seen) {
            return t;
        }
        drop(seen);
        let mut tables = self.tables.write().unwrap_or_else(|e| e.into_inner());
        if let Some(t) = find(&tables) {
            return t;
        }
        let made = Arc::new(Tables::of(g));
        tables.push((g.batch, made.clone()));
        made
    }

    /// The parameters, `input`, the `tables` of its geometry and the transformed kernel of
    /// the pass's `tiles` as the kernels take them.
    fn data<'a>(
        &'a self,
        input: &'a [E],
        tables: &'a Tables,
        tiles: Option<&'a Transformed<E>>,
    ) -> ConvData<'a, E> {
        ConvData {
            tiles,
            input,
            kernel: &self.kernel,
            bias: &self.bias,
            tables,
            path: KernelPath::selected(),
            packed: [&self.packed[0], &self.packed[1]],
        }
    }

    /// Writes the output of geometry `g` for `input` into `out`, with the products on
    /// `threads` threads.
    pub(crate) fn forward(&self, g: &ConvGeometry, input: &[E], out: &mut [E], threads: usize) {
        let tables = self.tables(g);
        let data = self.data(input, &tables, self.tiles(g, false));
        kernels::forward(g, data, self.activation, out, threads);
    }

    /// Makes what the forward passes of geometry `g` read and the first of them would
    /// otherwise make alone while the others wait for it: the transformed kernel, when the
    /// convolution takes the tiles. With the threads of the current pool: to be called
    /// before the chunks of a pass share them.
    pub(crate) fn prepare_forward(&self, g: &ConvGeometry) {
        if g.batch > 0 {
            self.tiles(g, false);
        }
    }

    /// [`Self::prepare_forward`] for the backward passes of geometry `g`: the flipped
    /// kernel (or its transform) when the input gradient is computed (`input_grad`) and
    /// reads it.
    pub(crate) fn prepare_backward(&self, g: &ConvGeometry, input_grad: bool) {
        if input_grad && g.batch > 0 {
            self.input_kernel(g);
        }
    }

    /// What the input gradient of geometry `g` reads: the transformed flipped kernel for
    /// the tiles (made here, returned as `(None, Some)`), the flipped kernel for the direct
    /// correlation (`(Some, None)`), or neither when it reads the kernel itself
    /// ([`kernels::input_grad_by_kernel`]).
    fn input_kernel(&self, g: &ConvGeometry) -> (Option<&[E]>, Option<&Transformed<E>>) {
        if let Some(tiles) = self.tiles(g, true) {
            return (None, Some(tiles));
        }
        if kernels::input_grad_by_kernel(g, &self.tables(g)) {
            return (None, None);
        }
        (Some(self.flipped()), None)
    }

    /// Adds the gradients of `input` and of the parameters to `grads`, for the gradient
    /// `grad_out` of the output, with the products on `threads` threads. `relu_out` is the
    /// output of a relu ([`Self::reads_output`]), whose zeros mask `grad_out`; `None` for a
    /// linear convolution, or for a `grad_out` that is already the gradient of the relu's
    /// input (masked by its maker).
    pub(crate) fn backward(
        &self,
        g: &ConvGeometry,
        (input, relu_out): (&[E], Option<&[E]>),
        grad_out: &[E],
        grads: ConvGrads<'_, E>,
        threads: usize,
    ) {
        let tables = self.tables(g);
        let (flipped, tiles) = match grads.input {
            Some(_) => self.input_kernel(g),
            None => (None, None),
        };
        let data = self.data(input, &tables, tiles);
        kernels::backward(g, data, flipped, relu_out, grad_out, grads, threads);
    }

    /// The kernel of the input gradient (see [`geometry::flip`]), made by the first pass
    /// that needs it.
    fn flipped(&self) -> &[E] {
        self.flipped
            .get_or_init(|| geometry::flip(&self.kernel, self.kernel_dims))
    }

    /// The kernel (the flipped kernel, when `flipped`) transformed for F(2x2, 3x3) when
    /// the convolution of `g` takes the tiles ([`winograd::applies`]), made by the first
    /// pass that needs it.
    fn tiles(&self, g: &ConvGeometry, flipped: bool) -> Option<&Transformed<E>> {
        if !winograd::applies(g) {
            return None;
        }
        let forward = || Transformed::new(&self.kernel, self.kernel_dims);
        if !flipped {
            return Some(self.transformed[0].get_or_init(forward));
        }
        // From the forward pass's transform rather than from the flipped kernel.
        let transformed = self.transformed[0].get_or_init(forward);
        Some(self.transformed[1].get_or_init(|| transformed.flipped()))
    }

    /// Adds `params` (flat, as [`Self::param_len`] counts them) to the gradients of the
    /// parameters in `grads`.
    ///
    /// # Panics
    /// For a convolution made from another's parameters ([`StackedConv`]).
    pub(crate) fn add_param_grads(
        &self,
        grads: &mut Gradients<E, Cpu>,
        params: &[E],
    ) -> Result<(), CpuError> {
        let (kernel, bias) = params.split_at(self.kernel.len());
        let slots = self
            .grads
            .as_ref()
            .expect("a stacked convolution's gradients are folded into its maker's");
        for (slot, values) in slots.iter().zip([kernel, bias]) {
            add_in_parallel(grad_values::<E>(slot(grads)?), values);
        }
        Ok(())
    }
}
