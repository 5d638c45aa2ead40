//! Chattering metrics of a sampled control signal (DESIGN.md §6).

use crate::SmcError;
use serde::{Deserialize, Serialize};

thread_local! {
    /// FFT plans by length, shared by the calls of [`measure`] on this thread.
    static PLANNER: std::cell::RefCell<realfft::RealFftPlanner<f64>> = std::cell::RefCell::new(realfft::RealFftPlanner::new());
}

/// Chattering measures of u sampled at a fixed step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Chattering {
    /// Σ|u_{k+1} − u_k|.
    pub total_variation: f64,
    /// max|u_k|.
    pub peak: f64,
    /// Share of the signal's power (mean removed) above `cutoff_hz`.
    pub high_frequency_share: f64,
}

/// Measures `u` sampled every `dt_s` seconds; power above `cutoff_hz` by an FFT periodogram.
pub fn measure(u: &[f64], dt_s: f64, cutoff_hz: f64) -> Result<Chattering, SmcError> {
    if u.len() < 2 {
        return Err(SmcError::Shape { name: "u", expected: 2, found: u.len() });
    }
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(SmcError::InvalidParameter { name: "dt_s", value: dt_s, expected: "a finite value > 0" });
    }
    if !(cutoff_hz.is_finite() && cutoff_hz >= 0.0) {
        return Err(SmcError::InvalidParameter { name: "cutoff_hz", value: cutoff_hz, expected: "a finite value >= 0" });
    }
    if let Some(v) = u.iter().find(|v| !v.is_finite()) {
        return Err(SmcError::InvalidParameter { name: "u", value: *v, expected: "finite samples" });
    }
    let peak = u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    // Signals near the top of the f64 range are scaled by 1/peak first (the share is
    // scale-invariant; below 1e150 the scale is 1, exactly the unscaled arithmetic), so that
    // neither the differences nor the spectrum's squares overflow.
    let scale = if peak > 1e150 { 1.0 / peak } else { 1.0 };
    let total_variation = u.windows(2).map(|w| (w[1] * scale - w[0] * scale).abs()).sum::<f64>() / scale;
    if !total_variation.is_finite() {
        return Err(SmcError::InvalidParameter {
            name: "u (total variation)",
            value: total_variation,
            expected: "a signal whose total variation is below f64::MAX",
        });
    }
    // Zero-padded to a power of two; the real-input FFT of `realfft` (measured 1.1 ms against
    // 27-48 ms for the hand-written radix-2 it replaced, at the 262 144 points of a 20 s run).
    let n = u.len().next_power_of_two();
    let mean = u.iter().map(|v| v * scale).sum::<f64>() / u.len() as f64;
    let mut input: Vec<f64> = u.iter().map(|v| v * scale - mean).chain(std::iter::repeat(0.0)).take(n).collect();
    // The plan (its twiddle factors: ~5 % of a whole learning + control run when made anew)
    // is kept per thread and length, so that a sweep of runs plans each length once.
    let fft = PLANNER.with(|p| p.borrow_mut().plan_fft_forward(n));
    let mut spectrum = fft.make_output_vec();
    fft.process(&mut input, &mut spectrum).map_err(|_| SmcError::Shape { name: "u", expected: n, found: input.len() })?;
    let df = 1.0 / (n as f64 * dt_s);
    let (mut total, mut high) = (0.0, 0.0);
    for (k, c) in spectrum.iter().enumerate().skip(1) {
        let p = c.norm_sqr();
        total += p;
        if k as f64 * df > cutoff_hz {
            high += p;
        }
    }
    Ok(Chattering { total_variation, peak, high_frequency_share: if total > 0.0 { high / total } else { 0.0 } })
}

/// Bins below the cut-off above which [`Streaming`] keeps the samples and measures them at the
/// end (as [`measure`]) instead of accumulating the spectrum's low part: that costs about
/// 4π·K²·(3·20 + 10) ≈ 900·K² flops over a run whatever its length (4 Gflop, a few seconds, at
/// this bound). K = f₁·n·dt, n the power of two at or above the sample count, grows with the
/// horizon: the default arm (f₁ = 3.27 Hz at 0 kg) streams up to 419 s of run at 1e-4 s
/// (n = 2²²), longer ones keep 8 bytes a sample (24 with [`measure`]'s padded copy and spectrum
/// at the end).
pub const MAX_STREAMED_BINS: usize = 2048;

