//! Monte-Carlo and grid sweeps: a base configuration (a paper run plus
//! overrides), parameter axes, the controllers to compare on the same samples,
//! and the number of noise seeds per sample point.
//!
//! Runs are numbered `i = 0 .. n_runs`. With `C` controllers and `K` noise seeds,
//! run `i` is controller `i % C` of *sample* `j = i / C`; sample `j` is noise seed
//! `k = j % K` of *point* `p = j / K`; point `p` is grid cell `p / N` and random
//! draw `n = p % N` of the `N = samples` draws of the random and low-discrepancy
//! axes (the grid's first axis varies slowest). The noise of run `i` is keyed by
//! (sweep seed, j) — both controllers of a sample see the same noise — and the
//! draw `n` of a random axis by (sweep seed, n, axis) — every grid cell sees the
//! same draws. So every row is a pure function of (spec, i): bit-identical for
//! any thread count, any chunking, any machine.

pub mod sampling;

use std::collections::BTreeMap;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::AtomicBool;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::Error;
use crate::grid::TimeGrid;
use crate::metrics::Metrics;
use crate::noise::standard_normals;
use crate::params::{ControllerKind, Kind, PaperRun, Params, Range, Value, VOCABULARY};
use crate::simulate::{lanes_per_batch, run_batch_at, run_with, simd_level, BatchKey, NoiseInput, Status};

/// Largest number of runs a sweep may have.
pub const MAX_RUNS: u64 = 1 << 40;

/// Runs of at most this many steps share a chunk's [`TimeGrid`] (24 bytes × 3 per step:
/// 75 MB at most); longer runs compute their sines and cosines on the spot.
pub const GRID_MAX_STEPS: usize = 1 << 20;

/// The largest noise draw a task of batches shares (bytes): 8 MiB, 32,768 samples of a
/// batch of sixteen, i.e. runs up to 327 s at the default `noise_period`. Longer runs
/// draw their noise as they go, once per controller (the same numbers).
pub const NOISE_SHARE_MAX_BYTES: usize = 8 << 20;

/// A value in a spec: a number or a choice's name.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum SpecValue {
    /// A number.
    Number(f64),
    /// A choice's name.
    Text(String),
}

impl SpecValue {
    fn to_value(&self) -> Value {
        match self {
            SpecValue::Number(x) => Value::Real(*x),
            SpecValue::Text(s) => Value::Choice(s.clone()),
        }
    }
}

/// One axis as written in a spec: its parameter and exactly one kind.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    /// The parameter, by its vocabulary name.
    pub name: String,
    /// Grid: the listed values (numbers, or option names of a choice).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub values: Option<Vec<SpecValue>>,
    /// Grid: `[start, stop, num]`, evenly spaced, both ends included.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub linspace: Option<(f64, f64, f64)>,
    /// Grid: `[start, stop, num]`, geometrically spaced, both ends included (start, stop > 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub logspace: Option<(f64, f64, f64)>,
    /// Random: uniform on `[low, high)`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub uniform: Option<(f64, f64)>,
    /// Random: log-uniform on `[low, high)` (low > 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub loguniform: Option<(f64, f64)>,
    /// Random: normal `[mean, std, low, high]`, truncated to `[low, high]`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub normal: Option<(f64, f64, f64, f64)>,
    /// Low-discrepancy: one dimension of a Latin hypercube over `[low, high)`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lhs: Option<(f64, f64)>,
    /// Low-discrepancy: one dimension of an Owen-scrambled Sobol sequence over `[low, high)`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sobol: Option<(f64, f64)>,
}

fn default_run() -> String {
    "nominal".into()
}
fn default_controllers() -> Vec<String> {
    vec!["ftsmc".into(), "pid".into()]
}
fn one() -> u64 {
    1
}

/// A sweep as written in TOML or given as a dict (see the README's "Sweeps").
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// The paper run the base configuration starts from.
    #[serde(default = "default_run")]
    pub run: String,
    /// Overrides of the base configuration.
    #[serde(default)]
    pub set: BTreeMap<String, SpecValue>,
    /// The controllers compared on every sample.
    #[serde(default = "default_controllers")]
    pub controllers: Vec<String>,
    /// Noise seeds per sample point.
    #[serde(default = "one")]
    pub seeds: u64,
    /// Number of draws of the random and low-discrepancy axes.
    #[serde(default)]
    pub samples: Option<u64>,
    /// The sweep's seed.
    #[serde(default)]
    pub seed: u64,
    /// The axes, in order.
    #[serde(default)]
    pub axes: Vec<AxisSpec>,
}

