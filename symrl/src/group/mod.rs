//! Finite groups, and the symmetry groups of the square grid.
//!
//! A [`Group`] is a finite set of small `Copy` elements with an identity, a composition and
//! inverses. The groups of the square grid are all subgroups of the dihedral group [`D4`]
//! (the eight rotations and reflections of a square); each of them implements
//! [`GridSymmetry`], which embeds its elements into `D4` so that one implementation of an
//! action on grids, positions and directions serves every grid group.
//!
//! # Conventions
//!
//! - `g.compose(h)` is `g ∘ h`: the transformation that applies `h` first, then `g`.
//! - Grids use image coordinates: `x` is the column (east is `+x`), `y` is the row and grows
//!   downwards (south is `+y`).
//! - The generator rotation `r` turns the picture a quarter turn **counter-clockwise** as it
//!   is displayed: east becomes north, south becomes east (as `numpy.rot90` does).
//! - The generator reflection `f` mirrors left and right: east and west swap.
//!
//! # Groups beyond the grid
//!
//! Any finite group can be used: implement [`Group`] for a small `Copy` type. Two
//! capabilities let the derive macros act with it on values that are not grids:
//! [`Reflection`] (which elements reverse orientation: the sign flips of `#[act(negate)]`
//! and the exchanges of `swap`) and [`Permuting`] (how elements move the entries of a
//! sequence: `#[act(permute)]`, `#[entry(i)]` actions). Ready-made: [`Mirror`] (the
//! two-element mirror group) and [`Sym`] (the symmetric groups `S_n`).
//!
//! # Groups built at run time
//!
//! A [`FiniteGroup`] is a group known by its multiplication table: closed from generator
//! tables ([`crate::tables::Closure`]) or copied from a compiled group. Installed in the
//! [`Slot`] of a type declared with [`group_slot!`](crate::group_slot), its [`Element`]s are
//! a [`Group`] like the compiled ones.

mod dihedral;
mod finite;
mod mirror;
mod slot;
mod subgroups;
mod symmetric;

pub use dihedral::D4;
pub(crate) use finite::{check_generator_names, word_name};
pub use finite::{FiniteGroup, FiniteGroupError, MAX_ORDER};
pub use mirror::Mirror;
pub use slot::{Element, GroupSlot, Slot, SlotError};
pub use subgroups::{FlipDiagonal, FlipX, FlipY, Klein4, Trivial, C2, C4};
pub use symmetric::{NotAPermutation, Sym};

use std::fmt::Debug;
use std::hash::Hash;

/// A finite group whose elements are small `Copy` values.
///
/// The laws (checked for any implementation by [`crate::laws::check_group`]):
/// closure, associativity of [`compose`](Group::compose), [`identity`](Group::identity) as
/// neutral element, [`inverse`](Group::inverse) as two-sided inverse, and
/// [`elements`](Group::elements) listing every element exactly once, identity first.
///
/// A compiled group lists its elements in a constant ([`D4`], [`Mirror`], ...); a group
/// built at run time from tables ([`Element`]) reads them from the
/// table it was built with. Either way the list is `'static`, so that code generic over any
/// group iterates it without allocating.
pub trait Group: Copy + Eq + Hash + Debug + Send + Sync + 'static {
    /// Every element of the group, each exactly once, the identity first.
    fn elements() -> &'static [Self];

    /// The neutral element.
    fn identity() -> Self;

    /// `self ∘ other`: the element that acts like `other` first and `self` second.
    fn compose(self, other: Self) -> Self;

    /// The element `g⁻¹` with `g ∘ g⁻¹ = g⁻¹ ∘ g = identity`.
    fn inverse(self) -> Self;

    /// Number of elements, `|G|`.
    fn order() -> usize {
        Self::elements().len()
    }

    /// The element of [`D4`] this element stands for when the group is a [`GridSymmetry`]
    /// (then `Some(self.to_d4())`, checked by [`crate::laws::check_grid_symmetry`]), `None`
    /// otherwise (the default). Code generic over any group asks it to use the grid action:
    /// an ensemble batches each map once when every member moves the cells as an element
    /// of `D4` ([`crate::model::Observation::batch_members`]). A grid group without it stays
    /// correct, only without that saving.
    fn grid_symmetry(self) -> Option<D4> {
        None
    }

    /// What a checkpoint records of the group, so that a run resumed under another group
    /// is refused: by default the type's name and its elements' names; a group built at run
    /// time ([`Element`]) adds the tables it was built from.
    fn signature() -> String {
        format!("{}: {:?}", std::any::type_name::<Self>(), Self::elements())
    }

    /// Position of `self` in [`elements`](Group::elements).
    fn element_index(self) -> usize {
        Self::elements()
            .iter()
            .position(|&e| e == self)
            .expect("Group::elements() must list every element")
    }
}

