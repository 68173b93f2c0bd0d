//! A vectorised `exp` for the arguments of Gaussian basis functions (x ≤ 0).
//!
//! The basis activations are most of the cost of fitting and of roll-outs whose τ differ
//! (one table of N·T exponentials per distinct τ). `wide`'s general `f64x4::exp` handles the
//! whole f64 range and was barely faster than libm here; this kernel does only what the basis
//! needs: arguments in [`FAST_EXP_MIN`, 0],
//! Cody-Waite reduction by ln 2, a degree-12 Taylor polynomial on |r| ≤ ln 2 / 2 (truncation
//! below 2e-16) and the power of two built in the exponent bits. Callers fall back to libm for
//! anything below `FAST_EXP_MIN`, so subnormal results and underflow stay exact.

use wide::{f64x4, i64x4};

/// Smallest argument the kernel accepts; below it `2^n` would leave the normal range.
pub(crate) const FAST_EXP_MIN: f64 = -708.0;

const LOG2_E: f64 = std::f64::consts::LOG2_E;
// ln 2 split so that n * LN2_HI is exact for |n| < 2^11 (fdlibm's split).
const LN2_HI: f64 = 0.693_145_751_953_125;
const LN2_LO: f64 = 1.428_606_820_309_417_2e-6;
// 1/k! for k = 12 down to 2.
const TAYLOR: [f64; 11] = [
    1.0 / 479_001_600.0,
    1.0 / 39_916_800.0,
    1.0 / 3_628_800.0,
    1.0 / 362_880.0,
    1.0 / 40_320.0,
    1.0 / 5_040.0,
    1.0 / 720.0,
    1.0 / 120.0,
    1.0 / 24.0,
    1.0 / 6.0,
    0.5,
];
/// Adding and subtracting 1.5 * 2^52 rounds to the nearest integer (ties to even) in two
/// additions, cheaper than a general `round`.
const SHIFTER: f64 = 6_755_399_441_055_744.0;

/// `exp` of four arguments, each in [`FAST_EXP_MIN`, 0]; within 2 ulp of libm there.
#[inline(always)]
pub(crate) fn exp_nonpositive(x: f64x4) -> f64x4 {
    let c = |k: f64| f64x4::splat(k);
    let n = x.mul_add(c(LOG2_E), c(SHIFTER)) - c(SHIFTER);
    let r = n.mul_neg_add(c(LN2_HI), x);
    let r = n.mul_neg_add(c(LN2_LO), r);
    let mut p = c(TAYLOR[0]);
    for k in &TAYLOR[1..] {
        p = p.mul_add(r, c(*k));
    }
    p = p.mul_add(r, f64x4::ONE);
    p = p.mul_add(r, f64x4::ONE);
    // 2^n: n + 1023 in the exponent field, via the 2^52 trick (exact for integer n).
    let biased = n + c(1023.0 + 4_503_599_627_370_496.0);
    let bits: i64x4 = wide::bytemuck::cast::<f64x4, i64x4>(biased) << 52;
    p * wide::bytemuck::cast::<i64x4, f64x4>(bits)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The spacing of the `f64`s at `x` (positive, finite): the distance to the next one up.
    /// `f64::EPSILON * x` is up to twice that (it is the spacing at the top of `x`'s binade).
    fn ulp(x: f64) -> f64 {
        f64::from_bits(x.to_bits() + 1) - x
    }

    #[test]
    fn ulp_is_the_real_spacing() {
        assert_eq!(ulp(1.0), f64::EPSILON);
        assert_eq!(ulp(1.999), f64::EPSILON);
        assert_eq!(ulp(0.75), f64::EPSILON / 2.0);
    }

    #[test]
    fn matches_libm_within_two_ulp_on_the_whole_range() {
        let mut worst: f64 = 0.0;
        let count = 200_000;
        for i in 0..count {
            let x = FAST_EXP_MIN * (i as f64 / count as f64).powi(2);
            let xs = [x, x * 0.5, x * 0.125, -(i as f64) * 1e-6];
            let fast = exp_nonpositive(f64x4::from(xs)).to_array();
            for (v, a) in fast.iter().zip(xs) {
                let exact = a.exp();
                worst = worst.max((v - exact).abs() / ulp(exact));
            }
        }
        assert!(worst <= 2.0, "worst error {worst} ulp");
        let edge = exp_nonpositive(f64x4::from([0.0, -0.0, FAST_EXP_MIN, -1e-300])).to_array();
        assert_eq!(edge[0], 1.0);
        assert_eq!(edge[1], 1.0);
        assert!((edge[2] / FAST_EXP_MIN.exp() - 1.0).abs() < 1e-15);
        assert_eq!(edge[3], 1.0);
    }
}
