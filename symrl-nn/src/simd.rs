//! Wider vector instructions than the build targets, where the CPU has them.
//!
//! A build for plain x86-64 vectorises loops with SSE2 (4 floats at a time, no masked or
//! blended selects); the CPUs this runs on have AVX2 and FMA (8 at a time), many AVX-512
//! (16 at a time). [`KernelPath`] names the instructions the f32 products' micro-kernels use,
//! chosen at run time ([`KernelPath::selected`]: the widest the CPU has, or the one the
//! `SYMRL_KERNEL` environment variable names); [`vectorized`] compiles a closure for AVX2 and
//! FMA on the AVX2 and AVX-512 paths.

use crate::Float;
use rayon::prelude::*;
use std::sync::OnceLock;

/// Runs `$call` with the const `$C` the largest of 8, 4, 2 and 1 that divides `$channels`:
/// loops over the channels of a cell then go `C` values at a time, as arrays of a size the
/// compiler knows (one vector move or operation each), where a loop over a few channels of
/// a size known at run time costs more than its work.
macro_rules! by_width {
    ($channels:expr, $C:ident => $call:expr) => {
        match $channels {
            c if c % 8 == 0 => {
                const $C: usize = 8;
                $call
            }
            c if c % 4 == 0 => {
                const $C: usize = 4;
                $call
            }
            c if c % 2 == 0 => {
                const $C: usize = 2;
                $call
            }
            _ => {
                const $C: usize = 1;
                $call
            }
        }
    };
}
pub(crate) use by_width;

/// The environment variable that forces a [`KernelPath`]: `portable`, `avx2`, `avx512` or
/// `auto` (the default: the widest the CPU has).
pub(crate) const KERNEL_VAR: &str = "SYMRL_KERNEL";

/// The instructions of the f32 matrix products of the CPU kernels.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum KernelPath {
    /// No explicit SIMD code: tiles of the gathered matrices copied out for the `gemm`
    /// crate's products (the path of every other CPU, and of f64).
    Portable,
    /// The AVX2 and FMA micro-kernels (8 floats per vector).
    Avx2,
    /// The AVX-512F micro-kernels (16 floats per vector): one term at a time, or four for
    /// narrow products whose terms come in fours; the AVX2 ones for other products of at
    /// most 8 columns.
    Avx512,
}

impl KernelPath {
    /// Every path, from the narrowest.
    pub(crate) const ALL: [KernelPath; 3] =
        [KernelPath::Portable, KernelPath::Avx2, KernelPath::Avx512];

    /// The path's name, as [`KERNEL_VAR`] takes it.
    pub(crate) fn name(self) -> &'static str {
        match self {
            KernelPath::Portable => "portable",
            KernelPath::Avx2 => "avx2",
            KernelPath::Avx512 => "avx512",
        }
    }

    /// Whether this CPU can run the path.
    pub(crate) fn is_available(self) -> bool {
        match self {
            KernelPath::Portable => true,
            #[cfg(target_arch = "x86_64")]
            KernelPath::Avx2 => has_avx2_fma(),
            #[cfg(target_arch = "x86_64")]
            KernelPath::Avx512 => has_avx2_fma() && is_x86_feature_detected!("avx512f"),
            #[cfg(not(target_arch = "x86_64"))]
            KernelPath::Avx2 | KernelPath::Avx512 => false,
        }
    }

    /// The widest path this CPU can run.
    pub(crate) fn best() -> Self {
        Self::ALL
            .into_iter()
            .rev()
            .find(|path| path.is_available())
            .unwrap_or(KernelPath::Portable)
    }

    /// The path named by `value` (the value of [`KERNEL_VAR`]; `None` or `auto`: the
    /// widest available), or why there is none.
    fn from_setting(value: Option<&str>) -> Result<Self, String> {
        let name = value.map(str::trim).unwrap_or("auto");
        if name.is_empty() || name.eq_ignore_ascii_case("auto") {
            return Ok(Self::best());
        }
        let path = Self::ALL
            .into_iter()
            .find(|path| path.name().eq_ignore_ascii_case(name))
            .ok_or_else(|| {
                format!("{KERNEL_VAR}={name}: expected portable, avx2, avx512 or auto")
            })?;
        if path.is_available() {
            Ok(path)
        } else {
            Err(format!(
                "{KERNEL_VAR}={name}: this CPU lacks the instructions"
            ))
        }
    }

    /// The path of this process: the one [`KERNEL_VAR`] names, otherwise the widest this
    /// CPU can run (the variable is read once, on the first call).
    ///
    /// # Panics
    /// When the variable names no path or one this CPU cannot run.
    pub(crate) fn selected() -> Self {
        static SELECTED: OnceLock<KernelPath> = OnceLock::new();
        *SELECTED.get_or_init(|| {
            let value = std::env::var(KERNEL_VAR).ok();
            Self::from_setting(value.as_deref()).unwrap_or_else(|e| panic!("{e}"))
        })
    }
}

