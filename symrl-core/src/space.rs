//! Action spaces: the actions an environment takes, discrete ([`DiscreteAction`], masked by
//! an [`ActionMask`]) or continuous ([`BoxAction`], unmasked), and the [`ActionSpace`]
//! the environment interface and the trainer ask of either.
//!
//! Every [`DiscreteAction`] is an [`ActionSpace`];
//! [`continuous_action!`](crate::continuous_action) makes a [`BoxAction`] one. How a
//! group moves the actions is their [`GroupAction`], from which
//! [`crate::action::Permutation::of_actions`] and
//! [`crate::action::SignedPermutation::of_actions`] read the permutations off.

use crate::action::{GroupAction, NotSignedPermutation, Permutation, SignedPermutation};
use crate::group::Group;
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::fmt;
use std::marker::PhantomData;

/// A finite, indexed set of actions, such as the moves of a grid agent.
///
/// `#[derive(DiscreteAction)]` implements it for field-less enums, indexing the variants in
/// declaration order.
pub trait DiscreteAction: Copy + Eq + fmt::Debug + 'static {
    /// Number of actions. A type's number is fixed; a derived action type returns a
    /// constant, an action type whose number comes with a run's tables (symrl-py's) reads it
    /// from them.
    fn count() -> usize;

    /// Index of this action, in `0..count()`.
    fn index(self) -> usize;

    /// The action with the given index, or `None` when `index >= count()`.
    fn from_index(index: usize) -> Option<Self>;

    /// Human-readable names, indexed like the actions.
    fn names() -> &'static [&'static str];

    /// The name of this action.
    fn name(self) -> &'static str {
        Self::names()[self.index()]
    }

    /// Every action, in index order.
    fn all() -> impl Iterator<Item = Self> {
        (0..Self::count()).map(|i| Self::from_index(i).expect("index below count()"))
    }
}

/// Which actions of `A` are allowed, indexed like `A`.
///
/// A mask is a function of the actions, so it moves with them: under `g`, the entry of
/// action `a` moves to action `K_g a`.
#[derive(Clone, PartialEq, Eq, Hash)]
pub struct ActionMask<A> {
    allowed: Vec<bool>,
    actions: PhantomData<A>,
}

impl<A: DiscreteAction> ActionMask<A> {
    /// Every action allowed.
    pub fn all_allowed() -> Self {
        Self::from_fn(|_| true)
    }

    /// The mask that allows `a` iff `allowed(a)`.
    pub fn from_fn(mut allowed: impl FnMut(A) -> bool) -> Self {
        ActionMask {
            allowed: A::all().map(&mut allowed).collect(),
            actions: PhantomData,
        }
    }

    /// A mask from one flag per action index.
    ///
    /// # Panics
    /// When `flags.len() != A::count()`.
    pub fn from_flags(flags: &[bool]) -> Self {
        assert_eq!(flags.len(), A::count(), "a mask needs one flag per action");
        ActionMask {
            allowed: flags.to_vec(),
            actions: PhantomData,
        }
    }

    /// Whether `action` is allowed.
    pub fn allows(&self, action: A) -> bool {
        self.allowed[action.index()]
    }

    /// Allows or forbids `action`.
    pub fn set(&mut self, action: A, allowed: bool) {
        self.allowed[action.index()] = allowed;
    }

    /// One flag per action index.
    pub fn flags(&self) -> &[bool] {
        &self.allowed
    }

    /// The allowed actions, in index order.
    pub fn allowed_actions(&self) -> impl Iterator<Item = A> + '_ {
        A::all().filter(|&a| self.allows(a))
    }

    /// Number of allowed actions.
    pub fn count_allowed(&self) -> usize {
        self.allowed.iter().filter(|&&b| b).count()
    }
}

impl<A: DiscreteAction> fmt::Debug for ActionMask<A> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_set().entries(self.allowed_actions()).finish()
    }
}

impl<G: Group, A: DiscreteAction + GroupAction<G>> GroupAction<G> for ActionMask<A> {
    fn act(&self, g: G) -> Self {
        let mut allowed = vec![false; A::count()];
        for a in self.allowed_actions() {
            allowed[a.act(g).index()] = true;
        }
        ActionMask {
            allowed,
            actions: PhantomData,
        }
    }
}

