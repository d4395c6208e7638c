fn main() {
    let n: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(3_200_000);
    {
        let mut s = ftsmc_core::noise::NormalStream::new(1, 0, 0);
        let mut words = 0u64;
        for _ in 0..n { ftsmc_core::noise::ziggurat::standard_normal(&mut || { words += 1; s.next_u64() }); }
        eprintln!("words per normal: {:.5}", words as f64 / n as f64);
    }
    let mut s = ftsmc_core::noise::NormalStream::new(1, 0, 0);
    let t0 = std::time::Instant::now();
    let mut acc = 0.0;
    for _ in 0..n { acc += s.next_normal(); }
    let dt = t0.elapsed().as_secs_f64();
    eprintln!("{n} normals in {:.4} s: {:.2} ns each ({acc})", dt, dt / n as f64 * 1e9);
    let mut s = ftsmc_core::noise::NormalStream::new(1, 0, 0);
    let t0 = std::time::Instant::now();
    let mut x = 0u64;
    for _ in 0..n { x ^= s.next_u64(); }
    let dt = t0.elapsed().as_secs_f64();
    eprintln!("{n} u64 in {:.4} s: {:.2} ns each ({x})", dt, dt / n as f64 * 1e9);
    // 16 streams interleaved, like a batch
    let mut ss: Vec<_> = (0..16).map(|i| ftsmc_core::noise::NormalStream::new(1, i, 0)).collect();
    let t0 = std::time::Instant::now();
    for _ in 0..n/16 { for s in ss.iter_mut() { std::hint::black_box(s.next_normal()); } }
    let dt = t0.elapsed().as_secs_f64();
    eprintln!("16 interleaved: {:.2} ns each ({acc})", dt / n as f64 * 1e9);
    for level in [ftsmc_core::simulate::SimdLevel::Avx512, ftsmc_core::simulate::SimdLevel::Avx2, ftsmc_core::simulate::SimdLevel::Portable] {
        use ftsmc_core::noise::{NoiseLanes, NoiseSource};
        let sources: Vec<_> = (0..8).map(|i| NoiseSource::seeded(1, i, 0.001, 0.2)).collect();
        let mut lanes = NoiseLanes::new(sources, level);
        let t0 = std::time::Instant::now();
        let mut d = [[0.0; 2]; 8]; for k in 0..n / 16 { lanes.next_samples(k, &mut d); std::hint::black_box(&d); }
        let dt = t0.elapsed().as_secs_f64();
        eprintln!("NoiseLanes {level:?}: {:.2} ns per normal ({acc})", dt / n as f64 * 1e9);
        let mut st = ftsmc_core::noise::chacha8::ChaCha8Streams::new(level);
        for s in 0..16 { st.set(s, [s as u8; 32], 0); }
        let t0 = std::time::Instant::now();
        for _ in 0..n / 16 { for s in 0..16 { x ^= st.next_u64(s); } }
        let dt = t0.elapsed().as_secs_f64();
        eprintln!("ChaCha8Streams {level:?}: {:.2} ns per u64 ({x})", dt / n as f64 * 1e9);
        let t0 = std::time::Instant::now();
        for _ in 0..n / 128 { st.refill(); for s in 0..16 { x ^= st.next_u64(s); } }
        let dt = t0.elapsed().as_secs_f64();
        eprintln!("refill {level:?}: {:.2} ns per refill ({x})", dt / (n / 128) as f64 * 1e9);
        #[cfg(target_arch = "x86_64")]
        if level == ftsmc_core::simulate::SimdLevel::Avx512 {
            let t0 = std::time::Instant::now();
            for _ in 0..n / 16 { std::hint::black_box(unsafe { st.next_u64_each_avx512() }); }
            let dt = t0.elapsed().as_secs_f64();
            eprintln!("each {level:?}: {:.2} ns per call of 16", dt / (n / 16) as f64 * 1e9);
            let t0 = std::time::Instant::now();
            for _ in 0..n / 16 { unsafe { let f = st.next_u64_each_avx512(); std::hint::black_box(ftsmc_core::noise::ziggurat::standard_normals_avx512(f, &mut |s| st.next_u64(s))); } }
            let dt = t0.elapsed().as_secs_f64();
            eprintln!("each+normals {level:?}: {:.2} ns per call of 16", dt / (n / 16) as f64 * 1e9);
        }
    }
}
#[allow(dead_code)]
fn unused() {}
