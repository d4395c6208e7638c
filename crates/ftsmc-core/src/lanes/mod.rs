//! The number type of the closed loop ([`ftsmc_laws::lanes`]: `f64`, or a batch of runs in
//! lanes), and the SIMD level a batch runs at ([`simd`]), which needs `std` to detect.

pub use ftsmc_laws::lanes::*;

pub mod simd;

pub use simd::{SimdLevel, MAX_LANES_PER_BATCH};