/// The action type of an environment: what the trainer samples, stores and replays.
///
/// Implemented for every [`DiscreteAction`] (masked categorical policies) and, through
/// [`continuous_action!`](crate::continuous_action), for [`BoxAction`]s (Gaussian
/// policies). `Kind` ([`Discrete`] or [`Continuous`]) selects the policy family in
/// `symrl::ppo`.
pub trait ActionSpace: Clone + fmt::Debug + Send + Sync + 'static {
    /// Which actions a state allows: an [`ActionMask`] for discrete actions, [`Unmasked`]
    /// for continuous ones.
    type Mask: Clone + fmt::Debug + PartialEq + Send + Sync + 'static;
    /// An action as checkpoints store it (an index, a vector of floats).
    type Record: Clone + fmt::Debug + PartialEq + Serialize + DeserializeOwned + Send + Sync;
    /// [`Discrete<Self>`] or [`Continuous<Self>`].
    type Kind: 'static;

    /// The record of `self`.
    fn record(&self) -> Self::Record;

    /// The action of a record, or `None` when it is not one of this space.
    fn from_record(record: &Self::Record) -> Option<Self>;

    /// A few actions that exercise the dynamics, for symmetry checks: every discrete
    /// action; the bounds, the centre, points off every symmetry axis and points beyond
    /// the bounds of a box.
    fn probes() -> Vec<Self>;
}

/// The policy family of discrete actions: a masked categorical distribution.
#[derive(Debug)]
pub struct Discrete<A>(PhantomData<A>);

/// The policy family of continuous actions: a diagonal Gaussian.
#[derive(Debug)]
pub struct Continuous<A>(PhantomData<A>);

impl<A: DiscreteAction + Send + Sync> ActionSpace for A {
    type Mask = ActionMask<A>;
    type Record = u32;
    type Kind = Discrete<A>;

    fn record(&self) -> u32 {
        self.index() as u32
    }

    fn from_record(record: &u32) -> Option<Self> {
        A::from_index(*record as usize)
    }

    fn probes() -> Vec<Self> {
        A::all().collect()
    }
}

/// The mask of continuous actions: every action is allowed (the environment clips to
/// the bounds).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Unmasked;

impl<G: Group> GroupAction<G> for Unmasked {
    fn act(&self, _g: G) -> Self {
        Unmasked
    }
}

/// A bounded vector of `dim()` floats: a continuous action (Gymnasium's `Box`).
///
/// The group acts on it through its `GroupAction`, which must be a signed permutation of
/// the entries ([`SignedPermutation::of_actions`](crate::action::SignedPermutation::of_actions) checks) that maps the box
/// `[low, high]` onto itself. Make it an [`ActionSpace`] with
/// [`continuous_action!`](crate::continuous_action).
pub trait BoxAction: Clone + fmt::Debug + Send + Sync + 'static {
    /// Number of entries (fixed for the type, like [`DiscreteAction::count`]).
    fn dim() -> usize;

    /// The lower bounds, `dim()` entries.
    fn low() -> Vec<f32>;

    /// The upper bounds, `dim()` entries.
    fn high() -> Vec<f32>;

    /// The entries, `dim()` of them.
    fn to_vec(&self) -> Vec<f32>;

    /// The action with the given entries, or `None` when there are not `dim()` of them.
    fn from_slice(values: &[f32]) -> Option<Self>;

    /// `values` clipped to the bounds, entry by entry.
    fn clip(values: &[f32]) -> Vec<f32> {
        let (low, high) = (Self::low(), Self::high());
        values
            .iter()
            .zip(low.iter().zip(&high))
            .map(|(v, (l, h))| v.clamp(*l, *h))
            .collect()
    }
}

impl Permutation {
    /// `K_g` for a discrete action type: index `i` maps to the index of
    /// `A::from_index(i).act(g)`.
    ///
    /// # Panics
    /// When `A`'s `GroupAction` is not a bijection of its actions, which violates the action
    /// laws (`crate::laws::check_discrete_action` reports it without panicking).
    pub fn of_actions<G: Group, A: DiscreteAction + GroupAction<G>>(g: G) -> Self {
        let image = A::all().map(|a| a.act(g).index()).collect();
        Self::from_images(image).unwrap_or_else(|e| {
            panic!(
                "the GroupAction of {} under {g:?} is not a permutation: {e}",
                std::any::type_name::<A>()
            )
        })
    }
}

