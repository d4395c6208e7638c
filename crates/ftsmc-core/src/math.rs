//! Scalar functions of the paper's notation, with one implementation on every machine.
//!
//! `pow`, `sin` and `cos` come from the pure-Rust `libm` crate rather than the
//! platform's C library, whose last bit differs between systems: the same
//! parameters and seed then give the same numbers everywhere.

/// `sgn(x)`: −1, 0 or +1, with `sgn(0) = 0` (MODEL.md); NaN stays NaN.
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

/// `sig(x, p) = sgn(x)·|x|^p`, the paper's `x^p` for every real x (MODEL.md).
#[inline]
pub fn sig(x: f64, p: f64) -> f64 {
    sgn(x) * pow(x.abs(), p)
}

/// `x^p` for `x ≥ 0` (musl's `pow`, < 1 ulp).
#[inline]
pub fn pow(x: f64, p: f64) -> f64 {
    libm::pow(x, p)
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

/// `max(a, b)` that keeps a NaN in `a` (f64::max would return `b`).
#[inline]
pub fn max_keep_nan(a: f64, b: f64) -> f64 {
    if a < b {
        b
    } else {
        a
    }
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

    #[test]
    fn max_keep_nan_does_not_hide_nan() {
        assert!(max_keep_nan(f64::NAN, 1e-4).is_nan());
        assert_eq!(max_keep_nan(1e-6, 1e-4), 1e-4);
        assert_eq!(max_keep_nan(2.0, 1e-4), 2.0);
    }
}
