//! Wider vector instructions than the build targets, where the CPU has them.
//!
//! A build for plain x86-64 vectorises loops with SSE2 (4 floats at a time, no masked or
//! blended selects); the CPUs this runs on have AVX2 and FMA (8 at a time). [`vectorized`]
//! compiles a closure for those when the CPU has them, chosen at run time.

/// Whether the CPU has AVX2 and FMA (cached by the standard library after the first query).
#[cfg(target_arch = "x86_64")]
pub(crate) fn has_avx2_fma() -> bool {
    is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")
}

/// Runs `f`, compiled with AVX2 and FMA when the CPU has them (on x86-64; elsewhere as is).
///
/// `f` is compiled into a function with those features enabled, where it is inlined (it
/// has a single call site), so that its loops vectorise for them; it should be the
/// loops themselves, not a call to a function compiled elsewhere.
#[inline(always)]
pub(crate) fn vectorized<R>(f: impl FnOnce() -> R) -> R {
    #[cfg(target_arch = "x86_64")]
    if has_avx2_fma() {
        /// `f()`, compiled with AVX2 and FMA.
        ///
        /// # Safety
        /// The CPU must have AVX2 and FMA.
        #[target_feature(enable = "avx2,fma")]
        unsafe fn with_avx2_fma<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        // SAFETY: the CPU has the features (checked above).
        return unsafe { with_avx2_fma(f) };
    }
    f()
}
