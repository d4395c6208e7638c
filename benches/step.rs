//! Criterion: one `Controller::step` of each law (the deployable, no-std law), on one core.
//!
//! `cargo bench --bench step`. Each iteration steps one controller once, at a new instant of a
//! slow sine, so the law sees a realistic measurement; the reference's sin and cos are part of it.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use ftsmc_core::params::AccelSource;
use ftsmc_core::step::Controller;
use ftsmc_core::{ControllerKind, Params};

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("controller_step");
    let gains = Params { accel: AccelSource::Model, ..Params::default() };
    for &law in ControllerKind::ALL {
        let mut controller = Controller::new(law, &gains, 0.01).unwrap();
        let mut k = 0u32;
        group.bench_function(law.name(), |b| {
            b.iter(|| {
                k = k.wrapping_add(1);
                let t = f64::from(k % 4000) * 0.01;
                let x1m = 0.02 * (t * 0.9).sin();
                black_box(controller.step(black_box(t), black_box(x1m), black_box(0.0), f64::NAN))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
