//! Loops that the compiler vectorises, run with AVX (four f64 lanes) where the processor has
//! it. The default build targets baseline x86-64 (two lanes), so a method's body is compiled
//! twice: as it is, and inside a twin with AVX enabled, chosen at run time. Both twins perform
//! the same IEEE operations in the same order (no fused multiply-add), so they give the same
//! bits.

/// `avx_twin!(name, name_avx, name_portable, (arg: Type, …) -> Ret);` inside an `impl` block
/// (`-> Ret` optional) defines the method `name(&self, arg, …) -> Ret`, which calls the
/// `#[inline(always)]` method `name_portable(&self, arg, …)` inside the AVX twin `name_avx`
/// when the processor has AVX, and directly otherwise.
///
/// `avx_twin! { fn name(arg: Type, …) { body } }`, with doc comments and a visibility before
/// `fn`, defines the free function `name` the same way: its body is compiled once as it is
/// and once inside an AVX twin.
macro_rules! avx_twin {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $body:block) => {
        $(#[$meta])*
        #[inline]
        $vis fn $name($($arg: $ty),*) {
            #[inline(always)]
            fn portable($($arg: $ty),*) $body

            #[cfg(target_arch = "x86_64")]
            #[target_feature(enable = "avx")]
            unsafe fn avx($($arg: $ty),*) {
                portable($($arg),*)
            }

            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx") {
                // SAFETY: the processor supports AVX, checked just above.
                return unsafe { avx($($arg),*) };
            }
            portable($($arg),*)
        }
    };
    ($name:ident, $avx:ident, $portable:ident, ($($arg:ident: $ty:ty),* $(,)?)) => {
        $crate::simd::avx_twin!($name, $avx, $portable, ($($arg: $ty),*) -> ());
    };
    ($name:ident, $avx:ident, $portable:ident, ($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty) => {
        #[inline]
        fn $name(&self, $($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            if std::arch::is_x86_feature_detected!("avx") {
                // SAFETY: the processor supports AVX, checked just above.
                return unsafe { self.$avx($($arg),*) };
            }
            self.$portable($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx")]
        unsafe fn $avx(&self, $($arg: $ty),*) -> $ret {
            self.$portable($($arg),*)
        }
    };
}
pub(crate) use avx_twin;

/// The registers a loop with an AVX twin runs on: AVX where the processor has it, or baseline
/// x86-64 (the tests' reference; both give the same bits).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Lanes {
    Detect,
    #[cfg_attr(not(test), allow(dead_code))]
    Portable,
}

impl Lanes {
    /// Whether to take the AVX twin: `Detect` on a processor with AVX.
    #[inline]
    pub(crate) fn avx(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        if self == Lanes::Detect {
            return std::arch::is_x86_feature_detected!("avx");
        }
        false
    }
}
