//! Seeded exploration signals.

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

    /// Writes e(t) into `out` (length = channels).
    pub fn eval(&self, t: f64, out: &mut [f64]) {
        for (j, o) in out.iter_mut().enumerate() {
            *o = self.amplitude_per_term
                * self.frequencies_rad_s[j].iter().zip(&self.phases_rad[j]).map(|(w, p)| (w * t + p).sin()).sum::<f64>();
        }
    }
}
