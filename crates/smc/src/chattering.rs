//! Chattering metrics of a sampled control signal (DESIGN.md §6).

use crate::SmcError;
use serde::{Deserialize, Serialize};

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
    let total_variation = u.windows(2).map(|w| (w[1] - w[0]).abs()).sum();
    let peak = u.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let n = u.len().next_power_of_two();
    let mean = u.iter().sum::<f64>() / u.len() as f64;
    let mut re: Vec<f64> = u.iter().map(|v| v - mean).chain(std::iter::repeat(0.0)).take(n).collect();
    let mut im = vec![0.0; n];
    fft(&mut re, &mut im);
    let df = 1.0 / (n as f64 * dt_s);
    let (mut total, mut high) = (0.0, 0.0);
    for k in 1..=n / 2 {
        let p = re[k] * re[k] + im[k] * im[k];
        total += p;
        if k as f64 * df > cutoff_hz {
            high += p;
        }
    }
    Ok(Chattering { total_variation, peak, high_frequency_share: if total > 0.0 { high / total } else { 0.0 } })
}

/// In-place iterative radix-2 FFT (length a power of two).
fn fft(re: &mut [f64], im: &mut [f64]) {
    let n = re.len();
    let mut j = 0;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            re.swap(i, j);
            im.swap(i, j);
        }
    }
    let mut len = 2;
    while len <= n {
        let ang = -2.0 * std::f64::consts::PI / len as f64;
        for start in (0..n).step_by(len) {
            for k in 0..len / 2 {
                let (s, c) = (ang * k as f64).sin_cos();
                let (a, b) = (start + k, start + k + len / 2);
                let (tr, ti) = (re[b] * c - im[b] * s, re[b] * s + im[b] * c);
                re[b] = re[a] - tr;
                im[b] = im[a] - ti;
                re[a] += tr;
                im[a] += ti;
            }
        }
        len <<= 1;
    }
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
}
