//! Tells the tests whether the build machine runs AVX-512 code (`cfg(host_avx512)`) and AVX2
//! code (`cfg(host_avx2)`), so
//! that the tests of the AVX-512 paths are reported as ignored, with the reason, on a
//! machine that lacks it (or when `FTSMC_SIMD` caps the level), instead of passing
//! vacuously. The library itself chooses its level at run time.

fn main() {
    println!("cargo::rustc-check-cfg=cfg(host_avx512)");
    println!("cargo::rustc-check-cfg=cfg(host_avx2)");
    println!("cargo::rerun-if-env-changed=FTSMC_SIMD");
    println!("cargo::rerun-if-changed=build.rs");
    let cap = std::env::var("FTSMC_SIMD").unwrap_or_default();
    #[cfg(target_arch = "x86_64")]
    {
        use std::is_x86_feature_detected as has;
        let target_is_host = std::env::var("TARGET").ok() == std::env::var("HOST").ok();
        let avx2 = target_is_host && cap != "portable" && has!("avx2") && has!("fma");
        if avx2 {
            println!("cargo::rustc-cfg=host_avx2");
        }
        if avx2 && cap != "avx2" && has!("avx512f") && has!("avx512dq") && has!("avx512vl") {
            println!("cargo::rustc-cfg=host_avx512");
        }
    }
    let _ = cap;
}
