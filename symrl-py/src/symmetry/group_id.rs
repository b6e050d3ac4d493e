//! The named groups of the library, chosen at run time by name.

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A group of the library, chosen at run time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum GroupId {
    /// [`Mirror`](symrl::group::Mirror).
    Mirror,
    /// [`C2`](symrl::group::C2).
    C2,
    /// [`C4`](symrl::group::C4).
    C4,
    /// [`D4`](symrl::group::D4).
    D4,
    /// [`FlipX`](symrl::group::FlipX).
    FlipX,
    /// [`FlipY`](symrl::group::FlipY).
    FlipY,
    /// [`FlipDiagonal`](symrl::group::FlipDiagonal).
    FlipDiagonal,
    /// `Sym<2>`.
    Sym2,
    /// `Sym<3>`.
    Sym3,
    /// `Sym<4>`.
    Sym4,
}

impl GroupId {
    /// Every group, in the order the docs list them.
    pub const ALL: [GroupId; 10] = [
        GroupId::Mirror,
        GroupId::C2,
        GroupId::C4,
        GroupId::D4,
        GroupId::FlipX,
        GroupId::FlipY,
        GroupId::FlipDiagonal,
        GroupId::Sym2,
        GroupId::Sym3,
        GroupId::Sym4,
    ];

    /// The name Python code uses.
    pub const fn name(self) -> &'static str {
        match self {
            GroupId::Mirror => "Mirror",
            GroupId::C2 => "C2",
            GroupId::C4 => "C4",
            GroupId::D4 => "D4",
            GroupId::FlipX => "FlipX",
            GroupId::FlipY => "FlipY",
            GroupId::FlipDiagonal => "FlipDiagonal",
            GroupId::Sym2 => "Sym(2)",
            GroupId::Sym3 => "Sym(3)",
            GroupId::Sym4 => "Sym(4)",
        }
    }
}

impl fmt::Display for GroupId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for GroupId {
    type Err = PyErr;

    fn from_str(s: &str) -> PyResult<Self> {
        let key = |name: &str| name.to_ascii_lowercase().replace(['(', ')', '_', ' '], "");
        GroupId::ALL
            .into_iter()
            .find(|g| key(g.name()) == key(s))
            .ok_or_else(|| {
                let names: Vec<&str> = GroupId::ALL.iter().map(|g| g.name()).collect();
                PyValueError::new_err(format!(
                    "unknown group {s:?}; expected one of {}",
                    names.join(", ")
                ))
            })
    }
}

/// Runs `$body` with `$g` the type of the group `$id`.
macro_rules! with_group {
    ($id:expr, $g:ident => $body:expr) => {{
        use symrl::group::*;
        match $id {
            $crate::symmetry::GroupId::Mirror => {
                type $g = Mirror;
                $body
            }
            $crate::symmetry::GroupId::C2 => {
                type $g = C2;
                $body
            }
            $crate::symmetry::GroupId::C4 => {
                type $g = C4;
                $body
            }
            $crate::symmetry::GroupId::D4 => {
                type $g = D4;
                $body
            }
            $crate::symmetry::GroupId::FlipX => {
                type $g = FlipX;
                $body
            }
            $crate::symmetry::GroupId::FlipY => {
                type $g = FlipY;
                $body
            }
            $crate::symmetry::GroupId::FlipDiagonal => {
                type $g = FlipDiagonal;
                $body
            }
            $crate::symmetry::GroupId::Sym2 => {
                type $g = Sym<2>;
                $body
            }
            $crate::symmetry::GroupId::Sym3 => {
                type $g = Sym<3>;
                $body
            }
            $crate::symmetry::GroupId::Sym4 => {
                type $g = Sym<4>;
                $body
            }
        }
    }};
}

pub(crate) use with_group;
