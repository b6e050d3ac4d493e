//! Network inputs: batches of maps, and why an input does not fit.

use super::conv::Motion;
use super::simd::by_width;
use super::{Activation, Float, MapShape};
use dfdx::prelude::*;

/// A batch of NHWC maps.
type Maps<E> = Tensor<MapShape, E, Cpu>;

/// One row of values per map.
type Rows<E> = Tensor<(usize, usize), E, Cpu>;

/// The input of a [`MapNet`](super::MapNet): a batch of feature maps as one NHWC tensor
/// (laid out like symrl's `Grid`, so observations are copied without transposing)
/// and a feature vector per map, `[batch, features]`. `symrl::model::MapBatchBuilder`
/// makes one from observations.
///
/// The batch of an ensemble's members may hold each observation's map once, with the
/// members' cell orders ([`MapBatch::members`]): a [`MapNet`](super::MapNet) then runs its
/// embedding (and, for rotations and reflections, the convolution after it) once per
/// observation. [`MapBatch::maps`] gives every member's maps either way.
#[derive(Clone, Debug)]
pub struct MapBatch<E: Dtype = f32> {
    /// `[batch, rows, cols, channels]`, or one map per observation with `members`.
    maps: Maps<E>,
    /// `[batch, features]`.
    scalars: Rows<E>,
    members: Option<MapMembers>,
}

/// The cell orders of the members of an ensemble batch whose maps are held once per
/// observation: member `m` of observation `b` (row `b * M + m` of the batch) reads the map
/// of `b` with its cell `j` (row-major) taken from the map's cell `source(m)[j]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MapMembers {
    count: usize,
    cells: usize,
    sources: Vec<usize>,
}

impl MapMembers {
    /// The members reading maps of `cells` cells in the orders `sources` (one per member, each
    /// a permutation of `0..cells`).
    ///
    /// # Panics
    /// When there is no member, or an order is not a permutation of `0..cells`.
    pub fn new(cells: usize, sources: Vec<Vec<usize>>) -> Self {
        assert!(!sources.is_empty(), "an ensemble batch needs a member");
        for order in &sources {
            let mut seen = vec![false; cells];
            assert!(
                order.len() == cells
                    && order
                        .iter()
                        .all(|&j| j < cells && !std::mem::replace(&mut seen[j], true)),
                "a member's cell order is a permutation of the map's {cells} cells"
            );
        }
        MapMembers {
            count: sources.len(),
            cells,
            sources: sources.concat(),
        }
    }

    /// Number of members, `M`.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Cells of each map.
    pub fn cells(&self) -> usize {
        self.cells
    }

    /// Member `m`'s cell order.
    fn source(&self, m: usize) -> &[usize] {
        &self.sources[m * self.cells..(m + 1) * self.cells]
    }

    /// The motion of each member's cell order on maps of `rows` x `cols` cells, when every
    /// order is one (a rotation or reflection of the map: [`Motion`]).
    pub(crate) fn motions(&self, rows: usize, cols: usize) -> Option<Vec<Motion>> {
        (0..self.count)
            .map(|m| Motion::of_order(self.source(m), rows, cols))
            .collect()
    }

    /// Writes every member's copy of each image of `base` (`channels` values per cell) to
    /// `out`, member-minor.
    pub(crate) fn gather<E: Copy>(&self, base: &[E], channels: usize, out: &mut [E]) {
        let blocks = Blocks::shared(channels);
        by_width!(channels, C => self.gather_in::<E, C>(base, blocks, |v| v, out));
    }

    /// Writes member `m`'s copy of block `m` of each image of `base` (`count() * channels`
    /// values per cell: the members' blocks side by side), `activation` applied, to `out`
    /// (`channels` values per cell, member-minor).
    pub(crate) fn gather_own<E: Float>(
        &self,
        base: &[E],
        channels: usize,
        activation: Activation,
        out: &mut [E],
    ) {
        let blocks = Blocks::own(channels, self.count);
        match activation {
            Activation::Linear => {
                by_width!(channels, C => self.gather_in::<E, C>(base, blocks, |v| v, out))
            }
            Activation::Relu => by_width!(channels, C => self.gather_in::<E, C>(
                base, blocks, |v| v.max(E::zero()), out
            )),
        }
    }

    /// [`gather`](Self::gather) and [`gather_own`](Self::gather_own) for `channels` a
    /// multiple of `C`, the values of a cell copied `C` at a time (`f` applied to each): a
    /// vector move each, where a loop over a cell's few channels (the embedding of the small
    /// networks: 4 or 8) cost more than the copy. Measured (128 observations of 16x16 maps,
    /// 4 members, best of 50): 4 channels 342 -> 205 us, 8 channels 482 -> 391 us.
    fn gather_in<E: Copy, const C: usize>(
        &self,
        base: &[E],
        blocks: Blocks,
        f: impl Fn(E) -> E,
        out: &mut [E],
    ) {
        let (units, stride, shift) = blocks.units(C);
        let (base, out) = (base.as_chunks::<C>().0, out.as_chunks_mut::<C>().0);
        let members = out.chunks_exact_mut(self.cells * units * self.count);
        for (base, out) in base.chunks_exact(self.cells * stride).zip(members) {
            for (m, out) in out.chunks_exact_mut(self.cells * units).enumerate() {
                let cells = out.chunks_exact_mut(units);
                for (out, &j) in cells.zip(self.source(m)) {
                    let from = &base[j * stride + m * shift..][..units];
                    for (o, v) in out.iter_mut().zip(from) {
                        *o = v.map(&f);
                    }
                }
            }
        }
    }

