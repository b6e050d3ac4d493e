//! The interface between observations, networks and the algorithms.
//!
//! - An [`Observation`] says how a batch of observations becomes a network's input
//!   ([`Observation::Input`]): a feature matrix `[B, D]` ([`Tensor2`]) for vector
//!   observations, a [`MapBatch`] (an NHWC map tensor plus a feature matrix) for map
//!   observations. `#[derive(Observation)]` writes it: fields marked `#[input(map)]` become
//!   the map, `#[input(skip)]` fields (such as the action mask) are left out, and every other
//!   field is written into the feature vector in declaration order through [`Features`].
//!   Fields marked `#[input(normalize)]` are features too, and the ones that observation
//!   normalisation rescales when a run asks for it ([`Observation::map_normalized`],
//!   `PpoConfig::normalize_observations`).
//! - A [`Network`] maps such an input to one row of outputs per observation: logits for an
//!   actor, one value for a critic. [`MapNet`] and [`Mlp`] implement it; a user's own dfdx
//!   module needs a few lines (below).
//!
//! The ensemble transforms observations by their `GroupAction` *before* they are batched
//! ([`Observation::batch_members`]), so the features may turn with the group (a heading, a
//! wind vector) as freely as the maps; a map that turns as a grid is held once, with the
//! members' cell orders, and read by them as turned ([`batch_grid_members`]).
//!
//! # A network of your own
//!
//! A network needs dfdx's parameter visitor (`TensorCollection`, for the optimizer,
//! gradients and checkpoints) and [`Network::run`]. Here a fixed-size MLP of dfdx's own
//! layers:
//!
//! ```
//! use symrl::dfdx::nn::modules;
//! use symrl::dfdx::prelude::*;
//! use symrl::model::{InputError, Network};
//! use symrl::tensor::Tensor2;
//!
//! #[derive(Clone)]
//! struct Small<E: Dtype, D: Storage<E>> {
//!     net: (modules::Linear<4, 32, E, D>, Tanh, modules::Linear<32, 2, E, D>),
//! }
//!
//! impl<E: symrl::nn::Float, D: Device<E>> TensorCollection<E, D> for Small<E, D> {
//!     type To<E2: Dtype, D2: Device<E2>> = Small<E2, D2>;
//!     fn iter_tensors<V: ModuleVisitor<Self, E, D>>(
//!         visitor: &mut V,
//!     ) -> Result<Option<Self::To<V::E2, V::D2>>, V::Err> {
//!         visitor.visit_fields(Self::module("net", |s| &s.net, |s| &mut s.net), |net| Small { net })
//!     }
//! }
//!
//! impl Network for Small<f32, Cpu> {
//!     type Input = Tensor2;
//!     fn run<T: Tape<f32, Cpu>>(&self, x: Tensor2, tape: T) -> Result<Tensor2<T>, InputError> {
//!         let (batch, found) = *x.shape();
//!         let x = x
//!             .try_realize::<(usize, Const<4>)>()
//!             .map_err(|_| InputError::Features { index: 0, expected: 4, found })?;
//!         Ok(self.net.forward(x.put_tape(tape)).reshape_like(&(batch, 2)))
//!     }
//! }
//!
//! let dev = Cpu::default();
//! let net = Small { net: dev.build_module::<(Linear<4, 32>, Tanh, Linear<32, 2>), f32>() };
//! let y = net.run(dev.sample_normal_like(&(3, 4)), NoneTape)?;
//! assert_eq!(*y.shape(), (3, 2));
//! # Ok::<(), InputError>(())
//! ```

use crate::action::GroupAction;
use crate::grid::{Dir, Grid, GridLike, Pos, Vec2};
use crate::group::Group;
use crate::nn::{GaussianHead, MapBatch, MapMembers, MapNet, MapNetIo, Mlp, MlpIo, ShapeError};
use crate::space::{ActionMask, DiscreteAction};
use crate::tensor::{Tensor0, Tensor2};
use dfdx::nn::tensor_collection::TensorCollection;
use dfdx::prelude::*;

