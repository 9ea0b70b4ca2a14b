//! The one place that asks the CPU what it has, and the one rule for which
//! vector code may run.
//!
//! Every function compiled for a CPU feature set (`#[target_feature]`) in
//! this workspace belongs to one of two sets, and is called only behind the
//! check of its set here:
//!
//! | set | target features | check |
//! | --- | --- | --- |
//! | AVX2 | `avx2`, `fma`, `f16c` (or fewer of them) | [`Kernel::Avx2`]`.is_available()` |
//! | AVX-512 | `avx512f` (which implies the AVX2 set) | [`Kernel::Avx512`]`.is_available()` |
//!
//! WebAssembly cannot ask at run time: the SIMD128 kernel
//! ([`Kernel::Simd128`]) is compiled in, and supported, exactly when the
//! binary is built for `wasm32` with `-C target-feature=+simd128`
//! (an engine without SIMD refuses to load such a module at all).
//!
//! AVX-512 code lives only in modules named `avx512`, so the release
//! binaries can be checked for stray AVX-512 instructions by function name
//! (`crates/cli/tests/isa.rs`).
//!
//! `MANN_KERNEL=avx512|avx2|simd128|portable` caps the kernels at run time: a kernel
//! above the one named is treated as absent by every check, the matrix
//! kernels, the trainer's and the benchmarks' probes alike. A binary calls
//! [`kernel_from_env`] at start-up to turn a bad value into an error; the
//! library, if it was not called, takes a bad value as `portable` (never an
//! instruction the CPU lacks) and logs it.

use std::sync::OnceLock;

use crate::Kernel;

/// The environment variable that caps the kernels.
pub const KERNEL_ENV: &str = "MANN_KERNEL";

/// The vector instructions this CPU reports (whatever `MANN_KERNEL` says).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Features {
    pub avx2: bool,
    pub fma: bool,
    pub f16c: bool,
    pub avx512f: bool,
    /// WebAssembly SIMD128, compiled in (`wasm32` only).
    pub simd128: bool,
}

impl Features {
    /// The features of this CPU, asked once.
    pub fn detect() -> Self {
        static FEATURES: OnceLock<Features> = OnceLock::new();
        *FEATURES.get_or_init(|| {
            #[cfg(target_arch = "x86_64")]
            {
                Features {
                    avx2: std::is_x86_feature_detected!("avx2"),
                    fma: std::is_x86_feature_detected!("fma"),
                    f16c: std::is_x86_feature_detected!("f16c"),
                    avx512f: std::is_x86_feature_detected!("avx512f"),
                    simd128: false,
                }
            }
            #[cfg(not(target_arch = "x86_64"))]
            Features { simd128: cfg!(all(target_arch = "wasm32", target_feature = "simd128")), ..Features::default() }
        })
    }

    /// Whether these features run `kernel`'s code.
    pub fn supports(self, kernel: Kernel) -> bool {
        let avx2 = self.avx2 && self.fma && self.f16c;
        match kernel {
            Kernel::Avx512 => avx2 && self.avx512f,
            Kernel::Avx2 => avx2,
            Kernel::Simd128 => self.simd128,
            Kernel::Portable => true,
        }
    }

    /// The kernels these features run, fastest first.
    pub fn kernels(self) -> impl Iterator<Item = Kernel> {
        Kernel::ALL.into_iter().filter(move |&k| self.supports(k))
    }

    /// The features' names as reports print them, e.g. `avx2+fma+f16c`.
    pub fn names(self) -> String {
        let all = [
            ("avx512f", self.avx512f),
            ("avx2", self.avx2),
            ("fma", self.fma),
            ("f16c", self.f16c),
            ("simd128", self.simd128),
        ];
        let names: Vec<&str> = all.iter().filter(|(_, on)| *on).map(|(n, _)| *n).collect();
        if names.is_empty() { "none".to_owned() } else { names.join("+") }
    }
}

/// `MANN_KERNEL` names no kernel, or one this CPU cannot run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KernelEnvError {
    #[error("{KERNEL_ENV}={value}: not a kernel (expected avx512, avx2, simd128 or portable; this CPU runs {here})")]
    Unknown { value: String, here: String },
    #[error("{KERNEL_ENV}={kernel}: this CPU lacks its instructions (it has {features}; it runs {here})")]
    Unsupported { kernel: Kernel, features: String, here: String },
}

/// The kernel `value` (the variable's text, `None` if unset) asks for on a
/// CPU with `features`: `Ok(None)` when unset or empty.
pub fn parse_kernel_env(value: Option<&str>, features: Features) -> Result<Option<Kernel>, KernelEnvError> {
    let here = || features.kernels().map(Kernel::name).collect::<Vec<_>>().join(", ");
    let Some(value) = value.map(str::trim).filter(|v| !v.is_empty()) else { return Ok(None) };
    let kernel: Kernel =
        value.parse().map_err(|_| KernelEnvError::Unknown { value: value.to_owned(), here: here() })?;
    if !features.supports(kernel) {
        return Err(KernelEnvError::Unsupported { kernel, features: features.names(), here: here() });
    }
    Ok(Some(kernel))
}