/// A validated axis.
#[derive(Debug, Clone, PartialEq)]
pub enum Axis {
    /// Grid of numbers.
    Grid(Vec<f64>),
    /// Grid of a choice's options.
    Choices(Vec<String>),
    /// Uniform on [low, high).
    Uniform(f64, f64),
    /// Log-uniform on [low, high).
    LogUniform(f64, f64),
    /// Normal (mean, std) truncated to [low, high].
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation.
        std: f64,
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
    },
    /// Latin hypercube over [low, high).
    Lhs(f64, f64),
    /// Scrambled Sobol over [low, high), with its Sobol dimension.
    Sobol(f64, f64, usize),
}

/// The value of an axis in one run.
#[derive(Debug, Clone, PartialEq)]
pub enum AxisValue {
    /// A number.
    Real(f64),
    /// A choice.
    Choice(String),
}

/// A checked, ready-to-run sweep.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The spec it came from.
    pub spec: SweepSpec,
    /// The base configuration: the run plus overrides.
    pub base: Params,
    /// Axis names, in order.
    pub names: Vec<String>,
    /// The axes.
    pub axes: Vec<Axis>,
    /// The controllers.
    pub controllers: Vec<ControllerKind>,
    /// Grid cells.
    pub grid_size: u64,
    /// Draws of the random axes (1 when there are none).
    pub draws: u64,
    /// Sample points: grid cells × draws.
    pub n_points: u64,
    /// Runs: points × seeds × controllers.
    pub n_runs: u64,
    /// Test-only hook: run this index panics (to prove panics become errors, not aborts).
    pub panic_at: Option<u64>,
}

/// A panic inside the engine while running a sweep, with the run it happened in.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("internal error in the engine at run {index}: {message}")]
pub struct RunPanic {
    /// The run index.
    pub index: u64,
    /// The panic's message.
    pub message: String,
}

fn panic_message(p: Box<dyn std::any::Any + Send>) -> String {
    p.downcast_ref::<String>()
        .cloned()
        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "unknown panic".into())
}

/// How a sweep run ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RunStatus {
    /// Reached t_end.
    Completed,
    /// Stopped being finite at `t`.
    Diverged(f64),
    /// Its parameters failed a check that ties parameters together.
    Invalid,
}

/// One row of a sweep's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Run index i.
    pub index: u64,
    /// Sample point p.
    pub point: u64,
    /// Noise seed k of the point.
    pub noise_seed: u64,
    /// The controller.
    pub controller: ControllerKind,
    /// The axes' values.
    pub values: Vec<AxisValue>,
    /// How the run ended.
    pub status: RunStatus,
    /// Metrics (NaN when invalid).
    pub metrics: [f64; 25],
    /// Why the run was invalid (empty otherwise).
    pub message: String,
    /// `h·(|c1/c2| + λ + μη·s_min^(η−1))` of an FTSMC run (NaN for the PID): above
    /// [`crate::params::RK3_STABILITY_LIMIT`] the step cannot resolve the gains.
    pub step_ratio: f64,
}

/// What one run of a sweep is: its full parameters, controller and noise key.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// Parameters after base, overrides and axis values (not yet validated).
    pub params: Params,
    /// The controller.
    pub controller: ControllerKind,
    /// The noise key j (the sample index).
    pub noise_key: u64,
    /// Point index p.
    pub point: u64,
    /// Noise seed k.
    pub noise_seed: u64,
    /// The axis values.
    pub values: Vec<AxisValue>,
}

fn spec_error(field: impl Into<String>, reason: impl Into<String>) -> Error {
    Error::Spec { field: field.into(), reason: reason.into() }
}

/// The fields of a sweep spec, and of one of its axes.
const SPEC_FIELDS: &[&str] = &["run", "set", "controllers", "seeds", "samples", "seed", "axes"];
const AXIS_FIELDS: &[&str] = &["name", "values", "linspace", "logspace", "uniform", "loguniform", "normal", "lhs", "sobol"];

/// Refuse an unknown field of the spec or of an axis by name, suggesting the closest.
fn check_field_names(spec: &serde_json::Value) -> Result<(), Error> {
    let Some(top) = spec.as_object() else { return Ok(()) };
    if let Some(k) = top.keys().find(|k| !SPEC_FIELDS.contains(&k.as_str())) {
        return Err(Error::unknown_name("sweep spec field", k, SPEC_FIELDS));
    }
    for axis in top.get("axes").and_then(|a| a.as_array()).into_iter().flatten() {
        if let Some(k) = axis.as_object().and_then(|o| o.keys().find(|k| !AXIS_FIELDS.contains(&k.as_str()))) {
            return Err(Error::unknown_name("axis field", k, AXIS_FIELDS));
        }
    }
    Ok(())
}