/// Terms of the Taylor series of each chunk's phasor (|a| ≤ 1: the 20th term is below
/// 1/20! ≈ 4e-19 of the chunk's first moment, and no term exceeds it).
const TERMS: usize = 20;

/// [`measure`] of a signal seen one sample at a time, with the same numbers (to round-off)
/// without keeping the samples: what a simulation that records every r-th sample needs.
///
/// The total variation and the peak are summed as they come (in [`measure`]'s order: the same
/// bits). The high-frequency share is the same periodogram share over the same zero-padded
/// length n (the power of two at or above the announced sample count): its total by Parseval's
/// identity (n·Σ(u − ū)² and the Nyquist bin, Welford's update of the mean), its K bins at or
/// below the cut-off exactly, each chunk of samples (short enough that a bin's phase turns by
/// at most two radians across it) entering every low bin through the chunk's moments
/// Σ u·sᵐ (s ∈ [−1, 1] the position in the chunk) and the Taylor series of its phasor. Samples
/// are shifted by the first one, so a large mean costs no precision. Above
/// [`MAX_STREAMED_BINS`] low bins the samples are kept and measured at the end.
#[derive(Debug, Clone)]
pub struct Streaming {
    dt_s: f64,
    cutoff_hz: f64,
    expected: usize,
    n_fft: usize,
    count: usize,
    // Total variation and peak, as in `measure`.
    prev: f64,
    total_variation: f64,
    peak: f64,
    // The first non-finite or oversized sample.
    bad: Option<f64>,
    // Welford's mean and Σ(v − v̄)² of v = u − shift; Σ v(−1)^j.
    shift: f64,
    mean: f64,
    m2: f64,
    alternating: f64,
    // The low bins 1..=K: Σ v_j e^{−2πikj/n}, accumulated chunk by chunk.
    low_bins: usize,
    chunk_len: usize,
    moments: [f64; TERMS],
    acc_re: Vec<f64>,
    acc_im: Vec<f64>,
    // Above MAX_STREAMED_BINS: the samples themselves.
    kept: Option<Vec<f64>>,
}

