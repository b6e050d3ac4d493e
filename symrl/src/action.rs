//! Group actions on values (`L_g`), and the permutations they induce on discrete actions
//! (`K_g`) and on continuous ones (`rho(g)`).
//!
//! [`GroupAction`] is the one trait every symmetric type implements, usually through
//! `#[derive(GroupAction)]`. For a discrete action type the permutation `K_g` of action
//! indices is not written by hand: [`Permutation::of_actions`] reads it off the type's own
//! `GroupAction` and [`DiscreteAction`](crate::space::DiscreteAction) implementations.
//!
//! # Continuous actions
//!
//! A [`BoxAction`](crate::space::BoxAction) is a vector of `dim()` floats with bounds. The group acts on it linearly,
//! by a signed permutation `rho(g)` (a torque that changes sign, a left and a right joint
//! that swap), and that too is read off the type's derived `GroupAction`:
//! [`SignedPermutation::of_actions`] acts on the unit vectors and fails unless their
//! images are signed unit vectors.
//!
//! ```
//! use symrl::action::SignedPermutation;
//! use symrl::space::BoxAction;
//! use symrl::prelude::*;
//!
//! #[derive(Clone, Copy, Debug, PartialEq, GroupAction)]
//! struct Legs {
//!     #[act(swap = right)]
//!     left: f32,
//!     right: f32,
//!     #[act(negate)]
//!     yaw: f32,
//! }
//!
//! impl BoxAction for Legs {
//!     fn dim() -> usize {
//!         3
//!     }
//!     fn low() -> Vec<f32> { vec![-1.0; 3] }
//!     fn high() -> Vec<f32> { vec![1.0; 3] }
//!     fn to_vec(&self) -> Vec<f32> { vec![self.left, self.right, self.yaw] }
//!     fn from_slice(v: &[f32]) -> Option<Self> {
//!         let [left, right, yaw] = v.try_into().ok()?;
//!         Some(Legs { left, right, yaw })
//!     }
//! }
//! symrl::continuous_action!(Legs);
//!
//! let rho = SignedPermutation::of_actions::<Mirror, Legs>(Mirror::Reflect).unwrap();
//! assert_eq!(rho.apply(&[0.1, 0.2, 0.3]), vec![0.2, 0.1, -0.3]);
//! ```
//!
//! The action spaces themselves (what an environment takes, its masks) are in
//! [`crate::space`].

use crate::group::Group;
use std::fmt;

/// A (left) action of the group `G` on `Self`.
///
/// Laws, checked for any value by [`crate::laws::check_action`]:
/// - identity: `x.act(G::identity()) == x`;
/// - compatibility: `x.act(h).act(g) == x.act(g.compose(h))` (act by `h`, then by `g`, is
///   acting by `g ∘ h`).
#[diagnostic::on_unimplemented(
    message = "`{Self}` does not implement `GroupAction`",
    label = "`#[rotate(nested)]` needs a field whose type implements `GroupAction`",
    note = "derive it with `#[derive(GroupAction)]`, or leave the field unannotated if the group leaves it unchanged"
)]
pub trait GroupAction<G: Group>: Sized {
    /// The image of `self` under `g`.
    fn act(&self, g: G) -> Self;
}

/// A permutation of `0..n`, stored as the image of each index.
#[derive(Clone, PartialEq, Eq, Hash)]
pub struct Permutation {
    image: Vec<usize>,
}

/// Why a list of indices is not a permutation.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PermutationError {
    /// An image is out of range.
    #[error("index {index} maps to {image}, which is out of range")]
    OutOfRange {
        /// The index whose image is out of range.
        index: usize,
        /// The image.
        image: usize,
    },
    /// Two indices have the same image.
    #[error("two indices map to {image}")]
    Repeated {
        /// The image that occurs twice.
        image: usize,
    },
}

impl Permutation {
    /// The identity permutation of `0..n`.
    pub fn identity(n: usize) -> Self {
        Permutation {
            image: (0..n).collect(),
        }
    }

    /// The permutation with `self.apply(i) == image[i]`; fails unless `image` is a
    /// bijection of `0..image.len()`.
    pub fn from_images(image: Vec<usize>) -> Result<Self, PermutationError> {
        let mut seen = vec![false; image.len()];
        for (index, &to) in image.iter().enumerate() {
            let slot = seen
                .get_mut(to)
                .ok_or(PermutationError::OutOfRange { index, image: to })?;
            if std::mem::replace(slot, true) {
                return Err(PermutationError::Repeated { image: to });
            }
        }
        Ok(Permutation { image })
    }

    /// Number of permuted indices.
    pub fn len(&self) -> usize {
        self.image.len()
    }

    /// Whether the permutation acts on the empty set.
    pub fn is_empty(&self) -> bool {
        self.image.is_empty()
    }

    /// The image of `index`.
    pub fn apply(&self, index: usize) -> usize {
        self.image[index]
    }

    /// The images of `0..n`, in order.
    pub fn images(&self) -> &[usize] {
        &self.image
    }

    /// The inverse permutation.
    pub fn inverse(&self) -> Self {
        let mut image = vec![0; self.image.len()];
        for (i, &j) in self.image.iter().enumerate() {
            image[j] = i;
        }
        Permutation { image }
    }

    /// `self ∘ other`: apply `other` first.
    pub fn compose(&self, other: &Permutation) -> Self {
        assert_eq!(self.len(), other.len(), "permutations of different sizes");
        Permutation {
            image: other.image.iter().map(|&i| self.image[i]).collect(),
        }
    }

