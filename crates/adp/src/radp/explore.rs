//! Seeded exploration signals.

use crate::AdpError;
use serde::{Deserialize, Serialize};

/// The splitmix64 generator (Steele, Lea & Flood 2014): a tiny, seedable, reproducible source
/// of uniform numbers for exploration signals, measurement noise and benches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator started from `seed`.
    pub fn new(seed: u64) -> Self {
        Self { state: seed }
    }
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1) with 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Standard normal by Box-Muller.
    pub fn next_gaussian(&mut self) -> f64 {
        let u1 = ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
        let u2 = self.next_f64();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// e_j(t) = Σ_i a_i sin(ω_ij t + φ_ij) for each input channel j.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SumOfSines {
    /// ω_ij \[rad/s\], one row per channel.
    pub frequencies_rad_s: Vec<Vec<f64>>,
    /// Phases φ_ij \[rad\], same layout.
    pub phases_rad: Vec<Vec<f64>>,
    /// Amplitude of every term.
    pub amplitude_per_term: f64,
}

impl SumOfSines {
    /// `terms` frequencies per channel drawn uniformly in [f_min, f_max] from `seed`
    /// (splitmix64), zero phases: Jiang & Jiang's book exploration.
    pub fn seeded(channels: usize, terms: usize, amplitude_per_term: f64, f_min: f64, f_max: f64, seed: u64) -> Self {
        let mut rng = SplitMix64::new(seed);
        let mut next = || rng.next_f64();
        let frequencies_rad_s = (0..channels).map(|_| (0..terms).map(|_| f_min + (f_max - f_min) * next()).collect()).collect();
        Self { frequencies_rad_s, phases_rad: vec![vec![0.0; terms]; channels], amplitude_per_term }
    }

    /// `terms` equally spaced frequencies in [f_min, f_max] with Schroeder phases (low crest
    /// factor), total amplitude `total_amplitude` split evenly, one channel.
    pub fn multisine(terms: usize, total_amplitude: f64, f_min: f64, f_max: f64) -> Self {
        let step = if terms > 1 { (f_max - f_min) / (terms - 1) as f64 } else { 0.0 };
        let freqs = (0..terms).map(|i| f_min + step * i as f64).collect();
        let phases = (0..terms).map(|i| -std::f64::consts::PI * (i * (i + 1)) as f64 / terms as f64).collect();
        Self { frequencies_rad_s: vec![freqs], phases_rad: vec![phases], amplitude_per_term: total_amplitude / terms as f64 }
    }

    /// `terms` equally spaced frequencies in [f_min, f_max], zero phases (so e(0) = 0: no torque
    /// step at the start), total amplitude `total_amplitude` split evenly, one channel.
    pub fn sines(terms: usize, total_amplitude: f64, f_min: f64, f_max: f64) -> Self {
        let mut s = Self::multisine(terms, total_amplitude, f_min, f_max);
        s.phases_rad = vec![vec![0.0; terms]];
        s
    }

    /// Number of channels.
    pub fn channels(&self) -> usize {
        self.frequencies_rad_s.len()
    }

    /// Checks the signal (the constructors and a deserialised value alike): at least one
    /// channel, one phase row per frequency row of the same length, every frequency, phase and
    /// the amplitude finite (a [`Self::multisine`] of 0 terms has a NaN amplitude).
    pub fn validate(&self) -> Result<(), AdpError> {
        let shape = |name, expected_rows, expected_cols, found_rows, found_cols| {
            Err(AdpError::Shape { name, expected_rows, expected_cols, found_rows, found_cols })
        };
        if self.frequencies_rad_s.is_empty() {
            return Err(AdpError::InvalidParameter {
                name: "exploration channels",
                value: 0.0,
                expected: "at least one channel (a row of frequencies)",
            });
        }
        if self.phases_rad.len() != self.frequencies_rad_s.len() {
            return shape("exploration phases_rad (channels)", self.frequencies_rad_s.len(), 0, self.phases_rad.len(), 0);
        }
        for (j, (w, p)) in self.frequencies_rad_s.iter().zip(&self.phases_rad).enumerate() {
            if p.len() != w.len() {
                return shape("exploration phases_rad (terms of a channel)", j, w.len(), j, p.len());
            }
        }
        let bad = |name, value| Err(AdpError::InvalidParameter { name, value, expected: "finite values" });
        if !self.amplitude_per_term.is_finite() {
            return bad("exploration amplitude_per_term", self.amplitude_per_term);
        }
        if let Some(v) = self.frequencies_rad_s.iter().flatten().find(|v| !v.is_finite()) {
            return bad("exploration frequencies_rad_s", *v);
        }
        if let Some(v) = self.phases_rad.iter().flatten().find(|v| !v.is_finite()) {
            return bad("exploration phases_rad", *v);
        }
        Ok(())
    }

