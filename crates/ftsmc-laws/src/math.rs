//! Scalar functions of the paper's notation, with one implementation on every machine.
//!
//! `pow` is the project's own kernel ([`pow_kernel`]: only + − × ÷ and bit operations, at
//! most 2 ulp from musl's), the same on every path and every machine; `sin`, `cos` and
//! `log` come from the pure-Rust `libm` crate rather than the platform's C library, whose
//! last bit differs between systems. The same parameters and seed then give the same
//! numbers everywhere.

/// `sgn(x)`: −1, 0 or +1, with `sgn(0) = 0` (docs/model.md); NaN stays NaN.
#[inline]
pub fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        x * 0.0 // 0 for ±0, NaN for NaN
    }
}

/// `sig(x, p) = sgn(x)·|x|^p`, the paper's `x^p` for every real x (docs/model.md).
#[inline]
pub fn sig(x: f64, p: f64) -> f64 {
    sgn(x) * pow(x.abs(), p)
}

/// `x^p` for `x ≥ 0`: the project's own [`pow_kernel`] (about 1 ulp; the same bits on every machine).
#[inline]
pub fn pow(x: f64, p: f64) -> f64 {
    pow_kernel(x, p)
}

#[allow(clippy::excessive_precision)] // musl's constants, digit for digit
const LN2_HI: f64 = 6.931_471_803_691_238_164_90e-01; // ln 2 rounded to 32 significant bits: k·LN2_HI is exact
#[allow(clippy::excessive_precision)]
const LN2_LO: f64 = 1.908_214_929_270_587_700_02e-10; // ln 2 − LN2_HI

/// The exact product `a·b = hi + lo`: `lo = fma(a, b, −hi)`.
///
/// A fused multiply-add rounds once, so `lo` is the exact error of `hi` (no overflow
/// here) on every machine ([`fma`]).
#[inline(always)]
fn two_product(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    (p, fma(a, b, -p))
}

/// `a·b + c` rounded once (IEEE 754 fused multiply-add), the same bits on every path.
///
/// With the `std` feature (the simulator's build) this is `f64::mul_add`, which LLVM emits
/// as the FMA instruction inside the AVX2 batch path's `#[target_feature]` functions and as
/// the C library's correctly rounded `fma` elsewhere. Without `std` it is libm's correctly
/// rounded `fma`, which is chosen when the crate is compiled and so cannot use FMA in those
/// functions alone. Both round once: the value is the same.
#[inline(always)]
pub fn fma(a: f64, b: f64, c: f64) -> f64 {
    #[cfg(any(test, feature = "std"))]
    {
        a.mul_add(b, c)
    }
    #[cfg(not(any(test, feature = "std")))]
    {
        libm::fma(a, b, c)
    }
}

/// `√x`, correctly rounded (IEEE 754): `f64::sqrt` with `std` (which vectorises in the
/// batch path), libm's `sqrt` without; the same value.
#[inline(always)]
pub fn sqrt(x: f64) -> f64 {
    #[cfg(any(test, feature = "std"))]
    {
        x.sqrt()
    }
    #[cfg(not(any(test, feature = "std")))]
    {
        libm::sqrt(x)
    }
}

/// `ln m` for `m ∈ [√½, √2)`: `2·atanh(f)`, `f = (m−1)/(m+1)`, by its Taylor series to f²³
/// (|f| ≤ 0.1716, so the first term left out is below 3e-18). The series in `s = f²` is
/// evaluated by Estrin's scheme (short dependency chains), each `a + x·b` one fused
/// multiply-add ([`fma`]: one rounding, one instruction in the batch paths; engine 0.2).
#[inline(always)]
fn ln_reduced(m: f64) -> f64 {
    let f = (m - 1.0) / (m + 1.0);
    let s = f * f;
    let s2 = s * s;
    let s4 = s2 * s2;
    let s8 = s4 * s4;
    let a = fma(s2, fma(s, 1.0 / 9.0, 1.0 / 7.0), fma(s, 1.0 / 5.0, 1.0 / 3.0));
    let b = fma(s2, fma(s, 1.0 / 17.0, 1.0 / 15.0), fma(s, 1.0 / 13.0, 1.0 / 11.0));
    let c = fma(s2, 1.0 / 23.0, fma(s, 1.0 / 21.0, 1.0 / 19.0));
    let series = fma(s8, c, fma(s4, b, a));
    let two_f = 2.0 * f;
    fma(two_f * s, series, two_f)
}

