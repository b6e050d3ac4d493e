//! Whether a [`MapNetConfig`] describes a network that can be built and run on maps of a
//! given side, checked before anything is allocated.

use super::map_net::MapNetConfig;

/// A [`MapNetConfig`] that cannot be built, or cannot read maps of the given side. Fields
/// are named as in the configuration (`blocks`, `kernels`, ...).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum NetConfigError {
    /// A size that must be at least 1 is 0.
    #[error("`{0}` is 0; it must be at least 1")]
    Zero(&'static str),
    /// The pooled blocks shrink the maps below one cell.
    #[error(
        "`blocks` = {blocks} with pooling needs maps of at least {needed}x{needed} cells (each \
         block halves them), but the smallest map side is {side}; use at most {max_blocks} \
         blocks or turn `block_pooling` off"
    )]
    TooDeep {
        /// The blocks asked for.
        blocks: usize,
        /// The side they need.
        needed: u128,
        /// The side of the maps.
        side: usize,
        /// The most blocks that fit.
        max_blocks: u32,
    },
    /// The kernels are wider than anything they could read: from every cell, the rows and
    /// columns beyond `2 * side - 1` reach only the zero padding.
    #[error(
        "`kernel_size` = {kernel_size} is wider than maps of {side}x{side} cells can use \
         (beyond {max} a \"same\" convolution reads only zero padding); use at most {max}"
    )]
    KernelTooLarge {
        /// The kernel side asked for.
        kernel_size: usize,
        /// The side of the maps.
        side: usize,
        /// The widest useful kernel, `2 * side - 1`.
        max: usize,
    },
    /// More layers than a network of this kind can sensibly stack.
    #[error("`{field}` = {value} exceeds {max}, the most layers supported", max = MapNetConfig::MAX_LAYERS)]
    TooManyLayers {
        /// `blocks` or `hidden_layers`.
        field: &'static str,
        /// The count asked for.
        value: usize,
    },
    /// The network would be absurdly large.
    #[error(
        "`kernels` = {kernels}, `blocks` = {blocks}, `kernel_size` = {kernel_size}, \
         `hidden_size` = {hidden_size} make about {params:.2e} parameters; at most {max:.0e} \
         are supported (the paper's network has 5.6e6)",
        max = MapNetConfig::MAX_PARAMS
    )]
    TooLarge {
        /// Base kernels.
        kernels: usize,
        /// Blocks.
        blocks: usize,
        /// Kernel side.
        kernel_size: usize,
        /// Hidden units.
        hidden_size: usize,
        /// The estimated parameter count.
        params: f64,
    },
}

impl NetConfigError {
    /// The field of [`MapNetConfig`] to change.
    pub fn field(&self) -> &'static str {
        match self {
            NetConfigError::Zero(field) => field,
            NetConfigError::TooDeep { .. } => "blocks",
            NetConfigError::KernelTooLarge { .. } => "kernel_size",
            NetConfigError::TooManyLayers { field, .. } => field,
            NetConfigError::TooLarge { .. } => "kernels",
        }
    }
}

impl MapNetConfig {
    /// The most parameters a network may have (the paper's has 5.6 million).
    pub const MAX_PARAMS: f64 = 2e8;

    /// The most convolution blocks, and the most hidden dense layers, a network may have.
    pub const MAX_LAYERS: usize = 100;

    /// Checks that the network can be built and reads maps of `map_side` cells a side (the
    /// side of the frame the maps are padded to).
    ///
    /// # Errors
    /// The first problem: a size of 0, more than [`MAX_LAYERS`](Self::MAX_LAYERS) blocks or
    /// hidden layers, more pooled blocks than the maps can be halved, kernels wider than
    /// `2 * map_side - 1`, or more than [`MAX_PARAMS`](Self::MAX_PARAMS) parameters.
    pub fn validate(&self, map_side: usize) -> Result<(), NetConfigError> {
        for (name, value) in [("kernels", self.kernels), ("kernel_size", self.kernel_size)] {
            if value == 0 {
                return Err(NetConfigError::Zero(name));
            }
        }
        if self.hidden_layers > 0 && self.hidden_size == 0 {
            return Err(NetConfigError::Zero("hidden_size"));
        }
        for (field, value) in [
            ("blocks", self.blocks),
            ("hidden_layers", self.hidden_layers),
        ] {
            if value > Self::MAX_LAYERS {
                return Err(NetConfigError::TooManyLayers { field, value });
            }
        }
        if self.block_pooling {
            let needed = 1u128.checked_shl(self.blocks as u32).unwrap_or(u128::MAX);
            if self.blocks >= 128 || needed > map_side as u128 {
                return Err(NetConfigError::TooDeep {
                    blocks: self.blocks,
                    needed,
                    side: map_side,
                    max_blocks: map_side.max(1).ilog2(),
                });
            }
        }
        let max = (2 * map_side).saturating_sub(1).max(1);
        if self.kernel_size > max {
            return Err(NetConfigError::KernelTooLarge {
                kernel_size: self.kernel_size,
                side: map_side,
                max,
            });
        }
        let params = self.estimated_params();
        if params.is_nan() || params > Self::MAX_PARAMS {
            return Err(NetConfigError::TooLarge {
                kernels: self.kernels,
                blocks: self.blocks,
                kernel_size: self.kernel_size,
                hidden_size: self.hidden_size,
                params,
            });
        }
        Ok(())
    }

