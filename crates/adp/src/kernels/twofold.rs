//! Sums of products in twice the working precision (Ogita, Rump & Oishi, "Accurate sum and dot
//! product", SIAM J. Sci. Comput. 26 (2005)): the error-free transformations TwoSum (Knuth) and
//! TwoProduct (Dekker, by splitting, so no FMA instruction is needed). The result of [`Acc`] is
//! as accurate as if computed with a 106-bit significand and then rounded: its error is at most
//! ε|Σ| + γ²Σ|terms|. Used for the Riccati residual of the refinement in [`crate::care()`].
//!
//! Dekker's split overflows for |a| > 2^996 (≈ 6.7e299); the solvers' data are far from that.

/// s + e = a + b exactly (Knuth's TwoSum, no branch).
#[inline(always)]
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// a = h + l with h holding the upper 26 bits (Dekker's split by 2^27 + 1).
#[inline(always)]
fn split(a: f64) -> (f64, f64) {
    let c = 134_217_729.0 * a;
    let h = c - (c - a);
    (h, a - h)
}

/// p + e = a·b exactly (Dekker's TwoProduct).
#[inline(always)]
fn two_prod(a: f64, b: f64) -> (f64, f64) {
    let p = a * b;
    let (ah, al) = split(a);
    let (bh, bl) = split(b);
    (p, ((ah * bh - p) + ah * bl + al * bh) + al * bl)
}

/// A running sum s + c in twice the working precision (Dot2).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Acc {
    s: f64,
    c: f64,
}

impl Acc {
    /// Adds a·b (exactly, up to the final rounding of the correction term).
    #[inline(always)]
    pub fn add_prod(&mut self, a: f64, b: f64) {
        let (p, e) = two_prod(a, b);
        let (s, e2) = two_sum(self.s, p);
        self.s = s;
        self.c += e + e2;
    }

    /// Adds a.
    #[inline(always)]
    pub fn add(&mut self, a: f64) {
        let (s, e) = two_sum(self.s, a);
        self.s = s;
        self.c += e;
    }

    /// Adds a small term in working precision (a product of a low part, already ~ε times the
    /// leading terms: its own rounding is ε² relative).
    #[inline(always)]
    pub fn add_low(&mut self, a: f64) {
        self.c += a;
    }

    /// The sum as a double-double (hi, lo) with hi = fl(hi + lo).
    #[inline(always)]
    pub fn pair(self) -> (f64, f64) {
        let hi = self.s + self.c;
        (hi, self.c - (hi - self.s))
    }

    /// The sum rounded to working precision.
    #[inline(always)]
    pub fn value(self) -> f64 {
        self.s + self.c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_correction_carries_what_the_leading_sum_cannot_hold() {
        // 1 + 16·2⁻⁵⁴: each 2⁻⁵⁴ is below half an ulp of 1, so s stays 1 and the correction
        // gathers 2⁻⁵⁰ exactly; pair() rounds it into hi with nothing left over.
        let mut acc = Acc::default();
        acc.add(1.0);
        for _ in 0..16 {
            acc.add(2f64.powi(-54));
        }
        assert_eq!(acc.pair(), (1.0 + 2f64.powi(-50), 0.0));
        assert_eq!(acc.value(), 1.0 + 2f64.powi(-50));
        // 1 + 2⁻⁶⁰ - 1 = 2⁻⁶⁰ exactly (working precision gives 0).
        let mut acc = Acc::default();
        acc.add(1.0);
        acc.add(2f64.powi(-60));
        acc.add(-1.0);
        assert_eq!(acc.value(), 2f64.powi(-60));
        // a·b − fl(a·b) is recovered: (1 + 2⁻³⁰)² − fl((1 + 2⁻³⁰)²) = 2⁻⁶⁰.
        let a = 1.0 + 2f64.powi(-30);
        let mut acc = Acc::default();
        acc.add_prod(a, a);
        acc.add(-(a * a));
        assert_eq!(acc.value(), 2f64.powi(-60));
        let mut acc = Acc::default();
        acc.add(3.0);
        acc.add_low(0.5);
        assert_eq!(acc.pair(), (3.5, 0.0));
    }

    #[test]
    fn sums_that_cancel_are_exact() {
        // Analytic: (1 + 2^-30)(1 − 2^-30) − 1 = −2^-60, which plain f64 arithmetic returns as 0
        // (the product rounds to 1). The twofold sum returns it exactly.
        let d = 2f64.powi(-30);
        let mut acc = Acc::default();
        acc.add_prod(1.0 + d, 1.0 - d);
        acc.add(-1.0);
        assert_eq!((1.0 + d) * (1.0 - d) - 1.0, 0.0);
        assert_eq!(acc.value(), -(d * d));
        // Σ of 1e16, 1, −1e16 is 1 (plain: 0); the pair splits a value exactly.
        let mut acc = Acc::default();
        for v in [1e16, 1.0, -1e16] {
            acc.add(v);
        }
        assert_eq!(acc.value(), 1.0);
        let mut acc = Acc::default();
        acc.add(1.0);
        acc.add(1e-20);
        assert_eq!(acc.pair(), (1.0, 1e-20));
    }
}