/// A subgroup of the symmetries of the square grid, embedded into [`D4`].
///
/// Every grid type ([`crate::grid::Grid`], positions, directions, and everything the
/// `GroupAction` derive produces) acts through [`to_d4`](GridSymmetry::to_d4), so one
/// implementation covers every grid group. `to_d4` must be an injective homomorphism:
/// `to_d4(g ∘ h) == to_d4(g) ∘ to_d4(h)` (checked by [`crate::laws::check_grid_symmetry`]).
#[diagnostic::on_unimplemented(
    message = "`{Self}` is not a grid group (`GridSymmetry`)",
    note = "in a `#[derive(GroupAction)]` impl the group is the parameter `__SymrlG`: give a generic `#[act(with = f)]` function's bound to the derive, `#[act(with = f, bound = GridSymmetry)]`, or list the groups, `#[act(groups(D4, FlipX))]`"
)]
pub trait GridSymmetry: Group {
    /// The element of `D4` this element stands for.
    fn to_d4(self) -> D4;

    /// Whether every element keeps the grid's shape (no quarter turns or diagonal flips),
    /// so that the group acts on non-square grids without swapping rows and columns.
    fn preserves_shape() -> bool {
        Self::elements().iter().all(|g| !g.to_d4().swaps_axes())
    }
}

/// A group with a sign: each element either keeps or reverses orientation, and
/// `reflects(g ∘ h) == reflects(g) != reflects(h)` (a homomorphism onto the two-element
/// group, checked by [`crate::laws::check_reflection`]).
///
/// Under a reflecting element, `#[act(negate)]` fields change sign, fields paired by
/// `#[act(swap = other)]` exchange their values and action variants paired by `#[swap(..)]`
/// exchange. Every grid group is one (its mirrors reflect); so are [`Mirror`] and [`Sym`]
/// (odd permutations).
#[diagnostic::on_unimplemented(
    message = "`{Self}` is not a group with reflections (`Reflection`)",
    note = "in a `#[derive(GroupAction)]` impl the group is the parameter `__SymrlG`: give a generic `#[act(with = f)]` function's bound to the derive, `#[act(with = f, bound = Reflection)]`, or list the groups, `#[act(groups(D4, FlipX))]`"
)]
pub trait Reflection: Group {
    /// Whether `self` reverses orientation.
    fn reflects(self) -> bool;
}

impl<G: GridSymmetry> Reflection for G {
    fn reflects(self) -> bool {
        self.to_d4().is_reflection()
    }
}

/// A group that moves the entries of a sequence: entry `index` of a sequence of `len`
/// entries goes to position `entry(index, len)`. It must be a permutation of `0..len` and a
/// homomorphism, `entry(g ∘ h, i) == entry(g, entry(h, i))` (checked by
/// [`crate::laws::check_permuting`]).
///
/// This is the action behind `#[act(permute)]` fields (arrays and `Vec`s of identical
/// things: legs, objects, agents) and `#[entry(i)]` action variants.
#[diagnostic::on_unimplemented(
    message = "`{Self}` is not a group that permutes entries (`Permuting`)",
    note = "in a `#[derive(GroupAction)]` impl the group is the parameter `__SymrlG`: give a generic `#[act(with = f)]` function's bound to the derive, `#[act(with = f, bound = Permuting)]`, or list the groups, `#[act(groups(D4, FlipX))]`"
)]
pub trait Permuting: Group {
    /// The position entry `index` of a `len`-entry sequence moves to.
    fn entry(self, index: usize, len: usize) -> usize;
}

impl Permuting for Trivial {
    fn entry(self, index: usize, _len: usize) -> usize {
        index
    }
}