/// A TOML parse error at its line and column of `text`, naming the table it is in
/// (`[set]`, `axes[2]`, or the top level).
fn toml_error(text: &str, e: &toml::de::Error) -> Error {
    let at = e.span().map_or(0, |s| s.start).min(text.len());
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    let mut table = String::new();
    let mut axes = 0usize;
    for l in before.lines() {
        let l = l.trim();
        if l.starts_with("[[") {
            axes += 1;
            table = format!(" (table axes[{}])", axes - 1);
        } else if l.starts_with('[') {
            table = l.split(']').next().map_or(String::new(), |t| format!(" (table {t}])"));
        }
    }
    let reason = e.message().to_owned();
    Error::Syntax { field: "toml".into(), context: table, line, col, reason }
}

fn grid_count(field: &str, num: f64) -> Result<usize, Error> {
    if !(num.is_finite() && num >= 1.0 && num.fract() == 0.0 && num <= 1e7) {
        return Err(spec_error(field, format!("num = {num}: a whole number from 1 to 1e7")));
    }
    Ok(num as usize)
}

impl Sweep {
    /// Parse a TOML sweep spec and check it.
    pub fn from_toml(text: &str) -> Result<Sweep, Error> {
        let table: toml::Table = toml::from_str(text).map_err(|e| toml_error(text, &e))?;
        check_field_names(&serde_json::to_value(&table).map_err(|e| spec_error("toml", e.to_string()))?)?;
        let spec: SweepSpec = toml::from_str(text).map_err(|e| toml_error(text, &e))?;
        Sweep::new(spec)
    }

    /// Parse a JSON sweep spec (a dict from Python) and check it.
    pub fn from_json(text: &str) -> Result<Sweep, Error> {
        let syntax = |e: serde_json::Error| Error::Syntax {
            field: "spec".into(),
            context: String::new(),
            line: e.line(),
            col: e.column(),
            reason: e.to_string(),
        };
        check_field_names(&serde_json::from_str(text).map_err(syntax)?)?;
        let spec: SweepSpec = serde_json::from_str(text).map_err(syntax)?;
        Sweep::new(spec)
    }

