//! The SIMD level a batch runs at: its detection, its cap (`FTSMC_SIMD`) and the
//! batch width it implies, beside the lane types it chooses between (as pulp keeps
//! its `Arch` beside its `V3`/`V4` types).
//!
//! A level is a value passed down to what depends on it (the batch dispatch, the
//! noise draw). Every consumer caps it with [`SimdLevel::capped`], so a level never
//! claims an instruction set this CPU lacks. The numbers are the same at every level;
//! only the speed differs.

use super::{F64x8, Pair, Real};

/// The widest instruction set the batch path uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum SimdLevel {
    /// Whatever the compile target allows.
    Portable,
    /// AVX2 and FMA: two registers per eight lanes.
    Avx2,
    /// AVX-512 F/DQ/VL: one register holds eight lanes, a batch is two of them.
    Avx512,
}

/// The most runs a batch holds at any level ([`SimdLevel::lanes_per_batch`]).
pub const MAX_LANES_PER_BATCH: usize = <Pair<F64x8> as Real>::LANES;

impl SimdLevel {
    /// The best level this CPU has, capped by the environment variable `FTSMC_SIMD`
    /// (`avx2` or `portable`; for benchmarks and as an escape hatch). Detected once.
    pub fn detect() -> SimdLevel {
        static LEVEL: std::sync::OnceLock<SimdLevel> = std::sync::OnceLock::new();
        *LEVEL.get_or_init(|| {
            let cap = std::env::var("FTSMC_SIMD").unwrap_or_default();
            #[cfg(target_arch = "x86_64")]
            {
                use std::is_x86_feature_detected as has;
                let avx2 = has!("avx2") && has!("fma");
                if cap != "avx2" && cap != "portable" && avx2 && has!("avx512f") && has!("avx512dq") && has!("avx512vl") {
                    return SimdLevel::Avx512;
                }
                if cap != "portable" && avx2 {
                    return SimdLevel::Avx2;
                }
            }
            let _ = cap;
            SimdLevel::Portable
        })
    }

    /// This level, or [`SimdLevel::detect`]'s if that is lower: what a batch asked to run
    /// at `self` may run at on this CPU.
    pub fn capped(self) -> SimdLevel {
        self.min(SimdLevel::detect())
    }

    /// How many runs a batch holds at this level (capped to this CPU): sixteen on AVX-512,
    /// as two halves of eight whose dependency chains the core overlaps ([`Pair`]); eight
    /// elsewhere, where two halves need more registers than there are and run slower.
    pub fn lanes_per_batch(self) -> usize {
        match self.capped() {
            SimdLevel::Avx512 => Pair::<F64x8>::LANES,
            SimdLevel::Avx2 | SimdLevel::Portable => F64x8::LANES,
        }
    }
}
