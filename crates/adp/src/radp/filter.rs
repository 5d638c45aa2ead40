//! Low-pass filtering of RADP data that keeps the data exact.
//!
//! If x and u satisfy ẋ = Ax + Bu and both pass through the same linear time-invariant filter
//! F(s) (zero start, or a start at an equilibrium), the filtered signals satisfy the same
//! equation: ẋ_f = Ax_f + Bu_f. Their residual r = ẋ_f − Ax_f − Bu_f obeys ṙ = −ωr for a
//! first-order stage ω/(s + ω), so it stays 0 from a consistent start and otherwise decays as
//! e^(−ωt). RADP on (x_f, u_f) therefore learns the same (P, K) with no knowledge of A or B,
//! while measurement noise, encoder steps and the flexible modes (above the cutoff) are
//! attenuated by |F(jω)| before they enter δ_xx, I_xx and I_xu.
//!
//! The filter here is a cascade of `order` identical first-order stages ω_c/(s + ω_c),
//! discretised exactly for the signals a sampled-data controller sees: the state is taken as
//! linear between samples (first-order hold: exact for piecewise-linear x, O(h²) for smooth x)
//! and the first stage of the input as held from each sample to the next (zero-order hold: exact
//! for the held input); later stages of the input see the continuous output of the first and
//! use the first-order hold. With a = e^(−ω_c h) and c = (1 − a)/(ω_c h), one stage is
//! y_k = a y_(k−1) + (c − a) v_(k−1) + (1 − c) v_k (hold of v linear) or
//! y_k = a y_(k−1) + (1 − a) v_(k−1) (v held).

use crate::AdpError;
use serde::{Deserialize, Serialize};

/// A cascade of `order` first-order low-pass stages of cutoff `cutoff_rad_s`, applied alike to
/// the state and the input of RADP data (see the module docs for why that is exact).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DataFilter {
    /// Cutoff ω_c of each stage \[rad/s\].
    pub cutoff_rad_s: f64,
    /// Number of stages (1..=4).
    pub order: usize,
}

impl DataFilter {
    /// Checks the cutoff (finite, > 0) and the order (1..=4).
    pub fn validate(&self) -> Result<(), AdpError> {
        if !(self.cutoff_rad_s.is_finite() && self.cutoff_rad_s > 0.0) {
            return Err(AdpError::InvalidParameter {
                name: "filter.cutoff_rad_s",
                value: self.cutoff_rad_s,
                expected: "a finite cutoff > 0 rad/s",
            });
        }
        if !(1..=4).contains(&self.order) {
            return Err(AdpError::InvalidParameter { name: "filter.order", value: self.order as f64, expected: "1..=4 stages" });
        }
        Ok(())
    }

    /// The time after which the filter's memory of a unit input that stopped has decayed below
    /// `fraction`: the smallest t with e^(−ω_c t) Σ_(k<order) (ω_c t)^k/k! ≤ fraction (the
    /// impulse-response tail of the cascade), found by bisection.
    pub fn settling_time_s(&self, fraction: f64) -> f64 {
        let tail = |x: f64| {
            let (mut term, mut sum) = (1.0, 1.0);
            for k in 1..self.order {
                term *= x / k as f64;
                sum += term;
            }
            (-x).exp() * sum
        };
        let (mut lo, mut hi) = (0.0, 1.0);
        while tail(hi) > fraction && hi < 1e3 {
            hi *= 2.0;
        }
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if tail(mid) > fraction { lo = mid } else { hi = mid }
        }
        hi / self.cutoff_rad_s
    }

    /// |F(jω)| = (1 + (ω/ω_c)²)^(−order/2).
    pub fn gain_at(&self, omega_rad_s: f64) -> f64 {
        (1.0 + (omega_rad_s / self.cutoff_rad_s).powi(2)).powf(-0.5 * self.order as f64)
    }
}

