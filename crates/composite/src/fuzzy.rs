//! A fuzzy PD slow controller in the manner of Kuo & Lin (Applied Soft Computing 2 (2002) 24-38).
//!
//! Their rule base is not public; this one is ours: inputs e = θ − θ_d and ė, each normalised by
//! its range and fuzzified by three triangular sets N, Z, P (peaks −1, 0, 1; saturated outside);
//! nine rules "if e is A_i and ė is B_j then u = −U·clamp(i + j, −2, 2)/2" with i, j ∈ {−1, 0, 1};
//! product inference, weighted-average defuzzification. Near the origin it is the PD law
//! u ≈ −U/2 (e/e_range + ė/ė_range), saturating at ±U.

use serde::{Deserialize, Serialize};

/// The fuzzy PD law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FuzzyPd {
    /// Normalising range of e \[rad\].
    pub error_range_rad: f64,
    /// Normalising range of ė \[rad/s\].
    pub rate_range_rad_s: f64,
    /// Output scale U \[N m\].
    pub output_n_m: f64,
}

impl Default for FuzzyPd {
    fn default() -> Self {
        Self { error_range_rad: 1.0, rate_range_rad_s: 0.5, output_n_m: 2.0 }
    }
}

fn memberships(v: f64) -> [f64; 3] {
    let v = v.clamp(-1.0, 1.0);
    [(-v).max(0.0), 1.0 - v.abs(), v.max(0.0)]
}

impl FuzzyPd {
    /// Checks the ranges: both normalising ranges finite and > 0, the output scale finite and
    /// ≥ 0 ([`crate::CompositeController::new`] calls it; a zero or negative range would divide
    /// by zero or flip the rule base).
    pub fn validate(&self) -> Result<(), crate::CompositeError> {
        for (name, v, positive) in [
            ("fuzzy error_range_rad", self.error_range_rad, true),
            ("fuzzy rate_range_rad_s", self.rate_range_rad_s, true),
            ("fuzzy output_n_m", self.output_n_m, false),
        ] {
            let ok = v.is_finite() && if positive { v > 0.0 } else { v >= 0.0 };
            if !ok {
                let expected = if positive { "a finite range > 0" } else { "a finite scale >= 0" };
                return Err(crate::CompositeError::InvalidParameter { name, value: v, expected });
            }
        }
        Ok(())
    }

    /// u(e, ė) (for ranges that pass [`Self::validate`]).
    pub fn control(&self, e: f64, e_dot: f64) -> f64 {
        let me = memberships(e / self.error_range_rad);
        let md = memberships(e_dot / self.rate_range_rad_s);
        let (mut num, mut den) = (0.0, 0.0);
        for (i, wi) in me.iter().enumerate() {
            for (j, wj) in md.iter().enumerate() {
                let w = wi * wj;
                let level = (i as i32 - 1 + j as i32 - 1).clamp(-2, 2) as f64 / 2.0;
                num += w * -self.output_n_m * level;
                den += w;
            }
        }
        if den > 0.0 { num / den } else { 0.0 }
    }
}
