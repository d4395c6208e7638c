//! The number type of the closed loop: one run (`f64`) or a batch of runs in
//! lanes ([`Lanes`]; batches use [`F64x8`]), with the same operations in the same order per lane.
//!
//! Everything the closed loop computes per run is written once, generic over
//! [`Real`]. A lane of a `Lanes` therefore goes through exactly the IEEE
//! operations the `f64` path performs, and a run's numbers are bit-identical
//! whichever path, batch or lane computed it. Branches become selects; `pow` is
//! [`crate::math::pow_kernel`] lane by lane.

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, DivAssign, Mul, MulAssign, Neg, Sub, SubAssign};

use crate::math::{pow_core, pow_fast_domain, pow_kernel};
use crate::params::Params;

/// One parameter of a batch of runs, lane by lane; lanes past the last run repeat it.
#[inline]
pub fn per_lane<T: Real>(runs: &[Params], f: impl Fn(&Params) -> f64) -> T {
    T::from_fn(|i| f(&runs[i.min(runs.len() - 1)]))
}

/// A real number type of the closed loop: `f64`, or several runs' values side by side.
pub trait Real:
    Copy
    + Debug
    + PartialEq
    + 'static
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// A per-lane condition.
    type Mask: Copy;
    /// Number of lanes.
    const LANES: usize;
    /// Every lane `x`.
    fn splat(x: f64) -> Self;
    /// Lane `i`.
    fn lane(self, i: usize) -> f64;
    /// Lanes from a function of the lane index.
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self;
    /// `|x|`.
    fn abs(self) -> Self;
    /// `a > b`.
    fn gt(self, b: Self) -> Self::Mask;
    /// `a < b`.
    fn lt(self, b: Self) -> Self::Mask;
    /// `a >= b`.
    fn ge(self, b: Self) -> Self::Mask;
    /// `a <= b`.
    fn le(self, b: Self) -> Self::Mask;
    /// `x` is NaN.
    fn is_nan(self) -> Self::Mask;
    /// A mask from a function of the lane index.
    fn mask_from_fn(f: impl FnMut(usize) -> bool) -> Self::Mask;
    /// `a && b`, lane by lane.
    fn and(a: Self::Mask, b: Self::Mask) -> Self::Mask;
    /// `!a`, lane by lane.
    fn not(a: Self::Mask) -> Self::Mask;
    /// Whether any lane of the mask is set.
    fn any(a: Self::Mask) -> bool;
    /// Lane `i` of the mask.
    fn mask_lane(a: Self::Mask, i: usize) -> bool;
    /// `if mask { a } else { b }`, lane by lane.
    fn select(mask: Self::Mask, a: Self, b: Self) -> Self;
    /// `x` is finite (neither ±inf nor NaN), as `f64::is_finite`.
    #[inline(always)]
    fn is_finite(self) -> Self::Mask {
        self.abs().lt(Self::splat(f64::INFINITY))
    }
    /// `x^y` by [`pow_kernel`], lane by lane.
    fn pow(self, y: Self) -> Self;
    /// `sgn(x)`: −1, 0, +1; NaN stays NaN (as [`crate::math::sgn`]).
    #[inline(always)]
    fn sgn(self) -> Self {
        let zero = Self::splat(0.0);
        Self::select(self.gt(zero), Self::splat(1.0), Self::select(self.lt(zero), Self::splat(-1.0), self * zero))
    }
    /// `sig(x, p) = sgn(x)·|x|^p` (as [`crate::math::sig`]).
    #[inline(always)]
    fn sig(self, p: Self) -> Self {
        self.sgn() * self.abs().pow(p)
    }
}

impl Real for f64 {
    type Mask = bool;
    const LANES: usize = 1;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn lane(self, _i: usize) -> f64 {
        self
    }
    #[inline(always)]
    fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        f(0)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn gt(self, b: Self) -> bool {
        self > b
    }
    #[inline(always)]
    fn lt(self, b: Self) -> bool {
        self < b
    }
    #[inline(always)]
    fn ge(self, b: Self) -> bool {
        self >= b
    }
    #[inline(always)]
    fn le(self, b: Self) -> bool {
        self <= b
    }
    #[inline(always)]
    fn is_nan(self) -> bool {
        f64::is_nan(self)
    }
    #[inline(always)]
    fn mask_from_fn(mut f: impl FnMut(usize) -> bool) -> bool {
        f(0)
    }
    #[inline(always)]
    fn and(a: bool, b: bool) -> bool {
        a & b
    }
    #[inline(always)]
    fn not(a: bool) -> bool {
        !a
    }
    #[inline(always)]
    fn any(a: bool) -> bool {
        a
    }
    #[inline(always)]
    fn mask_lane(a: bool, _i: usize) -> bool {
        a
    }
    #[inline(always)]
    fn select(mask: bool, a: Self, b: Self) -> Self {
        if mask {
            a
        } else {
            b
        }
    }
    #[inline(always)]
    fn pow(self, y: Self) -> Self {
        pow_kernel(self, y)
    }
}

/// `N` runs' values side by side (structure of arrays).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(32))]
pub struct Lanes<const N: usize>(pub [f64; N]);

/// Four lanes: one AVX2 register.
pub type F64x4 = Lanes<4>;
/// Eight lanes: two AVX2 registers, two independent dependency chains for the CPU to overlap.
pub type F64x8 = Lanes<8>;