/// The running state of a [`DataFilter`] on n states and m inputs, advanced one sample at a
/// time (what an online learner carries; [`super::RadpData::from_filtered_samples`] runs it over
/// recorded data).
#[derive(Debug, Clone, PartialEq)]
pub struct FilterState {
    filter: DataFilter,
    /// Stage outputs, stage-major: x stages then u stages.
    x: Vec<f64>,
    u: Vec<f64>,
    /// The last raw state (the first stage's previous input).
    x_raw: Vec<f64>,
    n: usize,
    m: usize,
    /// (h, a, c) of the last step, reused while h is unchanged.
    coef: (f64, f64, f64),
}

impl FilterState {
    /// Starts at rest: every stage at the state `x0` and at the input `u_before` (the input
    /// held before the first sample; an equilibrium start makes the filtered data exact from
    /// the first sample).
    pub fn new(filter: DataFilter, x0: &[f64], u_before: &[f64]) -> Result<Self, AdpError> {
        filter.validate()?;
        if let Some(v) = x0.iter().chain(u_before).find(|v| !v.is_finite()) {
            return Err(AdpError::NonFinite { name: "filter start (x0, u_before)", row: 0, col: 0, value: *v });
        }
        let (n, m) = (x0.len(), u_before.len());
        if n == 0 || m == 0 {
            return Err(AdpError::InvalidParameter {
                name: "filter start",
                value: (n.min(m)) as f64,
                expected: "at least one state and one input",
            });
        }
        let x = x0.iter().copied().cycle().take(n * filter.order).collect();
        let u = u_before.iter().copied().cycle().take(m * filter.order).collect();
        Ok(Self { filter, x, u, x_raw: x0.to_vec(), n, m, coef: (f64::NAN, 0.0, 0.0) })
    }

    /// Restarts at rest at `x0` with the input `u_before` held before (as [`Self::new`]).
    ///
    /// # Errors
    /// [`AdpError::Shape`] if the lengths differ from the start's, [`AdpError::NonFinite`] for
    /// a non-finite entry; the state is left as it was.
    pub fn reset(&mut self, x0: &[f64], u_before: &[f64]) -> Result<(), AdpError> {
        self.check(x0, u_before)?;
        for (y, v) in self.x.iter_mut().zip(x0.iter().cycle()) {
            *y = *v;
        }
        for (y, v) in self.u.iter_mut().zip(u_before.iter().cycle()) {
            *y = *v;
        }
        self.x_raw.copy_from_slice(x0);
        Ok(())
    }

