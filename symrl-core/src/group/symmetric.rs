//! The symmetric groups `S_n`: every permutation of `n` identical things.

use super::{Group, Permuting, Reflection};
use std::fmt;

/// An element of the symmetric group `S_N`, the permutations of `0..N`: the symmetry of
/// `N` identical objects (agents, targets, items) whose order in an observation carries no
/// meaning.
///
/// `Sym<N>` acts on `#[act(permute)]` sequences of exactly `N` entries (entry `i` moves to
/// position `self.image(i)`) and on action enums whose variants carry `#[entry(i)]`. As a
/// [`Reflection`] its odd permutations reflect (the sign of the permutation).
///
/// Implemented for `N` from 1 to 6 (`|S_6| = 720`); the elements are listed in
/// lexicographic order of their images, the identity first.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Sym<const N: usize> {
    images: [u8; N],
}

/// Why a list of images is not an element of `S_N`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{images:?} is not a permutation of 0..{n}")]
pub struct NotAPermutation {
    /// The images given.
    pub images: Vec<usize>,
    /// The size of the permuted set.
    pub n: usize,
}

impl<const N: usize> Sym<N> {
    /// The permutation `i -> images[i]`.
    ///
    /// # Errors
    /// When `images` is not a bijection of `0..N`.
    pub fn new(images: [usize; N]) -> Result<Self, NotAPermutation> {
        let mut seen = [false; N];
        let mut out = [0u8; N];
        for (i, &image) in images.iter().enumerate() {
            if image >= N || std::mem::replace(&mut seen[image], true) {
                return Err(NotAPermutation {
                    images: images.to_vec(),
                    n: N,
                });
            }
            out[i] = image as u8;
        }
        Ok(Sym { images: out })
    }

    /// The transposition of `a` and `b`.
    ///
    /// # Panics
    /// When `a` or `b` is not below `N`.
    pub fn swap(a: usize, b: usize) -> Self {
        assert!(a < N && b < N, "swap({a}, {b}) in S_{N}");
        let mut images = Self::IDENTITY.images;
        images.swap(a, b);
        Sym { images }
    }

    /// The identity permutation.
    pub const IDENTITY: Self = {
        let mut images = [0u8; N];
        let mut i = 0;
        while i < N {
            images[i] = i as u8;
            i += 1;
        }
        Sym { images }
    };

    /// Where `index` goes.
    ///
    /// # Panics
    /// When `index >= N`.
    pub fn image(self, index: usize) -> usize {
        usize::from(self.images[index])
    }

    /// The images of `0..N`.
    pub fn images(self) -> [usize; N] {
        self.images.map(usize::from)
    }

    /// Whether the permutation is odd (a product of an odd number of transpositions).
    pub fn is_odd(self) -> bool {
        let mut odd = false;
        for i in 0..N {
            for j in i + 1..N {
                odd ^= self.images[i] > self.images[j];
            }
        }
        odd
    }

    /// The next permutation in lexicographic order, or `None` after the last.
    const fn next(self) -> Option<Self> {
        let mut images = self.images;
        if N < 2 {
            return None;
        }
        let mut i = N - 1;
        while i > 0 && images[i - 1] >= images[i] {
            i -= 1;
        }
        if i == 0 {
            return None;
        }
        let mut j = N - 1;
        while images[j] <= images[i - 1] {
            j -= 1;
        }
        let t = images[i - 1];
        images[i - 1] = images[j];
        images[j] = t;
        let mut k = N - 1;
        while i < k {
            let t = images[i];
            images[i] = images[k];
            images[k] = t;
            i += 1;
            k -= 1;
        }
        Some(Sym { images })
    }

    /// All `F = N!` permutations in lexicographic order, the identity first.
    const fn all<const F: usize>() -> [Self; F] {
        let mut out = [Self::IDENTITY; F];
        let mut i = 1;
        while i < F {
            out[i] = match out[i - 1].next() {
                Some(next) => next,
                None => panic!("F is larger than N!"),
            };
            i += 1;
        }
        assert!(out[F - 1].next().is_none(), "F is smaller than N!");
        out
    }
}

impl<const N: usize> fmt::Debug for Sym<N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Sym{:?}", self.images)
    }
}

macro_rules! symmetric_groups {
    ($($n:literal => $factorial:literal),*) => {$(
        impl Group for Sym<$n> {
            fn elements() -> &'static [Self] {
                const ELEMENTS: &[Sym<$n>] = &Sym::<$n>::all::<$factorial>();
                ELEMENTS
            }
            fn identity() -> Self {
                Self::IDENTITY
            }
            fn compose(self, other: Self) -> Self {
                Sym {
                    images: other.images.map(|i| self.images[usize::from(i)]),
                }
            }
            fn inverse(self) -> Self {
                let mut images = [0u8; $n];
                for (i, &image) in self.images.iter().enumerate() {
                    images[usize::from(image)] = i as u8;
                }
                Sym { images }
            }
        }
    )*};
}

symmetric_groups!(1 => 1, 2 => 2, 3 => 6, 4 => 24, 5 => 120, 6 => 720);

impl<const N: usize> Reflection for Sym<N>
where
    Sym<N>: Group,
{
    fn reflects(self) -> bool {
        self.is_odd()
    }
}

impl<const N: usize> Permuting for Sym<N>
where
    Sym<N>: Group,
{
    /// # Panics
    /// When `len` is not `N`: `S_N` permutes exactly `N` entries.
    fn entry(self, index: usize, len: usize) -> usize {
        assert_eq!(
            len, N,
            "S_{N} permutes sequences of {N} entries, not {len}: give the field exactly {N} entries"
        );
        self.image(index)
    }
}
