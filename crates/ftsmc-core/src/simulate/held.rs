//! The plant alone, advanced by BS3 with the input held: how a user closes the loop in
//! their own code (hardware-in-the-loop tests) against the simulator's plant.
//!
//! With the same `u` held over each step of size `h`, [`HeldInputPlant::step`] performs,
//! on `(x1, x2)`, exactly the operations the closed loop performs on them in `mode =
//! "sampled"` (where `ż = 0` inside a step), so a loop of it and [`crate::step::Controller`]
//! reproduces sampled-mode simulation bit for bit.

use nalgebra::SVector;

use crate::error::Error;
use crate::friction::{FrictionLaw, WithFriction};
use crate::integrator::{bs3_step, OdeSystem};
use crate::params::{Params, Value, Vocabulary, VOCABULARY};
use crate::plant::Plant;

/// The plant of a [`Params`], its state `(x1, x2)` and its clock.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldInputPlant {
    params: Params,
    x: [f64; 2],
    /// Time at the last change of step size.
    t0: f64,
    /// Steps of size `dt` since `t0`.
    steps: u64,
    dt: f64,
}

/// Whether the plant reads the parameters of vocabulary group `group`: the plant's, the
/// mass step's, the disturbance's and the initial state.
pub fn plant_reads(group: &str) -> bool {
    matches!(group, "plant" | "mass step" | "disturbance" | "initial state")
}

/// The parameters [`HeldInputPlant`] reads, in vocabulary order.
pub fn plant_parameters() -> Vec<&'static str> {
    VOCABULARY.iter().filter(|p| plant_reads(p.group)).map(|p| p.name).collect()
}

impl HeldInputPlant {
    /// The plant of `p` at its initial state `(x1_0, x2_0)`, at `t = 0`.
    pub fn new(p: &Params) -> Result<Self, Error> {
        p.validate()?;
        Ok(HeldInputPlant { params: p.clone(), x: [p.x1_0, p.x2_0], t0: 0.0, steps: 0, dt: f64::NAN })
    }

    /// The plant of `base` with `set` applied, refusing a name the plant does not read (a
    /// controller gain has no effect on it: it is an error, not ignored).
    pub fn with_overrides(base: &Params, set: &[(String, Value)]) -> Result<Self, Error> {
        let reads = plant_parameters();
        let mut p = base.clone();
        for (name, value) in set {
            if !reads.contains(&name.as_str()) {
                return Err(Error::unknown_name("plant parameter", name, &reads));
            }
            p.set(name, value.clone())?;
        }
        HeldInputPlant::new(&p)
    }

    /// Its parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The time (s): `t0 + n·dt` over the `n` steps since the step size last changed, as the
    /// simulator's grid `n·h` is (no sum of rounded steps).
    pub fn t(&self) -> f64 {
        if self.steps == 0 {
            self.t0
        } else {
            self.t0 + self.steps as f64 * self.dt
        }
    }

    /// The state `(x1, x2)` (m, m/s).
    pub fn state(&self) -> [f64; 2] {
        self.x
    }

    /// Set the state (m, m/s), keeping the time.
    pub fn set_state(&mut self, x: [f64; 2]) {
        self.x = x;
    }

    /// The acceleration `ẋ2` (m/s²) under input `u` (m) at the current time and state.
    pub fn acceleration(&self, u: f64) -> f64 {
        let p = &self.params;
        p.friction.with_friction::<f64, _>(core::slice::from_ref(p), Acceleration { p, t: self.t(), x: self.x, u })
    }

    /// Advance by one BS3 step of size `dt` (s) with `u` (m) held: the new `(x1, x2)`.
    pub fn step(&mut self, u: f64, dt: f64) -> Result<[f64; 2], Error> {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(Error::out_of_range("dt", dt, "a finite number > 0"));
        }
        if !u.is_finite() {
            return Err(Error::out_of_range("u", u, "a finite number"));
        }
        let t = self.t();
        if dt != self.dt {
            (self.t0, self.steps, self.dt) = (t, 0, dt);
        }
        let p = &self.params;
        let next = p.friction.with_friction::<f64, _>(core::slice::from_ref(p), Step { p, t, y: SVector::from(self.x), u, dt });
        self.x = [next[0], next[1]];
        self.steps += 1;
        Ok(self.x)
    }
}

/// The plant's `(ẋ1, ẋ2) = (x2, ẋ2(t, x, u))` with `u` held.
struct HeldInput<F> {
    plant: Plant<f64, F>,
    u: f64,
}

impl<F: FrictionLaw<f64>> OdeSystem<2, f64> for HeldInput<F> {
    #[inline]
    fn rhs(&mut self, t: f64, y: &SVector<f64, 2>) -> SVector<f64, 2> {
        SVector::from([y[1], self.plant.acceleration(t, y[0], y[1], self.u)])
    }
}

/// One BS3 step of [`HeldInput`], once the friction law is chosen.
struct Step<'a> {
    p: &'a Params,
    t: f64,
    y: SVector<f64, 2>,
    u: f64,
    dt: f64,
}

impl WithFriction<f64> for Step<'_> {
    type Output = SVector<f64, 2>;
    fn call<F: FrictionLaw<f64>>(self, friction: F) -> Self::Output {
        let mut system = HeldInput { plant: Plant::new(self.p, friction), u: self.u };
        bs3_step(&mut system, self.t, &self.y, self.dt)
    }
}

/// The acceleration at one instant, once the friction law is chosen.
struct Acceleration<'a> {
    p: &'a Params,
    t: f64,
    x: [f64; 2],
    u: f64,
}

impl WithFriction<f64> for Acceleration<'_> {
    type Output = f64;
    fn call<F: FrictionLaw<f64>>(self, friction: F) -> f64 {
        Plant::new(self.p, friction).acceleration(self.t, self.x[0], self.x[1], self.u)
    }
}