impl Streaming {
    /// A measure of `n_samples` samples taken every `dt_s` seconds, power above `cutoff_hz`.
    ///
    /// # Errors
    /// Fewer than two samples, a sample time not finite and > 0, a cut-off not finite and ≥ 0.
    pub fn new(n_samples: usize, dt_s: f64, cutoff_hz: f64) -> Result<Self, SmcError> {
        if n_samples < 2 {
            return Err(SmcError::Shape { name: "u", expected: 2, found: n_samples });
        }
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(SmcError::InvalidParameter { name: "dt_s", value: dt_s, expected: "a finite value > 0" });
        }
        if !(cutoff_hz.is_finite() && cutoff_hz >= 0.0) {
            return Err(SmcError::InvalidParameter { name: "cutoff_hz", value: cutoff_hz, expected: "a finite value >= 0" });
        }
        let n_fft = n_samples.checked_next_power_of_two().ok_or(SmcError::Shape { name: "u", expected: 1 << 62, found: n_samples })?;
        let low_bins = low_bin_count(n_fft, dt_s, cutoff_hz);
        let kept = (low_bins > MAX_STREAMED_BINS).then(Vec::new);
        // A bin's phase turns by 2πk·h/n over half a chunk h: at most 1 for every k ≤ K.
        let chunk_len = if low_bins == 0 { 1 } else { ((n_fft as f64 / (std::f64::consts::PI * low_bins as f64)).floor() as usize).max(1) };
        let streamed = if kept.is_some() { 0 } else { low_bins };
        Ok(Self {
            dt_s,
            cutoff_hz,
            expected: n_samples,
            n_fft,
            count: 0,
            prev: 0.0,
            total_variation: 0.0,
            peak: 0.0,
            bad: None,
            shift: 0.0,
            mean: 0.0,
            m2: 0.0,
            alternating: 0.0,
            low_bins,
            chunk_len,
            moments: [0.0; TERMS],
            acc_re: vec![0.0; streamed],
            acc_im: vec![0.0; streamed],
            kept,
        })
    }

    /// The bytes this measure holds for `n_samples` samples at (`dt_s`, `cutoff_hz`): its low
    /// bins, or the samples where it keeps them (for a memory budget before a run).
    /// Invalid arguments count as the costliest case, the samples kept.
    pub fn bytes(n_samples: usize, dt_s: f64, cutoff_hz: f64) -> u64 {
        let n_fft = n_samples.checked_next_power_of_two().unwrap_or(1 << (usize::BITS - 1));
        let valid = dt_s.is_finite() && dt_s > 0.0 && cutoff_hz.is_finite() && cutoff_hz >= 0.0;
        let k = if valid { low_bin_count(n_fft, dt_s, cutoff_hz) } else { usize::MAX };
        // Kept samples also need measure's padded copy and spectrum at the end (~3 × 8 bytes).
        if k > MAX_STREAMED_BINS { (n_fft as u64).saturating_mul(24) } else { 16 * k as u64 }
    }

    /// Whether this measure keeps its samples (more than [`MAX_STREAMED_BINS`] low bins).
    pub fn keeps_samples(&self) -> bool {
        self.kept.is_some()
    }

    /// Takes the next sample.
    pub fn push(&mut self, u: f64) {
        if self.bad.is_some() {
            return;
        }
        if !u.is_finite() || u.abs() > 1e150 {
            self.bad = Some(u);
            return;
        }
        let j = self.count;
        self.count += 1;
        self.peak = self.peak.max(u.abs());
        if j == 0 {
            self.shift = u;
        } else {
            self.total_variation += (u - self.prev).abs();
        }
        self.prev = u;
        if let Some(k) = &mut self.kept {
            k.push(u);
            return;
        }
        let v = u - self.shift;
        let d = v - self.mean;
        self.mean += d / self.count as f64;
        self.m2 += d * (v - self.mean);
        self.alternating += if j.is_multiple_of(2) { v } else { -v };
        if self.low_bins == 0 {
            return;
        }
        let r = j % self.chunk_len;
        let h = 0.5 * (self.chunk_len - 1) as f64;
        let s = if h > 0.0 { (r as f64 - h) / h } else { 0.0 };
        let mut p = v;
        for m in &mut self.moments {
            *m += p;
            p *= s;
        }
        if r + 1 == self.chunk_len {
            self.flush(j + 1 - self.chunk_len);
        }
    }

    /// Adds the chunk that starts at sample `start` to the low bins and clears its moments.
    fn flush(&mut self, start: usize) {
        let (n, c) = (self.n_fft as u128, self.chunk_len);
        let h = 0.5 * (c - 1) as f64;
        let unit = 2.0 * std::f64::consts::PI / self.n_fft as f64;
        // Twice the chunk's centre, an integer: the phase of bin k there is π·k·(2g)/n.
        let two_g = 2 * start as u128 + c as u128 - 1;
        let mut inv_fact = [1.0; TERMS];
        for m in 1..TERMS {
            inv_fact[m] = inv_fact[m - 1] / m as f64;
        }
        let (bs, bc) = (std::f64::consts::PI * (two_g % (2 * n)) as f64 / self.n_fft as f64).sin_cos();
        let rot = (bc, -bs);
        let mut ph = (1.0, 0.0);
        for k in 1..=self.low_bins {
            // Every 32nd bin from an exact phase (k·2g mod 2n), the others by one rotation.
            if (k - 1) % 32 == 0 {
                let phase = std::f64::consts::PI * ((k as u128 * two_g) % (2 * n)) as f64 / self.n_fft as f64;
                let (s, co) = phase.sin_cos();
                ph = (co, -s);
            } else {
                ph = (ph.0 * rot.0 - ph.1 * rot.1, ph.0 * rot.1 + ph.1 * rot.0);
            }
            // Σ_m (−ia)^m/m! M_m by Horner, a the phase turned over half a chunk.
            let a = unit * k as f64 * h;
            let (mut re, mut im) = (0.0, 0.0);
            for m in (0..TERMS).rev() {
                (re, im) = (a * im + inv_fact[m] * self.moments[m], -a * re);
            }
            self.acc_re[k - 1] += ph.0 * re - ph.1 * im;
            self.acc_im[k - 1] += ph.0 * im + ph.1 * re;
        }
        self.moments = [0.0; TERMS];
    }

    /// The measures of the samples taken.
    ///
    /// # Errors
    /// A sample not finite or above 1e150 in magnitude (the first one is named), or a count
    /// other than the one announced to [`Streaming::new`].
    pub fn finish(mut self) -> Result<Chattering, SmcError> {
        if let Some(v) = self.bad {
            return Err(SmcError::InvalidParameter { name: "u", value: v, expected: "finite samples below 1e150 in magnitude" });
        }
        if self.count != self.expected {
            return Err(SmcError::Shape { name: "u (samples taken)", expected: self.expected, found: self.count });
        }
        if let Some(k) = self.kept.take() {
            return measure(&k, self.dt_s, self.cutoff_hz);
        }
        let r = self.count % self.chunk_len;
        if self.low_bins > 0 && r != 0 {
            self.flush(self.count - r);
        }
        let n = self.n_fft as f64;
        let nyquist = self.alternating - if self.count % 2 == 1 { self.mean } else { 0.0 };
        let total = 0.5 * (n * self.m2 + nyquist * nyquist);
        let unit = 2.0 * std::f64::consts::PI / n;
        let mut low = 0.0;
        for k in 1..=self.low_bins {
            // X_k = Σ v_j w^{kj} − v̄·Σ_{j<N} w^{kj}, the second a geometric sum.
            let th = unit * k as f64;
            let tn = std::f64::consts::PI * ((k as u128 * 2 * self.count as u128) % (2 * self.n_fft as u128)) as f64 / n;
            // (1 − e^{−iθN}) / (1 − e^{−iθ}), with 1 − e^{−iφ} = 2sin²(φ/2) + i·sin φ.
            let (num_re, num_im) = (2.0 * (0.5 * tn).sin().powi(2), tn.sin());
            let (den_re, den_im) = (2.0 * (0.5 * th).sin().powi(2), th.sin());
            let dd = den_re * den_re + den_im * den_im;
            let (g_re, g_im) = ((num_re * den_re + num_im * den_im) / dd, (num_im * den_re - num_re * den_im) / dd);
            let (x_re, x_im) = (self.acc_re[k - 1] - self.mean * g_re, self.acc_im[k - 1] - self.mean * g_im);
            low += x_re * x_re + x_im * x_im;
        }
        let share = if total > 0.0 { ((total - low) / total).clamp(0.0, 1.0) } else { 0.0 };
        Ok(Chattering { total_variation: self.total_variation, peak: self.peak, high_frequency_share: share })
    }
}

