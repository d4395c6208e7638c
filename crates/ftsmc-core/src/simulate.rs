//! One closed-loop run: plant + reference + noise + control law, integrated by BS3.
//!
//! The state is `y = (x1, x2, z)` with `z` the controller's state (MODEL.md
//! "Integration"). In `continuous` mode the law is evaluated inside `F` at
//! every stage, with the noise sample of the current step held; in `sampled`
//! mode it is evaluated once per `control_period` at the step start, `u` is
//! held until the next control instant, and `z` advances by one explicit
//! Euler step of the control period (the discrete integrator a
//! microcontroller runs).

use nalgebra::SVector;

use crate::controller::{ControlLaw, ControlRates, Ftsmc, Measurement, Pid};
use crate::error::Error;
use crate::friction::{FrictionLaw, Karnopp, SignFriction};
use crate::integrator::{bs3_step_with_k1, OdeSystem};
use crate::metrics::{Metrics, MetricsAccumulator};
use crate::noise::{sample_index, NoiseSource};
use crate::params::{ControllerKind, FrictionKind, Mode, Params};
use crate::plant::Plant;
use crate::reference::{Reference, ReferenceSample, Sinusoid};

/// The closed-loop state `(x1, x2, z)`.
pub type State = SVector<f64, 3>;

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Status {
    /// It reached `t_end`.
    Completed,
    /// Its state or output stopped being finite at time `t`; the run ends there.
    Diverged {
        /// Time of the first non-finite state or output (s).
        t: f64,
    },
}

/// Where a run's measurement noise comes from.
#[derive(Debug, Clone, Copy)]
pub enum NoiseInput<'a> {
    /// The seeded stream of run `run` under `seed` (off when `noise_amp·√noise_var = 0`).
    Seeded {
        /// The seed.
        seed: u64,
        /// The run's index within its sweep (0 for a single run).
        run: u64,
    },
    /// Explicit samples `(n1, n2)` in m and m/s, one per `noise_period`, used as they are.
    Given(&'a [[f64; 2]]),
}

/// One output sample, at a step start `t_n = n·h` (and at the final time).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// True position (m).
    pub x1: f64,
    /// True velocity (m/s).
    pub x2: f64,
    /// Control output applied (m).
    pub u: f64,
    /// The reference and its derivatives.
    pub reference: ReferenceSample,
    /// True tracking error `x1 − x1d` (m).
    pub e1: f64,
    /// Sliding surface (eq. 6, measured errors); NaN for the PID.
    pub s: f64,
    /// Fast terminal manifold (eq. 7); NaN for the PID.
    pub sigma: f64,
    /// The plant's true acceleration ẋ2 (m/s²).
    pub accel: f64,
}

/// Receives a run's samples as they are produced.
pub trait Recorder {
    /// One output sample.
    fn record(&mut self, sample: &Sample);
    /// Noise sample `k` as drawn (`k` counts up from 0).
    fn record_noise(&mut self, _k: usize, _n: [f64; 2]) {}
}

/// Records nothing: a run for its metrics alone.
impl Recorder for () {
    #[inline]
    fn record(&mut self, _sample: &Sample) {}
}

/// A run's full time series, one entry per output sample.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trajectory {
    /// Time (s).
    pub t: Vec<f64>,
    /// True position (m).
    pub x1: Vec<f64>,
    /// True velocity (m/s).
    pub x2: Vec<f64>,
    /// Control output (m).
    pub u: Vec<f64>,
    /// Reference position (m).
    pub x1d: Vec<f64>,
    /// Reference velocity (m/s).
    pub x2d: Vec<f64>,
    /// True tracking error (m).
    pub e1: Vec<f64>,
    /// Sliding surface s (NaN for the PID).
    pub s: Vec<f64>,
    /// Fast terminal manifold σ (NaN for the PID).
    pub sigma: Vec<f64>,
    /// True acceleration ẋ2 (m/s²).
    pub accel: Vec<f64>,
    /// Noise samples `(n1, n2)`, one per `noise_period` (empty when noise is off).
    pub noise: Vec<[f64; 2]>,
}

