//! Criterion: one 40 s closed-loop run (4,000 BS3 steps, 12,000 closed-loop evaluations) on one core.
//!
//! `cargo bench` (release profile). `metrics_only` is the path a sweep takes;
//! `with_trajectory` also stores the ten time series a `simulate` returns.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use ftsmc_core::{run_with, simulate, ControllerKind, NoiseInput, PaperRun};

fn single_run(c: &mut Criterion) {
    let mut group = c.benchmark_group("single_run_40s");
    for (run, controller) in [
        (PaperRun::Nominal, ControllerKind::Ftsmc),
        (PaperRun::NoisyMass, ControllerKind::Ftsmc),
        (PaperRun::NoisyMass, ControllerKind::Pid),
    ] {
        let p = run.params();
        let id = format!("{}/{}", run.name(), controller.name());
        group.bench_function(format!("metrics_only/{id}"), |b| {
            b.iter(|| run_with(black_box(&p), controller, NoiseInput::Seeded { seed: 1, run: 0 }, &mut ()).unwrap())
        });
        group.bench_function(format!("with_trajectory/{id}"), |b| {
            b.iter(|| simulate(black_box(&p), controller, NoiseInput::Seeded { seed: 1, run: 0 }).unwrap())
        });
    }
    group.finish();
}

criterion_group!(benches, single_run);
criterion_main!(benches);
