//! What field types need for the derive's roles beyond the grid: sign flips and
//! permutations of entries.
//!
//! `#[act(negate)]` fields implement [`Negate`] and change sign under the elements of a
//! [`Reflection`](crate::group::Reflection) group that reflect; `#[act(permute)]` fields
//! implement [`Entries`] and have their entries moved by a
//! [`Permuting`](crate::group::Permuting) group.

use crate::grid::Vec2;

/// A value with an additive inverse, negated by `#[act(negate)]` under reflections.
#[diagnostic::on_unimplemented(
    message = "`{Self}` cannot be negated",
    label = "`#[act(negate)]` needs a field whose type implements `Negate`",
    note = "signed numbers, `Vec2`, and arrays / `Vec`s / `Option`s of them implement `symrl::fields::Negate`"
)]
pub trait Negate: Sized {
    /// `-self`.
    fn negated(&self) -> Self;
}

macro_rules! negate_numbers {
    ($($t:ty),*) => {$(
        impl Negate for $t {
            fn negated(&self) -> Self {
                -*self
            }
        }
    )*};
}

negate_numbers!(f32, f64, i8, i16, i32, i64, isize);

impl Negate for Vec2 {
    fn negated(&self) -> Self {
        Vec2 {
            dx: -self.dx,
            dy: -self.dy,
        }
    }
}

impl<T: Negate, const N: usize> Negate for [T; N] {
    fn negated(&self) -> Self {
        std::array::from_fn(|i| self[i].negated())
    }
}

impl<T: Negate> Negate for Vec<T> {
    fn negated(&self) -> Self {
        self.iter().map(Negate::negated).collect()
    }
}

impl<T: Negate> Negate for Option<T> {
    fn negated(&self) -> Self {
        self.as_ref().map(Negate::negated)
    }
}

/// A sequence of entries that a group may reorder, for `#[act(permute)]`.
#[diagnostic::on_unimplemented(
    message = "`{Self}` is not a sequence of entries",
    label = "`#[act(permute)]` needs a field whose type implements `Entries`",
    note = "arrays `[T; N]` and `Vec<T>` of `Clone` values implement `symrl::fields::Entries`"
)]
pub trait Entries: Sized {
    /// Number of entries.
    fn len(&self) -> usize;

    /// Whether there are none.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The sequence with entry `i` moved to position `to(i)` (`to` must be a permutation
    /// of `0..len`).
    fn moved(&self, to: impl Fn(usize) -> usize) -> Self;
}

impl<T: Clone, const N: usize> Entries for [T; N] {
    fn len(&self) -> usize {
        N
    }

    fn moved(&self, to: impl Fn(usize) -> usize) -> Self {
        let mut out = self.clone();
        move_entries(self, &mut out, to);
        out
    }
}

impl<T: Clone> Entries for Vec<T> {
    fn len(&self) -> usize {
        self.len()
    }

    fn moved(&self, to: impl Fn(usize) -> usize) -> Self {
        let mut out = self.clone();
        move_entries(self, &mut out, to);
        out
    }
}

/// `out[to(i)] = values[i]` for every `i`.
fn move_entries<T: Clone>(values: &[T], out: &mut [T], to: impl Fn(usize) -> usize) {
    for (i, value) in values.iter().enumerate() {
        out[to(i)] = value.clone();
    }
}