impl Trajectory {
    /// An empty trajectory with room for `n` samples.
    pub fn with_capacity(n: usize) -> Self {
        let v = || Vec::with_capacity(n);
        Trajectory { t: v(), x1: v(), x2: v(), u: v(), x1d: v(), x2d: v(), e1: v(), s: v(), sigma: v(), accel: v(), noise: Vec::new() }
    }
}

impl Recorder for Trajectory {
    fn record(&mut self, p: &Sample) {
        self.t.push(p.t);
        self.x1.push(p.x1);
        self.x2.push(p.x2);
        self.u.push(p.u);
        self.x1d.push(p.reference.x1d);
        self.x2d.push(p.reference.x2d);
        self.e1.push(p.e1);
        self.s.push(p.s);
        self.sigma.push(p.sigma);
        self.accel.push(p.accel);
    }

    fn record_noise(&mut self, _k: usize, n: [f64; 2]) {
        self.noise.push(n);
    }
}

/// A finished run: its time series, metrics and how it ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Simulation {
    /// The time series.
    pub trajectory: Trajectory,
    /// Metrics accumulated during the run.
    pub metrics: Metrics,
    /// Completed, or diverged at some time.
    pub status: Status,
}

/// What one evaluation of the closed loop gives.
#[derive(Debug, Clone, Copy)]
struct Evaluation {
    dy: State,
    u: f64,
    accel: f64,
    reference: ReferenceSample,
    rates: ControlRates,
}

/// The closed loop as an ODE system `ẏ = F(t, y)`.
struct ClosedLoop<C, F, R> {
    plant: Plant<F>,
    law: C,
    reference: R,
    /// The noise sample held over the current step.
    noise: [f64; 2],
    /// In sampled mode, the output held since the last control instant.
    held_u: Option<f64>,
}

impl<C: ControlLaw, F: FrictionLaw, R: Reference> ClosedLoop<C, F, R> {
    #[inline]
    fn evaluate(&self, t: f64, y: &State) -> Evaluation {
        let reference = self.reference.sample(t);
        let m = Measurement::new(y[0], y[1], self.noise, reference);
        match self.held_u {
            None => {
                let u = self.law.output(y[2], &m);
                let accel = self.plant.acceleration(t, y[0], y[1], u);
                let rates = self.law.rates(y[2], u, &m, accel);
                Evaluation { dy: State::new(y[1], accel, rates.z_dot), u, accel, reference, rates }
            }
            Some(u) => {
                let accel = self.plant.acceleration(t, y[0], y[1], u);
                let rates = ControlRates { z_dot: 0.0, s: f64::NAN, sigma: f64::NAN };
                Evaluation { dy: State::new(y[1], accel, 0.0), u, accel, reference, rates }
            }
        }
    }
}

impl<C: ControlLaw, F: FrictionLaw, R: Reference> OdeSystem<3> for ClosedLoop<C, F, R> {
    #[inline]
    fn rhs(&mut self, t: f64, y: &State) -> State {
        self.evaluate(t, y).dy
    }
}

fn check_given_noise(p: &Params, samples: &[[f64; 2]]) -> Result<(), Error> {
    let need = p.n_noise_samples();
    if samples.len() < need {
        return Err(Error::Noise {
            reason: format!(
                "it has {} rows; the run needs at least {need} (one per noise_period = {} s over [0, {}] s, both ends included)",
                samples.len(),
                p.noise_period,
                p.n_steps() as f64 * p.h
            ),
        });
    }
    if let Some(i) = samples[..need].iter().position(|r| !(r[0].is_finite() && r[1].is_finite())) {
        return Err(Error::Noise { reason: format!("row {i} is not finite: {:?}", samples[i]) });
    }
    Ok(())
}