macro_rules! lanewise {
    ($tr:ident, $f:ident, $op:tt, $tra:ident, $fa:ident) => {
        impl<const N: usize> $tr for Lanes<N> {
            type Output = Lanes<N>;
            #[inline(always)]
            fn $f(self, b: Lanes<N>) -> Lanes<N> {
                Lanes(core::array::from_fn(|i| self.0[i] $op b.0[i]))
            }
        }
        impl<const N: usize> $tra for Lanes<N> {
            #[inline(always)]
            fn $fa(&mut self, b: Lanes<N>) {
                *self = *self $op b;
            }
        }
    };
}
lanewise!(Add, add, +, AddAssign, add_assign);
lanewise!(Sub, sub, -, SubAssign, sub_assign);
lanewise!(Mul, mul, *, MulAssign, mul_assign);
lanewise!(Div, div, /, DivAssign, div_assign);

impl<const N: usize> Neg for Lanes<N> {
    type Output = Lanes<N>;
    #[inline(always)]
    fn neg(self) -> Lanes<N> {
        Lanes(self.0.map(|x| -x))
    }
}

/// A lane-wise condition of [`Lanes`]: all ones (true) or all zeros (false) per lane,
/// as the vector compare instructions produce it, so selects are bitwise blends.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(32))]
pub struct LaneMask<const N: usize>(pub [u64; N]);

#[inline(always)]
fn bits(c: bool) -> u64 {
    if c {
        u64::MAX
    } else {
        0
    }
}

impl<const N: usize> Real for Lanes<N> {
    type Mask = LaneMask<N>;
    const LANES: usize = N;
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Lanes([x; N])
    }
    #[inline(always)]
    fn lane(self, i: usize) -> f64 {
        self.0[i]
    }
    #[inline(always)]
    fn from_fn(f: impl FnMut(usize) -> f64) -> Self {
        Lanes(core::array::from_fn(f))
    }
    #[inline(always)]
    fn abs(self) -> Self {
        Lanes(self.0.map(f64::abs))
    }
    #[inline(always)]
    fn gt(self, b: Self) -> LaneMask<N> {
        LaneMask(core::array::from_fn(|i| bits(self.0[i] > b.0[i])))
    }
    #[inline(always)]
    fn lt(self, b: Self) -> LaneMask<N> {
        LaneMask(core::array::from_fn(|i| bits(self.0[i] < b.0[i])))
    }
    #[inline(always)]
    fn ge(self, b: Self) -> LaneMask<N> {
        LaneMask(core::array::from_fn(|i| bits(self.0[i] >= b.0[i])))
    }
    #[inline(always)]
    fn le(self, b: Self) -> LaneMask<N> {
        LaneMask(core::array::from_fn(|i| bits(self.0[i] <= b.0[i])))
    }
    #[inline(always)]
    fn is_nan(self) -> LaneMask<N> {
        LaneMask(core::array::from_fn(|i| bits(self.0[i].is_nan())))
    }
    #[inline(always)]
    fn mask_from_fn(mut f: impl FnMut(usize) -> bool) -> LaneMask<N> {
        LaneMask(core::array::from_fn(|i| bits(f(i))))
    }
    #[inline(always)]
    fn and(a: LaneMask<N>, b: LaneMask<N>) -> LaneMask<N> {
        LaneMask(core::array::from_fn(|i| a.0[i] & b.0[i]))
    }
    #[inline(always)]
    fn not(a: LaneMask<N>) -> LaneMask<N> {
        LaneMask(a.0.map(|x| !x))
    }
    #[inline(always)]
    fn any(a: LaneMask<N>) -> bool {
        a.0.iter().fold(0, |acc, &x| acc | x) != 0
    }
    #[inline(always)]
    fn mask_lane(a: LaneMask<N>, i: usize) -> bool {
        a.0[i] != 0
    }
    #[inline(always)]
    fn select(mask: LaneMask<N>, a: Self, b: Self) -> Self {
        Lanes(core::array::from_fn(|i| f64::from_bits((a.0[i].to_bits() & mask.0[i]) | (b.0[i].to_bits() & !mask.0[i]))))
    }
    #[inline(always)]
    fn pow(self, y: Self) -> Self {
        // The branch-free core on all lanes, then the slow path for lanes it does not cover:
        // per lane, the very operations pow_kernel performs.
        let mut out = [0.0; N];
        let mut all_ok = true;
        for i in 0..N {
            let (v, ok) = pow_core(self.0[i], y.0[i]);
            out[i] = v;
            all_ok &= ok & pow_fast_domain(self.0[i], y.0[i]);
        }
        if !all_ok {
            for i in 0..N {
                out[i] = pow_kernel(self.0[i], y.0[i]);
            }
        }
        Lanes(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_compute_what_f64_computes() {
        let xs = [0.0, -0.0, 1e-300, 5e-324, 0.37, 2.5, f64::NAN, f64::INFINITY, -3.0, 1e-4];
        for w in xs.windows(4) {
            let v: F64x4 = Lanes([w[0], w[1], w[2], w[3]]);
            let y: F64x4 = Lanes([0.6, -0.4, 0.6, 0.3]);
            let p = v.abs().pow(y);
            let s = v.sgn();
            for i in 0..4 {
                assert_eq!(p.0[i].to_bits(), pow_kernel(w[i].abs(), y.0[i]).to_bits());
                assert_eq!(s.0[i].to_bits(), crate::math::sgn(w[i]).to_bits(), "{}", w[i]);
            }
        }
    }
}