/// `e^r` for `|r| ≤ 0.35`, by its Taylor series to r¹³ (remainder below 5e-18):
/// `1 + (r + r²·q(r))`, the leading 1 added last so its rounding is the only large one;
/// `q` by Estrin's scheme, each `a + x·b` one fused multiply-add (engine 0.2).
#[inline(always)]
fn exp_reduced(r: f64) -> f64 {
    const C: [f64; 14] = [
        1.0,
        1.0,
        1.0 / 2.0,
        1.0 / 6.0,
        1.0 / 24.0,
        1.0 / 120.0,
        1.0 / 720.0,
        1.0 / 5040.0,
        1.0 / 40320.0,
        1.0 / 362_880.0,
        1.0 / 3_628_800.0,
        1.0 / 39_916_800.0,
        1.0 / 479_001_600.0,
        1.0 / 6_227_020_800.0,
    ];
    let r2 = r * r;
    let r4 = r2 * r2;
    let r8 = r4 * r4;
    let a = fma(r2, fma(r, C[5], C[4]), fma(r, C[3], C[2]));
    let b = fma(r2, fma(r, C[9], C[8]), fma(r, C[7], C[6]));
    let c = fma(r2, fma(r, C[13], C[12]), fma(r, C[11], C[10]));
    let q = fma(r8, c, fma(r4, b, a));
    C[0] + fma(r2, q, C[1] * r)
}

/// `2^k` for an integer `k ∈ [−1022, 1023]`, from its bits.
#[inline(always)]
fn exp2i(k: i64) -> f64 {
    f64::from_bits(((k + 1023) as u64) << 52)
}

/// `x^y` for `x ≥ 0` as `exp(y·ln x)`, with `y·ln x` carried in double-double so the
/// result is within about 1 ulp (see the tests: at most 2 ulp from musl's pow).
///
/// Only `+ − × ÷`, exact products by fused multiply-add, comparisons and bit operations,
/// so every machine, and every lane of a batch ([`crate::lanes`]), gets the same bits.
/// Special cases: NaN in → NaN out; `x < 0` → NaN; `x^0 = 1`; `0^y` = 0 (y > 0) or
/// +inf (y < 0); `inf^y` = inf (y > 0) or 0 (y < 0); results past the double range
/// go to 0 or inf.
#[inline]
pub fn pow_kernel(x: f64, y: f64) -> f64 {
    if pow_fast_domain(x, y) {
        let (v, ok) = pow_core(x, y);
        if ok {
            return v;
        }
    }
    pow_slow(x, y)
}

/// Whether [`pow_core`] applies: `x` positive, normal and finite; `y` finite and ≠ 0.
#[inline(always)]
pub fn pow_fast_domain(x: f64, y: f64) -> bool {
    let b = x.to_bits();
    ((1u64 << 52)..0x7ff0_0000_0000_0000).contains(&b) && y.is_finite() && y != 0.0
}

/// `x^y` on [`pow_fast_domain`], without branches; `ok` is false when the result
/// would leave the normal range (then [`pow_kernel`] takes its slow path).
#[inline(always)]
pub fn pow_core(x: f64, y: f64) -> (f64, bool) {
    let (ef, m) = exponent_mantissa(x);
    let (hi, lo) = y_ln_x(ef, m, y);
    // e^(hi + lo) = 2^k · e^r,  r = hi − k·ln 2 + lo, |r| ≤ ln2/2 + ε.
    // Round to nearest (even) by the 1.5·2^52 trick: plain IEEE adds, no libm call.
    const ROUNDER: f64 = 6_755_399_441_055_744.0;
    let k = (hi * core::f64::consts::LOG2_E + ROUNDER) - ROUNDER;
    let r = (hi - k * LN2_HI) - k * LN2_LO + lo;
    let ok = (-708.0..=709.0).contains(&hi);
    // 2^k from the bits of k + ROUNDER, whose low mantissa bits hold k (two's complement):
    // adding 1023 there and shifting gives the exponent field directly.
    let kb = (if ok { k } else { 0.0 } + ROUNDER).to_bits().wrapping_add(1023);
    (exp_reduced(r) * f64::from_bits(kb << 52), ok)
}

