//! One closed-loop run: plant + reference + noise + control law, integrated by BS3.
//!
//! The state is `y = (x1, x2, z)` with `z` the controller's state (MODEL.md
//! "Integration"). In `continuous` mode the law is evaluated inside `F` at
//! every stage, with the noise sample of the current step held; in `sampled`
//! mode it is evaluated once per `control_period` at the step start, `u` is
//! held until the next control instant, and `z` advances by one explicit
//! Euler step of the control period (the discrete integrator a
//! microcontroller runs).
//!
//! The loop is written once over [`Real`]: [`simulate`] runs it on `f64`, and
//! [`run_batch`] runs up to [`lanes_per_batch`] runs that share a time grid side by side
//! in lanes ([`F64x8`], or a [`Pair`] of them on AVX-512) — with, per lane, the very
//! operations of the `f64` path.

use nalgebra::SVector;

use crate::controller::{ControlLaw, ControlRates, Ftsmc, Measurement, Pid};
use crate::error::Error;
use crate::friction::{FrictionLaw, Karnopp, SignFriction};
use crate::grid::TimeGrid;
use crate::integrator::{bs3_step_with_k1, OdeSystem};
use crate::lanes::{per_lane, F64x8, Pair, Real};
use crate::math::{pow_kernel, sin};
use crate::metrics::{Metrics, MetricsLanes};
use crate::noise::{sample_index, NoiseLanes, NoiseSource};
use crate::params::{AccelSource, ControllerKind, FrictionKind, Mode, Params, PhiSdot};
use crate::plant::Plant;
use crate::reference::{Reference, ReferenceSample, Sinusoid};

