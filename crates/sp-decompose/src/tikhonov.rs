//! Tikhonov checks of eq. (9): the full-order arm against its slow and boundary-layer
//! approximations under the same slow control.

use crate::{DecomposeError, Decomposition};
use flex_model::sim::{LinearPlant, SimOptions, simulate};
use flex_model::{ArmConfig, ArmModel, ArmParams, ArmState, SlowState};
use nalgebra::{DMatrix, DVector, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// Options of [`tikhonov`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TikhonovOptions {
    /// Horizon \[s\].
    pub horizon_s: f64,
    /// Sample time of the ZOH control \[s\].
    pub sample_time_s: f64,
    /// Slow feedback τ^s = −K x^s, K = [k1, k2] (the same law on both systems).
    pub gain: [f64; 2],
    /// Step setpoint θ_d \[rad\] from rest.
    pub setpoint_rad: f64,
    /// Record every k-th sample.
    pub record_every: usize,
}

impl Default for TikhonovOptions {
    fn default() -> Self {
        Self { horizon_s: 5.0, sample_time_s: 1e-4, gain: [1.0, 2.1406], setpoint_rad: 1.0, record_every: 10 }
    }
}

/// Time series and error measures of one Tikhonov check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TikhonovReport {
    /// ε of the arm \[s²\].
    pub epsilon: f64,
    /// Recorded times \[s\].
    pub times: Vec<f64>,
    /// θ of the full arm.
    pub theta_full: Vec<f64>,
    /// θ^s of the slow subsystem.
    pub theta_slow: Vec<f64>,
    /// q_i of the full arm, one series per mode.
    pub q_full: Vec<Vec<f64>>,
    /// ε(z^s + z^f)_i, one series per mode.
    pub q_approx: Vec<Vec<f64>>,
    /// max|θ − θ^s| \[rad\].
    pub max_theta_error: f64,
    /// max|q − ε(z^s + z^f)| over modes and time.
    pub max_q_error: f64,
    /// max_q_error / max|q|.
    pub max_q_relative_error: f64,
}

/// Simulates the full arm, the slow subsystem and the boundary layer under τ^s = −Kx^s.
pub fn tikhonov(model: &ArmModel, options: &TikhonovOptions) -> Result<TikhonovReport, DecomposeError> {
    if options.gain.iter().any(|g| !g.is_finite()) || !options.setpoint_rad.is_finite() {
        return Err(DecomposeError::InvalidParameter { name: "gain/setpoint_rad", value: f64::NAN, expected: "finite values" });
    }
    let dec = Decomposition::new(model)?;
    let n = dec.n_modes();
    let [k1, k2] = options.gain;
    let thd = options.setpoint_rad;
    let sim = SimOptions {
        sample_time_s: options.sample_time_s,
        horizon_s: options.horizon_s,
        record_every: options.record_every,
        ..Default::default()
    };
    let nx = 2 * (n + 1);
    let mut full_ctrl = |_t: f64, x: &[f64], u: &mut [f64]| {
        let xs = ArmState::one_link(x, n).map_or([f64::NAN; 2], |st| SlowState::of(&st, thd, 0.0).to_array());
        u[0] = -k1 * xs[0] - k2 * xs[1];
    };
    let full = simulate(model, &mut full_ctrl, &vec![0.0; nx], &sim)?;
    let s = dec.slow();
    let slow_plant = LinearPlant::from_matrices(&s.A, &s.B)?;
    let mut slow_ctrl = |_t: f64, x: &[f64], u: &mut [f64]| u[0] = -k1 * (x[0] - thd) - k2 * x[1];
    let slow = simulate(&slow_plant, &mut slow_ctrl, &[0.0, 0.0], &sim)?;

    // Boundary layer (τ^f = 0) from x^f(0) = [z(0) − z^s(0); √ε ż(0)], solved exactly through
    // the symmetric S = D̃^{1/2}H22D̃^{1/2} = VΛVᵀ: w = D̃^{1/2}z_1^f obeys w'' = −Sw.
    let eps = dec.epsilon();
    let x0 = full.state(0);
    let xf0 = dec.fast_state(x0, slow.input(0)[0])?;
    let dt_sqrt = dec.d_tilde().map(f64::sqrt);
    let h22 = dec.H().view((1, 1), (n, n)).into_owned();
    let sm = DMatrix::from_diagonal(&dt_sqrt) * h22 * DMatrix::from_diagonal(&dt_sqrt);
    let eig = SymmetricEigen::new((&sm + sm.transpose()) * 0.5);
    let w0 = eig.eigenvectors.transpose() * DVector::from_fn(n, |i, _| dt_sqrt[i] * xf0[i]);
    let v0 = eig.eigenvectors.transpose() * DVector::from_fn(n, |i, _| dt_sqrt[i] * xf0[n + i]);
    let omega_fast: Vec<f64> = eig.eigenvalues.iter().map(|l| l.max(0.0).sqrt()).collect();

    let mut q_full = vec![Vec::with_capacity(full.len()); n];
    let mut q_approx = vec![Vec::with_capacity(full.len()); n];
    let (mut max_q, mut max_q_err, mut max_th_err) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..full.len() {
        let xi = full.times[k] / eps.sqrt();
        let modal = DVector::from_fn(n, |i, _| {
            let w = omega_fast[i];
            w0[i] * (w * xi).cos() + if w > 0.0 { v0[i] * (w * xi).sin() / w } else { v0[i] * xi }
        });
        let w = &eig.eigenvectors * modal;
        let xs = slow.state(k);
        let zs = dec.quasi_steady_z(slow.input(k)[0], xs[1])?;
        let x = ArmState::one_link(full.state(k), n)?;
        for i in 0..n {
            let approx = eps * (zs[i] + w[i] / dt_sqrt[i]);
            q_full[i].push(x.q[i]);
            q_approx[i].push(approx);
            max_q = max_q.max(x.q[i].abs());
            max_q_err = max_q_err.max((x.q[i] - approx).abs());
        }
        max_th_err = max_th_err.max((x.hub_angle() - xs[0]).abs());
    }
    Ok(TikhonovReport {
        epsilon: eps,
        theta_full: full.state_series(0),
        theta_slow: slow.state_series(0),
        times: full.times,
        q_full,
        q_approx,
        max_theta_error: max_th_err,
        max_q_error: max_q_err,
        max_q_relative_error: if max_q > 0.0 { max_q_err / max_q } else { 0.0 },
    })
}

