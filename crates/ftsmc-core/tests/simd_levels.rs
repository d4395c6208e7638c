//! A batch gives every run the numbers it gets alone, at every SIMD level this
//! CPU has (AVX-512, AVX2, portable), with full and partial batches (on AVX-512 a
//! batch is two halves of eight lanes, or one for up to eight runs) and with lanes that
//! diverge part way, a lane without noise, and the noise draw a sweep
//! shares between the controllers it compares.

use ftsmc_core::lanes::SimdLevel;
use ftsmc_core::params::Vocabulary;
use ftsmc_core::simulate::{run_batch_at, run_with, NoiseInput};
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
            if i % 8 == 2 {
                p.chi = 1e7; // diverges: |x1| passes x1_max, or the state stops being finite
                p.s_min = 1e-12;
            }
            if i == 3 || i == 9 {
                p.noise_amp = 0.0; // a lane without noise among seeded ones, in each half of a batch
            }
            p
        })
        .collect()
}

fn bits(m: &ftsmc_core::Metrics) -> Vec<u64> {
    m.values().iter().map(|x| x.to_bits()).collect()
}

#[test]
fn the_portable_level_gives_each_run_its_numbers_alone() {
    each_run_its_numbers_alone(SimdLevel::Portable);
}

#[test]
#[cfg_attr(not(host_avx2), ignore = "this CPU has no AVX2 and FMA (or FTSMC_SIMD caps it)")]
fn the_avx2_level_gives_each_run_its_numbers_alone() {
    assert_eq!(SimdLevel::Avx2.capped(), SimdLevel::Avx2);
    each_run_its_numbers_alone(SimdLevel::Avx2);
}

#[test]
#[cfg_attr(not(host_avx512), ignore = "this CPU has no AVX-512 (or FTSMC_SIMD caps it)")]
fn the_avx512_level_gives_each_run_its_numbers_alone() {
    assert_eq!(SimdLevel::Avx512.capped(), SimdLevel::Avx512);
    each_run_its_numbers_alone(SimdLevel::Avx512);
}

/// Every law and friction law, batches of 16, 11 and 5 runs at `level`: each run's metrics
/// and status bit for bit those of the run alone, with its own and with the shared noise draw.
fn each_run_its_numbers_alone(level: SimdLevel) {
    let mut diverged = 0;
    for &controller in ControllerKind::ALL {
        for friction in ["karnopp", "sign"] {
            for n in [16usize, 11, 5] {
                let ps = runs(n, friction);
                let noise: Vec<NoiseInput<'_>> = (0..n as u64).map(|i| NoiseInput::Seeded { seed: 9, run: i }).collect();
                let alone: Vec<_> = ps.iter().zip(&noise).map(|(p, z)| run_with(p, controller, *z, &mut ()).unwrap()).collect();
                diverged += alone.iter().filter(|(_, s)| *s != ftsmc_core::Status::Completed).count();
                {
                    // Batches as wide as the level runs them (16 on AVX-512, else 8).
                    let width = level.lanes_per_batch();
                    let batched = |noise: &[NoiseInput<'_>]| -> Vec<_> {
                        ps.chunks(width)
                            .zip(noise.chunks(width))
                            .flat_map(|(ps, noise)| run_batch_at(level, ps, controller, noise, None, None).unwrap())
                            .collect()
                    };
                    let batch = batched(&noise);
                    for (i, ((mb, sb), (ma, sa))) in batch.iter().zip(&alone).enumerate() {
                        assert_eq!(sb, sa, "{level:?} {controller:?} {friction} run {i}: status");
                        assert_eq!(bits(mb), bits(ma), "{level:?} {controller:?} {friction} run {i}: metrics");
                    }
                    // The draw a sweep shares between controllers gives the same numbers.
                    let keys: Vec<u64> = (0..n as u64).collect();
                    let normals = ftsmc_core::noise::standard_normals(9, &keys, ps[0].n_noise_samples(), level);
                    let shared: Vec<NoiseInput<'_>> = normals.iter().map(|v| NoiseInput::Normals(v)).collect();
                    let batch = batched(&shared);
                    for (i, ((mb, sb), (ma, sa))) in batch.iter().zip(&alone).enumerate() {
                        assert_eq!(sb, sa, "{level:?} {controller:?} {friction} run {i}: status, shared noise");
                        assert_eq!(bits(mb), bits(ma), "{level:?} {controller:?} {friction} run {i}: metrics, shared noise");
                    }
                }
            }
        }
    }
    assert!(diverged >= 4, "the FTSMC runs with chi = 1e7 diverge ({diverged})");
}
