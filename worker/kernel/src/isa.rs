//! The instruction sets the kernels are compiled for, and the one they use:
//! the best this processor runs, or the one `ROBOPT_ISA` names. Every one
//! gives the same bits (see `lanes.rs`), so the choice only changes speed.

/// The environment variable that picks the kernels' instruction set
/// (`avx512`, `avx2` or `baseline`) instead of the best one.
pub const ISA_VARIABLE: &str = "ROBOPT_ISA";

/// The instruction sets the kernel is compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Isa {
    Avx512,
    Avx2,
    Baseline,
}

impl Isa {
    /// Whether this processor can run the kernel compiled for `self`: the
    /// AVX2 path is compiled for AVX2 *and* FMA, so it needs both.
    pub fn is_supported(self) -> bool {
        match self {
            #[cfg(target_arch = "x86_64")]
            Isa::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
            #[cfg(target_arch = "x86_64")]
            Isa::Avx2 => std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma"),
            #[cfg(not(target_arch = "x86_64"))]
            Isa::Avx512 | Isa::Avx2 => false,
            Isa::Baseline => true,
        }
    }

    /// The one the kernels use: the best this processor has, or the one
    /// [`ISA_VARIABLE`] names ([`Isa::chosen`]; a value that names none this
    /// processor runs is ignored here, and refused by the programs'
    /// start-up check).
    pub fn detect() -> Isa {
        static CHOSEN: std::sync::OnceLock<Isa> = std::sync::OnceLock::new();
        *CHOSEN.get_or_init(|| Isa::chosen().ok().flatten().unwrap_or_else(Isa::best))
    }

    /// The best one this processor has.
    pub fn best() -> Isa {
        [Isa::Avx512, Isa::Avx2]
            .into_iter()
            .find(|isa| isa.is_supported())
            .unwrap_or(Isa::Baseline)
    }

    /// The instruction set [`ISA_VARIABLE`] asks for, if set: every one
    /// gives the same bits, so this only changes the speed (`baseline`
    /// runs the chain's runs one by one on the scalar path).
    pub fn chosen() -> Result<Option<Isa>, String> {
        let Some(value) = std::env::var_os(ISA_VARIABLE) else {
            return Ok(None);
        };
        let value = value.to_string_lossy();
        let spellings = |isas: &[Isa]| isas.iter().map(|isa| isa.key()).collect::<Vec<_>>().join(", ");
        let all = [Isa::Avx512, Isa::Avx2, Isa::Baseline];
        let Some(isa) = all.into_iter().find(|isa| isa.key() == value) else {
            return Err(format!("{ISA_VARIABLE} = '{value}': not one of {}", spellings(&all)));
        };
        if !isa.is_supported() {
            return Err(format!(
                "{ISA_VARIABLE} = '{value}': this processor does not run it (it runs {})",
                spellings(&Isa::available())
            ));
        }
        Ok(Some(isa))
    }

    /// How [`ISA_VARIABLE`] names it.
    pub fn key(self) -> &'static str {
        match self {
            Isa::Avx512 => "avx512",
            Isa::Avx2 => "avx2",
            Isa::Baseline => "baseline",
        }
    }

    /// Every one this processor can run.
    pub fn available() -> Vec<Isa> {
        [Isa::Avx512, Isa::Avx2, Isa::Baseline]
            .into_iter()
            .filter(|isa| isa.is_supported())
            .collect()
    }

    pub fn name(self) -> &'static str {
        match self {
            Isa::Avx512 => "avx512",
            Isa::Avx2 => "avx2",
            Isa::Baseline => "x86-64 baseline",
        }
    }
}