/// `(e, m)` with `x = 2^e·m`, `m ∈ [√½, √2)`, for positive, normal, finite `x`; `e` as a
/// double. Without branches.
#[inline(always)]
fn exponent_mantissa(x: f64) -> (f64, f64) {
    let bits = x.to_bits();
    let m0 = f64::from_bits((bits & ((1u64 << 52) - 1)) | (1023u64 << 52));
    let big = m0 >= core::f64::consts::SQRT_2;
    let m = if big { m0 * 0.5 } else { m0 };
    // The exponent as a double without an int→float conversion (AVX2 has none for 64 bits):
    // 2^52 + biased exponent, read as a double, minus 2^52 + 1023 — exact.
    let ef = f64::from_bits(0x4330_0000_0000_0000 | (bits >> 52)) - 4_503_599_627_371_519.0 + if big { 1.0 } else { 0.0 };
    (ef, m)
}

/// `ln x = e·ln 2 + ln m` for positive, normal, finite `x = 2^e·m` (`m ∈ [√½, √2)`), with
/// `e·ln 2` split as in [`pow_core`] and `ln m` by the same series; without branches, so
/// a loop over lanes vectorises. About 1 ulp; the same bits on every path and machine.
#[inline(always)]
pub fn ln_core(x: f64) -> f64 {
    let (ef, m) = exponent_mantissa(x);
    ef * LN2_HI + (ef * LN2_LO + ln_reduced(m))
}

/// `y·ln x = hi + lo` (double-double) for `x = 2^e·m`.
#[inline(always)]
fn y_ln_x(ef: f64, m: f64, y: f64) -> (f64, f64) {
    // ln x = L_hi + L_lo with L_hi = e·LN2_HI exact.
    let l_hi = ef * LN2_HI;
    let l_lo = ef * LN2_LO + ln_reduced(m);
    let (big, big_err) = two_product(y, l_hi);
    let (small, small_err) = two_product(y, l_lo);
    let s = big + small;
    // Knuth's two-sum: the rounding error of big + small, exactly.
    let bv = s - big;
    (s, ((big - (s - bv)) + (small - bv)) + big_err + small_err)
}

/// Every case [`pow_core`] does not take: special values, subnormal `x`, results near
/// or past the ends of the double range. On the fast domain it computes what `pow_core` does.
#[cold]
fn pow_slow(x: f64, y: f64) -> f64 {
    if !(x > 0.0 && x < f64::INFINITY && y.is_finite()) || y == 0.0 {
        return pow_special(x, y);
    }
    let (mut bits, mut e) = (x.to_bits(), 0i64);
    if bits < (1u64 << 52) {
        // subnormal: scale into the normal range first
        bits = (x * 18_014_398_509_481_984.0).to_bits(); // 2^54
        e = -54;
    }
    e += ((bits >> 52) as i64) - 1023;
    let mut m = f64::from_bits((bits & ((1u64 << 52) - 1)) | (1023u64 << 52));
    if m >= core::f64::consts::SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    let (hi, lo) = y_ln_x(e as f64, m, y);
    if hi > 709.8 {
        return f64::INFINITY;
    }
    if hi < -745.2 {
        return 0.0;
    }
    const ROUNDER: f64 = 6_755_399_441_055_744.0;
    let k = (hi * core::f64::consts::LOG2_E + ROUNDER) - ROUNDER;
    let r = (hi - k * LN2_HI) - k * LN2_LO + lo;
    let ki = k as i64;
    let v = exp_reduced(r);
    if ki >= -1021 {
        if ki <= 1023 {
            v * exp2i(ki)
        } else {
            v * exp2i(ki - 1) * 2.0
        }
    } else {
        v * exp2i(ki + 600) * exp2i(-600)
    }
}

#[cold]
fn pow_special(x: f64, y: f64) -> f64 {
    if x.is_nan() || y.is_nan() || x < 0.0 {
        f64::NAN
    } else if y == 0.0 {
        1.0
    } else if x == 0.0 {
        if y > 0.0 {
            0.0
        } else {
            f64::INFINITY
        }
    } else if x == f64::INFINITY {
        if y > 0.0 {
            f64::INFINITY
        } else {
            0.0
        }
    } else if x == 1.0 {
        1.0
    } else if (x > 1.0) == (y > 0.0) {
        f64::INFINITY // y = ±inf
    } else {
        0.0
    }
}

