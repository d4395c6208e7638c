//! Throughput of the measurement-noise draw: one run's stream, a batch's sixteen
//! streams at each SIMD level, and the draw a sweep shares between its controllers
//! (`standard_normals`, then read back scaled by a batch)
//! (`cargo run --release -p ftsmc-core --example noise_speed`).
use ftsmc_core::lanes::SimdLevel;
use ftsmc_core::noise::{NoiseChannel, NoiseLanes, NoiseSource};

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(3_200_000);
    let mut stream = NoiseChannel::new(1, 0, 0);
    let t0 = std::time::Instant::now();
    for _ in 0..n {
        std::hint::black_box(stream.next_normal());
    }
    println!("one stream: {:.2} ns per normal", t0.elapsed().as_secs_f64() / n as f64 * 1e9);
    for level in [SimdLevel::Avx512, SimdLevel::Avx2, SimdLevel::Portable] {
        let sources: Vec<_> = (0..8).map(|i| NoiseSource::seeded(1, i, 0.001 * 0.2f64.sqrt())).collect();
        let mut lanes = NoiseLanes::new(sources, level.capped());
        let mut drawn = [[0.0; 2]; 8];
        let t0 = std::time::Instant::now();
        for k in 0..n / 16 {
            lanes.next_samples(k, &mut drawn);
            std::hint::black_box(&drawn);
        }
        println!("eight lanes at {level:?}: {:.2} ns per normal", t0.elapsed().as_secs_f64() / n as f64 * 1e9);
    }
    // The shared draw of a sweep's task: 16 runs of 4,001 samples, then one batch reading it back.
    let level = ftsmc_core::lanes::SimdLevel::detect();
    let runs: Vec<u64> = (0..16).collect();
    let samples = 4001;
    let tasks = (n / (32 * samples)).max(1);
    let t0 = std::time::Instant::now();
    let mut normals = Vec::new();
    for _ in 0..tasks {
        normals = ftsmc_core::noise::standard_normals(1, &runs, samples, level);
        std::hint::black_box(&normals);
    }
    let drawn_s = t0.elapsed().as_secs_f64();
    let t0 = std::time::Instant::now();
    for _ in 0..tasks {
        let mut lanes = NoiseLanes::new(normals.iter().map(|v| NoiseSource::scaled(v, 0.001 * 0.2f64.sqrt())).collect(), level);
        let mut drawn = [[0.0; 2]; 16];
        for k in 0..samples {
            lanes.next_samples(k, &mut drawn);
            std::hint::black_box(&drawn);
        }
    }
    let read_s = t0.elapsed().as_secs_f64();
    let per = (tasks * 32 * samples) as f64;
    println!(
        "shared draw at {level:?}: {:.2} ns per normal drawn, {:.2} ns per normal read back scaled",
        drawn_s / per * 1e9,
        read_s / per * 1e9
    );
}
