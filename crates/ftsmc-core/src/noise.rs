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
    /// The second normal of the last Box–Muller pair, not yet handed out.
    spare: Option<f64>,
}

impl NormalStream {
    /// The stream of channel `channel` of run `run` under `seed`.
    pub fn new(seed: u64, run: u64, channel: u64) -> Self {
        NormalStream { rng: keyed_rng(seed, run, *b"ftsmc-n1", channel), spare: None }
    }

    /// A stream keyed like [`NormalStream::new`] but under another domain `tag`.
    pub fn with_tag(seed: u64, index: u64, tag: [u8; 8], channel: u64) -> Self {
        NormalStream { rng: keyed_rng(seed, index, tag, channel), spare: None }
    }

    /// The next uniform number in [0, 1) (53 random bits).
    pub fn next_uniform(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// The next raw 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.rng.next_u64()
    }

    /// The next N(0,1) number: Box–Muller on two 53-bit uniforms (libm's log and
    /// sincos) gives two, handed out in turn (cosine first).
    pub fn next_normal(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let u1 = 1.0 - self.next_uniform(); // (0, 1]
        let u2 = self.next_uniform(); // [0, 1)
        let radius = libm::sqrt(-2.0 * libm::log(u1));
        let (s, c) = libm::sincos(core::f64::consts::TAU * u2);
        self.spare = Some(radius * s);
        radius * c
    }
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
    }

    #[test]
    fn sample_index_is_robust_at_boundaries() {
        for n in 0..5000usize {
            assert_eq!(sample_index(n as f64 * 0.01, 0.01), n);
            assert_eq!(sample_index(n as f64 * 0.01 + 0.0075, 0.01), n);
        }
    }
}