    fn check(&self, x: &[f64], u: &[f64]) -> Result<(), AdpError> {
        for (name, v, len) in [("filter state x", x, self.n), ("filter input u", u, self.m)] {
            if v.len() != len {
                return Err(AdpError::Shape { name, expected_rows: len, expected_cols: 1, found_rows: v.len(), found_cols: 1 });
            }
            if let Some((i, bad)) = v.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(AdpError::NonFinite { name, row: i, col: 0, value: *bad });
            }
        }
        Ok(())
    }

    /// The filter.
    pub fn filter(&self) -> DataFilter {
        self.filter
    }

    /// Advances by one sample step h: `x` the state measured at the new sample, `u_held` the
    /// input held over the step just ended. The filtered state and input at the new sample are
    /// then [`Self::state`] and [`Self::input`].
    ///
    /// # Errors
    /// [`AdpError::Shape`] if `x` or `u_held` do not have the lengths of the start,
    /// [`AdpError::NonFinite`] for a non-finite entry, [`AdpError::InvalidParameter`] unless
    /// 0 < h < ∞; the state is left as it was.
    pub fn step(&mut self, h: f64, x: &[f64], u_held: &[f64]) -> Result<(), AdpError> {
        self.check(x, u_held)?;
        if !(h > 0.0 && h.is_finite()) {
            return Err(AdpError::InvalidParameter { name: "h (filter step)", value: h, expected: "a finite step > 0" });
        }
        if h != self.coef.0 {
            let wh = self.filter.cutoff_rad_s * h;
            let a = (-wh).exp();
            // c = (1 − e^(−wh))/wh, by exp_m1 so that small wh keeps its digits; below 1e-12 its
            // series 1 − wh/2 (exact to ε, and defined where wh underflows to 0). Each stage is
            // then a convex combination (a, c − a, 1 − c ≥ 0, summing to 1): finite in, finite out.
            let c = if wh > 1e-12 { -(-wh).exp_m1() / wh } else { 1.0 - 0.5 * wh };
            self.coef = (h, a, c);
        }
        let (_, a, c) = self.coef;
        let order = self.filter.order;
        for i in 0..self.n {
            let (mut v_old, mut v_new) = (self.x_raw[i], x[i]);
            for s in 0..order {
                let y = &mut self.x[s * self.n + i];
                let old = *y;
                *y = a * old + (c - a) * v_old + (1.0 - c) * v_new;
                (v_old, v_new) = (old, *y);
            }
            self.x_raw[i] = x[i];
        }
        for j in 0..self.m {
            let y = &mut self.u[j];
            let old = *y;
            *y = a * old + (1.0 - a) * u_held[j];
            let (mut v_old, mut v_new) = (old, *y);
            for s in 1..order {
                let y = &mut self.u[s * self.m + j];
                let old = *y;
                *y = a * old + (c - a) * v_old + (1.0 - c) * v_new;
                (v_old, v_new) = (old, *y);
            }
        }
        Ok(())
    }

    /// The filtered state at the last sample.
    pub fn state(&self) -> &[f64] {
        let s = self.filter.order - 1;
        &self.x[s * self.n..(s + 1) * self.n]
    }

    /// The filtered input at the last sample (continuous in time: the trapezoidal rule applies).
    pub fn input(&self) -> &[f64] {
        let s = self.filter.order - 1;
        &self.u[s * self.m..(s + 1) * self.m]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiny_cutoff_steps_by_the_series() {
        // ω_c h = 1e-13 (the series branch of c): from rest, a state that ramps from 0 to 1 over
        // the step leaves the first stage at ω_c h/2 (the first-order filter of a ramp, to
        // O((ω_c h)²)); the exact branch at ω_c h = 1e-6 gives the same law, scaled.
        for (cutoff, h) in [(1e-10, 1e-3), (1e-3, 1e-3)] {
            let mut f = FilterState::new(DataFilter { cutoff_rad_s: cutoff, order: 1 }, &[0.0], &[0.0]).unwrap();
            f.step(h, &[1.0], &[0.0]).unwrap();
            let wh = cutoff * h;
            // The stage is a convex combination with weight 1 − c on the new sample: that
            // difference carries an absolute rounding of a few ε (2e-3 relative at 1e-13).
            assert!((f.state()[0] - 0.5 * wh).abs() < 1e-6 * wh + 4.0 * f64::EPSILON, "ω_c h = {wh}: {}", f.state()[0]);
        }
    }

    fn filt(order: usize) -> DataFilter {
        DataFilter { cutoff_rad_s: 10.0, order }
    }

    #[test]
    fn a_sine_leaves_with_the_analytic_gain_and_a_constant_unchanged() {
        // x = sin(ωt) sampled at h = 1e-4 s, ω = 7 rad/s: after 5 s (35 time constants of the
        // stages) the output amplitude is |F(jω)| to the FOH's O((ωh)²) ≈ 5e-7 relative.
        for order in 1..=3 {
            let f = filt(order);
            let (h, w) = (1e-4, 7.0);
            let mut st = FilterState::new(f, &[0.0, 2.5], &[2.5]).unwrap();
            let mut peak: f64 = 0.0;
            for k in 1..=80_000 {
                let t = k as f64 * h;
                st.step(h, &[(w * t).sin(), 2.5], &[2.5]).unwrap();
                if t > 5.0 {
                    peak = peak.max(st.state()[0].abs());
                }
                assert!((st.state()[1] - 2.5).abs() < 1e-12 && (st.input()[0] - 2.5).abs() < 1e-12);
            }
            // The sampled peak misses the true one by at most 1 − cos(ωh/2) ≈ 6e-8.
            assert!((peak / f.gain_at(w) - 1.0).abs() < 1e-5, "order {order}: {peak} vs {}", f.gain_at(w));
        }
    }

    #[test]
    fn the_held_input_is_filtered_exactly() {
        // One stage, u held at 1 from t = 0: y(t) = 1 − e^(−ω_c t) exactly at every sample,
        // whatever the step (here a coarse h = 0.03 s, ω_c h = 0.3).
        let mut st = FilterState::new(filt(1), &[0.0], &[0.0]).unwrap();
        for k in 1..=50 {
            st.step(0.03, &[0.0], &[1.0]).unwrap();
            let exact = 1.0 - (-10.0 * 0.03 * k as f64).exp();
            assert!((st.input()[0] - exact).abs() < 1e-14, "{k}");
        }
    }

    #[test]
    fn settling_times_match_the_closed_forms() {
        // One stage: e^(−ω_c t) = f at t = ln(1/f)/ω_c. Two stages: (1 + x)e^(−x) = 1e-2 at
        // x = 6.6384 (the root, by hand to 5 digits).
        let one = DataFilter { cutoff_rad_s: 20.0, order: 1 };
        assert!((one.settling_time_s(1e-2) - (100.0f64).ln() / 20.0).abs() < 1e-12);
        let two = DataFilter { cutoff_rad_s: 20.0, order: 2 };
        assert!((two.settling_time_s(1e-2) * 20.0 - 6.6384).abs() < 1e-4, "{}", two.settling_time_s(1e-2) * 20.0);
    }

    #[test]
    fn bad_filters_are_typed_errors() {
        assert!(DataFilter { cutoff_rad_s: 0.0, order: 2 }.validate().is_err());
        assert!(DataFilter { cutoff_rad_s: f64::NAN, order: 2 }.validate().is_err());
        assert!(DataFilter { cutoff_rad_s: 1.0, order: 0 }.validate().is_err());
        assert!(DataFilter { cutoff_rad_s: 1.0, order: 5 }.validate().is_err());
        assert!(FilterState::new(filt(2), &[f64::INFINITY], &[0.0]).is_err());
        assert!(FilterState::new(filt(2), &[], &[0.0]).is_err());
    }
}