/// The closed-loop state `(x1, x2, z)`.
pub type State<T = f64> = SVector<T, 3>;

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Status {
    /// It reached `t_end`.
    Completed,
    /// Its state or output stopped being finite, or |x1| passed `x1_max`, at time `t`; the run ends there.
    Diverged {
        /// Time of the first non-finite (or out-of-bound) state or output (s).
        t: f64,
    },
    /// Its recorder asked it to stop (an interrupt), at time `t`; the run ends there.
    Stopped {
        /// Time of the step at which it stopped (s).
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
    /// Standard normal samples, one pair per `noise_period`, scaled by `noise_amp·√noise_var`
    /// as the seeded stream's are: how a sweep hands one draw of a sample point's noise
    /// ([`crate::noise::standard_normals`]) to every controller it compares there.
    Normals(&'a [[f64; 2]]),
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
    /// Whether [`Recorder::record`] and [`Recorder::record_noise`] do anything (`false` skips building the samples).
    const RECORDS: bool = true;
    /// One output sample.
    fn record(&mut self, sample: &Sample);
    /// Noise sample `k` as drawn (`k` counts up from 0).
    fn record_noise(&mut self, _k: usize, _n: [f64; 2]) {}
    /// Asked every [`STOP_CHECK_STEPS`] steps; `false` ends the run with [`Status::Stopped`]
    /// (how an interactive caller honours Ctrl-C during a long run).
    fn keep_going(&mut self) -> bool {
        true
    }
}

/// How often, in steps, a run asks its recorders whether to keep going.
pub const STOP_CHECK_STEPS: usize = 1 << 16;

/// Records nothing: a run for its metrics alone.
impl Recorder for () {
    const RECORDS: bool = false;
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
struct Evaluation<T> {
    dy: State<T>,
    u: T,
    accel: T,
    reference: ReferenceSample<T>,
    rates: ControlRates<T>,
}

/// The closed loop as an ODE system `ẏ = F(t, y)`.
struct ClosedLoop<'g, T, C, F, R> {
    /// Shared sines and cosines, if a sweep provided them.
    grid: Option<&'g TimeGrid>,
    /// The step being integrated (to look stage times up in `grid`).
    step: usize,
    plant: Plant<T, F>,
    law: C,
    reference: R,
    /// The noise sample held over the current step.
    noise: [T; 2],
    /// In sampled mode, the output held since the last control instant.
    held_u: Option<T>,
}

impl<T: Real, C: ControlLaw<T>, F: FrictionLaw<T>, R: Reference<T>> ClosedLoop<'_, T, C, F, R> {
    #[inline(always)]
    fn evaluate(&self, t: f64, y: &State<T>) -> Evaluation<T> {
        let shared = self.grid.and_then(|g| g.at(self.step, t));
        let (reference, sin_d) = match shared {
            Some([sr, cr, sd]) => (self.reference.sample_with(t, (sr, cr)), sd),
            None => (self.reference.sample(t), sin(self.plant.d_omega * t)),
        };
        let m = Measurement::new(y[0], y[1], self.noise, reference);
        match self.held_u {
            None => {
                let u = self.law.output(y[2], &m);
                let accel = self.plant.acceleration_with(t, sin_d, y[0], y[1], u);
                let rates = self.law.rates(y[2], u, &m, accel);
                Evaluation { dy: State::new(y[1], accel, rates.z_dot), u, accel, reference, rates }
            }
            Some(u) => {
                let accel = self.plant.acceleration_with(t, sin_d, y[0], y[1], u);
                let nan = T::splat(f64::NAN);
                let rates = ControlRates { z_dot: T::splat(0.0), s: nan, sigma: nan };
                Evaluation { dy: State::new(y[1], accel, T::splat(0.0)), u, accel, reference, rates }
            }
        }
    }
}

impl<T: Real, C: ControlLaw<T>, F: FrictionLaw<T>, R: Reference<T>> OdeSystem<3, T> for ClosedLoop<'_, T, C, F, R> {
    #[inline(always)]
    fn rhs(&mut self, t: f64, y: &State<T>) -> State<T> {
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

fn noise_source<'a>(p: &Params, noise: NoiseInput<'a>) -> Result<NoiseSource<'a>, Error> {
    Ok(match noise {
        NoiseInput::Seeded { seed, run } => NoiseSource::seeded(seed, run, p.noise_scale()),
        NoiseInput::Given(samples) => {
            check_given_noise(p, samples)?;
            NoiseSource::Given(samples)
        }
        NoiseInput::Normals(normals) => {
            check_given_noise(p, normals)?;
            NoiseSource::scaled(normals, p.noise_scale())
        }
    })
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
    let source = noise_source(p, noise)?;
    let noise = NoiseLanes::new(vec![source], simd_level());
    let mut out = dispatch::<f64, Rec>(core::slice::from_ref(p), controller, noise, core::slice::from_mut(recorder), None);
    Ok(out.pop().expect("one run in, one out"))
}

/// Run the closed loop of `p` under `controller` and keep its whole trajectory.
pub fn simulate(p: &Params, controller: ControllerKind, noise: NoiseInput<'_>) -> Result<Simulation, Error> {
    let mut trajectory = Trajectory::with_capacity(p.n_steps().min(1 << 24) + 1);
    let (metrics, status) = run_with(p, controller, noise, &mut trajectory)?;
    Ok(Simulation { trajectory, metrics, status })
}

/// What runs must share to go through one batch: the time grid, the noise and
/// control periods, the reference's and disturbance's frequencies and every choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct BatchKey([u64; 10]);

impl BatchKey {
    /// The key of `p` under `controller`.
    pub fn of(p: &Params, controller: ControllerKind) -> Self {
        BatchKey([
            p.h.to_bits(),
            p.n_steps() as u64,
            p.noise_period.to_bits(),
            p.r_omega.to_bits(),
            p.d_omega.to_bits(),
            p.friction as u64,
            (p.accel as u64) << 8 | p.phi_sdot as u64,
            p.mode as u64,
            p.steps_per_control() as u64,
            controller as u64,
        ])
    }