impl SignedPermutation {
    /// `rho(g)` for a continuous action type, read off its `GroupAction`: the image of
    /// each unit vector `e_i` must be `+-e_j`, the `j` distinct, and the box must map onto
    /// itself.
    ///
    /// # Errors
    /// When one of these fails, naming the type, the element and the offending vector.
    pub fn of_actions<G: Group, A: BoxAction + GroupAction<G>>(
        g: G,
    ) -> Result<Self, NotSignedPermutation> {
        let action = std::any::type_name::<A>();
        let element = format!("{g:?}");
        let mut image = Vec::with_capacity(A::dim());
        let mut signs = Vec::with_capacity(A::dim());
        for index in 0..A::dim() {
            let mut unit = vec![0.0; A::dim()];
            unit[index] = 1.0;
            let moved = A::from_slice(&unit)
                .expect("dim() entries make an action")
                .act(g)
                .to_vec();
            let nonzero: Vec<usize> = (0..moved.len()).filter(|&j| moved[j] != 0.0).collect();
            match nonzero[..] {
                [j] if moved[j].abs() == 1.0 && moved.len() == A::dim() => {
                    image.push(j);
                    signs.push(moved[j]);
                }
                _ => {
                    return Err(NotSignedPermutation::NotUnit {
                        action,
                        element,
                        index,
                        image: moved,
                    })
                }
            }
        }
        let perm = Permutation::from_images(image).map_err(|source| {
            NotSignedPermutation::NotBijective {
                action,
                element: element.clone(),
                source,
            }
        })?;
        let rho = SignedPermutation::new(perm, signs);
        let (low, high) = (A::low(), A::high());
        let (a, b) = (rho.apply(&low), rho.apply(&high));
        let lows: Vec<f32> = a.iter().zip(&b).map(|(x, y)| x.min(*y)).collect();
        let highs: Vec<f32> = a.iter().zip(&b).map(|(x, y)| x.max(*y)).collect();
        if lows != low || highs != high {
            return Err(NotSignedPermutation::Bounds {
                action,
                element,
                low,
                high,
            });
        }
        Ok(rho)
    }
}

/// Makes a [`BoxAction`] type an [`ActionSpace`] (a continuous action, without a mask,
/// stored as its entries): `symrl::continuous_action!(Torque);`.
#[macro_export]
macro_rules! continuous_action {
    ($t:ty) => {
        impl $crate::space::ActionSpace for $t {
            type Mask = $crate::space::Unmasked;
            type Record = ::std::vec::Vec<f32>;
            type Kind = $crate::space::Continuous<$t>;

            fn record(&self) -> ::std::vec::Vec<f32> {
                <$t as $crate::space::BoxAction>::to_vec(self)
            }

            fn from_record(record: &::std::vec::Vec<f32>) -> ::std::option::Option<Self> {
                <$t as $crate::space::BoxAction>::from_slice(record)
            }

            fn probes() -> ::std::vec::Vec<Self> {
                $crate::space::box_probes::<$t>()
            }
        }
    };
}

/// The probes of a box: its corners `low` and `high`, its centre, points inside off every
/// symmetry axis, and points beyond the bounds (to exercise the clipping).
///
/// The points off the axes are seeded draws whose components, measured from the centre in
/// units of the half-widths, are nonzero and of pairwise distinct magnitudes, in varying
/// orders and with varying signs: no sign flip, exchange or permutation of components maps
/// one to itself, so they lie off the mirror axes and diagonals of every group the library
/// ships (`D4` and its subgroups on a 2-D vector, `Mirror`, `Sym<N>`). An asymmetry that
/// shows only when the components differ in size is exercised. Add probes of your own with
/// [`check_symmetry_with`](crate::env::check_symmetry_with).
#[doc(hidden)]
pub fn box_probes<A: BoxAction>() -> Vec<A> {
    box_probe_points(&A::low(), &A::high())
        .into_iter()
        .map(|v| A::from_slice(&v).expect("dim() entries"))
        .collect()
}