/// Why observations do not make a network input.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum InputError {
    /// There are no observations (a batch's shape comes from its first one).
    #[error("a batch needs at least one observation")]
    Empty,
    /// Observation `index` has a map of another shape than the first.
    #[error(
        "observation {index} has a {}x{}x{} map, the batch's maps are {}x{}x{} \
         (rows x cols x channels); pad the maps to a common size, and use a group that keeps \
         the shape of non-square maps (no quarter turns or diagonal flips)",
        found.0, found.1, found.2, expected.0, expected.1, expected.2
    )]
    MapShape {
        /// Position of the observation in the batch.
        index: usize,
        /// `(rows, cols, channels)` of the first observation's map.
        expected: (usize, usize, usize),
        /// `(rows, cols, channels)` of this one's.
        found: (usize, usize, usize),
    },
    /// Observation `index` has another number of features than the first.
    #[error("observation {index} has {found} features, the batch's have {expected}")]
    Features {
        /// Position of the observation in the batch.
        index: usize,
        /// Features of the first observation.
        expected: usize,
        /// Features of this one.
        found: usize,
    },
    /// The input does not fit the network.
    #[error(transparent)]
    Network(#[from] ShapeError),
}

/// An observation a network can read: how a batch of them becomes the network's input.
/// Usually derived, `#[derive(Observation)]` (see the [module docs](self)).
pub trait Observation: Clone + Send + Sync + 'static {
    /// The network input a batch of these becomes: [`Tensor2`] (features) or [`MapBatch`]
    /// (maps and features).
    type Input: Clone + Send;

    /// The input of `observations`, in order.
    ///
    /// # Errors
    /// When there are none, or they differ in shape.
    fn batch(dev: &Cpu, observations: &[Self]) -> Result<Self::Input, InputError>;

    /// The input of this observation alone, a batch of one (to size a network from).
    ///
    /// # Errors
    /// As [`Observation::batch`].
    fn input(&self, dev: &Cpu) -> Result<Self::Input, InputError> {
        Self::batch(dev, std::slice::from_ref(self))
    }

    /// The input of every observation transformed by each of `elements`, member-minor (row
    /// `b * M + m` stands for `observations[b].act(elements[m])`): what an ensemble feeds
    /// its networks. The default batches the transformed observations. The derive, for a
    /// map that turns as a grid (`#[rotate(grid)] #[input(map)]`), holds each map once with
    /// the members' cell orders ([`batch_grid_members`]), so that a [`MapNet`] runs its
    /// embedding and its first 3x3 convolution once per observation.
    ///
    /// # Errors
    /// As [`Observation::batch`] of the transformed observations.
    fn batch_members<'a, G: Group>(
        dev: &Cpu,
        observations: impl IntoIterator<Item = &'a Self>,
        elements: &[G],
    ) -> Result<Self::Input, InputError>
    where
        Self: GroupAction<G>,
    {
        let members: Vec<Self> = observations
            .into_iter()
            .flat_map(|o| elements.iter().map(move |&g| o.act(g)))
            .collect();
        Self::batch(dev, &members)
    }

    /// Replaces each value of the fields that observation normalisation rescales
    /// (`#[input(normalize)]` in the derive) by `f(value)`, always in the same order. The
    /// default has no such fields.
    fn map_normalized(&mut self, f: &mut dyn FnMut(f64) -> f64) {
        let _ = f;
    }
}

/// The [`MlpIo`] of a network that reads `obs` (and observations like it) and has
/// `outputs` outputs: sizing an [`Mlp`] from an observation, without a batch by hand.
///
/// # Errors
/// As [`Observation::batch`].
pub fn mlp_io<O: Observation<Input = Tensor2>>(
    obs: &O,
    outputs: usize,
) -> Result<MlpIo, InputError> {
    Ok(MlpIo {
        inputs: obs.input(&Cpu::default())?.shape().1,
        outputs,
    })
}

