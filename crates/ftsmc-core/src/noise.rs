//! Measurement noise (MODEL.md "Measurement"): `n = a·√v·N(0,1)`, drawn once
//! per `noise_period` and held, independently for position and velocity.
//!
//! The seeded stream is counter-based: sample k of channel c of run i under
//! seed S is a pure function of (S, i, c, k). Each (S, i) keys a ChaCha8
//! generator, each channel is one of its streams, so runs and channels never
//! share random numbers and any run can be recomputed alone.

use rand_chacha::ChaCha8Rng;
use rand_core::{Rng, SeedableRng};

/// Channel of the noise stream on the position measurement.
pub const CHANNEL_POSITION: u64 = 0;
/// Channel of the noise stream on the velocity measurement.
pub const CHANNEL_VELOCITY: u64 = 1;

/// Index of the noise sample held at time `t`: `⌊t/period + 10⁻⁹⌋`
/// (the 10⁻⁹ absorbs round-off of `n·h` at sample boundaries).
#[inline]
pub fn sample_index(t: f64, period: f64) -> usize {
    (t / period + 1e-9).floor().max(0.0) as usize
}

/// The ChaCha8 generator keyed by `(seed, index, tag)`, on stream `channel`.
///
/// Distinct keys give independent streams (ChaCha is a pseudo-random function of its key),
/// so no two (seed, index, tag, channel) share numbers, whatever order they are used in.
pub fn keyed_rng(seed: u64, index: u64, tag: [u8; 8], channel: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    key[8..16].copy_from_slice(&index.to_le_bytes());
    key[16..24].copy_from_slice(&tag);
    let mut rng = ChaCha8Rng::from_seed(key);
    rng.set_stream(channel);
    rng
}

/// One independent stream of standard normal numbers, keyed by (seed, run, channel).
#[derive(Debug, Clone)]
pub struct NormalStream {
    rng: ChaCha8Rng,
}

impl NormalStream {
    /// The stream of channel `channel` of run `run` under `seed`.
    pub fn new(seed: u64, run: u64, channel: u64) -> Self {
        NormalStream { rng: keyed_rng(seed, run, *b"ftsmc-n1", channel) }
    }

    /// A stream keyed like [`NormalStream::new`] but under another domain `tag`.
    pub fn with_tag(seed: u64, index: u64, tag: [u8; 8], channel: u64) -> Self {
        NormalStream { rng: keyed_rng(seed, index, tag, channel) }
    }

    /// The next uniform number in [0, 1) (53 random bits).
    pub fn next_uniform(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// The next raw 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.rng.next_u64()
    }

    /// The next N(0,1) number, by the ziggurat method (Marsaglia & Tsang 2000, 128
    /// layers, with Doornik's 2005 choice of independent bits for the layer). About
    /// 99 % of draws cost one uniform and a comparison; the rest use libm's exp and
    /// log, so every machine draws the same numbers.
    pub fn next_normal(&mut self) -> f64 {
        let z = ziggurat();
        loop {
            let bits = self.rng.next_u64();
            let i = (bits & 0x7f) as usize;
            let u = 2.0 * ((bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)) - 1.0; // [-1, 1)
            if u.abs() < z.ratio[i] {
                return u * z.x[i];
            }
            if i == 0 {
                return self.tail(ZIG_R, u < 0.0);
            }
            let x = u * z.x[i];
            let f0 = libm::exp(-0.5 * (z.x[i] * z.x[i] - x * x));
            let f1 = libm::exp(-0.5 * (z.x[i + 1] * z.x[i + 1] - x * x));
            if f1 + self.next_uniform() * (f0 - f1) < 1.0 {
                return x;
            }
        }
    }

    /// A draw from the normal's tail beyond `r` (Marsaglia 1964).
    #[cold]
    fn tail(&mut self, r: f64, negative: bool) -> f64 {
        loop {
            let x = libm::log(1.0 - self.next_uniform()) / r;
            let y = libm::log(1.0 - self.next_uniform());
            if -2.0 * y >= x * x {
                return if negative { x - r } else { r - x };
            }
        }
    }
}

const ZIG_LAYERS: usize = 128;
const ZIG_R: f64 = 3.442_619_855_899;
const ZIG_V: f64 = 9.912_563_035_262_17e-3;

/// The ziggurat's layer edges `x[i]` and ratios `x[i+1]/x[i]` (Doornik's construction).
struct Ziggurat {
    x: [f64; ZIG_LAYERS + 1],
    ratio: [f64; ZIG_LAYERS],
}