    /// Check a spec: names, ranges, counts; refuses absurd sizes before anything runs.
    pub fn new(spec: SweepSpec) -> Result<Sweep, Error> {
        let mut base = PaperRun::parse("run", &spec.run)?.params();
        for (name, v) in &spec.set {
            if name.trim().is_empty() {
                return Err(spec_error("set", format!("an empty parameter name {name:?}: each key names a parameter")));
            }
            base.set(name, v.to_value())?;
        }
        base.validate()?;
        if spec.controllers.is_empty() {
            return Err(spec_error("controllers", "at least one of ftsmc, pid"));
        }
        let controllers = spec.controllers.iter().map(|c| ControllerKind::parse("controllers", c)).collect::<Result<Vec<_>, _>>()?;
        if spec.seeds == 0 || spec.seeds > 1 << 20 {
            return Err(spec_error("seeds", format!("{}: from 1 to 2^20", spec.seeds)));
        }
        let mut names = Vec::new();
        let mut axes = Vec::new();
        let mut random = false;
        let mut sobol_dims = 0usize;
        let mut grid_size: u64 = 1;
        for (a, ax) in spec.axes.iter().enumerate() {
            if ax.name.trim().is_empty() {
                return Err(spec_error(format!("axes[{a}]"), format!("name = {:?}: the name of a parameter", ax.name)));
            }
            let field = format!("axes[{a}] ({})", ax.name);
            let spec_of = VOCABULARY
                .iter()
                .find(|p| p.name == ax.name)
                .ok_or_else(|| Error::unknown_parameter(&ax.name, &VOCABULARY.iter().map(|p| p.name).collect::<Vec<_>>()))?;
            if names.contains(&ax.name) {
                return Err(spec_error(field, "the parameter has two axes"));
            }
            let kinds = [
                ax.values.is_some(),
                ax.linspace.is_some(),
                ax.logspace.is_some(),
                ax.uniform.is_some(),
                ax.loguniform.is_some(),
                ax.normal.is_some(),
                ax.lhs.is_some(),
                ax.sobol.is_some(),
            ];
            if kinds.iter().filter(|k| **k).count() != 1 {
                return Err(spec_error(field, "exactly one of values, linspace, logspace, uniform, loguniform, normal, lhs, sobol"));
            }
            let is_choice = matches!(spec_of.kind, Kind::Choice(_));
            if is_choice && ax.values.is_none() {
                return Err(spec_error(field, "a choice parameter takes a `values` axis of option names"));
            }
            let check_range = |lo: f64, hi: f64, what: &str| -> Result<(), Error> {
                if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                    return Err(spec_error(field.clone(), format!("{what} = [{lo}, {hi}]: finite with low < high")));
                }
                Ok(())
            };
            let axis = if let Some(vals) = &ax.values {
                if vals.is_empty() || vals.len() > 10_000_000 {
                    return Err(spec_error(field, "values: from 1 to 1e7 entries"));
                }
                if is_choice {
                    let mut opts = Vec::new();
                    for v in vals {
                        match v {
                            SpecValue::Text(t) => {
                                Params::default().set(&ax.name, Value::Choice(t.clone()))?;
                                opts.push(t.clone());
                            }
                            SpecValue::Number(x) => {
                                return Err(Error::WrongType {
                                    name: ax.name.clone(),
                                    expected: "an option name".into(),
                                    got: x.to_string(),
                                })
                            }
                        }
                    }
                    Axis::Choices(opts)
                } else {
                    let mut xs = Vec::new();
                    for v in vals {
                        match v {
                            SpecValue::Number(x) => xs.push(*x),
                            SpecValue::Text(t) => {
                                return Err(Error::WrongType { name: ax.name.clone(), expected: "a number".into(), got: format!("{t:?}") })
                            }
                        }
                    }
                    Axis::Grid(xs)
                }
            } else if let Some((start, stop, num)) = ax.linspace {
                let n = grid_count(&field, num)?;
                check_range(start.min(stop), start.max(stop) + if start == stop { 1.0 } else { 0.0 }, "linspace")?;
                Axis::Grid((0..n).map(|i| if n == 1 { start } else { start + (stop - start) * i as f64 / (n - 1) as f64 }).collect())
            } else if let Some((start, stop, num)) = ax.logspace {
                let n = grid_count(&field, num)?;
                if !(start > 0.0 && stop > 0.0 && start.is_finite() && stop.is_finite()) {
                    return Err(spec_error(field, format!("logspace = [{start}, {stop}, {num}]: start and stop finite and > 0")));
                }
                let (l0, l1) = (libm::log(start), libm::log(stop));
                Axis::Grid(
                    (0..n)
                        .map(|i| match i {
                            0 => start,
                            _ if i == n - 1 => stop,
                            _ => libm::exp(l0 + (l1 - l0) * i as f64 / (n - 1) as f64),
                        })
                        .collect(),
                )
            } else if let Some((lo, hi)) = ax.uniform {
                check_range(lo, hi, "uniform")?;
                Axis::Uniform(lo, hi)
            } else if let Some((lo, hi)) = ax.loguniform {
                check_range(lo, hi, "loguniform")?;
                if lo <= 0.0 {
                    return Err(spec_error(field, format!("loguniform low = {lo}: > 0")));
                }
                Axis::LogUniform(lo, hi)
            } else if let Some((mean, std, lo, hi)) = ax.normal {
                check_range(lo, hi, "normal [low, high]")?;
                if !(mean.is_finite() && std.is_finite() && std > 0.0) {
                    return Err(spec_error(field, format!("normal mean = {mean}, std = {std}: finite, std > 0")));
                }
                // Rejection sampling: refuse intervals that hold almost none of the mass.
                let cdf = |x: f64| 0.5 * libm::erfc(-(x - mean) / (std * core::f64::consts::SQRT_2));
                let mass = cdf(hi) - cdf(lo);
                if mass.is_nan() || mass < 1e-3 {
                    return Err(spec_error(field, format!("normal: [low, high] holds {mass:e} of the distribution; at least 1e-3")));
                }
                Axis::Normal { mean, std, low: lo, high: hi }
            } else if let Some((lo, hi)) = ax.lhs {
                check_range(lo, hi, "lhs")?;
                Axis::Lhs(lo, hi)
            } else if let Some((lo, hi)) = ax.sobol {
                check_range(lo, hi, "sobol")?;
                if sobol_dims >= sampling::SOBOL_MAX_DIMENSIONS {
                    return Err(spec_error(field, format!("at most {} sobol axes", sampling::SOBOL_MAX_DIMENSIONS)));
                }
                sobol_dims += 1;
                Axis::Sobol(lo, hi, sobol_dims - 1)
            } else {
                unreachable!("exactly one kind was checked above")
            };
            // Every value an axis can take must be in its parameter's range.
            if let Kind::Real(range) = spec_of.kind {
                let ends: Vec<f64> = match &axis {
                    Axis::Grid(xs) => xs.clone(),
                    Axis::Uniform(l, h) | Axis::LogUniform(l, h) | Axis::Lhs(l, h) | Axis::Sobol(l, h, _) => vec![*l, *h],
                    Axis::Normal { low, high, .. } => vec![*low, *high],
                    Axis::Choices(_) => vec![],
                };
                for &x in &ends {
                    if !range.contains(x) {
                        return Err(Error::out_of_range(&ax.name, x, format!("{} (in {field})", range.describe())));
                    }
                }
                // An interval's ends in range do not make its inside so when the range has a
                // hole: c2 != 0 must not be drawn from [-1, 1].
                if range == Range::NonZero && !matches!(axis, Axis::Grid(_)) && ends[0] < 0.0 && ends[1] > 0.0 {
                    return Err(Error::out_of_range(
                        &ax.name,
                        0.0,
                        format!("{}: the interval [{}, {}] of {field} contains 0", range.describe(), ends[0], ends[1]),
                    ));
                }
            }
            match &axis {
                Axis::Grid(xs) => grid_size = grid_size.saturating_mul(xs.len() as u64),
                Axis::Choices(xs) => grid_size = grid_size.saturating_mul(xs.len() as u64),
                _ => random = true,
            }
            names.push(ax.name.clone());
            axes.push(axis);
        }
        let draws = match (random, spec.samples) {
            (true, Some(n)) if (1..=u32::MAX as u64).contains(&n) => n,
            (true, Some(n)) => return Err(spec_error("samples", format!("{n}: from 1 to 2^32 - 1"))),
            (true, None) => return Err(spec_error("samples", "required with random or low-discrepancy axes")),
            (false, None) | (false, Some(1)) => 1,
            (false, Some(n)) => return Err(spec_error("samples", format!("{n}: only random or low-discrepancy axes take samples"))),
        };
        let n_points = grid_size.saturating_mul(draws);
        let n_runs = n_points.saturating_mul(spec.seeds).saturating_mul(controllers.len() as u64);
        if n_runs > MAX_RUNS {
            return Err(spec_error("samples", format!("the sweep has {n_runs} runs; at most 2^40 = {MAX_RUNS}")));
        }
        Ok(Sweep { spec, base, names, axes, controllers, grid_size, draws, n_points, n_runs, panic_at: None })
    }

    /// The spec in canonical form, as JSON: every default filled in (`samples` is the
    /// number of draws, 1 without random axes), numbers as shortest round-trip floats and
    /// `set` in name order, so that a dict, its TOML and any spelling of the same numbers
    /// (`1`, `1.0`) or of a default give the same text. A sweep's output store is keyed by it.
    pub fn canonical_json(&self) -> String {
        let mut spec = self.spec.clone();
        spec.samples = Some(self.draws);
        serde_json::to_string(&spec).expect("a spec of numbers and strings serialises")
    }

    /// The value of axis `a` at grid cell `g` (row-major) and draw `n`.
    fn axis_value(&self, a: usize, grid_index: &[usize], n: u64) -> AxisValue {
        let seed = self.spec.seed;
        let u = || sampling::axis_stream(seed, n, a as u64).next_uniform();
        match &self.axes[a] {
            Axis::Grid(xs) => AxisValue::Real(xs[grid_index[a]]),
            Axis::Choices(xs) => AxisValue::Choice(xs[grid_index[a]].clone()),
            Axis::Uniform(l, h) => AxisValue::Real(l + (h - l) * u()),
            Axis::LogUniform(l, h) => {
                let (a0, a1) = (libm::log(*l), libm::log(*h));
                AxisValue::Real(libm::exp(a0 + (a1 - a0) * u()).clamp(*l, *h))
            }
            Axis::Normal { mean, std, low, high } => {
                let mut s = sampling::axis_stream(seed, n, a as u64);
                loop {
                    let x = mean + std * s.next_normal();
                    if (*low..=*high).contains(&x) {
                        break AxisValue::Real(x);
                    }
                }
            }
            Axis::Lhs(l, h) => AxisValue::Real(l + (h - l) * sampling::latin_hypercube(seed, a as u64, n, self.draws)),
            Axis::Sobol(l, h, d) => AxisValue::Real(l + (h - l) * sampling::sobol(seed, *d, n)),
        }
    }

    /// Run `i`'s configuration (panics if `i ≥ n_runs`; callers check).
    pub fn config(&self, i: u64) -> RunConfig {
        assert!(i < self.n_runs, "run index {i} out of 0..{}", self.n_runs);
        if self.panic_at == Some(i) {
            panic!("injected test panic (panic_at = {i})");
        }
        let n_ctrl = self.controllers.len() as u64;
        let controller = self.controllers[(i % n_ctrl) as usize];
        let j = i / n_ctrl;
        let k = j % self.spec.seeds;
        let p = j / self.spec.seeds;
        let (mut g, n) = (p / self.draws, p % self.draws);
        // Row-major grid index over the grid axes: the first grid axis varies slowest.
        let mut grid_index = vec![0usize; self.axes.len()];
        for a in (0..self.axes.len()).rev() {
            let len = match &self.axes[a] {
                Axis::Grid(xs) => xs.len(),
                Axis::Choices(xs) => xs.len(),
                _ => continue,
            } as u64;
            grid_index[a] = (g % len) as usize;
            g /= len;
        }
        let values: Vec<AxisValue> = (0..self.axes.len()).map(|a| self.axis_value(a, &grid_index, n)).collect();
        let mut params = self.base.clone();
        for (name, v) in self.names.iter().zip(&values) {
            let value = match v {
                AxisValue::Real(x) => Value::Real(*x),
                AxisValue::Choice(s) => Value::Choice(s.clone()),
            };
            params.set(name, value).expect("axis values were checked against their ranges");
        }
        RunConfig { params, controller, noise_key: j, point: p, noise_seed: k, values }
    }

    /// Run `i` alone for its metrics (the scalar path).
    pub fn run(&self, i: u64) -> Row {
        let c = self.config(i);
        let outcome = run_with(&c.params, c.controller, NoiseInput::Seeded { seed: self.spec.seed, run: c.noise_key }, &mut ());
        row(i, c, outcome)
    }

    /// Runs `start..end` in parallel on `pool`, rows in index order.
    ///
    /// Runs that share a [`BatchKey`] go [`lanes_per_batch`] at a time through the lanes of one
    /// batch ([`crate::simulate::run_batch`]), controllers compared at the same points sharing one noise draw; a row is bit-identical to [`Sweep::run`] of its index.
    /// A panic in any worker is caught and returned with the index of the run it hit.
    pub fn run_range(&self, start: u64, end: u64, pool: &rayon::ThreadPool) -> Result<Vec<Row>, RunPanic> {
        self.run_range_until(start, end, pool, &AtomicBool::new(false))
    }

    /// [`Sweep::run_range`] that ends early once `stop` is set: runs under way stop within
    /// [`crate::simulate::STOP_CHECK_STEPS`] steps, runs not begun are skipped, and their rows
    /// say `invalid` ("stopped"). A caller that sets `stop` discards the rows.
    pub fn run_range_until(&self, start: u64, end: u64, pool: &rayon::ThreadPool, stop: &AtomicBool) -> Result<Vec<Row>, RunPanic> {
        let end = end.min(self.n_runs);
        pool.install(|| {
            let configs: Vec<(u64, RunConfig)> = (start..end)
                .into_par_iter()
                .map(|i| {
                    catch_unwind(AssertUnwindSafe(|| (i, self.config(i)))).map_err(|p| RunPanic { index: i, message: panic_message(p) })
                })
                .collect::<Result<_, _>>()?;
            // Group by batch key, in index order within a group, one batch per `lanes` runs.
            let lanes = lanes_per_batch(simd_level());
            let mut groups: BTreeMap<BatchKey, Vec<usize>> = BTreeMap::new();
            for (k, (_, c)) in configs.iter().enumerate() {
                groups.entry(BatchKey::of(&c.params, c.controller)).or_default().push(k);
            }
            // A shared grid pays when several batches look it up, and must stay small:
            // long runs compute their sines on the spot (the same numbers, by construction).
            // The controllers' groups of the same key share one (it holds no controller).
            let mut by_grid: BTreeMap<BatchKey, Vec<usize>> = BTreeMap::new();
            for (key, members) in &groups {
                by_grid.entry(key.without_controller()).or_default().extend_from_slice(members);
            }
            let grids: BTreeMap<BatchKey, TimeGrid> = by_grid
                .par_iter()
                .filter(|(_, members)| members.len() > lanes && configs[members[0]].1.params.n_steps() <= GRID_MAX_STEPS)
                .map(|(key, members)| (*key, TimeGrid::new(&configs[members[0]].1.params)))
                .collect();
            let batches: Vec<(&BatchKey, &[usize])> =
                groups.iter().flat_map(|(key, members)| members.chunks(lanes).map(move |b| (key, b))).collect();
            // The batches of the controllers compared at the same sample points (the same key
            // but for the controller, the same noise keys lane by lane) draw the same noise:
            // one task draws it once for all of them.
            let mut tasks: BTreeMap<(BatchKey, Vec<u64>), Vec<usize>> = BTreeMap::new();
            for (b, (key, batch)) in batches.iter().enumerate() {
                tasks.entry((key.without_controller(), batch.iter().map(|&k| configs[k].1.noise_key).collect())).or_default().push(b);
            }
            let tasks: Vec<Vec<usize>> = tasks.into_values().collect();
            let mut rows: Vec<Option<Row>> = (start..end).map(|_| None).collect();
            let done: Vec<Vec<(usize, Row)>> =
                tasks.par_iter().map(|task| self.run_task(&configs, &batches, task, &grids, stop)).collect::<Result<_, _>>()?;
            for (k, r) in done.into_iter().flatten() {
                rows[k] = Some(r);
            }
            Ok(rows.into_iter().map(|r| r.expect("every run is in one batch")).collect())
        })
    }

    /// The batches `task` of `batches`, which share their noise: drawn once when there is
    /// more than one of them and the draw is small ([`NOISE_SHARE_MAX_BYTES`]).
    fn run_task(
        &self,
        configs: &[(u64, RunConfig)],
        batches: &[(&BatchKey, &[usize])],
        task: &[usize],
        grids: &BTreeMap<BatchKey, TimeGrid>,
        stop: &AtomicBool,
    ) -> Result<Vec<(usize, Row)>, RunPanic> {
        let first = batches[task[0]].1;
        let p = &configs[first[0]].1.params;
        let n = p.n_noise_samples();
        let noisy = first.iter().any(|&k| configs[k].1.params.noise_scale() != 0.0);
        let share = task.len() > 1
            && noisy
            && n * first.len() * core::mem::size_of::<[f64; 2]>() <= NOISE_SHARE_MAX_BYTES
            && !stop.load(std::sync::atomic::Ordering::Relaxed);
        let keys: Vec<u64> = first.iter().map(|&k| configs[k].1.noise_key).collect();
        // A draw that fails (it cannot, short of a bug) leaves each batch to draw its own.
        let normals =
            share.then(|| catch_unwind(AssertUnwindSafe(|| standard_normals(self.spec.seed, &keys, n, simd_level()))).ok()).flatten();
        let mut rows = Vec::with_capacity(task.len() * first.len());
        for &b in task {
            let (key, batch) = batches[b];
            rows.extend(self.run_members(configs, batch, grids.get(&key.without_controller()), stop, normals.as_deref())?);
        }
        Ok(rows)
    }

    fn run_members(
        &self,
        configs: &[(u64, RunConfig)],
        batch: &[usize],
        grid: Option<&TimeGrid>,
        stop: &AtomicBool,
        normals: Option<&[Vec<[f64; 2]>]>,
    ) -> Result<Vec<(usize, Row)>, RunPanic> {
        if stop.load(std::sync::atomic::Ordering::Relaxed) {
            let stopped = || Err(spec_error("stop", "the sweep was stopped before this run began"));
            return Ok(batch.iter().map(|&k| (k, row(configs[k].0, configs[k].1.clone(), stopped()))).collect());
        }
        let ps: Vec<Params> = batch.iter().map(|&k| configs[k].1.params.clone()).collect();
        let noise: Vec<NoiseInput<'_>> = match normals {
            Some(normals) => normals.iter().map(|n| NoiseInput::Normals(n)).collect(),
            None => batch.iter().map(|&k| NoiseInput::Seeded { seed: self.spec.seed, run: configs[k].1.noise_key }).collect(),
        };
        let controller = configs[batch[0]].1.controller;
        match catch_unwind(AssertUnwindSafe(|| run_batch_at(simd_level(), &ps, controller, &noise, grid, Some(stop)))) {
            Ok(Ok(outcomes)) => Ok(batch.iter().zip(outcomes).map(|(&k, o)| (k, row(configs[k].0, configs[k].1.clone(), Ok(o)))).collect()),
            // A run failing its checks fails the batch, and a panic needs its run found:
            // run each member alone, so each says why.
            _ => batch
                .iter()
                .map(|&k| {
                    let i = configs[k].0;
                    catch_unwind(AssertUnwindSafe(|| self.run(i)))
                        .map(|r| (k, r))
                        .map_err(|p| RunPanic { index: i, message: panic_message(p) })
                })
                .collect(),
        }
    }
}

