//! Chained (latency-bound) `pow` on 8 and on 16 lanes: does a second independent chain come for free?
use ftsmc_core::lanes::{Lanes, Real};

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
unsafe fn chained<const N: usize>(n: usize) -> (f64, f64) {
    let eta = Lanes::<N>::splat(0.7);
    let mut x = Lanes::<N>::from_fn(|i| 0.3 + 0.01 * i as f64);
    let t0 = std::time::Instant::now();
    for _ in 0..n {
        x = x.pow(eta) + Lanes::<N>::splat(0.01);
    }
    (t0.elapsed().as_secs_f64() / n as f64 * 1e9, x.lane(0))
}

fn main() {
    #[cfg(target_arch = "x86_64")]
    for _ in 0..3 {
        let (a, x) = unsafe { chained::<8>(4_000_000) };
        let (b, y) = unsafe { chained::<16>(4_000_000) };
        println!("chained pow: 8 lanes {a:.1} ns, 16 lanes {b:.1} ns per step ({x} {y})");
    }
}
