//! Bogacki–Shampine's third-order solution has global order 3: halving h divides the error by 2³ = 8.

use ftsmc_core::analytic::{HarmonicOscillator, RationalDecay};
use ftsmc_core::integrator::bs3_integrate;
use nalgebra::SVector;

/// Successive error ratios under step halving, from `n0` steps over `[0, t_end]`.
fn ratios<const N: usize>(mut solve: impl FnMut(f64, usize) -> SVector<f64, N>, exact: SVector<f64, N>, t_end: f64, n0: usize) -> Vec<f64> {
    let errors: Vec<f64> = (0..5)
        .map(|k| {
            let n = n0 << k;
            (solve(t_end / n as f64, n) - exact).norm()
        })
        .collect();
    errors.windows(2).map(|w| w[0] / w[1]).collect()
}

#[test]
fn harmonic_oscillator_error_ratio_is_eight() {
    let osc = HarmonicOscillator { omega: 2.0 };
    let t_end = 3.0;
    let r = ratios(|h, n| bs3_integrate(&mut osc.clone(), 0.0, SVector::<f64, 2>::new(1.0, 0.0), h, n), osc.exact(t_end), t_end, 40);
    for ratio in r {
        assert!((ratio - 8.0).abs() <= 0.15 * 8.0, "ratio {ratio}");
    }
}

#[test]
fn non_autonomous_problem_error_ratio_is_eight() {
    // Stage times enter: a wrong node c would show here as order < 3.
    let t_end = 2.0;
    let r = ratios(|h, n| bs3_integrate(&mut RationalDecay, 0.0, SVector::<f64, 1>::new(1.0), h, n), RationalDecay.exact(t_end), t_end, 20);
    for ratio in r {
        assert!((ratio - 8.0).abs() <= 0.15 * 8.0, "ratio {ratio}");
    }
}