    /// Moves the entries of `values` along the permutation: entry `i` goes to position
    /// `self.apply(i)`.
    pub fn permute<T: Clone>(&self, values: &[T]) -> Vec<T> {
        assert_eq!(
            values.len(),
            self.len(),
            "slice length differs from permutation"
        );
        let mut out = values.to_vec();
        for (i, v) in values.iter().enumerate() {
            out[self.image[i]] = v.clone();
        }
        out
    }
}

impl fmt::Debug for Permutation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Permutation{:?}", self.image)
    }
}

macro_rules! invariant_action {
    ($($t:ty),* $(,)?) => {$(
        impl<G: Group> GroupAction<G> for $t {
            fn act(&self, _g: G) -> Self {
                self.clone()
            }
        }
    )*};
}

invariant_action!(bool, u8, u16, u32, u64, usize, i8, i16, i32, i64, isize, f32, f64, String);

impl<G: Group, T: GroupAction<G>> GroupAction<G> for Vec<T> {
    fn act(&self, g: G) -> Self {
        self.iter().map(|x| x.act(g)).collect()
    }
}

impl<G: Group, T: GroupAction<G>> GroupAction<G> for Option<T> {
    fn act(&self, g: G) -> Self {
        self.as_ref().map(|x| x.act(g))
    }
}

impl<G: Group, T: GroupAction<G>, const N: usize> GroupAction<G> for [T; N] {
    fn act(&self, g: G) -> Self {
        std::array::from_fn(|i| self[i].act(g))
    }
}

impl<G: Group, T: GroupAction<G>> GroupAction<G> for Box<T> {
    fn act(&self, g: G) -> Self {
        Box::new((**self).act(g))
    }
}

impl<G: Group, T: GroupAction<G>> GroupAction<G> for std::sync::Arc<T> {
    fn act(&self, g: G) -> Self {
        std::sync::Arc::new((**self).act(g))
    }
}

impl<G: Group, A: GroupAction<G>, B: GroupAction<G>> GroupAction<G> for (A, B) {
    fn act(&self, g: G) -> Self {
        (self.0.act(g), self.1.act(g))
    }
}

/// A signed permutation of `0..n`: `rho e_i = signs[i] e_{perm(i)}`, the linear action of a
/// group element on a [`BoxAction`](crate::space::BoxAction).
#[derive(Clone, Debug, PartialEq)]
pub struct SignedPermutation {
    perm: Permutation,
    signs: Vec<f32>,
}

/// Why a group element does not act on a [`BoxAction`](crate::space::BoxAction) as a
/// signed permutation.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum NotSignedPermutation {
    /// The image of a unit vector is not a signed unit vector.
    #[error("{action}: under {element} the unit vector e_{index} maps to {image:?}, which is not +-1 times a unit vector")]
    NotUnit {
        /// The action type.
        action: &'static str,
        /// The group element.
        element: String,
        /// The unit vector.
        index: usize,
        /// Its image.
        image: Vec<f32>,
    },
    /// Two unit vectors map to the same axis.
    #[error("{action}: under {element} two unit vectors map to the same axis: {source}")]
    NotBijective {
        /// The action type.
        action: &'static str,
        /// The group element.
        element: String,
        /// Why.
        source: PermutationError,
    },
    /// The bounds do not map onto themselves.
    #[error("{action}: under {element} the box [low, high] does not map onto itself (low {low:?}, high {high:?})")]
    Bounds {
        /// The action type.
        action: &'static str,
        /// The group element.
        element: String,
        /// The lower bounds.
        low: Vec<f32>,
        /// The upper bounds.
        high: Vec<f32>,
    },
}

impl SignedPermutation {
    /// Entry `i` moves to `perm.apply(i)` with the sign `signs[i]`.
    ///
    /// # Panics
    /// When `signs` has another length than `perm` or a sign is not `1` or `-1`.
    pub fn new(perm: Permutation, signs: Vec<f32>) -> Self {
        assert_eq!(signs.len(), perm.len(), "one sign per permuted entry");
        assert!(
            signs.iter().all(|s| s.abs() == 1.0),
            "signs must be 1 or -1: {signs:?}"
        );
        SignedPermutation { perm, signs }
    }

    /// The identity of `0..n`.
    pub fn identity(n: usize) -> Self {
        SignedPermutation {
            perm: Permutation::identity(n),
            signs: vec![1.0; n],
        }
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.perm.len()
    }

    /// Whether it acts on no entries.
    pub fn is_empty(&self) -> bool {
        self.perm.is_empty()
    }

    /// The underlying permutation: entry `i` moves to `perm().apply(i)`.
    pub fn perm(&self) -> &Permutation {
        &self.perm
    }

    /// The sign entry `i` picks up.
    pub fn signs(&self) -> &[f32] {
        &self.signs
    }

    /// `rho v`: entry `i` of `v` moves to `perm(i)` with sign `signs[i]`.
    pub fn apply(&self, v: &[f32]) -> Vec<f32> {
        let mut out = vec![0.0; v.len()];
        for (i, x) in v.iter().enumerate() {
            out[self.perm.apply(i)] = self.signs[i] * x;
        }
        out
    }

    /// `rho^-1 v = rho^T v`: entry `i` is `signs[i] * v[perm(i)]`.
    pub fn apply_inverse(&self, v: &[f32]) -> Vec<f32> {
        (0..v.len())
            .map(|i| self.signs[i] * v[self.perm.apply(i)])
            .collect()
    }
}
