//! Karnopp friction: a mass under |F_a| < μ_s·m·g stays stuck; above it, it breaks away.

use ftsmc_core::friction::{FrictionLaw, Karnopp, SignFriction};
use ftsmc_core::integrator::{bs3_integrate, OdeSystem};
use ftsmc_core::params::Params;
use ftsmc_core::plant::Plant;
use nalgebra::SVector;

/// The plant alone with the base held at a constant displacement `u`.
struct HeldBase<F> {
    plant: Plant<f64, F>,
    u: f64,
}

impl<F: FrictionLaw<f64>> OdeSystem<2> for HeldBase<F> {
    fn rhs(&mut self, t: f64, y: &SVector<f64, 2>) -> SVector<f64, 2> {
        SVector::<f64, 2>::new(y[1], self.plant.acceleration(t, y[0], y[1], self.u))
    }
}

fn plant<F: FrictionLaw<f64>>(friction: F) -> Plant<f64, F> {
    let p = Params { d_amp: 0.0, ..Default::default() };
    Plant::new(&p, friction)
}

fn karnopp() -> Karnopp {
    let p = Params::default();
    Karnopp { mu_s: p.mu_s, mu_k: p.mu_k, v_tol: p.v_tol }
}

/// Base displacement whose spring force is `fraction` of the static limit μ_s·m·g.
fn base_for(fraction: f64) -> f64 {
    let p = Params::default();
    fraction * p.mu_s * p.mass0() * p.g / p.k
}

#[test]
fn below_the_static_limit_the_mass_stays_stuck() {
    for fraction in [0.0, 0.3, 0.99, -0.99] {
        let mut sys = HeldBase { plant: plant(karnopp()), u: base_for(fraction) };
        let y = bs3_integrate(&mut sys, 0.0, SVector::<f64, 2>::zeros(), 0.01, 500);
        assert_eq!(y, SVector::<f64, 2>::zeros(), "fraction {fraction}: moved to {y:?}");
    }
}

#[test]
fn above_the_static_limit_the_mass_breaks_away() {
    for fraction in [1.01, 1.5, -1.2] {
        let mut sys = HeldBase { plant: plant(karnopp()), u: base_for(fraction) };
        let y = bs3_integrate(&mut sys, 0.0, SVector::<f64, 2>::zeros(), 0.01, 5);
        // F_a = −k·u pushes the mass against the sign of u.
        assert!(y[1].abs() > karnopp().v_tol, "fraction {fraction}: x2 = {}", y[1]);
        assert_eq!(y[0].signum(), -fraction.signum());
    }
}

#[test]
fn sliding_friction_is_kinetic_and_opposes_motion() {
    let p = Params::default();
    let pl = plant(karnopp());
    let m = pl.mass0;
    let f = pl.friction.force(0.5, 0.0, m, p.g);
    assert_eq!(f, -p.mu_k * m * p.g);
    assert_eq!(pl.friction.force(-0.5, 3.0, m, p.g), p.mu_k * m * p.g);
    // The sign law applies μ_k even at rest: nothing sticks, a force below μ_s·m·g moves the mass.
    let mut sys = HeldBase { plant: plant(SignFriction { mu_k: p.mu_k }), u: base_for(0.8) };
    let y = bs3_integrate(&mut sys, 0.0, SVector::<f64, 2>::zeros(), 0.01, 5);
    assert!(y[0] < 0.0);
}

#[test]
fn a_nan_force_is_not_clamped_into_a_number() {
    let f = karnopp().force(0.0, f64::NAN, 1.0, 9.8);
    assert!(f.is_nan());
}