/// The kernel `MANN_KERNEL` forces on this CPU (`Ok(None)`: not set), read
/// once. Binaries call it at start-up and stop on the error.
pub fn kernel_from_env() -> Result<Option<Kernel>, KernelEnvError> {
    static CHOICE: OnceLock<Result<Option<Kernel>, KernelEnvError>> = OnceLock::new();
    CHOICE
        .get_or_init(|| {
            let value = std::env::var(KERNEL_ENV).ok();
            parse_kernel_env(value.as_deref(), Features::detect())
        })
        .clone()
}

/// The fastest kernel allowed to run: the CPU's best, capped by `MANN_KERNEL`.
pub(crate) fn ceiling() -> Kernel {
    static CEILING: OnceLock<Kernel> = OnceLock::new();
    *CEILING.get_or_init(|| {
        let best = Features::detect().kernels().next().unwrap_or(Kernel::Portable);
        match kernel_from_env() {
            Ok(Some(kernel)) => {
                tracing::info!("{KERNEL_ENV}={kernel}: kernels capped at {kernel}");
                kernel
            }
            Ok(None) => best,
            Err(e) => {
                tracing::error!("{e}; running the portable kernel");
                Kernel::Portable
            }
        }
    })
}

/// Speed rank: a kernel may run when its rank is at most the ceiling's.
pub(crate) fn rank(kernel: Kernel) -> u8 {
    match kernel {
        Kernel::Portable => 0,
        Kernel::Simd128 => 1,
        Kernel::Avx2 => 2,
        Kernel::Avx512 => 3,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const AVX2: Features = Features { avx2: true, fma: true, f16c: true, avx512f: false, simd128: false };
    const AVX512: Features = Features { avx2: true, fma: true, f16c: true, avx512f: true, simd128: false };
    const SIMD128: Features = Features { simd128: true, ..NONE };
    const NONE: Features = Features { avx2: false, fma: false, f16c: false, avx512f: false, simd128: false };

    #[test]
    fn the_variable_chooses_a_kernel_the_cpu_has() {
        assert_eq!(parse_kernel_env(None, AVX2), Ok(None));
        assert_eq!(parse_kernel_env(Some(" "), AVX2), Ok(None));
        assert_eq!(parse_kernel_env(Some("avx2"), AVX512), Ok(Some(Kernel::Avx2)));
        assert_eq!(parse_kernel_env(Some("portable"), AVX2), Ok(Some(Kernel::Portable)));
        assert_eq!(parse_kernel_env(Some("portable"), Features::default()), Ok(Some(Kernel::Portable)));
    }

    #[test]
    fn a_kernel_the_cpu_lacks_or_no_kernel_is_an_error_naming_the_variable() {
        let e = parse_kernel_env(Some("avx512"), AVX2).unwrap_err().to_string();
        assert!(e.contains("MANN_KERNEL=avx512") && e.contains("lacks") && e.contains("runs avx2, portable"), "{e}");
        let e = parse_kernel_env(Some("sse9"), AVX2).unwrap_err().to_string();
        assert!(e.contains("MANN_KERNEL=sse9") && e.contains("not a kernel") && e.contains("avx2, portable"), "{e}");
        // FMA missing: no AVX2 kernel, whatever AVX2 alone says.
        let no_fma = Features { fma: false, ..AVX2 };
        assert!(parse_kernel_env(Some("avx2"), no_fma).is_err());
        assert_eq!(no_fma.kernels().collect::<Vec<_>>(), [Kernel::Portable]);
        assert!(!Features { avx2: false, ..AVX512 }.supports(Kernel::Avx512));
    }

    #[test]
    fn simd128_is_a_kernel_of_wasm_builds_only() {
        assert_eq!(parse_kernel_env(Some("simd128"), SIMD128), Ok(Some(Kernel::Simd128)));
        assert_eq!(SIMD128.kernels().collect::<Vec<_>>(), [Kernel::Simd128, Kernel::Portable]);
        assert_eq!(SIMD128.names(), "simd128");
        assert_eq!(NONE.names(), "none");
        let e = parse_kernel_env(Some("simd128"), AVX512).unwrap_err().to_string();
        assert!(
            e.contains("MANN_KERNEL=simd128") && e.contains("lacks") && e.contains("runs avx512, avx2, portable"),
            "{e}"
        );
        assert!(!AVX512.supports(Kernel::Simd128) && !SIMD128.supports(Kernel::Avx2));
        // Compiled in exactly when the binary is built for it.
        let built = cfg!(all(target_arch = "wasm32", target_feature = "simd128"));
        assert_eq!(Features::detect().simd128, built);
    }

    #[test]
    fn kernels_at_most_the_ceiling_are_available() {
        for k in Kernel::ALL {
            assert_eq!(k.is_available(), Features::detect().supports(k) && rank(k) <= rank(ceiling()), "{k}");
        }
        assert!(Kernel::Portable.is_available());
        assert_eq!(Kernel::detect(), ceiling());
    }
}