    /// Adds every member's values of `grad` (member-minor, `channels` values per cell) to
    /// the cells of their image in `base_grad` they were gathered from: the adjoint of
    /// [`gather`](Self::gather), the members of each cell summed in order.
    pub(crate) fn add_to_base<E: Float>(&self, grad: &[E], channels: usize, base_grad: &mut [E]) {
        let blocks = Blocks::shared(channels);
        by_width!(channels, C => self.to_base_in::<E, C>(
            (grad, grad), blocks, |b, g, _| *b += g, base_grad
        ));
    }

    /// Writes each member's values of `grad` (member-minor, `channels` values per cell),
    /// times the derivative of `activation` at the output `out` they are the gradient of,
    /// to its block of the cell of `base_grad` they were gathered from: the gradient of
    /// [`gather_own`](Self::gather_own)'s input (each value of `base_grad` written once).
    pub(crate) fn scatter_own<E: Float>(
        &self,
        (grad, out): (&[E], &[E]),
        channels: usize,
        activation: Activation,
        base_grad: &mut [E],
    ) {
        let blocks = Blocks::own(channels, self.count);
        match activation {
            Activation::Linear => by_width!(channels, C => self.to_base_in::<E, C>(
                (grad, out), blocks, |b, g, _| *b = g, base_grad
            )),
            Activation::Relu => by_width!(channels, C => self.to_base_in::<E, C>(
                (grad, out), blocks,
                |b, g, o| *b = if o > E::zero() { g } else { E::zero() },
                base_grad
            )),
        }
    }

    /// [`add_to_base`](Self::add_to_base) and [`scatter_own`](Self::scatter_own) for
    /// `channels` a multiple of `C`, `C` values at a time (4 channels, as measured for
    /// [`gather_in`](Self::gather_in): 349 -> 220 us): `put(b, g, o)` for each value `b`
    /// of `base_grad`, `g` and `o` of `grad` and `out` that it was gathered to.
    fn to_base_in<E: Float, const C: usize>(
        &self,
        (grad, out): (&[E], &[E]),
        blocks: Blocks,
        put: impl Fn(&mut E, E, E),
        base_grad: &mut [E],
    ) {
        let (units, stride, shift) = blocks.units(C);
        let image = self.cells * units;
        let (grad, out) = (grad.as_chunks::<C>().0, out.as_chunks::<C>().0);
        let base_grad = base_grad.as_chunks_mut::<C>().0;
        let members = grad
            .chunks_exact(image * self.count)
            .zip(out.chunks_exact(image * self.count));
        for (base, (grad, out)) in base_grad.chunks_exact_mut(self.cells * stride).zip(members) {
            let images = grad.chunks_exact(image).zip(out.chunks_exact(image));
            for (m, (grad, out)) in images.enumerate() {
                let cells = grad.chunks_exact(units).zip(out.chunks_exact(units));
                for ((grad, out), &j) in cells.zip(self.source(m)) {
                    let to = &mut base[j * stride + m * shift..][..units];
                    for ((b, g), o) in to.iter_mut().zip(grad).zip(out) {
                        for ((b, &g), &o) in b.iter_mut().zip(g).zip(o) {
                            put(b, g, o);
                        }
                    }
                }
            }
        }
    }
}

/// Where the members' values lie in a cell of a held image: `channels` values each, in
/// cells of `stride` values, member `m`'s from value `m * shift`.
#[derive(Clone, Copy)]
struct Blocks {
    channels: usize,
    stride: usize,
    shift: usize,
}

impl Blocks {
    /// Every member reads the same `channels` values.
    fn shared(channels: usize) -> Self {
        Blocks {
            channels,
            stride: channels,
            shift: 0,
        }
    }

    /// Each of `members` reads its own block of `channels` values.
    fn own(channels: usize, members: usize) -> Self {
        Blocks {
            channels,
            stride: channels * members,
            shift: channels,
        }
    }

    /// The members' values, the stride and the shift, in arrays of `width` values.
    fn units(&self, width: usize) -> (usize, usize, usize) {
        (
            self.channels / width,
            self.stride / width,
            self.shift / width,
        )
    }
}

impl<E: Dtype> MapBatch<E> {
    /// The batch of `maps`, `[batch, rows, cols, channels]`, with the features `scalars`,
    /// `[batch, features]` (a network checks that they fit: [`MapNet::check_input`](
    /// super::MapNet::check_input)).
    pub fn new(maps: Maps<E>, scalars: Rows<E>) -> Self {
        MapBatch {
            maps,
            scalars,
            members: None,
        }
    }

