//! The one AVX2 dispatch of the engine.
//!
//! The hot loops (the RK4 step of four vehicles, the shield's row build, the dense QP solver,
//! the verification's rollout with the model steps and manoeuvre inputs it inlines) are written
//! once, as `#[inline(always)]` portable code laid out for SIMD lanes. [`multiversion!`]
//! compiles such a function a second time with AVX2 enabled and picks the build at run time
//! (`is_x86_feature_detected!`, cached by the standard library). No fused multiply-add is ever
//! formed (Rust does not contract floating-point expressions and FMA is not enabled), so both
//! builds perform the same IEEE operations in the same order: their results are bit-identical,
//! which the tests of each user check.

/// Declares `$name`, which runs `$portable` (an `#[inline(always)]` function or method with the
/// same parameters) compiled for AVX2 where the processor has it (through `$avx2`, generated
/// here), and as it is elsewhere.
///
/// ```text
/// multiversion! {
///     /// Doc.
///     pub fn name / name_avx2 [const L: usize] (a: A, b: B) -> R => name_portable
/// }
/// multiversion! {                       // a method: the receiver is written `self: &Self`
///     pub fn name / name_avx2 [] (self: &mut Self, a: A) -> R => name_portable
/// }
/// ```
macro_rules! multiversion {
    (
        $(#[$attr:meta])*
        $vis:vis fn $name:ident / $avx2:ident [$($gen:tt)*]
            (self: $sty:ty $(, $p:ident : $pty:ty)* $(,)?) $(-> $ret:ty)? => $portable:ident
    ) => {
        $(#[$attr])*
        $vis fn $name<$($gen)*>(self: $sty $(, $p: $pty)*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                if std::is_x86_feature_detected!("avx2") {
                    // SAFETY: the processor supports AVX2, checked just above.
                    return unsafe { self.$avx2($($p),*) };
                }
            }
            self.$portable($($p),*)
        }

        /// The AVX2 build (see [`crate::simd`]).
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        pub(crate) unsafe fn $avx2<$($gen)*>(self: $sty $(, $p: $pty)*) $(-> $ret)? {
            self.$portable($($p),*)
        }
    };
    (
        $(#[$attr:meta])*
        $vis:vis fn $name:ident / $avx2:ident [$($gen:tt)*]
            ($($p:ident : $pty:ty),* $(,)?) $(-> $ret:ty)? => $portable:ident
    ) => {
        $(#[$attr])*
        $vis fn $name<$($gen)*>($($p: $pty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                if std::is_x86_feature_detected!("avx2") {
                    // SAFETY: the processor supports AVX2, checked just above.
                    return unsafe { $avx2($($p),*) };
                }
            }
            $portable($($p),*)
        }

        /// The AVX2 build (see [`crate::simd`]).
        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        pub(crate) unsafe fn $avx2<$($gen)*>($($p: $pty),*) $(-> $ret)? {
            $portable($($p),*)
        }
    };
}
pub(crate) use multiversion;

/// Whether this processor runs the AVX2 builds (the tests compare them with the portable ones).
#[cfg(test)]
pub(crate) fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}
