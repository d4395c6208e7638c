//! Per-run metrics, accumulated sample by sample during the run (no stored arrays).
//!
//! Integrals use the trapezoidal rule on the output grid `t_n = n·h`; the
//! interval `[t_{n−1}, t_n]` counts towards the window of its start, so with
//! `t_event` on the grid the windows `[0, t_event)` and `[t_event, t_end]`
//! split the run exactly. `e1` here is the *true* tracking error `x1 − x1d`.

/// Tracking-error metrics over one time window.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorWindow {
    /// `√(ISE/T)` with T the window's length (m); NaN for an empty window.
    pub rms: f64,
    /// `max |e1|` over the window's samples (m).
    pub max_abs: f64,
    /// `∫|e1| dt` (m·s).
    pub iae: f64,
    /// `∫e1² dt` (m²·s).
    pub ise: f64,
    /// `∫t·|e1| dt` (m·s²), t from the run's start.
    pub itae: f64,
    /// The window's length T covered by the run (s).
    pub duration: f64,
}

/// Everything a run reports about itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metrics {
    /// Error metrics over the whole run.
    pub whole: ErrorWindow,
    /// Over `[0, t_event)`.
    pub pre: ErrorWindow,
    /// Over `[t_event, t_end]`.
    pub post: ErrorWindow,
    /// `∫u² dt` (m²·s), the control effort.
    pub u_l2: f64,
    /// `max |u|` (m).
    pub u_max_abs: f64,
    /// Total variation `Σ|u_n − u_{n−1}|` (m), the chattering measure.
    pub u_total_variation: f64,
    /// First sample time with `|σ| ≤ sigma_band` (s); +inf if never, NaN for a law without σ.
    pub sigma_entry: f64,
    /// Time after which `|σ| ≤ sigma_band` holds to the end (s); +inf if the last sample is outside.
    pub sigma_settle: f64,
    /// The same, over `[0, t_event)` only.
    pub sigma_settle_pre: f64,
    /// Time after which `|s| ≤ s_band` holds to the end (s).
    pub s_settle: f64,
    /// Whether the run stayed finite to its end.
    pub finite: bool,
    /// Time of the last sample (s).
    pub t_final: f64,
    /// Number of output samples.
    pub samples: usize,
}

impl Metrics {
    /// Names of [`Metrics::values`], in order: the columns of a metrics table.
    pub const NAMES: [&'static str; 25] = [
        "rms_e1", "max_abs_e1", "iae", "ise", "itae",
        "rms_e1_pre", "max_abs_e1_pre", "iae_pre", "ise_pre", "itae_pre",
        "rms_e1_post", "max_abs_e1_post", "iae_post", "ise_post", "itae_post",
        "u_l2", "u_max_abs", "u_total_variation",
        "sigma_entry", "sigma_settle", "sigma_settle_pre", "s_settle",
        "finite", "t_final", "samples",
    ];