    /// Writes e(t) into `out` (length = channels), term by term. A sampled-data controller
    /// evaluates it along its sample grid with [`SinesTracker`] instead.
    ///
    /// # Errors
    /// What [`Self::validate`] finds; [`AdpError::Shape`] if `out` is not of length
    /// [`Self::channels`].
    pub fn eval(&self, t: f64, out: &mut [f64]) -> Result<(), AdpError> {
        self.validate()?;
        check_out(out, self.channels())?;
        for (j, o) in out.iter_mut().enumerate() {
            *o = self.amplitude_per_term
                * self.frequencies_rad_s[j].iter().zip(&self.phases_rad[j]).map(|(w, p)| (w * t + p).sin()).sum::<f64>();
        }
        Ok(())
    }
}

fn check_out(out: &[f64], channels: usize) -> Result<(), AdpError> {
    if out.len() == channels {
        Ok(())
    } else {
        Err(AdpError::Shape {
            name: "out (one entry per exploration channel)",
            expected_rows: channels,
            expected_cols: 1,
            found_rows: out.len(),
            found_cols: 1,
        })
    }
}

/// A [`SumOfSines`] evaluated along a uniform time grid t_k = t_0 + kΔt, as a sampled-data
/// controller calls it: each term's (sin, cos) is rotated by the constant angle ω_iΔt from one
/// sample to the next (one complex multiplication, no `sin_cos`). The first
/// [`SinesTracker::RESYNC`] samples of a uniform run are evaluated directly and give Δt as the
/// mean spacing (so its rounding is ulp(t)/RESYNC, not ulp(t)); after that every RESYNC-th
/// sample is evaluated directly and re-estimates Δt, and any t off the grid restarts the run.
/// The rotation's rounding thus stays at a few ulps (tested to 1e-12 over 200 000 samples).
#[derive(Debug, Clone, PartialEq)]
pub struct SinesTracker {
    sines: SumOfSines,
    /// Per channel and term: (sin, cos) of ω t + φ at `last_t`.
    state: Vec<Vec<(f64, f64)>>,
    /// Per channel and term: (sin, cos) of ω Δt.
    rotation: Vec<Vec<(f64, f64)>>,
    last_t: f64,
    /// Start of the current uniform run and samples since.
    origin_t: f64,
    origin_n: usize,
    /// Δt estimate (NaN before the second sample of a run).
    dt: f64,
    since_sync: usize,
}

impl SinesTracker {
    /// Samples between direct evaluations (and the length of the directly evaluated start).
    pub const RESYNC: usize = 1024;

    /// A tracker of `sines`.
    ///
    /// # Errors
    /// What [`SumOfSines::validate`] finds.
    pub fn new(sines: SumOfSines) -> Result<Self, AdpError> {
        sines.validate()?;
        let shape: Vec<Vec<(f64, f64)>> = sines.frequencies_rad_s.iter().map(|w| vec![(0.0, 1.0); w.len()]).collect();
        Ok(Self {
            state: shape.clone(),
            rotation: shape,
            sines,
            last_t: f64::NAN,
            origin_t: f64::NAN,
            origin_n: 0,
            dt: f64::NAN,
            since_sync: 0,
        })
    }

    /// The signal tracked.
    pub fn sines(&self) -> &SumOfSines {
        &self.sines
    }

