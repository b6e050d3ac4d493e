//! Three identical thrusters: a 3-D box action whose forces permute with the objects they
//! push (under `Sym<3>`), written with the public API only.

use symrl::prelude::*;

/// Three identical thrusters: their forces permute with the objects they push.
#[derive(Clone, Copy, Debug, PartialEq, GroupAction)]
pub struct Thrust {
    /// The force of each thruster, in `[-1, 1]`.
    #[act(permute)]
    pub forces: [f32; 3],
}

impl BoxAction for Thrust {
    fn dim() -> usize {
        3
    }
    fn low() -> Vec<f32> {
        vec![-1.0; 3]
    }
    fn high() -> Vec<f32> {
        vec![1.0; 3]
    }
    fn to_vec(&self) -> Vec<f32> {
        self.forces.to_vec()
    }
    fn from_slice(v: &[f32]) -> Option<Self> {
        Some(Thrust {
            forces: v.try_into().ok()?,
        })
    }
}
symrl::continuous_action!(Thrust);