/// The bins k = 1 … n/2 that [`measure`] counts as low (k·df ≤ cut-off, df = 1/(n·dt)).
fn low_bin_count(n_fft: usize, dt_s: f64, cutoff_hz: f64) -> usize {
    let df = 1.0 / (n_fft as f64 * dt_s);
    let half = n_fft / 2;
    let guess = (cutoff_hz / df).floor();
    let mut k = if guess.is_finite() { (guess.max(0.0) as usize).min(half) } else { half };
    // The same comparison as measure's loop, at the boundary.
    while k < half && !((k + 1) as f64 * df > cutoff_hz) {
        k += 1;
    }
    while k > 0 && k as f64 * df > cutoff_hz {
        k -= 1;
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sine_power_lands_on_its_frequency() {
        // A sine on an exact bin (20 cycles in 2048 samples at 1 kHz: 9.765625 Hz), so there is no
        // leakage: all of its power is above 5 Hz and none above 20 Hz, up to round-off.
        let f = 20.0 / 2.048;
        let u: Vec<f64> = (0..2048).map(|k| (2.0 * std::f64::consts::PI * f * k as f64 * 1e-3).sin()).collect();
        let above5 = measure(&u, 1e-3, 5.0).unwrap();
        let above20 = measure(&u, 1e-3, 20.0).unwrap();
        assert!(above5.high_frequency_share > 0.99);
        assert!(above20.high_frequency_share < 0.01);
        assert!((above5.peak - 1.0).abs() < 1e-3);
    }

    #[test]
    fn high_frequency_share_equals_a_direct_dft() {
        // A second method: the periodogram by the O(n²) DFT on a zero-padded 100-sample signal
        // (n = 128). Both sum the same squares; they differ by round-off only (~1e-15 relative).
        let u: Vec<f64> = (0..100).map(|k| ((k * 37 % 11) as f64 - 5.0) + (0.3 * k as f64).sin()).collect();
        let dt = 1e-2;
        let n = 128;
        let mean = u.iter().sum::<f64>() / u.len() as f64;
        let x: Vec<f64> = (0..n).map(|k| if k < u.len() { u[k] - mean } else { 0.0 }).collect();
        let (mut total, mut high) = (0.0, 0.0);
        for k in 1..=n / 2 {
            let (mut re, mut im) = (0.0, 0.0);
            for (j, v) in x.iter().enumerate() {
                let a = -2.0 * std::f64::consts::PI * (k * j) as f64 / n as f64;
                re += v * a.cos();
                im += v * a.sin();
            }
            total += re * re + im * im;
            if k as f64 / (n as f64 * dt) > 12.0 {
                high += re * re + im * im;
            }
        }
        let m = measure(&u, dt, 12.0).unwrap();
        assert!((m.high_frequency_share - high / total).abs() < 1e-12, "{} vs {}", m.high_frequency_share, high / total);
    }

    #[test]
    fn variation_peak_and_constant_signals_are_exact() {
        // Σ|Δu| of [0, 1, −2, 3] is 1 + 3 + 5 = 9, max|u| = 3; a constant signal has no
        // fluctuation power at all (share 0, not 0/0).
        let m = measure(&[0.0, 1.0, -2.0, 3.0], 1e-3, 1.0).unwrap();
        assert_eq!((m.total_variation, m.peak), (9.0, 3.0));
        let c = measure(&[2.5; 64], 1e-3, 1.0).unwrap();
        assert_eq!((c.total_variation, c.peak, c.high_frequency_share), (0.0, 2.5, 0.0));
    }

    #[test]
    fn the_cutoff_is_strict_the_mean_is_removed_and_the_scale_does_not_matter() {
        // A sine exactly on bin 20 (9.765625 Hz at 1 kHz, 2048 samples): a cutoff at its own
        // frequency leaves it below (power above the cutoff only), one a hair lower counts it.
        let f = 20.0 / 2.048;
        let u: Vec<f64> = (0..2048).map(|k| (2.0 * std::f64::consts::PI * f * k as f64 * 1e-3).sin()).collect();
        assert!(measure(&u, 1e-3, f).unwrap().high_frequency_share < 1e-20);
        assert!(measure(&u, 1e-3, f * (1.0 - 1e-9)).unwrap().high_frequency_share > 1.0 - 1e-12);
        // An offset changes nothing but the peak: the mean is removed before the spectrum.
        let shifted: Vec<f64> = u.iter().map(|v| v + 7.0).collect();
        let (a, b) = (measure(&u, 1e-3, 5.0).unwrap(), measure(&shifted, 1e-3, 5.0).unwrap());
        assert!((a.high_frequency_share - b.high_frequency_share).abs() < 1e-12 && (a.total_variation - b.total_variation).abs() < 1e-9);
        // Near the top of the f64 range the signal is scaled first: the share is the same, the
        // variation and the peak scale exactly.
        let two_tone: Vec<f64> = (0..512).map(|k| (0.05 * k as f64).sin() + 0.3 * (2.5 * k as f64).sin()).collect();
        let big: Vec<f64> = two_tone.iter().map(|v| v * 1e300).collect();
        let (s, l) = (measure(&two_tone, 1e-3, 100.0).unwrap(), measure(&big, 1e-3, 100.0).unwrap());
        assert!(s.high_frequency_share > 0.05 && (s.high_frequency_share - l.high_frequency_share).abs() < 1e-12);
        assert!((l.total_variation / 1e300 / s.total_variation - 1.0).abs() < 1e-12 && (l.peak / 1e300 / s.peak - 1.0).abs() < 1e-15);
    }

    /// A seeded signal: a slow swing, a mid tone, sample-rate chatter and an offset.
    fn signal(len: usize, offset: f64, seed: u64) -> Vec<f64> {
        let mut state = seed;
        (0..len)
            .map(|k| {
                state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let noise = (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
                let t = k as f64 * 1e-3;
                offset + (1.3 * t).sin() + 0.2 * (2.0 * std::f64::consts::PI * 37.0 * t).cos() + 0.05 * noise
            })
            .collect()
    }

    fn streamed(u: &[f64], dt: f64, cutoff: f64) -> Chattering {
        let mut s = Streaming::new(u.len(), dt, cutoff).unwrap();
        for &v in u {
            s.push(v);
        }
        s.finish().unwrap()
    }

    #[test]
    fn streaming_equals_the_whole_signal_periodogram() {
        // A second method for the same number: the streamed moments and Parseval's identity
        // against the FFT periodogram of the kept signal. Lengths odd, even and a power of two
        // (n = len: no padding), offsets up to 1e3 (the shift by the first sample keeps their
        // precision), cut-offs from 0 (every fluctuation high) past Nyquist (none high). The
        // variation and the peak are the same sums in the same order (the same bits); the share
        // differs by round-off of the K low bins and the chunk series (terms below 7e-19):
        // measured at most 7.6e-15 absolute over these 48 cases, held to 1e-11.
        for (len, offset, seed) in [(2usize, 0.0, 1u64), (3, 0.5, 2), (1000, 0.0, 3), (1001, 1e3, 4), (4096, -7.0, 5), (20_001, 2.0, 6)] {
            let u = signal(len, offset, seed);
            for cutoff in [0.0, 0.3, 1.0, 20.0, 36.9, 120.0, 499.0, 600.0] {
                let (a, b) = (measure(&u, 1e-3, cutoff).unwrap(), streamed(&u, 1e-3, cutoff));
                assert_eq!((a.total_variation, a.peak), (b.total_variation, b.peak), "len {len} cutoff {cutoff}");
                let d = (a.high_frequency_share - b.high_frequency_share).abs();
                assert!(
                    d < 1e-11,
                    "len {len} offset {offset} cutoff {cutoff}: {} vs {} ({d:.1e})",
                    a.high_frequency_share,
                    b.high_frequency_share
                );
            }
        }
    }

    #[test]
    fn streaming_holds_only_its_low_bins_and_keeps_samples_above_the_bound() {
        // 200 000 samples at 1e-4 s (n = 262 144, df = 0.038 Hz): 4 Hz leaves 104 bins low,
        // 16 · 104 bytes instead of 1.6 MB of samples; 1 kHz leaves 26 214, past the bound, so
        // the samples are kept (and measured as they are: the same number, bit for bit).
        assert_eq!(Streaming::bytes(200_000, 1e-4, 4.0), 16 * 104);
        assert!(!Streaming::new(200_000, 1e-4, 4.0).unwrap().keeps_samples());
        assert!(Streaming::new(200_000, 1e-4, 1000.0).unwrap().keeps_samples());
        assert_eq!(Streaming::bytes(200_000, 1e-4, 1000.0), 24 * 262_144);
        // 5000 samples at 1 ms (n = 8192): 400 Hz leaves 3276 bins low, past the bound.
        let u = signal(5000, 1.0, 9);
        let mut s = Streaming::new(u.len(), 1e-3, 400.0).unwrap();
        assert!(s.keeps_samples());
        u.iter().for_each(|&v| s.push(v));
        assert_eq!(s.finish().unwrap(), measure(&u, 1e-3, 400.0).unwrap());
    }

    #[test]
    fn streaming_refuses_what_measure_refuses_and_a_short_count() {
        assert!(matches!(Streaming::new(1, 1e-3, 1.0), Err(SmcError::Shape { name: "u", .. })));
        assert!(matches!(Streaming::new(10, 0.0, 1.0), Err(SmcError::InvalidParameter { name: "dt_s", .. })));
        assert!(matches!(Streaming::new(10, 1e-3, f64::NAN), Err(SmcError::InvalidParameter { name: "cutoff_hz", .. })));
        let mut s = Streaming::new(3, 1e-3, 1.0).unwrap();
        s.push(1.0);
        s.push(2.0);
        assert!(matches!(s.finish(), Err(SmcError::Shape { name: "u (samples taken)", expected: 3, found: 2 })));
        let mut s = Streaming::new(3, 1e-3, 1.0).unwrap();
        for v in [1.0, f64::NAN, 2.0] {
            s.push(v);
        }
        assert!(matches!(s.finish(), Err(SmcError::InvalidParameter { name: "u", .. })));
        let mut s = Streaming::new(2, 1e-3, 1.0).unwrap();
        s.push(1e200);
        s.push(1.0);
        assert!(matches!(s.finish(), Err(SmcError::InvalidParameter { name: "u", .. })));
    }

    #[test]
    fn bad_inputs_are_typed_errors() {
        assert!(matches!(measure(&[1.0], 1e-3, 1.0), Err(SmcError::Shape { name: "u", expected: 2, found: 1 })));
        for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
            assert!(matches!(measure(&[1.0, 2.0], dt, 1.0), Err(SmcError::InvalidParameter { name: "dt_s", .. })), "{dt}");
        }
        for fc in [-1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(measure(&[1.0, 2.0], 1e-3, fc), Err(SmcError::InvalidParameter { name: "cutoff_hz", .. })), "{fc}");
        }
        // A zero cutoff is allowed: every fluctuation is above it.
        assert!((measure(&[1.0, 2.0, 1.0, 2.0], 1e-3, 0.0).unwrap().high_frequency_share - 1.0).abs() < 1e-12);
        assert!(matches!(measure(&[1.0, f64::NAN], 1e-3, 1.0), Err(SmcError::InvalidParameter { name: "u", .. })));
        let r = measure(&[f64::MAX, -f64::MAX, f64::MAX], 1e-3, 1.0);
        assert!(matches!(r, Err(SmcError::InvalidParameter { name: "u (total variation)", .. })), "{r:?}");
    }
}
