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