fn row(i: u64, c: RunConfig, outcome: Result<(Metrics, Status), Error>) -> Row {
    let (status, metrics, message) = match outcome {
        Ok((m, Status::Completed)) => (RunStatus::Completed, m.values(), String::new()),
        Ok((m, Status::Diverged { t })) => (RunStatus::Diverged(t), m.values(), String::new()),
        // Sweeps record with `()`, which never stops a run; kept honest all the same.
        Ok((_, Status::Stopped { t })) => (RunStatus::Invalid, [f64::NAN; 25], format!("stopped at t = {t}")),
        Err(e) => (RunStatus::Invalid, [f64::NAN; 25], e.to_string()),
    };
    let step_ratio = if c.controller == ControllerKind::Ftsmc { c.params.ftsmc_step_ratio() } else { f64::NAN };
    Row {
        index: i,
        point: c.point,
        noise_seed: c.noise_seed,
        controller: c.controller,
        values: c.values,
        status,
        metrics,
        message,
        step_ratio,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SPEC: &str = r#"
        run = "noisy_mass"
        controllers = ["ftsmc", "pid"]
        seeds = 2
        samples = 3
        seed = 7
        [set]
        t_end = 2.0
        [[axes]]
        name = "mu_s"
        values = [0.1, 0.3]
        [[axes]]
        name = "m_c"
        uniform = [0.5, 2.0]
        [[axes]]
        name = "friction"
        values = ["karnopp", "sign"]
    "#;

    #[test]
    fn counts_and_index_decomposition() {
        let s = Sweep::from_toml(SPEC).unwrap();
        assert_eq!((s.grid_size, s.draws, s.n_points, s.n_runs), (4, 3, 12, 48));
        let c0 = s.config(0);
        let c1 = s.config(1);
        assert_eq!((c0.controller, c1.controller), (ControllerKind::Ftsmc, ControllerKind::Pid));
        assert_eq!(c0.noise_key, c1.noise_key);
        assert_eq!(c0.values, c1.values);
        // Runs 2, 3 are the second noise seed of point 0: same parameters, other noise key.
        assert_eq!(s.config(2).values, c0.values);
        assert_eq!(s.config(2).noise_seed, 1);
        // Point 3 (i = 12) is draw 0 of grid cell 1: same m_c draw, other friction.
        let c12 = s.config(12);
        assert_eq!(c12.values[1], c0.values[1]);
        assert_eq!(c12.values[2], AxisValue::Choice("sign".into()));
    }

    #[test]
    fn rows_do_not_depend_on_threads_or_chunks() {
        let s = Sweep::from_toml(SPEC).unwrap();
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let a = s.run_range(0, s.n_runs, &one).unwrap();
        let mut b = s.run_range(0, 17, &two).unwrap();
        b.extend(s.run_range(17, s.n_runs, &two).unwrap());
        assert_eq!(a.len(), 48);
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.index, y.index);
            assert_eq!(x.values, y.values);
            assert_eq!(x.metrics.map(f64::to_bits), y.metrics.map(f64::to_bits));
        }
        // The batched rows are bit-identical to each run computed alone on the scalar path.
        for x in &a {
            let alone = s.run(x.index);
            assert_eq!(alone.metrics.map(f64::to_bits), x.metrics.map(f64::to_bits), "run {}", x.index);
            assert_eq!(alone.status, x.status);
        }
    }

    #[test]
    fn a_panic_in_a_worker_comes_back_with_its_run_index() {
        let mut s = Sweep::from_toml(SPEC).unwrap();
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        s.panic_at = Some(13);
        let err = s.run_range(0, s.n_runs, &pool).unwrap_err();
        assert_eq!(err.index, 13);
        assert!(err.message.contains("injected"));
        s.panic_at = None;
        assert_eq!(s.run_range(0, s.n_runs, &pool).unwrap().len(), 48);
    }

    #[test]
    fn bad_specs_name_the_field() {
        for (text, field) in [
            ("samples = 2\n[[axes]]\nname = \"nope\"\nuniform = [0, 1]", "nope"),
            ("samples = 2\n[[axes]]\nname = \"eta\"\nuniform = [0.5, 1.0]", "eta"),
            ("[[axes]]\nname = \"m_c\"\nuniform = [1, 2]", "samples"),
            ("seeds = 0", "seeds"),
            ("controllers = []", "controllers"),
            ("[[axes]]\nname = \"m_c\"\nlinspace = [1, 2, 2.5]", "axes[0] (m_c)"),
            ("[[axes]]\nname = \"m_c\"\nvalues = [1]\nuniform = [1, 2]", "axes[0] (m_c)"),
            ("bogus = 1", "toml"),
            ("samples = 1099511627776\n[[axes]]\nname = \"m_c\"\nuniform = [1, 2]", "samples"),
            ("samples = 4\n[[axes]]\nname = \"c2\"\nuniform = [-0.1, 0.1]", "c2"),
            // Found by cargo fuzz: an empty name was reported as the parameter ``.
            ("[[axes]]\nname = \"\"\nlogspace = [1.001, 0.02, 9]", "axes[0]"),
            ("[set]\n\"\" = 1", "set"),
            ("samples = 4\n[[axes]]\nname = \"c2\"\nsobol = [-0.1, 0.1]", "c2"),
        ] {
            let err = Sweep::from_toml(text).unwrap_err();
            assert_eq!(err.parameter(), field, "{text}: {err}");
        }
    }
}