/// The points of [`box_probes`] for the box `[low, high]` (finite bounds of one length):
/// the corners, the centre, the two points half a width beyond the corners, four points
/// inside off every symmetry axis and two beyond the bounds.
pub fn box_probe_points(low: &[f32], high: &[f32]) -> Vec<Vec<f32>> {
    use rand::seq::SliceRandom;
    use rand::{Rng, SeedableRng};
    let dim = low.len();
    let mix =
        |a: f32, b: f32| -> Vec<f32> { low.iter().zip(high).map(|(l, h)| a * l + b * h).collect() };
    // Components at `centre + scale * sign * magnitude * half_width`, the magnitudes a
    // shuffle of distinct levels in (0, 1) with a jitter smaller than their spacing.
    let mut rng = rand::rngs::StdRng::seed_from_u64(0x5e7_0b5);
    let spacing = 0.9 / dim as f32;
    let mut off_axis = |scale: f32| -> Vec<f32> {
        let mut levels: Vec<f32> = (0..dim)
            .map(|j| 0.1 + spacing * (j as f32 + 0.5) + spacing * rng.gen_range(-0.25..0.25))
            .collect();
        levels.shuffle(&mut rng);
        low.iter()
            .zip(high)
            .zip(levels)
            .map(|((l, h), level)| {
                let sign = if rng.gen::<bool>() { 1.0 } else { -1.0 };
                (l + h) / 2.0 + scale * sign * level * (h - l) / 2.0
            })
            .collect()
    };
    let inside: Vec<Vec<f32>> = (0..4).map(|_| off_axis(1.0)).collect();
    let beyond: Vec<Vec<f32>> = (0..2).map(|_| off_axis(1.6)).collect();
    [
        low.to_vec(),
        high.to_vec(),
        mix(0.5, 0.5),
        mix(1.5, -0.5),
        mix(-0.5, 1.5),
    ]
    .into_iter()
    .chain(inside)
    .chain(beyond)
    .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::group::{Mirror, Sym, D4};

    /// Three identical entries under `Sym<3>` (and reversed by the mirror).
    #[derive(Clone, Copy, Debug, PartialEq, crate::GroupAction)]
    struct Three {
        #[act(permute)]
        v: [f32; 3],
    }

    /// A force in the plane, turned by the grid groups.
    #[derive(Clone, Copy, Debug, PartialEq, crate::GroupAction)]
    struct Plane {
        #[rotate(vector)]
        v: [f32; 2],
    }

    macro_rules! boxed {
        ($t:ident, $dim:literal, $low:expr, $high:expr) => {
            impl BoxAction for $t {
                fn dim() -> usize {
                    $dim
                }
                fn low() -> Vec<f32> {
                    $low
                }
                fn high() -> Vec<f32> {
                    $high
                }
                fn to_vec(&self) -> Vec<f32> {
                    self.v.to_vec()
                }
                fn from_slice(v: &[f32]) -> Option<Self> {
                    Some($t {
                        v: v.try_into().ok()?,
                    })
                }
            }
        };
    }
    boxed!(Three, 3, vec![-1.0; 3], vec![1.0; 3]);
    boxed!(Plane, 2, vec![-2.0; 2], vec![2.0; 2]);

    /// The probes that no element but the identity maps to themselves.
    fn off_axis<G: Group, A: BoxAction + GroupAction<G> + PartialEq>() -> usize {
        box_probes::<A>()
            .iter()
            .filter(|p| G::elements()[1..].iter().all(|&g| p.act(g) != **p))
            .count()
    }

    #[test]
    fn six_box_probes_lie_off_every_axis_of_the_shipped_groups() {
        assert_eq!(off_axis::<D4, Plane>(), 6);
        assert_eq!(off_axis::<Sym<3>, Three>(), 6);
        assert_eq!(off_axis::<Mirror, Three>(), 6);
        // The corners, the centre and four of the points off the axes lie in the box.
        let inside = box_probes::<Three>()
            .iter()
            .filter(|p| p.v.iter().all(|x| x.abs() <= 1.0))
            .count();
        assert_eq!(inside, 7);
    }
}