    /// The batch of the members of an ensemble: `maps` holds one map per observation, and
    /// `scalars` one row per member of each (`[batch * M, features]`).
    pub fn of_members(maps: Maps<E>, scalars: Rows<E>, members: MapMembers) -> Self {
        MapBatch {
            maps,
            scalars,
            members: Some(members),
        }
    }

    /// Rows of the batch (observations, or members of observations).
    pub fn len(&self) -> usize {
        let per_map = self.members.as_ref().map_or(1, MapMembers::count);
        self.maps.shape().0 * per_map
    }

    /// Whether the batch is empty (never, for a batch built from observations).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The maps of every row, `[batch, rows, cols, channels]` (copied out when they are held
    /// once per observation).
    pub fn maps(&self) -> Maps<E> {
        let Some(members) = &self.members else {
            return self.maps.clone();
        };
        let (_, rows, cols, channels) = *self.maps.shape();
        let mut out = vec![E::default(); self.len() * rows * cols * channels];
        members.gather(&self.maps.as_vec(), channels, &mut out);
        self.maps
            .device()
            .tensor_from_vec(out, (self.len(), rows, cols, channels))
    }

    /// The features, `[batch, features]`.
    pub fn scalars(&self) -> &Rows<E> {
        &self.scalars
    }

    /// The maps of every row (as [`maps`](Self::maps)) and the features.
    pub fn into_parts(self) -> (Maps<E>, Rows<E>) {
        (self.maps(), self.scalars)
    }

    /// The members' cell orders, when the maps are held once per observation.
    pub fn members(&self) -> Option<&MapMembers> {
        self.members.as_ref()
    }

    /// The batch in the float type `E2` (for checks in `f64`), the members kept.
    pub fn to_dtype<E2: Dtype>(self) -> MapBatch<E2>
    where
        E: num_traits::AsPrimitive<E2>,
    {
        MapBatch {
            maps: self.maps.to_dtype(),
            scalars: self.scalars.to_dtype(),
            members: self.members,
        }
    }

    /// The maps as held: one per row, or one per observation with [`members`](Self::members).
    pub(crate) fn held_maps(&self) -> &Maps<E> {
        &self.maps
    }
}

/// Why an input does not fit a network.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ShapeError {
    /// The maps have another number of channels than the network reads.
    #[error("the network reads maps of {expected} channels, the input's have {found}")]
    Channels {
        /// Channels the network reads.
        expected: usize,
        /// Channels of the input.
        found: usize,
    },
    /// The feature vectors have another length than the network reads.
    #[error("the network reads {expected} features per observation, the input has {found}")]
    Features {
        /// Features the network reads.
        expected: usize,
        /// Features of the input.
        found: usize,
    },
    /// The maps and the features disagree on the batch size.
    #[error("{maps} maps but {features} feature rows")]
    Batch {
        /// Maps in the batch.
        maps: usize,
        /// Rows of features.
        features: usize,
    },
    /// The maps are smaller than the network's pooling allows.
    #[error("{rows}x{cols} maps are too small for the network's {blocks} pooled blocks (at least {min_side}x{min_side})")]
    MapTooSmall {
        /// Rows of the maps.
        rows: usize,
        /// Columns of the maps.
        cols: usize,
        /// Pooled blocks of the network.
        blocks: usize,
        /// The smallest side the network accepts.
        min_side: usize,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    /// For three members' cell orders (reversed, the identity, a shift) on maps of 6 cells
    /// and every number of channels from 1 to 17 (cells copied 8, 4, 2 and 1 values at a
    /// time): `gather` writes member `m`'s cell `j` of observation `b` from the
    /// observation's cell `source(m)[j]`, and `add_to_base` adds every member's values to
    /// the cells they came from (sums of halves: exact in any order).
    #[test]
    fn gather_and_add_to_base_move_each_cells_channels() {
        let (cells, observations) = (6, 2);
        let orders: Vec<Vec<usize>> = vec![
            (0..cells).rev().collect(),
            (0..cells).collect(),
            (0..cells).map(|j| (j + 2) % cells).collect(),
        ];
        let members = MapMembers::new(cells, orders.clone());
        for channels in 1..=17 {
            let len = observations * cells * channels;
            let base: Vec<f64> = (0..len).map(|i| i as f64 + 0.5).collect();
            let mut every = vec![f64::NAN; len * orders.len()];
            members.gather(&base, channels, &mut every);
            let mut want = vec![0.25; len];
            for b in 0..observations {
                for (m, order) in orders.iter().enumerate() {
                    for (j, &source) in order.iter().enumerate() {
                        for ch in 0..channels {
                            let at = ((b * orders.len() + m) * cells + j) * channels + ch;
                            let from = (b * cells + source) * channels + ch;
                            assert_eq!(every[at], base[from], "{channels} channels, {at}");
                            want[from] += every[at];
                        }
                    }
                }
            }
            let mut got = vec![0.25; len];
            members.add_to_base(&every, channels, &mut got);
            assert_eq!(got, want, "{channels} channels");
        }
    }
}