/// The [`MapNetIo`] of a network that reads `obs` (and observations like it) and has
/// `outputs` outputs: sizing a [`MapNet`] from an observation, without a batch by hand.
///
/// ```
/// use symrl::model::map_net_io;
/// use symrl::prelude::*;
///
/// #[derive(Clone, Debug, GroupAction, Observation)]
/// struct Seen {
///     #[rotate(grid)]
///     #[input(map)]
///     map: Grid<f32>,
///     #[rotate(vector)]
///     wind: [f32; 2],
///     battery: f32,
/// }
///
/// let obs = Seen { map: Grid::filled(GridShape::square(5), 3, 0.0), wind: [0.5, 0.0], battery: 1.0 };
/// let io = map_net_io(&obs, 4)?;
/// assert_eq!((io.map_channels, io.scalars, io.outputs), (3, 3, 4));
/// # Ok::<(), symrl::model::InputError>(())
/// ```
///
/// # Errors
/// As [`Observation::batch`].
pub fn map_net_io<O: Observation<Input = MapBatch>>(
    obs: &O,
    outputs: usize,
) -> Result<MapNetIo, InputError> {
    Ok(MapNetIo::of(&obs.input(&Cpu::default())?, outputs))
}

/// Real values that observation normalisation may rescale, `#[input(normalize)]`.
#[diagnostic::on_unimplemented(
    message = "`{Self}` cannot be normalised",
    label = "`#[input(normalize)]` needs a field of floating-point numbers",
    note = "`f32`, `f64`, and arrays / `Vec`s of them implement `symrl::model::Normalize`"
)]
pub trait Normalize {
    /// Replaces each value `x` by `f(x)`, in a fixed order.
    fn map_values(&mut self, f: &mut dyn FnMut(f64) -> f64);
}

impl Normalize for f64 {
    fn map_values(&mut self, f: &mut dyn FnMut(f64) -> f64) {
        *self = f(*self);
    }
}

/// Rounded back to `f32` (a value `f` returns unchanged stays bit for bit).
impl Normalize for f32 {
    fn map_values(&mut self, f: &mut dyn FnMut(f64) -> f64) {
        *self = f(f64::from(*self)) as f32;
    }
}

impl<T: Normalize, const N: usize> Normalize for [T; N] {
    fn map_values(&mut self, f: &mut dyn FnMut(f64) -> f64) {
        self.iter_mut().for_each(|x| x.map_values(f));
    }
}

impl<T: Normalize> Normalize for Vec<T> {
    fn map_values(&mut self, f: &mut dyn FnMut(f64) -> f64) {
        self.iter_mut().for_each(|x| x.map_values(f));
    }
}

/// A value written into an observation's feature vector as `f32` numbers.
#[diagnostic::on_unimplemented(
    message = "`{Self}` cannot be written as input features",
    label = "fields of a `#[derive(Observation)]` struct are input features unless marked `#[input(map)]` or `#[input(skip)]`",
    note = "numbers, `bool`, `Pos`, `Dir`, `Vec2`, `ActionMask`, map-less `#[derive(Observation)]` structs, and arrays / `Vec`s / pairs of them implement `symrl::model::Features`"
)]
pub trait Features {
    /// Appends the features of `self` to `out`.
    fn write_features(&self, out: &mut Vec<f32>);
}

macro_rules! number_features {
    ($($t:ty),*) => {$(
        impl Features for $t {
            fn write_features(&self, out: &mut Vec<f32>) {
                out.push(*self as f32);
            }
        }
    )*};
}

number_features!(f32, f64, i8, i16, i32, i64, u8, u16, u32, u64, usize, isize);

impl Features for bool {
    fn write_features(&self, out: &mut Vec<f32>) {
        out.push(f32::from(u8::from(*self)));
    }
}

/// `x` then `y`.
impl Features for Pos {
    fn write_features(&self, out: &mut Vec<f32>) {
        out.extend([self.x as f32, self.y as f32]);
    }
}