/// A sweep of Tikhonov checks over scaled flexural rigidity, with fitted log-log slopes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TikhonovSweep {
    /// EI scale factors.
    pub scales: Vec<f64>,
    /// ε per scale.
    pub epsilons: Vec<f64>,
    /// max|θ − θ^s| per scale.
    pub theta_errors: Vec<f64>,
    /// max|q − ε(z^s + z^f)| per scale.
    pub q_errors: Vec<f64>,
    /// max relative q error per scale.
    pub q_relative_errors: Vec<f64>,
    /// Least-squares slope of log max|θ − θ^s| against log ε (theory: ≈ 1).
    pub theta_slope: f64,
    /// Slope of log max|q − ε(z^s + z^f)| against log ε.
    pub q_slope: f64,
    /// Slope of the relative q error against log ε.
    pub q_relative_slope: f64,
}

/// Runs [`tikhonov`] for EI × each of `scales` (e.g. 1/4 … 8, so that ε spans 32×).
pub fn tikhonov_sweep(base: &ArmConfig, scales: &[f64], options: &TikhonovOptions) -> Result<TikhonovSweep, DecomposeError> {
    if scales.len() < 2 {
        return Err(DecomposeError::InvalidParameter {
            name: "scales",
            value: scales.len() as f64,
            expected: "at least two EI scale factors",
        });
    }
    let mut out = TikhonovSweep {
        scales: scales.to_vec(),
        epsilons: vec![],
        theta_errors: vec![],
        q_errors: vec![],
        q_relative_errors: vec![],
        theta_slope: 0.0,
        q_slope: 0.0,
        q_relative_slope: 0.0,
    };
    for &s in scales {
        let cfg = ArmConfig { flexural_rigidity_n_m2: base.flexural_rigidity_n_m2 * s, ..base.clone() };
        let model = ArmModel::new(&ArmParams::new(cfg)?)?;
        let r = tikhonov(&model, options)?;
        out.epsilons.push(r.epsilon);
        out.theta_errors.push(r.max_theta_error);
        out.q_errors.push(r.max_q_error);
        out.q_relative_errors.push(r.max_q_relative_error);
    }
    // The slopes need distinct ε (distinct scales) and positive errors.
    let slope = |y: &[f64]| {
        crate::chain::loglog_slope_of(&out.epsilons, y).ok_or(DecomposeError::InvalidParameter {
            name: "scales",
            value: scales.len() as f64,
            expected: "at least two distinct EI scale factors (and errors > 0 to fit a log-log slope)",
        })
    };
    (out.theta_slope, out.q_slope, out.q_relative_slope) =
        (slope(&out.theta_errors)?, slope(&out.q_errors)?, slope(&out.q_relative_errors)?);
    Ok(out)
}
