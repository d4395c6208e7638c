//! A batch gives every run the numbers it gets alone, at every SIMD level this
//! CPU has (AVX-512, AVX2, portable), with full and partial batches and with
//! lanes that diverge part way.

use ftsmc_core::simulate::{run_batch_at, run_with, NoiseInput, SimdLevel};
use ftsmc_core::{ControllerKind, PaperRun, Params, Value};

fn runs(n: usize, friction: &str) -> Vec<Params> {
    (0..n)
        .map(|i| {
            let mut p = PaperRun::NoisyMass.params();
            p.t_end = 8.0;
            p.t_event = 4.0;
            p.m_c = 0.6 + 0.1 * i as f64;
            p.chi = 0.5 + 1.5 * i as f64;
            p.set("friction", Value::Choice(friction.into())).unwrap();
            if i == 2 {
                p.chi = 1e7; // diverges: |x1| passes x1_max, or the state stops being finite
                p.s_min = 1e-12;
            }
            p
        })
        .collect()
}

fn bits(m: &ftsmc_core::Metrics) -> Vec<u64> {
    m.values().iter().map(|x| x.to_bits()).collect()
}

#[test]
fn every_level_gives_each_run_its_numbers_alone() {
    let mut diverged = 0;
    for controller in [ControllerKind::Ftsmc, ControllerKind::Pid] {
        for friction in ["karnopp", "sign"] {
            for n in [8usize, 5] {
                let ps = runs(n, friction);
                let noise: Vec<NoiseInput<'_>> = (0..n as u64).map(|i| NoiseInput::Seeded { seed: 9, run: i }).collect();
                let alone: Vec<_> = ps.iter().zip(&noise).map(|(p, z)| run_with(p, controller, *z, &mut ()).unwrap()).collect();
                diverged += alone.iter().filter(|(_, s)| *s != ftsmc_core::Status::Completed).count();
                for level in [SimdLevel::Avx512, SimdLevel::Avx2, SimdLevel::Portable] {
                    let batch = run_batch_at(level, &ps, controller, &noise, None, None).unwrap();
                    for (i, ((mb, sb), (ma, sa))) in batch.iter().zip(&alone).enumerate() {
                        assert_eq!(sb, sa, "{level:?} {controller:?} {friction} run {i}: status");
                        assert_eq!(bits(mb), bits(ma), "{level:?} {controller:?} {friction} run {i}: metrics");
                    }
                }
            }
        }
    }
    assert!(diverged >= 4, "the FTSMC runs with chi = 1e7 diverge ({diverged})");
}
