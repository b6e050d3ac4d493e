//! The two-element mirror group, for systems with a left-right symmetry that are not grids.

use super::{Group, Permuting, Reflection};

/// The identity and one reflection: the symmetry of a cart-pole, a pendulum, a legged robot
/// with a left and a right side.
///
/// The reflection negates the fields marked `#[act(negate)]`, exchanges the fields and
/// actions paired by `swap`, and reverses the entries of `#[act(permute)]` sequences
/// (entry `i` of `n` goes to `n - 1 - i`: a left-to-right list of legs or joints).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default, PartialOrd, Ord)]
pub enum Mirror {
    /// The identity.
    #[default]
    Identity,
    /// The reflection.
    Reflect,
}

impl Group for Mirror {
    fn elements() -> &'static [Self] {
        &[Mirror::Identity, Mirror::Reflect]
    }
    fn identity() -> Self {
        Mirror::Identity
    }
    fn compose(self, other: Self) -> Self {
        if self == other {
            Mirror::Identity
        } else {
            Mirror::Reflect
        }
    }
    fn inverse(self) -> Self {
        self
    }
}

impl Reflection for Mirror {
    fn reflects(self) -> bool {
        self == Mirror::Reflect
    }
}

impl Permuting for Mirror {
    fn entry(self, index: usize, len: usize) -> usize {
        match self {
            Mirror::Identity => index,
            Mirror::Reflect => len - 1 - index,
        }
    }
}
