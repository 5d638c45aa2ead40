//! Adaptive Dormand-Prince 5(4) (Hairer, Nørsett & Wanner, Solving ODEs I, §II.4), FSAL-free
//! (the input may jump at each sample, so the first stage is always re-evaluated).

use super::Plant;
use crate::error::ModelError;

const C: [f64; 7] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];
const A: [[f64; 6]; 7] = [
    [0.0; 6],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0, 0.0],
    [9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0, 0.0],
    [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0],
];
/// 5th-order weights (= last row of A).
const B5: [f64; 7] = [35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0, 0.0];
/// 4th-order embedded weights.
const B4: [f64; 7] = [5179.0 / 57600.0, 0.0, 7571.0 / 16695.0, 393.0 / 640.0, -92097.0 / 339200.0, 187.0 / 2100.0, 1.0 / 40.0];

/// Step statistics of the adaptive integrator.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DopriStats {
    /// Accepted steps.
    pub accepted: usize,
    /// Rejected steps.
    pub rejected: usize,
}

/// The error tolerances of one adaptive step: |e_i| ≤ atol + rtol·max(|x_i|, |y_i|) in RMS.
#[derive(Debug, Clone, Copy)]
pub(super) struct Tolerance {
    pub(super) rtol: f64,
    pub(super) atol: f64,
}

pub(super) struct Dopri {
    k: [Vec<f64>; 7],
    tmp: Vec<f64>,
    y5: Vec<f64>,
    h: f64,
    pub(super) stats: DopriStats,
}

impl Dopri {
    #[cfg(test)]
    pub(super) fn y5_copy(&self) -> Vec<f64> {
        self.y5.clone()
    }
}

impl Dopri {
    pub(super) fn new(n: usize, h0: f64) -> Self {
        Self { k: std::array::from_fn(|_| vec![0.0; n]), tmp: vec![0.0; n], y5: vec![0.0; n], h: h0, stats: DopriStats::default() }
    }

    /// One explicit DP5 step of size `h` from `x`; writes the 5th-order solution to `y5` and
    /// returns the scaled RMS error estimate.
    pub(super) fn step<P: Plant + ?Sized>(&mut self, p: &P, t: f64, h: f64, x: &[f64], u: &[f64], tol: Tolerance) -> f64 {
        let Tolerance { rtol, atol } = tol;
        let n = x.len();
        for s in 0..7 {
            for i in 0..n {
                let mut acc = x[i];
                for (r, a) in A[s].iter().enumerate().take(s) {
                    acc += h * a * self.k[r][i];
                }
                self.tmp[i] = acc;
            }
            let (before, rest) = self.k.split_at_mut(s);
            let _ = before;
            p.derivative(t + C[s] * h, &self.tmp, u, &mut rest[0]);
        }
        let mut err2 = 0.0;
        for i in 0..n {
            let mut y5 = x[i];
            let mut e = 0.0;
            for s in 0..7 {
                y5 += h * B5[s] * self.k[s][i];
                e += h * (B5[s] - B4[s]) * self.k[s][i];
            }
            self.y5[i] = y5;
            let sc = atol + rtol * x[i].abs().max(y5.abs());
            err2 += (e / sc).powi(2);
        }
        (err2 / n as f64).sqrt()
    }

    /// Integrates `x` over [t, t + dt] adaptively.
    pub(super) fn advance<P: Plant + ?Sized>(
        &mut self,
        p: &P,
        t: f64,
        dt: f64,
        tol: Tolerance,
        x: &mut [f64],
        u: &[f64],
    ) -> Result<(), ModelError> {
        let t_end = t + dt;
        let mut tc = t;
        let min_step = dt * 1e-12;
        while tc < t_end {
            let remaining = t_end - tc;
            let last = self.h >= remaining;
            let h = if last { remaining } else { self.h };
            let err = self.step(p, tc, h, x, u, tol);
            let factor = if err == 0.0 { 5.0 } else { (0.9 * err.powf(-0.2)).clamp(0.2, 5.0) };
            if err <= 1.0 {
                x.copy_from_slice(&self.y5);
                tc = if last { t_end } else { tc + h };
                self.stats.accepted += 1;
                // Keep the natural step across sample boundaries unless it was clipped.
                if !last || h >= self.h {
                    self.h = h * factor;
                }
            } else {
                self.stats.rejected += 1;
                self.h = h * factor;
                if self.h < min_step || !self.h.is_finite() {
                    return Err(ModelError::StepSizeUnderflow { time_s: tc, min_step_s: min_step });
                }
            }
        }
        Ok(())
    }
}