/// `sin(x)` (musl's, < 1 ulp).
#[inline]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}

/// `cos(x)` (musl's, < 1 ulp).
#[inline]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sgn_of_zero_is_zero_and_nan_propagates() {
        assert_eq!(sgn(0.0), 0.0);
        assert_eq!(sgn(-0.0), 0.0);
        assert_eq!(sgn(3.0), 1.0);
        assert_eq!(sgn(-1e-300), -1.0);
        assert!(sgn(f64::NAN).is_nan());
    }

    #[test]
    fn sig_is_odd_and_matches_odd_ratio_power() {
        // η = 3/5: x^(3/5) for x < 0 is the real fifth root of x³, negative.
        let x = -0.243_f64; // (-0.243)^(1/5) = -0.753...; cubed
        let expected = -((0.243_f64).powf(0.2)).powi(3);
        assert!((sig(x, 0.6) - expected).abs() < 1e-15);
        assert_eq!(sig(0.0, 0.6), 0.0);
    }

    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    #[test]
    fn pow_kernel_is_within_a_few_ulp_of_musl() {
        // A deterministic spread of x over 2^-1070 .. 2^1000 and y over (-3, 3), plus the exponents
        // the FTSMC uses (η and η − 1 for η in (0, 1)).
        let mut state = 0x1234_5678_9abc_def0u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut worst = 0;
        for i in 0..200_000 {
            let x = if i % 2 == 0 { 2f64.powf(next() * 60.0 - 50.0) } else { 2f64.powf(next() * 2070.0 - 1070.0) };
            let y = if i % 3 == 0 { next() - 1.0 } else { 6.0 * next() - 3.0 };
            let (ours, reference) = (pow_kernel(x, y), libm::pow(x, y));
            if reference.is_finite() && reference > 1e-300 {
                worst = worst.max(ulps(ours, reference));
            } else {
                assert!(ours == reference || (reference < 1e-300 && ours < 1e-290), "{x}^{y}: {ours} vs {reference}");
            }
        }
        // musl's pow is within 0.52 ulp of the true value; ours is within 1.5 of musl's.
        assert!(worst <= 2, "worst error {worst} ulp");
        eprintln!("pow_kernel: worst {worst} ulp from musl over 200k cases");
    }

    #[test]
    fn ln_core_is_within_an_ulp_or_two_of_musl() {
        // x over the whole normal range, dense near 1 where ln x is small and its ulp fine.
        let mut worst = 0;
        for i in 0..200_000u64 {
            let t = (i as f64 + 0.5) / 200_000.0;
            let x = if i % 2 == 0 { 2f64.powf(t * 2040.0 - 1021.0) } else { 1.0 + (t - 0.5) * 0.8 };
            let (ours, reference) = (ln_core(x), libm::log(x));
            if reference != 0.0 {
                worst = worst.max(ulps(ours, reference));
            } else {
                assert_eq!(ours, 0.0, "ln 1");
            }
        }
        assert!(worst <= 2, "worst error {worst} ulp");
    }

    #[test]
    fn pow_kernel_special_cases() {
        assert_eq!(pow_kernel(0.0, 0.6), 0.0);
        assert_eq!(pow_kernel(0.0, -0.4), f64::INFINITY);
        assert_eq!(pow_kernel(2.0, 0.0), 1.0);
        assert_eq!(pow_kernel(f64::INFINITY, 0.5), f64::INFINITY);
        assert_eq!(pow_kernel(f64::INFINITY, -0.5), 0.0);
        assert_eq!(pow_kernel(1.0, 0.3), 1.0);
        assert!(pow_kernel(f64::NAN, 0.5).is_nan());
        assert!(pow_kernel(0.5, f64::NAN).is_nan());
        assert!(pow_kernel(-1.0, 0.5).is_nan());
        assert_eq!(pow_kernel(4.0, 0.5), 2.0);
        assert_eq!(pow_kernel(1e-4, -0.4), libm::pow(1e-4, -0.4));
        assert_eq!(pow_kernel(5e-324, 0.5), libm::pow(5e-324, 0.5));
    }
}