/// The offset `(dx, dy)`.
impl Features for Vec2 {
    fn write_features(&self, out: &mut Vec<f32>) {
        out.extend([self.dx as f32, self.dy as f32]);
    }
}

/// The unit offset `(dx, dy)` of the direction.
impl Features for Dir {
    fn write_features(&self, out: &mut Vec<f32>) {
        self.offset().write_features(out);
    }
}

/// One flag per action, 1 where allowed.
impl<A: DiscreteAction> Features for ActionMask<A> {
    fn write_features(&self, out: &mut Vec<f32>) {
        out.extend(self.flags().iter().map(|&b| f32::from(u8::from(b))));
    }
}

impl<T: Features, const N: usize> Features for [T; N] {
    fn write_features(&self, out: &mut Vec<f32>) {
        self.iter().for_each(|x| x.write_features(out));
    }
}

impl<T: Features> Features for Vec<T> {
    fn write_features(&self, out: &mut Vec<f32>) {
        self.iter().for_each(|x| x.write_features(out));
    }
}

impl<A: Features, B: Features> Features for (A, B) {
    fn write_features(&self, out: &mut Vec<f32>) {
        self.0.write_features(out);
        self.1.write_features(out);
    }
}

/// A field that can be an observation's feature grid, `#[input(map)]`. When the field also
/// turns as a grid (`#[rotate(grid)]`), the grid of the turned field must be the turned grid
/// (`as_map(f.act_grid(d)) == as_map(f).act_grid(d)`), as for `Grid<f32>` itself: ensembles
/// then hold each map once ([`batch_grid_members`]).
#[diagnostic::on_unimplemented(
    message = "`{Self}` is not a feature grid",
    label = "`#[input(map)]` needs a field of type `Grid<f32>`"
)]
pub trait AsMap {
    /// The grid, `rows x cols x channels` with the channels of a cell contiguous.
    fn as_map(&self) -> &Grid<f32>;
}

impl AsMap for Grid<f32> {
    fn as_map(&self) -> &Grid<f32> {
        self
    }
}

/// Rows of a feature matrix of a common width, appended one observation at a time.
#[derive(Debug, Default)]
struct Rows {
    values: Vec<f32>,
    width: usize,
    count: usize,
}

impl Rows {
    fn with_capacity(rows: usize) -> Self {
        Rows {
            values: Vec::with_capacity(rows * 4),
            ..Rows::default()
        }
    }

    /// Appends the row `write` writes; its width must be the first row's.
    fn push(&mut self, write: impl FnOnce(&mut Vec<f32>)) -> Result<(), InputError> {
        let start = self.values.len();
        write(&mut self.values);
        let found = self.values.len() - start;
        if self.count == 0 {
            self.width = found;
        } else if found != self.width {
            self.values.truncate(start);
            return Err(InputError::Features {
                index: self.count,
                expected: self.width,
                found,
            });
        }
        self.count += 1;
        Ok(())
    }

    fn finish(self, dev: &Cpu) -> Result<Tensor2, InputError> {
        if self.count == 0 {
            return Err(InputError::Empty);
        }
        Ok(dev.tensor_from_vec(self.values, (self.count, self.width)))
    }
}