/// Whether the CPU has AVX2 and FMA (cached by the standard library after the first query).
#[cfg(target_arch = "x86_64")]
pub(crate) fn has_avx2_fma() -> bool {
    is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
}

/// Runs `f`, compiled with AVX2 and FMA when the selected path has them (on x86-64;
/// elsewhere, and on the portable path, as is).
///
/// `f` is compiled into a function with those features enabled, where it is inlined (it
/// has a single call site), so that its loops vectorise for them; it should be the
/// loops themselves, not a call to a function compiled elsewhere.
#[inline(always)]
pub(crate) fn vectorized<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if KernelPath::selected() != KernelPath::Portable {
        /// `f()`, compiled with AVX2 and FMA.
        ///
        /// # Safety
        /// The CPU must have AVX2 and FMA.
        #[target_feature(enable = "avx2,fma")]
        unsafe fn with_avx2_fma<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        // SAFETY: the CPU has the features (every path but the portable one needs them).
        return unsafe { with_avx2_fma(f) };
    }
    f()
}

/// `dst += values`, element-wise, in runs on the threads (a large kernel's gradient is
/// megabytes).
pub(crate) fn add_in_parallel<E: Float>(dst: &mut [E], values: &[E]) {
    const RUN: usize = 1 << 14;
    let runs = dst.par_chunks_mut(RUN).zip(values.par_chunks(RUN));
    runs.for_each(|(dst, values)| {
        vectorized(
            #[inline(always)]
            || {
                for (d, v) in dst.iter_mut().zip(values) {
                    *d += *v;
                }
            },
        );
    });
}

/// The paths this CPU can run, from the narrowest; prints that the tests skip the others,
/// and why.
#[cfg(test)]
pub(crate) fn available_paths() -> Vec<KernelPath> {
    KernelPath::ALL
        .into_iter()
        .filter(|path| {
            let available = path.is_available();
            if !available {
                println!(
                    "skipping the {} kernels: this CPU lacks their instructions",
                    path.name()
                );
            }
            available
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_setting_names_a_path_or_the_widest() {
        assert_eq!(KernelPath::from_setting(None), Ok(KernelPath::best()));
        assert_eq!(
            KernelPath::from_setting(Some("auto")),
            Ok(KernelPath::best())
        );
        assert_eq!(KernelPath::from_setting(Some(" ")), Ok(KernelPath::best()));
        for path in KernelPath::ALL {
            let named = KernelPath::from_setting(Some(&path.name().to_uppercase()));
            assert_eq!(named.is_ok(), path.is_available(), "{path:?}");
            if let Ok(named) = named {
                assert_eq!(named, path);
            }
        }
        let wrong = KernelPath::from_setting(Some("sse9")).unwrap_err();
        assert!(wrong.contains("SYMRL_KERNEL=sse9"), "{wrong}");
        assert!(KernelPath::Portable.is_available());
        assert!(KernelPath::best().is_available());
    }
}