fn ziggurat() -> &'static Ziggurat {
    static TABLE: std::sync::OnceLock<Ziggurat> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let mut x = [0.0; ZIG_LAYERS + 1];
        let mut f = libm::exp(-0.5 * ZIG_R * ZIG_R);
        x[0] = ZIG_V / f;
        x[1] = ZIG_R;
        for i in 2..ZIG_LAYERS {
            x[i] = libm::sqrt(-2.0 * libm::log(ZIG_V / x[i - 1] + f));
            f = libm::exp(-0.5 * x[i] * x[i]);
        }
        x[ZIG_LAYERS] = 0.0;
        let ratio = core::array::from_fn(|i| x[i + 1] / x[i]);
        Ziggurat { x, ratio }
    })
}

/// Where a run's measurement noise comes from.
#[derive(Debug, Clone)]
pub enum NoiseSource<'a> {
    /// No noise: `n ≡ 0`.
    Off,
    /// The seeded stream, scaled by `a·√v`.
    Seeded {
        /// `a·√v`.
        scale: f64,
        /// Position channel.
        position: NormalStream,
        /// Velocity channel.
        velocity: NormalStream,
    },
    /// Given samples `(n1, n2)` in m and m/s, used as they are.
    Given(&'a [[f64; 2]]),
}

impl<'a> NoiseSource<'a> {
    /// The seeded source of run `run` under `seed` with amplitude `a` and variance `v` (off when `a·√v = 0`).
    pub fn seeded(seed: u64, run: u64, amp: f64, var: f64) -> Self {
        let scale = amp * var.sqrt();
        if scale == 0.0 {
            NoiseSource::Off
        } else {
            NoiseSource::Seeded {
                scale,
                position: NormalStream::new(seed, run, CHANNEL_POSITION),
                velocity: NormalStream::new(seed, run, CHANNEL_VELOCITY),
            }
        }
    }

    /// The next sample `(n1, n2)`. Samples are drawn in order, index `k` at the k-th call.
    pub fn next_sample(&mut self, k: usize) -> [f64; 2] {
        match self {
            NoiseSource::Off => [0.0, 0.0],
            NoiseSource::Seeded { scale, position, velocity } => {
                [*scale * position.next_normal(), *scale * velocity.next_normal()]
            }
            NoiseSource::Given(samples) => samples[k],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let draw = |s, r, c| {
            let mut n = NormalStream::new(s, r, c);
            (0..4).map(|_| n.next_normal()).collect::<Vec<_>>()
        };
        assert_eq!(draw(7, 3, 0), draw(7, 3, 0));
        assert_ne!(draw(7, 3, 0), draw(7, 3, 1));
        assert_ne!(draw(7, 3, 0), draw(7, 4, 0));
        assert_ne!(draw(7, 3, 0), draw(8, 3, 0));
    }

    #[test]
    fn normal_moments() {
        // 200k draws: the standard error of the mean is 1/√n ≈ 0.0022, of the variance √(2/n) ≈ 0.0032.
        let mut n = NormalStream::new(1, 0, 0);
        let xs: Vec<f64> = (0..200_000).map(|_| n.next_normal()).collect();
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64;
        assert!(mean.abs() < 5.0 * 0.0023, "mean {mean}");
        assert!((var - 1.0).abs() < 5.0 * 0.0032, "var {var}");
        // The tails: P(|Z| > 2) = 0.0455, P(|Z| > 3) = 0.0027; binomial standard errors at n = 200k.
        let share = |c: f64| xs.iter().filter(|x| x.abs() > c).count() as f64 / xs.len() as f64;
        assert!((share(2.0) - 0.04550).abs() < 5.0 * (0.0455f64 * 0.9545 / 2e5).sqrt(), "{}", share(2.0));
        assert!((share(3.0) - 0.00270).abs() < 5.0 * (0.0027f64 * 0.9973 / 2e5).sqrt(), "{}", share(3.0));
        assert!((share(3.5) - 0.000465).abs() < 5.0 * (0.000465f64 / 2e5).sqrt(), "{}", share(3.5));
        // Symmetry.
        let positive = xs.iter().filter(|x| **x > 0.0).count() as f64 / xs.len() as f64;
        assert!((positive - 0.5).abs() < 5.0 * (0.25f64 / 2e5).sqrt());
    }

    #[test]
    fn sample_index_is_robust_at_boundaries() {
        for n in 0..5000usize {
            assert_eq!(sample_index(n as f64 * 0.01, 0.01), n);
            assert_eq!(sample_index(n as f64 * 0.01 + 0.0075, 0.01), n);
        }
    }
}
