//! Standard normal numbers from 64-bit random words, by the ziggurat method
//! (Marsaglia & Tsang 2000, 128 layers, with Doornik's 2005 choice of independent
//! bits for the layer).
//!
//! One function serves every stream (a run's [`super::NormalStream`], a batch's
//! [`super::NoiseLanes`]), and the sixteen-stream draw of [`super::chacha8`] runs its
//! first test with the same IEEE operations, so a run's noise is the same numbers
//! whichever path draws it.

/// The uniform number in [0, 1) of a random word's 53 high bits.
#[inline(always)]
pub fn uniform(bits: u64) -> f64 {
    (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// The next N(0,1) number from the words `next_u64` gives. About 99 % of draws cost
/// one word and a comparison; the rest use libm's exp and log (pure Rust), so every
/// machine draws the same numbers.
#[inline(always)]
pub fn standard_normal(next_u64: &mut impl FnMut() -> u64) -> f64 {
    let z = table();
    let bits = next_u64();
    let i = (bits & 0x7f) as usize;
    let u = 2.0 * uniform(bits) - 1.0; // [-1, 1)
    if u.abs() < z.ratio[i] {
        return u * z.x[i];
    }
    rejected(next_u64, i, u)
}

/// The rest of [`standard_normal`] after a first word that fell outside its layer's
/// inner box: the wedge test, then more words until one is accepted.
#[cold]
#[inline(never)]
pub(super) fn rejected(next_u64: &mut impl FnMut() -> u64, mut i: usize, mut u: f64) -> f64 {
    let z = table();
    loop {
        if i == 0 {
            return tail(next_u64, ZIG_R, u < 0.0);
        }
        let x = u * z.x[i];
        let f0 = libm::exp(-0.5 * (z.x[i] * z.x[i] - x * x));
        let f1 = libm::exp(-0.5 * (z.x[i + 1] * z.x[i + 1] - x * x));
        if f1 + uniform(next_u64()) * (f0 - f1) < 1.0 {
            return x;
        }
        let bits = next_u64();
        i = (bits & 0x7f) as usize;
        u = 2.0 * uniform(bits) - 1.0;
        if u.abs() < z.ratio[i] {
            return u * z.x[i];
        }
    }
}

/// A draw from the normal's tail beyond `r` (Marsaglia 1964).
fn tail(next_u64: &mut impl FnMut() -> u64, r: f64, negative: bool) -> f64 {
    loop {
        let x = libm::log(1.0 - uniform(next_u64())) / r;
        let y = libm::log(1.0 - uniform(next_u64()));
        if -2.0 * y >= x * x {
            return if negative { x - r } else { r - x };
        }
    }
}

const ZIG_LAYERS: usize = 128;
const ZIG_R: f64 = 3.442_619_855_899;
const ZIG_V: f64 = 9.912_563_035_262_17e-3;

/// The ziggurat's layer edges `x[i]` and ratios `x[i+1]/x[i]` (Doornik's construction).
pub(super) struct Ziggurat {
    pub(super) x: [f64; ZIG_LAYERS + 1],
    pub(super) ratio: [f64; ZIG_LAYERS],
}

pub(super) fn table() -> &'static Ziggurat {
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
