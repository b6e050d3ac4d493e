//! The proper subgroups of [`D4`] that are useful on grids.
//!
//! Each is a tiny `Copy` type with its own arithmetic and an embedding into `D4`.

use super::{GridSymmetry, Group, D4};

/// The group with one element: no symmetry. Wrapping a network in an ensemble over
/// `Trivial` gives back the plain network.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Trivial;

impl Group for Trivial {
    fn elements() -> &'static [Self] {
        &[Trivial]
    }
    fn identity() -> Self {
        Trivial
    }
    fn compose(self, _other: Self) -> Self {
        Trivial
    }
    fn inverse(self) -> Self {
        Trivial
    }

    fn grid_symmetry(self) -> Option<D4> {
        Some(GridSymmetry::to_d4(self))
    }
}

impl GridSymmetry for Trivial {
    fn to_d4(self) -> D4 {
        D4::IDENTITY
    }
}

/// The four rotations by multiples of 90 degrees (counter-clockwise as displayed).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct C4 {
    quarter_turns: u8,
}

impl C4 {
    /// Rotation by `quarter_turns` quarter turns counter-clockwise (taken modulo 4).
    pub const fn new(quarter_turns: u8) -> Self {
        C4 {
            quarter_turns: quarter_turns % 4,
        }
    }

    /// Number of counter-clockwise quarter turns, in `0..4`.
    pub const fn quarter_turns(self) -> u8 {
        self.quarter_turns
    }
}

impl Group for C4 {
    fn elements() -> &'static [Self] {
        const ELEMENTS: &[C4] = &[C4::new(0), C4::new(1), C4::new(2), C4::new(3)];
        ELEMENTS
    }
    fn identity() -> Self {
        C4::new(0)
    }
    fn compose(self, other: Self) -> Self {
        C4::new(self.quarter_turns + other.quarter_turns)
    }
    fn inverse(self) -> Self {
        C4::new(4 - self.quarter_turns)
    }

    fn grid_symmetry(self) -> Option<D4> {
        Some(GridSymmetry::to_d4(self))
    }
}

impl GridSymmetry for C4 {
    fn to_d4(self) -> D4 {
        D4::rotation(self.quarter_turns)
    }
}

/// Defines a group of order two: the identity and one involution of `D4`.
macro_rules! involution_group {
    ($(#[$doc:meta])* $name:ident, $element:expr) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
        pub struct $name {
            /// Whether this is the non-identity element.
            pub active: bool,
        }

        impl $name {
            /// The non-identity element.
            pub const GENERATOR: $name = $name { active: true };
        }

        impl Group for $name {
            fn elements() -> &'static [Self] {
                &[$name { active: false }, $name { active: true }]
            }
            fn identity() -> Self {
                $name { active: false }
            }
            fn compose(self, other: Self) -> Self {
                $name { active: self.active ^ other.active }
            }
            fn inverse(self) -> Self {
                self
            }

            fn grid_symmetry(self) -> Option<D4> {
                Some(GridSymmetry::to_d4(self))
            }
        }

        impl GridSymmetry for $name {
            fn to_d4(self) -> D4 {
                if self.active {
                    $element
                } else {
                    D4::IDENTITY
                }
            }
        }
    };
}

involution_group!(
    /// The identity and the half turn (180 degrees). Keeps every grid's shape.
    C2,
    D4::rotation(2)
);
involution_group!(
    /// The identity and the left-right mirror (east ↔ west). Keeps every grid's shape.
    FlipX,
    D4::FLIP_X
);
involution_group!(
    /// The identity and the top-bottom mirror (north ↔ south). Keeps every grid's shape.
    FlipY,
    D4::FLIP_Y
);
involution_group!(
    /// The identity and the transpose (mirror across the main diagonal, east ↔ south).
    /// Swaps the shape of non-square grids.
    FlipDiagonal,
    D4::TRANSPOSE
);

/// The Klein four-group of the rectangle: identity, both mirrors and the half turn.
/// The largest grid group that keeps non-square grids rectangular in place.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Klein4 {
    /// Mirror left-right.
    pub flip_x: bool,
    /// Mirror top-bottom.
    pub flip_y: bool,
}

impl Group for Klein4 {
    fn elements() -> &'static [Self] {
        const ELEMENTS: &[Klein4] = &[
            Klein4 {
                flip_x: false,
                flip_y: false,
            },
            Klein4 {
                flip_x: true,
                flip_y: false,
            },
            Klein4 {
                flip_x: false,
                flip_y: true,
            },
            Klein4 {
                flip_x: true,
                flip_y: true,
            },
        ];
        ELEMENTS
    }
    fn identity() -> Self {
        Klein4::default()
    }
    fn compose(self, other: Self) -> Self {
        Klein4 {
            flip_x: self.flip_x ^ other.flip_x,
            flip_y: self.flip_y ^ other.flip_y,
        }
    }
    fn inverse(self) -> Self {
        self
    }

    fn grid_symmetry(self) -> Option<D4> {
        Some(GridSymmetry::to_d4(self))
    }
}

impl GridSymmetry for Klein4 {
    fn to_d4(self) -> D4 {
        match (self.flip_x, self.flip_y) {
            (false, false) => D4::IDENTITY,
            (true, false) => D4::FLIP_X,
            (false, true) => D4::FLIP_Y,
            (true, true) => D4::rotation(2),
        }
    }
}