    /// About how many parameters the network has, leaving out the few that depend on the
    /// inputs and outputs (in floating point, so that absurd sizes do not overflow).
    fn estimated_params(&self) -> f64 {
        let area = (self.kernel_size as f64).powi(2);
        let blocks = (0..self.blocks)
            .map(|i| {
                let width = self.kernels as f64 * 2f64.powi(i as i32);
                area * width * width * 3.0 + 3.0 * width
            })
            .sum::<f64>();
        let features = self.kernels as f64 * 2f64.powi(self.blocks as i32);
        let hidden = self.hidden_size as f64;
        let dense = match self.hidden_layers {
            0 => 0.0,
            n => features * hidden + (n - 1) as f64 * hidden * hidden,
        };
        blocks + dense
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_and_paper_networks_fit_their_maps() {
        MapNetConfig::default().validate(16).unwrap();
        MapNetConfig::paper().validate(50).unwrap();
        let paper = MapNetConfig::paper().estimated_params();
        assert!((4e6..7e6).contains(&paper), "{paper}");
    }

    #[test]
    fn too_many_pooled_blocks_name_the_field_and_the_side() {
        let deep = MapNetConfig {
            blocks: 10,
            ..MapNetConfig::default()
        };
        let err = deep.validate(16).unwrap_err();
        assert_eq!(
            err,
            NetConfigError::TooDeep {
                blocks: 10,
                needed: 1024,
                side: 16,
                max_blocks: 4
            }
        );
        let text = err.to_string();
        assert!(text.contains("`blocks` = 10"), "{text}");
        assert!(text.contains("smallest map side is 16"), "{text}");
        MapNetConfig {
            blocks: 4,
            ..deep.clone()
        }
        .validate(16)
        .unwrap();
        let flat = MapNetConfig {
            block_pooling: false,
            blocks: 6,
            ..deep
        };
        flat.validate(16).unwrap();
    }

    #[test]
    fn kernels_wider_than_the_maps_can_use_and_endless_layers_are_refused() {
        // One kernel of 1000x1000 on 16x16 maps has few enough parameters to pass the
        // size check, and would take hours per update.
        let wide = MapNetConfig {
            kernels: 1,
            kernel_size: 1000,
            ..MapNetConfig::default()
        };
        let err = wide.validate(16).unwrap_err();
        assert_eq!(
            err,
            NetConfigError::KernelTooLarge {
                kernel_size: 1000,
                side: 16,
                max: 31
            }
        );
        assert_eq!(err.field(), "kernel_size");
        assert!(err.to_string().contains("use at most 31"), "{err}");
        MapNetConfig {
            kernel_size: 31,
            ..wide
        }
        .validate(16)
        .unwrap();
        let deep = MapNetConfig {
            hidden_size: 1,
            hidden_layers: 100_000_000,
            ..MapNetConfig::default()
        };
        let err = deep.validate(16).unwrap_err();
        assert_eq!(err.field(), "hidden_layers");
        assert!(err.to_string().contains("100000000 exceeds 100"), "{err}");
        let flat = MapNetConfig {
            block_pooling: false,
            blocks: 1000,
            ..MapNetConfig::default()
        };
        assert_eq!(flat.validate(16).unwrap_err().field(), "blocks");
    }

    #[test]
    fn zero_and_absurd_sizes_are_refused() {
        let zero = MapNetConfig {
            kernels: 0,
            ..MapNetConfig::default()
        };
        assert_eq!(zero.validate(16), Err(NetConfigError::Zero("kernels")));
        let huge = MapNetConfig {
            kernels: 1 << 40,
            ..MapNetConfig::default()
        };
        assert!(matches!(
            huge.validate(16),
            Err(NetConfigError::TooLarge { .. })
        ));
        let wide = MapNetConfig {
            block_pooling: false,
            blocks: 60,
            ..MapNetConfig::default()
        };
        assert!(matches!(
            wide.validate(16),
            Err(NetConfigError::TooLarge { .. })
        ));
    }
}