/// The [`Observation::batch_members`] of map observations whose map turns as a grid (what
/// `#[derive(Observation)]` calls for a `#[rotate(grid)] #[input(map)]` field): `map` reads
/// an observation's map, `features` writes its features.
///
/// When there are several elements, each a grid symmetry ([`Group::grid_symmetry`]) that
/// keeps the maps' shape, each map is held once, untransformed, with the members' cell
/// orders ([`MapBatch::members`]), and only the features come from the transformed
/// observations; otherwise every member's map is batched. Either way a network reads the
/// same maps.
///
/// # Errors
/// As [`Observation::batch`] of the transformed observations.
pub fn batch_grid_members<'a, O, G>(
    dev: &Cpu,
    observations: impl IntoIterator<Item = &'a O>,
    elements: &[G],
    map: impl Fn(&O) -> &Grid<f32>,
    features: impl Fn(&O, &mut Vec<f32>),
) -> Result<MapBatch, InputError>
where
    O: GroupAction<G> + 'a,
    G: Group,
{
    let observations: Vec<&O> = observations.into_iter().collect();
    // Every member's map, batched: when the maps cannot be held once, and for inputs that
    // do not make a batch (whose error this gives).
    let unshared = || {
        let mut batch = MapBatchBuilder::with_capacity(observations.len() * elements.len());
        for &o in &observations {
            for &g in elements {
                let member = o.act(g);
                batch.push_map(map(&member), |out| features(&member, out))?;
            }
        }
        batch.finish(dev)
    };
    let first = map(observations.first().ok_or(InputError::Empty)?);
    let (shape, channels) = (first.shape(), first.channels());
    let cells = shape.rows * shape.cols;
    // One member gains nothing from holding its maps once.
    let orders: Option<Vec<_>> = (elements.len() > 1 && cells > 0)
        .then(|| {
            elements
                .iter()
                .map(|g| g.grid_symmetry().filter(|&d4| shape.act(d4) == shape))
                .collect()
        })
        .flatten();
    let Some(orders) = orders else {
        return unshared();
    };
    let mut maps = Vec::with_capacity(observations.len() * cells * channels);
    let mut rows = FeatureBatchBuilder::with_capacity(observations.len() * elements.len());
    for &o in &observations {
        let grid = map(o);
        if (grid.shape(), grid.channels()) != (shape, channels) {
            return unshared();
        }
        maps.extend_from_slice(grid.as_slice());
        for &g in elements {
            let member = o.act(g);
            rows.push(|out| features(&member, out))?;
        }
    }
    let index = Grid::from_vec(shape, 1, (0..cells).collect()).expect("one index per cell");
    let sources = orders
        .into_iter()
        .map(|d4| index.act_grid(d4).as_slice().to_vec())
        .collect();
    let held = (observations.len(), shape.rows, shape.cols, channels);
    Ok(MapBatch::of_members(
        dev.tensor_from_vec(maps, held),
        rows.finish(dev)?,
        MapMembers::new(cells, sources),
    ))
}

/// Builds the feature matrix `[B, D]` of vector observations (the input of an [`Mlp`]),
/// one observation at a time; used by `#[derive(Observation)]`.
#[derive(Debug, Default)]
pub struct FeatureBatchBuilder {
    rows: Rows,
}

impl FeatureBatchBuilder {
    /// An empty batch with room for `observations` observations.
    pub fn with_capacity(observations: usize) -> Self {
        FeatureBatchBuilder {
            rows: Rows::with_capacity(observations),
        }
    }

    /// Appends the features `write` writes.
    ///
    /// # Errors
    /// When their number differs from the first observation's.
    pub fn push(&mut self, write: impl FnOnce(&mut Vec<f32>)) -> Result<(), InputError> {
        self.rows.push(write)
    }

    /// The `[B, D]` matrix.
    ///
    /// # Errors
    /// When no observation was pushed.
    pub fn finish(self, dev: &Cpu) -> Result<Tensor2, InputError> {
        self.rows.finish(dev)
    }
}

/// Builds a [`MapBatch`] (maps and features) one observation at a time; used by
/// `#[derive(Observation)]`.
#[derive(Debug, Default)]
pub struct MapBatchBuilder {
    maps: Vec<f32>,
    dims: (usize, usize, usize),
    rows: Rows,
}

impl MapBatchBuilder {
    /// An empty batch with room for `observations` observations.
    pub fn with_capacity(observations: usize) -> Self {
        MapBatchBuilder {
            maps: Vec::new(),
            dims: (0, 0, 0),
            rows: Rows::with_capacity(observations),
        }
    }

