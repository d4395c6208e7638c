//! Throughput of the measurement-noise draw: one run's stream, and a batch's sixteen
//! streams at each SIMD level (`cargo run --release -p ftsmc-core --example noise_speed`).
use ftsmc_core::noise::{NoiseLanes, NoiseSource, NormalStream};
use ftsmc_core::simulate::SimdLevel;

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(3_200_000);
    let mut stream = NormalStream::new(1, 0, 0);
    let t0 = std::time::Instant::now();
    for _ in 0..n {
        std::hint::black_box(stream.next_normal());
    }
    println!("one stream: {:.2} ns per normal", t0.elapsed().as_secs_f64() / n as f64 * 1e9);
    for level in [SimdLevel::Avx512, SimdLevel::Avx2, SimdLevel::Portable] {
        let sources: Vec<_> = (0..8).map(|i| NoiseSource::seeded(1, i, 0.001 * 0.2f64.sqrt())).collect();
        let mut lanes = NoiseLanes::new(sources, ftsmc_core::simulate::capped(level));
        let mut drawn = [[0.0; 2]; 8];
        let t0 = std::time::Instant::now();
        for k in 0..n / 16 {
            lanes.next_samples(k, &mut drawn);
            std::hint::black_box(&drawn);
        }
        println!("eight lanes at {level:?}: {:.2} ns per normal", t0.elapsed().as_secs_f64() / n as f64 * 1e9);
    }
}