    /// Every metric as a number, in the order of [`Metrics::NAMES`] (`finite` as 0/1).
    pub fn values(&self) -> [f64; 25] {
        let w = |e: &ErrorWindow| [e.rms, e.max_abs, e.iae, e.ise, e.itae];
        let (a, b, c) = (w(&self.whole), w(&self.pre), w(&self.post));
        [
            a[0], a[1], a[2], a[3], a[4],
            b[0], b[1], b[2], b[3], b[4],
            c[0], c[1], c[2], c[3], c[4],
            self.u_l2, self.u_max_abs, self.u_total_variation,
            self.sigma_entry, self.sigma_settle, self.sigma_settle_pre, self.s_settle,
            if self.finite { 1.0 } else { 0.0 }, self.t_final, self.samples as f64,
        ]
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct WindowSums {
    iae: f64,
    ise: f64,
    itae: f64,
    max_abs: f64,
    duration: f64,
}

impl WindowSums {
    fn add_interval(&mut self, t0: f64, e0: f64, t1: f64, e1: f64) {
        let dt = t1 - t0;
        let (a0, a1) = (e0.abs(), e1.abs());
        self.iae += 0.5 * (a0 + a1) * dt;
        self.ise += 0.5 * (e0 * e0 + e1 * e1) * dt;
        self.itae += 0.5 * (t0 * a0 + t1 * a1) * dt;
        self.duration += dt;
    }

    fn add_sample(&mut self, e: f64) {
        self.max_abs = crate::math::max_keep_nan(e.abs(), self.max_abs);
    }

    fn finish(&self) -> ErrorWindow {
        let rms = if self.duration > 0.0 { (self.ise / self.duration).sqrt() } else { f64::NAN };
        ErrorWindow { rms, max_abs: self.max_abs, iae: self.iae, ise: self.ise, itae: self.itae, duration: self.duration }
    }
}

/// Tracks since when a signal has stayed inside its band.
#[derive(Debug, Clone, Copy)]
struct Settling {
    band: f64,
    entry: Option<f64>,
    inside_since: Option<f64>,
    seen: bool,
}

impl Settling {
    fn new(band: f64) -> Self {
        Settling { band, entry: None, inside_since: None, seen: false }
    }

    fn push(&mut self, t: f64, x: f64) {
        if x.is_nan() {
            return; // a law without this variable
        }
        self.seen = true;
        if x.abs() <= self.band {
            self.entry.get_or_insert(t);
            self.inside_since.get_or_insert(t);
        } else {
            self.inside_since = None;
        }
    }

    fn settle(&self) -> f64 {
        match (self.seen, self.inside_since) {
            (false, _) => f64::NAN,
            (true, Some(t)) => t,
            (true, None) => f64::INFINITY,
        }
    }

    fn entry(&self) -> f64 {
        match (self.seen, self.entry) {
            (false, _) => f64::NAN,
            (true, Some(t)) => t,
            (true, None) => f64::INFINITY,
        }
    }
}

/// Accumulates [`Metrics`] one output sample at a time.
#[derive(Debug, Clone)]
pub struct MetricsAccumulator {
    t_event: f64,
    prev: Option<(f64, f64, f64)>, // (t, e1, u)
    whole: WindowSums,
    pre: WindowSums,
    post: WindowSums,
    u_l2: f64,
    u_max_abs: f64,
    u_tv: f64,
    sigma: Settling,
    sigma_pre: Settling,
    s: Settling,
    samples: usize,
    t_final: f64,
}

impl MetricsAccumulator {
    /// A fresh accumulator splitting at `t_event`, with the bands of σ and s.
    pub fn new(t_event: f64, sigma_band: f64, s_band: f64) -> Self {
        MetricsAccumulator {
            t_event,
            prev: None,
            whole: WindowSums::default(),
            pre: WindowSums::default(),
            post: WindowSums::default(),
            u_l2: 0.0,
            u_max_abs: 0.0,
            u_tv: 0.0,
            sigma: Settling::new(sigma_band),
            sigma_pre: Settling::new(sigma_band),
            s: Settling::new(s_band),
            samples: 0,
            t_final: 0.0,
        }
    }

    /// Add the sample at time `t` (true error `e1`, output `u`, sliding variables `s`, `sigma`).
    pub fn push(&mut self, t: f64, e1: f64, u: f64, s: f64, sigma: f64) {
        if let Some((t0, e0, u0)) = self.prev {
            self.whole.add_interval(t0, e0, t, e1);
            if t0 < self.t_event {
                self.pre.add_interval(t0, e0, t, e1);
            } else {
                self.post.add_interval(t0, e0, t, e1);
            }
            self.u_l2 += 0.5 * (u0 * u0 + u * u) * (t - t0);
            self.u_tv += (u - u0).abs();
        }
        self.whole.add_sample(e1);
        if t < self.t_event {
            self.pre.add_sample(e1);
            self.sigma_pre.push(t, sigma);
        } else {
            self.post.add_sample(e1);
        }
        self.u_max_abs = crate::math::max_keep_nan(u.abs(), self.u_max_abs);
        self.sigma.push(t, sigma);
        self.s.push(t, s);
        self.prev = Some((t, e1, u));
        self.samples += 1;
        self.t_final = t;
    }

    /// The metrics of the samples pushed so far; `finite` says whether the run reached its end.
    pub fn finish(&self, finite: bool) -> Metrics {
        Metrics {
            whole: self.whole.finish(),
            pre: self.pre.finish(),
            post: self.post.finish(),
            u_l2: self.u_l2,
            u_max_abs: self.u_max_abs,
            u_total_variation: self.u_tv,
            sigma_entry: self.sigma.entry(),
            sigma_settle: self.sigma.settle(),
            sigma_settle_pre: self.sigma_pre.settle(),
            s_settle: self.s.settle(),
            finite,
            t_final: self.t_final,
            samples: self.samples,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trapezoid_is_exact_for_linear_error_and_windows_add_up() {
        // e1(t) = t on [0, 2], t_event = 1: IAE = 2, pre = 1/2, post = 3/2; ITAE = ∫t² = 8/3 (trapezoid over-estimates by h²/6·T).
        let mut acc = MetricsAccumulator::new(1.0, 0.1, 0.1);
        let n = 200;
        for i in 0..=n {
            let t = 2.0 * i as f64 / n as f64;
            acc.push(t, t, 1.0, f64::NAN, f64::NAN);
        }
        let m = acc.finish(true);
        assert!((m.whole.iae - 2.0).abs() < 1e-12);
        assert!((m.pre.iae - 0.5).abs() < 1e-12);
        assert!((m.post.iae - 1.5).abs() < 1e-12);
        let h = 0.01;
        assert!((m.whole.itae - 8.0 / 3.0).abs() <= h * h / 6.0 * 2.0 * 2.0 + 1e-12);
        assert_eq!(m.whole.max_abs, 2.0);
        assert_eq!(m.u_total_variation, 0.0);
        assert!((m.u_l2 - 2.0).abs() < 1e-12);
        assert!(m.sigma_settle.is_nan());
    }

    #[test]
    fn settling_time_is_after_the_last_violation() {
        let mut acc = MetricsAccumulator::new(10.0, 0.5, 0.5);
        for (i, sig) in [2.0, 0.1, 1.0, 0.2, 0.3, 0.0].iter().enumerate() {
            acc.push(i as f64, 0.0, 0.0, 0.0, *sig);
        }
        let m = acc.finish(true);
        assert_eq!(m.sigma_entry, 1.0);
        assert_eq!(m.sigma_settle, 3.0);
        acc.push(6.0, 0.0, 0.0, 0.0, 5.0);
        assert_eq!(acc.finish(true).sigma_settle, f64::INFINITY);
    }
}
