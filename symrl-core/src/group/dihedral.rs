//! The dihedral group of the square.

use super::{GridSymmetry, Group};
use std::fmt;

/// An element of the dihedral group of the square, `r^rot ∘ f^flip`.
///
/// `r` is the quarter turn counter-clockwise (as displayed, east → north) and `f` the
/// left-right mirror (east ↔ west); see the [module conventions](super). Composition is
/// the arithmetic `r^a f^s ∘ r^b f^t = r^(a + (-1)^s b) f^(s xor t)`, which follows from
/// `f r = r⁻¹ f`.
#[derive(
    Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub struct D4 {
    rot: u8,
    flip: bool,
}

impl D4 {
    /// The identity.
    pub const IDENTITY: D4 = D4 {
        rot: 0,
        flip: false,
    };

    /// `r^quarter_turns ∘ f^flip`; `quarter_turns` is taken modulo 4.
    pub const fn new(quarter_turns: u8, flip: bool) -> Self {
        D4 {
            rot: quarter_turns % 4,
            flip,
        }
    }

    /// The counter-clockwise rotation by `quarter_turns` quarter turns.
    pub const fn rotation(quarter_turns: u8) -> Self {
        Self::new(quarter_turns, false)
    }

    /// The left-right mirror `f` (east ↔ west).
    pub const FLIP_X: D4 = D4 { rot: 0, flip: true };
    /// The top-bottom mirror (north ↔ south), `r² ∘ f`.
    pub const FLIP_Y: D4 = D4 { rot: 2, flip: true };
    /// The transpose (mirror across the main diagonal: east ↔ south), `r ∘ f`.
    pub const TRANSPOSE: D4 = D4 { rot: 1, flip: true };
    /// The mirror across the anti-diagonal (east ↔ north), `r³ ∘ f`.
    pub const ANTI_TRANSPOSE: D4 = D4 { rot: 3, flip: true };

    /// Number of counter-clockwise quarter turns applied after the optional mirror.
    pub const fn quarter_turns(self) -> u8 {
        self.rot
    }

    /// Whether the element includes the mirror `f` (reverses orientation).
    pub const fn is_reflection(self) -> bool {
        self.flip
    }

    /// Whether the element exchanges the x and y axes (a grid of `h x w` becomes `w x h`).
    pub const fn swaps_axes(self) -> bool {
        self.rot % 2 == 1
    }

    /// Applies the linear part of the element to an integer vector `(dx, dy)` in image
    /// coordinates (y down).
    pub const fn apply_vector(self, dx: i64, dy: i64) -> (i64, i64) {
        let (mut u, v) = (dx, dy);
        if self.flip {
            u = -u;
        }
        match self.rot {
            0 => (u, v),
            1 => (v, -u),
            2 => (-u, -v),
            _ => (-v, u),
        }
    }
}

impl fmt::Debug for D4 {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.rot, self.flip) {
            (0, false) => write!(f, "id"),
            (k, false) => write!(f, "rot{}", 90 * k as u32),
            (0, true) => write!(f, "flip"),
            (k, true) => write!(f, "rot{}∘flip", 90 * k as u32),
        }
    }
}

impl fmt::Display for D4 {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self, f)
    }
}

impl Group for D4 {
    fn elements() -> &'static [Self] {
        const ELEMENTS: &[D4] = &[
            D4::new(0, false),
            D4::new(1, false),
            D4::new(2, false),
            D4::new(3, false),
            D4::new(0, true),
            D4::new(1, true),
            D4::new(2, true),
            D4::new(3, true),
        ];
        ELEMENTS
    }

    fn identity() -> Self {
        Self::IDENTITY
    }

    fn compose(self, other: Self) -> Self {
        let turned = if self.flip { 4 - other.rot } else { other.rot };
        D4::new(self.rot + turned, self.flip ^ other.flip)
    }

    fn inverse(self) -> Self {
        if self.flip {
            self
        } else {
            D4::new(4 - self.rot, false)
        }
    }

    fn grid_symmetry(self) -> Option<D4> {
        Some(GridSymmetry::to_d4(self))
    }
}

impl GridSymmetry for D4 {
    fn to_d4(self) -> D4 {
        self
    }
}
