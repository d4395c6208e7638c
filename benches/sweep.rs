//! Criterion: a 10,000-run sweep (the paper's gains over m_c and d_amp, FTSMC and PID,
//! 40 s runs) on one and on two threads — the scaling figure is their ratio.
//!
//! `cargo bench --bench sweep` (release profile; about two minutes).

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use ftsmc_core::sweep::Sweep;

const SPEC: &str = r#"
    run = "noisy_mass"
    controllers = ["ftsmc", "pid"]
    samples = 5000
    seed = 1
    [[axes]]
    name = "m_c"
    uniform = [0.6, 1.2]
    [[axes]]
    name = "d_amp"
    uniform = [0.0, 10.0]
"#;

fn sweep_10k(c: &mut Criterion) {
    let sweep = Sweep::from_toml(SPEC).expect("valid spec");
    assert_eq!(sweep.n_runs, 10_000);
    let mut group = c.benchmark_group("sweep_10k_runs");
    group.sample_size(10);
    for threads in [1usize, 2] {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool");
        group.bench_function(format!("threads_{threads}"), |b| {
            b.iter(|| black_box(sweep.run_range(0, sweep.n_runs, &pool).expect("no panic")).len())
        });
    }
    group.finish();
}

criterion_group!(benches, sweep_10k);
criterion_main!(benches);
