//! The choice of SIMD path: what the CPU supports, `STICKSLIP_SIMD`, and
//! [`Simd::run`], which compiles a closure for the path.

use std::cell::Cell;
use std::sync::OnceLock;

use crate::{Error, Result};

/// The SIMD path the kernels are compiled for. Every path computes the same bits.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Simd {
    /// The x86-64 baseline (SSE2), or the target's own baseline elsewhere.
    Scalar,
    /// AVX2 with FMA (x86-64-v3).
    Avx2,
    /// AVX-512 F/DQ/VL with FMA.
    Avx512,
}

/// The environment variable that forces a SIMD path.
pub const SIMD_ENV: &str = "STICKSLIP_SIMD";

impl Simd {
    pub const NAMES: [&'static str; 3] = ["scalar", "avx2", "avx512"];

    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }

    /// Whether this CPU can run the path.
    pub fn supported(self) -> bool {
        match self {
            Simd::Scalar => true,
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma"),
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => {
                Simd::Avx2.supported()
                    && is_x86_feature_detected!("avx512f")
                    && is_x86_feature_detected!("avx512dq")
                    && is_x86_feature_detected!("avx512vl")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The fastest path this CPU supports.
    pub fn best() -> Simd {
        [Simd::Avx512, Simd::Avx2].into_iter().find(|s| s.supported()).unwrap_or(Simd::Scalar)
    }

    /// The path named `name` (`auto` = [`Simd::best`]), if this CPU supports it.
    pub fn from_name(name: &str) -> Result<Simd> {
        let s = match name.trim().to_ascii_lowercase().as_str() {
            "" | "auto" => return Ok(Simd::best()),
            "scalar" => Simd::Scalar,
            "avx2" => Simd::Avx2,
            "avx512" => Simd::Avx512,
            other => {
                return Err(Error::invalid(
                    SIMD_ENV,
                    f64::NAN,
                    format!("{other:?} is not a SIMD path: use one of auto, scalar, avx2, avx512"),
                ))
            }
        };
        if s.supported() {
            Ok(s)
        } else {
            Err(Error::invalid(
                SIMD_ENV,
                f64::NAN,
                format!("this CPU cannot run the {} path (it supports: {})", s.name(), Simd::available().join(", ")),
            ))
        }
    }

    /// The names of the paths this CPU supports.
    pub fn available() -> Vec<&'static str> {
        [Simd::Scalar, Simd::Avx2, Simd::Avx512].into_iter().filter(|s| s.supported()).map(Simd::name).collect()
    }

    /// The path a block of `lanes` lanes runs on: on AVX-512 CPUs a block of 8
    /// lanes runs the AVX2 code, twice as fast there (measured on batches of 8–32
    /// envs); every path computes the same bits.
    pub fn for_lanes(self, lanes: usize) -> Simd {
        if self == Simd::Avx512 && lanes == 8 {
            Simd::Avx2
        } else {
            self
        }
    }

    /// Run `f` compiled for this path: `f`'s body (and whatever it inlines) is
    /// code-generated with the path's instruction set.
    #[inline(always)]
    pub fn run<R>(self, f: impl FnOnce() -> R) -> R {
        match self {
            // SAFETY: a `Simd` other than `Scalar` is only made by `from_name`/`best`,
            // which check that the CPU has the path's features.
            #[cfg(target_arch = "x86_64")]
            Simd::Avx512 => unsafe { with_avx512(f) },
            #[cfg(target_arch = "x86_64")]
            Simd::Avx2 => unsafe { with_avx2(f) },
            _ => f(),
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn with_avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
unsafe fn with_avx512<R>(f: impl FnOnce() -> R) -> R {
    f()
}

thread_local! {
    static FORCED: Cell<Option<Simd>> = const { Cell::new(None) };
}

/// For tests: make [`simd`] return `path` on the calling thread (`None`: the
/// process's path again). Entry points read the path once on the calling thread
/// and hand it to their workers.
#[doc(hidden)]
pub fn force_simd_on_this_thread(path: Option<Simd>) {
    FORCED.with(|f| f.set(path))
}

/// The path of this process: `STICKSLIP_SIMD` if set (an error if this CPU
/// cannot run it), else the fastest the CPU supports. Read once.
pub fn simd() -> Result<Simd> {
    if let Some(s) = FORCED.with(|f| f.get()) {
        return Ok(s);
    }
    static PATH: OnceLock<Result<Simd>> = OnceLock::new();
    PATH.get_or_init(|| match std::env::var_os(SIMD_ENV) {
        None => Simd::from_name(""),
        Some(v) => match v.into_string() {
            Ok(v) => Simd::from_name(&v),
            Err(v) => Err(Error::invalid(
                SIMD_ENV,
                f64::NAN,
                format!("{v:?} is not UTF-8: use one of auto, scalar, avx2, avx512"),
            )),
        },
    })
    .clone()
}
#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simd_names() {
        assert_eq!(Simd::from_name("scalar"), Ok(Simd::Scalar));
        assert_eq!(Simd::from_name("auto"), Ok(Simd::best()));
        assert!(Simd::from_name("sse9").is_err());
        assert!(Simd::best().supported());
        assert_eq!(Simd::Scalar.run(|| 1 + 1), 2);
    }
}