/// Run the closed loop of `p` under `controller`, sending every sample to `recorder`.
///
/// Checks `p` first ([`Params::validate`]). Returns the metrics and how the run ended.
pub fn run_with<Rec: Recorder>(
    p: &Params,
    controller: ControllerKind,
    noise: NoiseInput<'_>,
    recorder: &mut Rec,
) -> Result<(Metrics, Status), Error> {
    p.validate()?;
    let source = match noise {
        NoiseInput::Seeded { seed, run } => NoiseSource::seeded(seed, run, p.noise_amp, p.noise_var),
        NoiseInput::Given(samples) => {
            check_given_noise(p, samples)?;
            NoiseSource::Given(samples)
        }
    };
    let reference = Sinusoid { amp: p.r_amp, omega: p.r_omega };
    Ok(match (controller, p.friction) {
        (ControllerKind::Ftsmc, FrictionKind::Karnopp) => run_loop(p, Ftsmc::new(p), karnopp(p), reference, source, recorder),
        (ControllerKind::Ftsmc, FrictionKind::Sign) => run_loop(p, Ftsmc::new(p), sign(p), reference, source, recorder),
        (ControllerKind::Pid, FrictionKind::Karnopp) => run_loop(p, Pid::new(p), karnopp(p), reference, source, recorder),
        (ControllerKind::Pid, FrictionKind::Sign) => run_loop(p, Pid::new(p), sign(p), reference, source, recorder),
    })
}

fn karnopp(p: &Params) -> Karnopp {
    Karnopp { mu_s: p.mu_s, mu_k: p.mu_k, v_tol: p.v_tol }
}

fn sign(p: &Params) -> SignFriction {
    SignFriction { mu_k: p.mu_k }
}

/// Run the closed loop of `p` under `controller` and keep its whole trajectory.
pub fn simulate(p: &Params, controller: ControllerKind, noise: NoiseInput<'_>) -> Result<Simulation, Error> {
    let mut trajectory = Trajectory::with_capacity(p.n_steps().min(1 << 24) + 1);
    let (metrics, status) = run_with(p, controller, noise, &mut trajectory)?;
    Ok(Simulation { trajectory, metrics, status })
}

fn run_loop<C: ControlLaw, F: FrictionLaw, R: Reference, Rec: Recorder>(
    p: &Params,
    law: C,
    friction: F,
    reference: R,
    mut source: NoiseSource<'_>,
    recorder: &mut Rec,
) -> (Metrics, Status) {
    let h = p.h;
    let n_steps = p.n_steps();
    let noise_on = !matches!(source, NoiseSource::Off);
    let sampled = p.mode == Mode::Sampled;
    let steps_per_control = p.steps_per_control();
    let control_period = steps_per_control as f64 * h;

    let mut cl = ClosedLoop { plant: Plant::new(p, friction), law, reference, noise: [0.0, 0.0], held_u: None };
    let mut acc = MetricsAccumulator::new(p.t_event, p.sigma_band, p.s_band);
    let mut y = State::new(p.x1_0, p.x2_0, 0.0);
    let mut next_noise = 0usize;
    let mut last_rates = ControlRates { z_dot: 0.0, s: f64::NAN, sigma: f64::NAN };
    let mut status = Status::Completed;

    for n in 0..=n_steps {
        let t = n as f64 * h;
        if noise_on {
            let k = sample_index(t, p.noise_period);
            while next_noise <= k {
                cl.noise = source.next_sample(next_noise);
                recorder.record_noise(next_noise, cl.noise);
                next_noise += 1;
            }
        }
        if sampled && n % steps_per_control == 0 {
            cl.held_u = None;
            let control = cl.evaluate(t, &y);
            cl.held_u = Some(control.u);
            last_rates = control.rates;
            y[2] += control_period * control.rates.z_dot;
        }
        let ev = cl.evaluate(t, &y);
        let rates = if sampled { last_rates } else { ev.rates };
        if !(ev.u.is_finite() && ev.accel.is_finite() && y[2].is_finite()) {
            status = Status::Diverged { t };
            break;
        }
        let e1 = y[0] - ev.reference.x1d;
        recorder.record(&Sample {
            t,
            x1: y[0],
            x2: y[1],
            u: ev.u,
            reference: ev.reference,
            e1,
            s: rates.s,
            sigma: rates.sigma,
            accel: ev.accel,
        });
        acc.push(t, e1, ev.u, rates.s, rates.sigma);
        if n == n_steps {
            break;
        }
        let y_next = bs3_step_with_k1(&mut cl, t, &y, h, &ev.dy);
        if !y_next.iter().all(|v| v.is_finite()) {
            status = Status::Diverged { t: (n + 1) as f64 * h };
            break;
        }
        y = y_next;
    }
    (acc.finish(status == Status::Completed), status)
}