#[cfg(test)]
mod learning_tests {
    use super::*;
    use crate::radp::{RadpData, RadpOptions, SplitMix64, radp};
    use crate::{care, mat_from_row_major};

    /// A double integrator ẋ = [x2, 0.5u] under u = −K_0x + e (ZOH, h = 1e-3 s, simulated by
    /// its exact discretisation), learned from samples of x with white noise of standard
    /// deviation `sigma` on x1, raw or filtered; returns ‖K − K_care‖/‖K_care‖.
    fn learned_error(sigma: f64, filter: Option<DataFilter>) -> Result<f64, crate::AdpError> {
        let (h, b, n_samples) = (1e-3, 0.5, 20_000);
        let k0 = [3.0, 5.0];
        let mut rng = SplitMix64::new(7);
        let (mut x, mut times, mut states, mut inputs) = ([0.0f64, 0.0], vec![], vec![], vec![]);
        for k in 0..=n_samples {
            let t = k as f64 * h;
            let meas = [x[0] + sigma * rng.next_gaussian(), x[1]];
            let e: f64 = (1..=6).map(|i| 0.3 * (0.4 * i as f64 * t).sin()).sum();
            let u = -k0[0] * meas[0] - k0[1] * meas[1] + e;
            times.push(t);
            states.extend_from_slice(&meas);
            inputs.push(u);
            x = [x[0] + h * x[1] + 0.5 * b * h * h * u, x[1] + b * h * u];
        }
        let boundaries: Vec<usize> = (0..=n_samples).step_by(50).collect();
        let data = match filter {
            None => RadpData::from_samples(2, 1, &times, &states, &inputs, &boundaries),
            Some(f) => RadpData::from_filtered_samples(2, 1, &times, &states, &inputs, &boundaries, f),
        }
        .unwrap();
        let q = mat_from_row_major(&[1.0, 0.0, 0.0, 0.1], 2, 2);
        let r = mat_from_row_major(&[1.0], 1, 1);
        let res = radp(&data, q.as_ref(), r.as_ref(), mat_from_row_major(&k0, 1, 2).as_ref(), &RadpOptions::default())?;
        let a = mat_from_row_major(&[0.0, 1.0, 0.0, 0.0], 2, 2);
        let bm = mat_from_row_major(&[0.0, b], 2, 1);
        let exact = care(a.as_ref(), bm.as_ref(), q.as_ref(), r.as_ref()).unwrap();
        let d = [res.K()[(0, 0)] - exact.K[(0, 0)], res.K()[(0, 1)] - exact.K[(0, 1)]];
        Ok(d[0].hypot(d[1]) / exact.K[(0, 0)].hypot(exact.K[(0, 1)]))
    }