    fn direct(&mut self, t: f64) {
        for ((state, w), p) in self.state.iter_mut().zip(&self.sines.frequencies_rad_s).zip(&self.sines.phases_rad) {
            for ((st, w), p) in state.iter_mut().zip(w).zip(p) {
                *st = (w * t + p).sin_cos();
            }
        }
    }

    /// Writes e(t) into `out` (length = channels).
    ///
    /// # Errors
    /// [`AdpError::Shape`] if `out` is not of length [`SumOfSines::channels`],
    /// [`AdpError::InvalidParameter`] if t is not finite; the tracker is left as it was.
    pub fn eval(&mut self, t: f64, out: &mut [f64]) -> Result<(), AdpError> {
        check_out(out, self.sines.channels())?;
        if !t.is_finite() {
            return Err(AdpError::InvalidParameter { name: "t", value: t, expected: "a finite time" });
        }
        let d = t - self.last_t;
        // On the grid: the next sample of the current run (NaN comparisons are false: restart).
        let on_grid = if self.dt.is_nan() { d > 0.0 } else { (d - self.dt).abs() <= 1e-6 * self.dt };
        if !on_grid {
            self.origin_t = t;
            self.origin_n = 0;
            self.dt = f64::NAN;
            self.direct(t);
        } else {
            self.origin_n += 1;
            if self.origin_n < Self::RESYNC {
                if self.dt.is_nan() {
                    self.dt = d;
                }
                self.direct(t);
            } else if self.since_sync + 1 >= Self::RESYNC || self.origin_n == Self::RESYNC {
                self.dt = (t - self.origin_t) / self.origin_n as f64;
                let dt = self.dt;
                for (rot, w) in self.rotation.iter_mut().zip(&self.sines.frequencies_rad_s) {
                    for (r, w) in rot.iter_mut().zip(w) {
                        *r = (w * dt).sin_cos();
                    }
                }
                self.direct(t);
                self.since_sync = 0;
            } else {
                for (state, rot) in self.state.iter_mut().zip(&self.rotation) {
                    for ((s, c), (sd, cd)) in state.iter_mut().zip(rot) {
                        (*s, *c) = (*s * cd + *c * sd, *c * cd - *s * sd);
                    }
                }
                self.since_sync += 1;
            }
        }
        self.last_t = t;
        for (o, state) in out.iter_mut().zip(&self.state) {
            *o = self.sines.amplitude_per_term * state.iter().map(|(s, _)| s).sum::<f64>();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_matches_the_reference_sequence() {
        // Vigna's splitmix64 from seed 0: its first outputs, as published with the algorithm.
        let mut rng = SplitMix64::new(0);
        assert_eq!(rng.next_u64(), 0xe220_a839_7b1d_cdaf);
        assert_eq!(rng.next_u64(), 0x6e78_9e6a_a1b9_65f4);
        assert_eq!(rng.next_u64(), 0x06c4_5d18_8009_454f);
    }

    #[test]
    fn multisine_by_value() {
        // 3 terms on [1, 2] rad/s: ω = 1, 1.5, 2, Schroeder phases −πk(k+1)/3, amplitude 0.9/3.
        let e = SumOfSines::multisine(3, 0.9, 1.0, 2.0);
        let mut out = [0.0];
        for t in [0.0, 0.37, 11.0] {
            e.eval(t, &mut out).unwrap();
            let want: f64 =
                (0..3).map(|k| 0.3 * ((1.0 + 0.5 * k as f64) * t - std::f64::consts::PI * (k * (k + 1)) as f64 / 3.0).sin()).sum();
            assert!((out[0] - want).abs() < 1e-15, "t = {t}: {} vs {want}", out[0]);
        }
        // One term: the frequency f_min.
        let one = SumOfSines::multisine(1, 2.0, 3.0, 5.0);
        one.eval(0.25, &mut out).unwrap();
        assert!((out[0] - 2.0 * 0.75f64.sin()).abs() < 1e-15);
    }

    #[test]
    fn tracker_restarts_off_the_grid() {
        // On a 1e-3 s grid the tracker rotates; a step of 1.5·dt (0.5e-3 off the grid, far
        // beyond its 1e-9 tolerance) must restart it from the direct values, and it must stay
        // within 1e-12 of the direct sum through a resynchronisation (RESYNC steps).
        let e = SumOfSines::seeded(2, 5, 0.4, 0.5, 20.0, 11);
        let mut tracker = SinesTracker::new(e.clone()).unwrap();
        let (mut a, mut b) = ([0.0; 2], [0.0; 2]);
        let mut t = 0.0;
        let mut check = |t: f64, tracker: &mut SinesTracker| {
            tracker.eval(t, &mut a).unwrap();
            e.eval(t, &mut b).unwrap();
            assert!((a[0] - b[0]).abs() < 1e-12 && (a[1] - b[1]).abs() < 1e-12, "t = {t}: {a:?} vs {b:?}");
        };
        for k in 0..(SinesTracker::RESYNC + 50) {
            t = k as f64 * 1e-3;
            check(t, &mut tracker);
        }
        t += 1.5e-3;
        check(t, &mut tracker);
        for _ in 0..10 {
            t += 1e-3;
            check(t, &mut tracker);
        }
    }

    #[test]
    fn the_tracker_equals_the_direct_sum() {
        let s = SumOfSines::seeded(1, 5, 0.2, 0.2, 2.2, 7);
        let mut tracker = SinesTracker::new(s.clone()).unwrap();
        let (mut a, mut b) = ([0.0], [0.0]);
        // A sampled-data run: 200 000 samples of 1e-4 s (with a jump in the middle, which the
        // tracker must notice): the rotated terms stay within 1e-12 of the direct sum.
        let mut worst = 0.0f64;
        for k in 0..200_000u32 {
            let t = if k < 100_000 { f64::from(k) * 1e-4 } else { 3.0 + f64::from(k) * 1e-4 };
            tracker.eval(t, &mut a).unwrap();
            s.eval(t, &mut b).unwrap();
            worst = worst.max((a[0] - b[0]).abs());
        }
        assert!(worst < 1e-12, "tracker error {worst:e}");
        // With phases (the multisine) and with equally spaced frequencies.
        for s in [SumOfSines::multisine(7, 0.5, 0.3, 2.0), SumOfSines::sines(10, 1.0, 0.2, 2.2)] {
            let mut tr = SinesTracker::new(s.clone()).unwrap();
            let mut worst = 0.0f64;
            for k in 0..100_000u32 {
                let t = f64::from(k) * 1e-4;
                tr.eval(t, &mut a).unwrap();
                s.eval(t, &mut b).unwrap();
                worst = worst.max((a[0] - b[0]).abs());
            }
            assert!(worst < 1e-12, "tracker error {worst:e}");
        }
    }

    #[test]
    fn malformed_signals_are_typed_errors() {
        let good = SumOfSines::sines(3, 1.0, 0.2, 2.2);
        assert!(good.validate().is_ok());
        let none = SumOfSines { frequencies_rad_s: vec![], phases_rad: vec![], amplitude_per_term: 0.1 };
        let ragged = SumOfSines { phases_rad: vec![vec![0.0; 2]], ..good.clone() };
        let rows = SumOfSines { phases_rad: vec![vec![0.0; 3]; 2], ..good.clone() };
        let nan = SumOfSines { amplitude_per_term: f64::NAN, ..good.clone() };
        let inf = SumOfSines { frequencies_rad_s: vec![vec![1.0, f64::INFINITY, 2.0]], ..good.clone() };
        for (s, what) in [(none, "no channel"), (ragged, "ragged"), (rows, "rows"), (nan, "NaN"), (inf, "inf")] {
            assert!(s.validate().is_err() && SinesTracker::new(s.clone()).is_err(), "{what}");
            assert!(s.eval(0.0, &mut [0.0]).is_err(), "{what}");
        }
        // Zero terms: amplitude 1/0 is caught.
        assert!(SumOfSines::multisine(0, 1.0, 0.5, 2.0).validate().is_err());
        let mut tr = SinesTracker::new(good.clone()).unwrap();
        assert!(tr.eval(0.0, &mut [0.0, 0.0]).is_err() && good.eval(0.0, &mut []).is_err());
        assert!(tr.eval(f64::NAN, &mut [0.0]).is_err());
    }
}