    /// Appends the map `map` and the features `write` writes.
    ///
    /// # Errors
    /// When the map's shape or the number of features differs from the first observation's.
    pub fn push_map(
        &mut self,
        map: &Grid<f32>,
        write: impl FnOnce(&mut Vec<f32>),
    ) -> Result<(), InputError> {
        let (index, found) = (self.rows.count, (map.rows(), map.cols(), map.channels()));
        if index == 0 {
            self.dims = found;
            self.maps
                .reserve(self.rows.values.capacity() / 4 * map.as_slice().len());
        } else if found != self.dims {
            return Err(InputError::MapShape {
                index,
                expected: self.dims,
                found,
            });
        }
        self.rows.push(write)?;
        self.maps.extend_from_slice(map.as_slice());
        Ok(())
    }

    /// The batch.
    ///
    /// # Errors
    /// When no observation was pushed.
    pub fn finish(self, dev: &Cpu) -> Result<MapBatch, InputError> {
        let batch = self.rows.count;
        let (rows, cols, channels) = self.dims;
        let scalars = self.rows.finish(dev)?;
        Ok(MapBatch::new(
            dev.tensor_from_vec(self.maps, (batch, rows, cols, channels)),
            scalars,
        ))
    }
}

/// A trainable network over batches of observations: an actor (one logit, mean or other
/// parameter per output) or a critic (one value). Any such network can be wrapped in an
/// [`Ensemble`](crate::ensemble::Ensemble) and trained by [`crate::ppo`].
#[diagnostic::on_unimplemented(
    message = "`{Self}` is not a network that symrl can train",
    label = "needs `symrl::model::Network`",
    note = "`MapNet<f32>` (maps, an `#[input(map)]` field), `Mlp<f32>` (feature vectors) and `GaussianHead<N>` (continuous actions) implement it; for a network of your own, implement `Network` and dfdx's `TensorCollection`"
)]
pub trait Network: TensorCollection<f32, Cpu> + Clone + Send {
    /// What it reads: [`Tensor2`] features, a [`MapBatch`], or a type of your own.
    type Input: Clone + Send;

    /// Outputs `[N, outputs]` for a batch of `N` inputs, recording on `tape` (pass
    /// `NoneTape` for inference; [`tape`] makes one from gradients).
    ///
    /// # Errors
    /// When the input does not fit the network (other feature or channel counts, maps too
    /// small).
    fn run<T: Tape<f32, Cpu>>(&self, input: Self::Input, tape: T)
        -> Result<Tensor2<T>, InputError>;
}

impl Network for MapNet<f32, Cpu> {
    type Input = MapBatch;

    /// The maps get no gradient: see [`MapNet::forward_batch`].
    fn run<T: Tape<f32, Cpu>>(&self, input: MapBatch, tape: T) -> Result<Tensor2<T>, InputError> {
        self.check_input(&input)?;
        Ok(self.forward_batch(input, tape))
    }
}

impl Network for Mlp<f32, Cpu> {
    type Input = Tensor2;

    fn run<T: Tape<f32, Cpu>>(&self, input: Tensor2, tape: T) -> Result<Tensor2<T>, InputError> {
        self.check_input(input.shape().1)?;
        Ok(Module::forward(self, input.put_tape(tape)))
    }
}

/// The wrapped network's outputs are the means; the log-stds are appended.
impl<N: Network> Network for GaussianHead<N> {
    type Input = N::Input;

    fn run<T: Tape<f32, Cpu>>(&self, input: N::Input, tape: T) -> Result<Tensor2<T>, InputError> {
        Ok(self.append_log_stds(self.net.run(input, tape)?))
    }
}

/// A tape that records into `gradients`, for [`Network::run`].
pub fn tape(dev: &Cpu, gradients: Gradients<f32, Cpu>) -> OwnedTape<f32, Cpu> {
    let anchor: Tensor0 = dev.zeros();
    anchor.traced(gradients).split_tape().1
}