    #[test]
    fn filtered_data_learn_the_exact_gain_and_reject_noise() {
        let f = DataFilter { cutoff_rad_s: 10.0, order: 2 };
        // Noise-free: both rules are O(h²) quadratures of exact data (measured 2.4e-7 raw,
        // 2.1e-6 filtered at h = 1e-3, where the filter's hold adds its O((ω_c h)²) = 1e-4
        // relative): the filter changes no gain beyond the quadrature error.
        let (raw, filt) = (learned_error(0.0, None).unwrap(), learned_error(0.0, Some(f)).unwrap());
        assert!(raw < 1e-6 && filt < 1e-5, "noise-free: raw {raw:.2e}, filtered {filt:.2e}");
        // 3e-4 of white noise on x1 (x1 ~ 0.1): the raw data are biased by the noise in δ_xx
        // and ∫x⊗u (measured 3.2e-2), the filtered ones carry its |F|-attenuated rest (measured
        // 7.5e-5); at 1e-3 the raw data break Kleinman's iteration (an indefinite P_12, a typed
        // error) while the filtered ones learn K to 2.9e-4.
        let (raw, filt) = (learned_error(3e-4, None).unwrap(), learned_error(3e-4, Some(f)).unwrap());
        assert!(filt < 0.1 * raw && filt < 1e-3, "noisy: raw {raw:.2e}, filtered {filt:.2e}");
        let filt = learned_error(1e-3, Some(f)).unwrap();
        assert!(learned_error(1e-3, None).is_err(), "raw data at 1e-3 noise");
        assert!(filt < 1e-3, "1e-3 noise, filtered: {filt:.2e}");
    }

    #[test]
    fn bad_steps_and_resets_are_typed_errors_and_leave_the_state() {
        let mut st = FilterState::new(DataFilter { cutoff_rad_s: 10.0, order: 2 }, &[0.0, 1.0], &[0.5]).unwrap();
        let before = (st.state().to_vec(), st.input().to_vec());
        assert!(matches!(st.step(0.01, &[0.0], &[0.5]), Err(AdpError::Shape { .. })));
        assert!(matches!(st.step(0.01, &[0.0, 1.0], &[]), Err(AdpError::Shape { .. })));
        assert!(matches!(st.step(0.01, &[f64::NAN, 1.0], &[0.5]), Err(AdpError::NonFinite { .. })));
        for h in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
            assert!(matches!(st.step(h, &[0.0, 1.0], &[0.5]), Err(AdpError::InvalidParameter { .. })), "{h}");
        }
        assert!(matches!(st.reset(&[0.0; 3], &[0.5]), Err(AdpError::Shape { .. })));
        assert_eq!((st.state().to_vec(), st.input().to_vec()), before);
    }
}