    /// The key with the controller left out: what the batches of the controllers compared
    /// at the same sample points share (their time grid, and their noise if the noise keys match).
    pub fn without_controller(self) -> Self {
        let mut key = self.0;
        key[9] = u64::MAX;
        BatchKey(key)
    }
}

/// Run up to [`lanes_per_batch`] checked runs that share a [`BatchKey`] side by side, for
/// their metrics, looking sines and cosines up in `grid` (built from any of them) when given.
///
/// Each run's metrics and status are bit-identical to [`run_with`] on it alone.
/// Panics if the runs do not share a key or there are more than `lanes_per_batch`
/// (callers group them).
pub fn run_batch(
    ps: &[Params],
    controller: ControllerKind,
    noise: &[NoiseInput<'_>],
    grid: Option<&TimeGrid>,
) -> Result<Vec<(Metrics, Status)>, Error> {
    run_batch_at(simd_level(), ps, controller, noise, grid, None)
}

/// A recorder that records nothing and stops its run once the flag is set:
/// how a sweep's caller stops long runs already under way (Ctrl-C).
#[derive(Debug, Clone, Copy)]
pub struct StopFlag<'a>(pub &'a std::sync::atomic::AtomicBool);

impl Recorder for StopFlag<'_> {
    const RECORDS: bool = false;
    #[inline]
    fn record(&mut self, _sample: &Sample) {}
    fn keep_going(&mut self) -> bool {
        !self.0.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// [`run_batch`] at a given [`SimdLevel`] (capped to what this CPU has): the same numbers
/// at every level, which the tests check.
pub fn run_batch_at(
    level: SimdLevel,
    ps: &[Params],
    controller: ControllerKind,
    noise: &[NoiseInput<'_>],
    grid: Option<&TimeGrid>,
    stop: Option<&std::sync::atomic::AtomicBool>,
) -> Result<Vec<(Metrics, Status)>, Error> {
    let level = capped(level);
    assert!(!ps.is_empty() && ps.len() <= lanes_per_batch(level) && ps.len() == noise.len());
    let key = BatchKey::of(&ps[0], controller);
    assert!(ps.iter().all(|p| BatchKey::of(p, controller) == key), "a batch shares its BatchKey");
    let mut sources = Vec::with_capacity(ps.len());
    for (p, n) in ps.iter().zip(noise) {
        p.validate()?;
        sources.push(noise_source(p, *n)?);
    }
    let sources = NoiseLanes::new(sources, level);
    let never = std::sync::atomic::AtomicBool::new(false);
    let mut recorders = vec![StopFlag(stop.unwrap_or(&never)); ps.len()];
    #[cfg(target_arch = "x86_64")]
    match level {
        // SAFETY: `simd_level` found the CPU supports the features each path is compiled for.
        // Up to eight runs fill one half: the other would compute copies of the last run.
        SimdLevel::Avx512 if ps.len() <= F64x8::LANES => {
            return Ok(unsafe { dispatch_avx512::<F64x8, _>(ps, controller, sources, &mut recorders, grid) })
        }
        SimdLevel::Avx512 => return Ok(unsafe { dispatch_avx512::<Pair<F64x8>, _>(ps, controller, sources, &mut recorders, grid) }),
        SimdLevel::Avx2 => return Ok(unsafe { dispatch_avx2(ps, controller, sources, &mut recorders, grid) }),
        SimdLevel::Portable => {}
    }
    Ok(dispatch::<F64x8, StopFlag<'_>>(ps, controller, sources, &mut recorders, grid))
}

/// How many runs a batch holds at `level` (capped to this CPU): sixteen on AVX-512, as
/// two halves of eight whose dependency chains the core overlaps ([`Pair`]); eight
/// elsewhere, where two halves need more registers than there are and run slower.
/// Only the speed depends on it: each run's numbers are those it gets alone.
pub fn lanes_per_batch(level: SimdLevel) -> usize {
    match capped(level) {
        SimdLevel::Avx512 => Pair::<F64x8>::LANES,
        SimdLevel::Avx2 | SimdLevel::Portable => F64x8::LANES,
    }
}

/// The most runs a batch holds at any level ([`lanes_per_batch`]).
pub const MAX_LANES_PER_BATCH: usize = <Pair<F64x8> as Real>::LANES;

/// The widest instruction set the batch path uses on this CPU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimdLevel {
    /// AVX-512 F/DQ/VL: one register holds eight lanes, a batch is two of them.
    Avx512,
    /// AVX2 and FMA: two registers per eight lanes.
    Avx2,
    /// Whatever the compile target allows.
    Portable,
}

/// `level`, or the best level this CPU has (and `FTSMC_SIMD` allows) if that is lower.
pub fn capped(level: SimdLevel) -> SimdLevel {
    match (level, simd_level()) {
        (_, SimdLevel::Portable) | (SimdLevel::Portable, _) => SimdLevel::Portable,
        (SimdLevel::Avx512, SimdLevel::Avx2) => SimdLevel::Avx2,
        (wanted, _) => wanted,
    }
}

/// The [`SimdLevel`] batches run at: the best the CPU has, capped by the environment
/// variable `FTSMC_SIMD` (`avx2` or `portable`; for benchmarks and as an escape hatch).
/// The numbers are the same at every level; only the speed differs.
pub fn simd_level() -> SimdLevel {
    static LEVEL: std::sync::OnceLock<SimdLevel> = std::sync::OnceLock::new();
    *LEVEL.get_or_init(|| {
        let cap = std::env::var("FTSMC_SIMD").unwrap_or_default();
        #[cfg(target_arch = "x86_64")]
        {
            use std::is_x86_feature_detected as has;
            if cap != "avx2" && cap != "portable" && has!("avx512f") && has!("avx512dq") && has!("avx512vl") && has!("avx2") && has!("fma")
            {
                return SimdLevel::Avx512;
            }
            if cap != "portable" && has!("avx2") && has!("fma") {
                return SimdLevel::Avx2;
            }
        }
        let _ = cap;
        SimdLevel::Portable
    })
}

/// [`dispatch`] on lanes `T` compiled for AVX-512 (one register holds eight): two halves
/// of eight ([`Pair`]), or eight for a batch that would leave the second half empty.
/// Same IEEE operations per lane as every other path, as for [`dispatch_avx2`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq,avx512vl,avx2,fma")]
unsafe fn dispatch_avx512<T: Real, Rec: Recorder>(
    ps: &[Params],
    controller: ControllerKind,
    sources: NoiseLanes<'_>,
    recorders: &mut [Rec],
    grid: Option<&TimeGrid>,
) -> Vec<(Metrics, Status)> {
    dispatch::<T, Rec>(ps, controller, sources, recorders, grid)
}

/// [`dispatch`] on eight lanes compiled for AVX2 and FMA. The IEEE operations per
/// lane are the same as on any other path (Rust never fuses a multiply and an add by
/// itself; the one explicit fused multiply-add, in the pow kernel, rounds once on every
/// path), so the numbers are too; only the instructions that carry them are wider.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn dispatch_avx2<Rec: Recorder>(
    ps: &[Params],
    controller: ControllerKind,
    sources: NoiseLanes<'_>,
    recorders: &mut [Rec],
    grid: Option<&TimeGrid>,
) -> Vec<(Metrics, Status)> {
    dispatch::<F64x8, Rec>(ps, controller, sources, recorders, grid)
}

#[inline(always)]
fn dispatch<T: Real, Rec: Recorder>(
    ps: &[Params],
    controller: ControllerKind,
    sources: NoiseLanes<'_>,
    recorders: &mut [Rec],
    grid: Option<&TimeGrid>,
) -> Vec<(Metrics, Status)> {
    let p0 = &ps[0];
    let reference = Sinusoid::<T> { amp: per_lane(ps, |p| p.r_amp), omega: p0.r_omega };
    match (controller, p0.friction) {
        (ControllerKind::Ftsmc, FrictionKind::Karnopp) => {
            run_loop(ps, ftsmc(ps, p0.accel, p0.phi_sdot), karnopp(ps), reference, sources, recorders, grid)
        }
        (ControllerKind::Ftsmc, FrictionKind::Sign) => {
            run_loop(ps, ftsmc(ps, p0.accel, p0.phi_sdot), sign(ps), reference, sources, recorders, grid)
        }
        (ControllerKind::Pid, FrictionKind::Karnopp) => run_loop(ps, pid(ps), karnopp(ps), reference, sources, recorders, grid),
        (ControllerKind::Pid, FrictionKind::Sign) => run_loop(ps, pid(ps), sign(ps), reference, sources, recorders, grid),
    }
}

fn karnopp<T: Real>(ps: &[Params]) -> Karnopp<T> {
    Karnopp { mu_s: per_lane(ps, |p| p.mu_s), mu_k: per_lane(ps, |p| p.mu_k), v_tol: per_lane(ps, |p| p.v_tol) }
}

fn sign<T: Real>(ps: &[Params]) -> SignFriction<T> {
    SignFriction { mu_k: per_lane(ps, |p| p.mu_k) }
}

fn pid<T: Real>(ps: &[Params]) -> Pid<T> {
    Pid { kp: per_lane(ps, |p| p.kp), ki: per_lane(ps, |p| p.ki), kd: per_lane(ps, |p| p.kd) }
}

/// The FTSMC of each run's gains, nominal model (`m_hat`, `k_hat`, `mu_hat`, `g`) and the batch's readings.
fn ftsmc<T: Real>(ps: &[Params], accel: AccelSource, phi_sdot: PhiSdot) -> Ftsmc<T> {
    Ftsmc {
        c1: per_lane(ps, |p| p.c1),
        c2: per_lane(ps, |p| p.c2),
        lam: per_lane(ps, |p| p.lam),
        mu: per_lane(ps, |p| p.mu),
        eta: per_lane(ps, |p| p.eta),
        kappa: per_lane(ps, |p| p.kappa),
        gamma: per_lane(ps, |p| p.gamma),
        chi: per_lane(ps, |p| p.chi),
        s_min: per_lane(ps, |p| p.s_min),
        s_min_pow: per_lane(ps, |p| pow_kernel(p.s_min, p.eta - 1.0)),
        a: per_lane(ps, |p| p.k_hat / p.m_hat),
        mu_hat_g: per_lane(ps, |p| p.mu_hat * p.g),
        gain: per_lane(ps, |p| p.m_hat / (p.k_hat * p.c2)),
        accel,
        phi_sdot,
    }
}

#[inline(always)]
fn run_loop<T: Real, C: ControlLaw<T>, F: FrictionLaw<T>, R: Reference<T>, Rec: Recorder>(
    ps: &[Params],
    law: C,
    friction: F,
    reference: R,
    mut sources: NoiseLanes<'_>,
    recorders: &mut [Rec],
    grid: Option<&TimeGrid>,
) -> Vec<(Metrics, Status)> {
    let runs = ps.len();
    let p0 = &ps[0];
    let h = p0.h;
    let n_steps = p0.n_steps();
    let noisy: Vec<bool> = (0..runs).map(|i| !sources.is_off(i)).collect();
    let any_noise = noisy.iter().any(|x| *x);
    let sampled = p0.mode == Mode::Sampled;
    let steps_per_control = p0.steps_per_control();
    let control_period = T::splat(steps_per_control as f64 * h);

    let mut cl =
        ClosedLoop { grid, step: 0, plant: Plant::from_params(ps, friction), law, reference, noise: [T::splat(0.0); 2], held_u: None };
    let mut acc = MetricsLanes::<T>::new(per_lane(ps, |p| p.t_event), per_lane(ps, |p| p.sigma_band), per_lane(ps, |p| p.s_band));
    let mut y = State::new(per_lane(ps, |p| p.x1_0), per_lane(ps, |p| p.x2_0), T::splat(0.0));
    let mut next_noise = 0usize;
    let nan = T::splat(f64::NAN);
    let mut last_rates = ControlRates { z_dot: T::splat(0.0), s: nan, sigma: nan };
    let mut status = vec![Status::Completed; runs];
    let mut alive = vec![true; runs];
    let mut n_alive = runs;
    let x1_max: T = per_lane(ps, |p| p.x1_max);
    let mut alive_mask = T::mask_from_fn(|i| i < runs);
    let mut drawn = vec![[0.0f64; 2]; runs]; // this step's noise, one row per run

    for n in 0..=n_steps {
        let t = n as f64 * h;
        cl.step = n;
        if n % STOP_CHECK_STEPS == 0 && n > 0 && !recorders.iter_mut().fold(true, |go, r| r.keep_going() && go) {
            for i in (0..runs).filter(|&i| alive[i]) {
                status[i] = Status::Stopped { t };
            }
            break;
        }
        if any_noise {
            let k = sample_index(t, p0.noise_period);
            while next_noise <= k {
                sources.next_samples(next_noise, &mut drawn);
                if Rec::RECORDS {
                    for i in (0..runs).filter(|&i| noisy[i]) {
                        recorders[i].record_noise(next_noise, drawn[i]);
                    }
                }
                cl.noise = [T::from_fn(|i| drawn[i.min(runs - 1)][0]), T::from_fn(|i| drawn[i.min(runs - 1)][1])];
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
        // Finiteness and the bound are tested before anything clamps: a NaN fails `<=`.
        let healthy = T::and(T::and(ev.u.is_finite(), ev.accel.is_finite()), T::and(y[2].is_finite(), y[0].abs().le(x1_max)));
        if T::any(T::and(alive_mask, T::not(healthy))) {
            for i in 0..runs {
                if !alive[i] || T::mask_lane(healthy, i) {
                    continue;
                }
                status[i] = Status::Diverged { t };
                alive[i] = false;
                n_alive -= 1;
            }
            alive_mask = T::mask_from_fn(|i| i < runs && alive[i]);
        }
        let e1 = y[0] - ev.reference.x1d;
        if Rec::RECORDS {
            for i in (0..runs).filter(|&i| alive[i]) {
                let r = &ev.reference;
                let reference =
                    ReferenceSample { x1d: r.x1d.lane(i), x2d: r.x2d.lane(i), x2d_dot: r.x2d_dot.lane(i), x2d_ddot: r.x2d_ddot.lane(i) };
                let (x1, s, sigma) = (y[0].lane(i), rates.s.lane(i), rates.sigma.lane(i));
                recorders[i].record(&Sample {
                    t,
                    x1,
                    x2: y[1].lane(i),
                    u: ev.u.lane(i),
                    reference,
                    e1: e1.lane(i),
                    s,
                    sigma,
                    accel: ev.accel.lane(i),
                });
            }
        }
        acc.push_lanes(t, e1, ev.u, rates.s, rates.sigma, alive_mask);
        if n_alive == 0 || n == n_steps {
            break;
        }
        let y_next = bs3_step_with_k1(&mut cl, t, &y, h, &ev.dy);
        let finite = T::and(y_next[0].is_finite(), T::and(y_next[1].is_finite(), y_next[2].is_finite()));
        if T::any(T::and(alive_mask, T::not(finite))) {
            for i in 0..runs {
                if !alive[i] || T::mask_lane(finite, i) {
                    continue;
                }
                status[i] = Status::Diverged { t: (n + 1) as f64 * h };
                alive[i] = false;
                n_alive -= 1;
            }
            alive_mask = T::mask_from_fn(|i| i < runs && alive[i]);
        }
        y = y_next;
    }
    (0..runs).map(|i| (acc.finish_lane(i, status[i] == Status::Completed), status[i])).collect()
}
