//! Group actions on values (`L_g`) and on discrete actions (`K_g`).
//!
//! [`GroupAction`] is the one trait every symmetric type implements, usually through
//! `#[derive(GroupAction)]`. For a discrete action type the permutation `K_g` of action
//! indices is not written by hand: [`Permutation::of_actions`] reads it off the type's own
//! `GroupAction` and [`DiscreteAction`] implementations.

use crate::group::Group;
use std::fmt;
use std::marker::PhantomData;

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

/// A finite, indexed set of actions, such as the moves of a grid agent.
///
/// `#[derive(DiscreteAction)]` implements it for field-less enums, indexing the variants in
/// declaration order.
pub trait DiscreteAction: Copy + Eq + fmt::Debug + 'static {
    /// Number of actions.
    const COUNT: usize;

    /// Index of this action, in `0..COUNT`.
    fn index(self) -> usize;

    /// The action with the given index, or `None` when `index >= COUNT`.
    fn from_index(index: usize) -> Option<Self>;

    /// Human-readable names, indexed like the actions.
    fn names() -> &'static [&'static str];

    /// The name of this action.
    fn name(self) -> &'static str {
        Self::names()[self.index()]
    }

    /// Every action, in index order.
    fn all() -> impl Iterator<Item = Self> {
        (0..Self::COUNT).map(|i| Self::from_index(i).expect("index below COUNT"))
    }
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
    /// When `flags.len() != A::COUNT`.
    pub fn from_flags(flags: &[bool]) -> Self {
        assert_eq!(flags.len(), A::COUNT, "a mask needs one flag per action");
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
        let mut allowed = vec![false; A::COUNT];
        for a in self.allowed_actions() {
            allowed[a.act(g).index()] = true;
        }
        ActionMask {
            allowed,
            actions: PhantomData,
        }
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
