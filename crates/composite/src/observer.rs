//! A steady-state Kalman observer of the design model's state from θ and one deflection sensor
//! (DESIGN.md §13 `[sensors] measured = "tip" | "root-strain"`).
//!
//! Design model: the arm linearised at rest, ẋ = Ax + Bτ, x = [θ, q (N), θ̇, q̇], A = [[0, I],
//! [−M⁻¹K, 0]], B = [0; M⁻¹e₁] (M = M(0), K = blockdiag(0, ω²) of the design's assumed modes).
//! Measurements y = Cx: the hub angle θ and either the tip deflection w(L) = φ(L)ᵀq \[m\] or the
//! root curvature w''(0) = φ''(0)ᵀq \[1/m\] (a strain gauge of a link of thickness t reads
//! −(t/2)w''(0); the curvature is the gauge-independent quantity). The gain L = PCᵀR⁻¹ comes
//! from adp's `care` on the dual problem (Aᵀ, Cᵀ, Q_w, R): Q_w = q_a on the accelerations (the
//! unmodelled dynamics and the nonlinear terms as acceleration noise), R = diag(σ_θ², σ_y²) from
//! the sensors' noise (with floors, so a noise-free sensor still gives a finite gain).
//! Between samples the observer ẋ̂ = (A − LC)x̂ + Bτ + Ly is integrated exactly with τ and y held
//! (ZOH), by one matrix exponential computed at construction.

use crate::CompositeError;
use adp::radp::SplitMix64;
use flex_model::ArmModel;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// What the fast law measures besides θ (`[sensors] measured` of a scenario file).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Measured {
    /// The modal coordinates and rates (the paper's ideal).
    #[default]
    Modal,
    /// The tip deflection w(L).
    Tip,
    /// The root curvature w''(0) (a strain gauge at the link root).
    RootStrain,
}

/// Acceleration process-noise intensity of the Kalman design \[(rad/s²)² s, (m/s²)² s\]: chosen so
/// that the estimate of the ideal case's fast state leaves the closed-loop metrics within the
/// margins of `tests/observer.rs` (measured there).
pub const PROCESS_NOISE: f64 = 1e2;

/// The observer (module docs).
#[derive(Debug, Clone)]
pub(crate) struct Observer {
    phi: DMatrix<f64>,
    gamma_u: DVector<f64>,
    gamma_y: DMatrix<f64>,
    xhat: DVector<f64>,
    next: DVector<f64>,
    /// Rows of the measurement on the truth's coordinates: θ at 0, the sensor over the coordinates.
    sensor_row: Vec<f64>,
    n_truth: usize,
    noise: f64,
    rng: SplitMix64,
    started: bool,
}

impl Observer {
    /// Designs the observer on `design` for `measured` (Tip or RootStrain), with the truth's
    /// sensor row `sensor_row` (the sensor as a linear function of the truth's coordinates),
    /// θ noise `sigma_theta` \[rad\], sensor noise `sigma_y`, sample time `t`.
    pub(crate) fn new(
        design: &ArmModel,
        measured: Measured,
        sensor_row: Vec<f64>,
        sigma_theta: f64,
        sigma_y: f64,
        sample_time_s: f64,
        seed: u64,
    ) -> Result<Self, CompositeError> {
        let nd = design.n_modes();
        let n = 2 * (nd + 1);
        let m = design.mass_matrix(&vec![0.0; nd])?;
        let minv = m.cholesky().ok_or(CompositeError::InvalidParameter { name: "M", value: 0.0, expected: "positive definite" })?.inverse();
        let k = design.stiffness_matrix();
        let mut a = DMatrix::zeros(n, n);
        a.view_mut((0, nd + 1), (nd + 1, nd + 1)).fill_with_identity();
        a.view_mut((nd + 1, 0), (nd + 1, nd + 1)).copy_from(&(-(&minv * k)));
        let mut b = DVector::zeros(n);
        for i in 0..=nd {
            b[nd + 1 + i] = minv[(i, 0)];
        }
        let row: Vec<f64> = match measured {
            Measured::Tip => design.integrals().phi_tip.clone(),
            Measured::RootStrain => design.modes().iter().map(|md| md.eval(0.0).d2).collect(),
            Measured::Modal => {
                return Err(CompositeError::InvalidParameter {
                    name: "sensors.measured",
                    value: 0.0,
                    expected: "tip or root-strain for an observer",
                });
            }
        };
        let mut c = DMatrix::zeros(2, n);
        c[(0, 0)] = 1.0;
        for i in 0..nd {
            c[(1, 1 + i)] = row[i];
        }
        // Floors: 1e-5 rad, and the sensor's reading of 1e-6 m of tip deflection.
        let scale = row.iter().fold(0.0f64, |s, v| s.max(v.abs())) / design.integrals().phi_tip.iter().fold(0.0f64, |s, v| s.max(v.abs()));
        let st = sigma_theta.max(1e-5);
        let sy = sigma_y.max(1e-6 * scale);
        let qw = DMatrix::from_fn(n, n, |i, j| if i == j && i > nd { PROCESS_NOISE } else { 0.0 });
        let fa = faer::Mat::from_fn(n, n, |i, j| a[(j, i)]);
        let fc = faer::Mat::from_fn(n, 2, |i, j| c[(j, i)]);
        let fq = faer::Mat::from_fn(n, n, |i, j| qw[(i, j)]);
        let fr = faer::Mat::from_fn(2, 2, |i, j| {
            if i != j {
                0.0
            } else if i == 0 {
                st * st
            } else {
                sy * sy
            }
        });
        let sol = adp::care(fa.as_ref(), fc.as_ref(), fq.as_ref(), fr.as_ref())?;
        // care on the dual returns K = R⁻¹CP: L = Kᵀ.
        let gain = DMatrix::from_fn(n, 2, |i, j| sol.K[(j, i)]);
        let ao = &a - &gain * &c;
        // Exact ZOH: exp([[A_o, [B L]], [0, 0]] T) = [[Φ, Γ], [0, I]].
        let mut aug = DMatrix::zeros(n + 3, n + 3);
        aug.view_mut((0, 0), (n, n)).copy_from(&(&ao * sample_time_s));
        aug.view_mut((0, n), (n, 1)).copy_from(&(&b * sample_time_s));
        aug.view_mut((0, n + 1), (n, 2)).copy_from(&(&gain * sample_time_s));
        let e = aug.exp();
        let phi = e.view((0, 0), (n, n)).into_owned();
        let gamma_u = e.view((0, n), (n, 1)).column(0).into_owned();
        let gamma_y = e.view((0, n + 1), (n, 2)).into_owned();
        if phi.iter().chain(gamma_y.iter()).any(|v| !v.is_finite()) {
            return Err(CompositeError::InvalidParameter { name: "observer", value: sample_time_s, expected: "a finite discretisation" });
        }
        let n_truth = sensor_row.len();
        Ok(Self {
            phi,
            gamma_u,
            gamma_y,
            xhat: DVector::zeros(n),
            next: DVector::zeros(n),
            sensor_row,
            n_truth,
            noise: sigma_y,
            rng: SplitMix64::new(seed),
            started: false,
        })
    }

    /// Length of the estimate.
    pub(crate) fn len(&self) -> usize {
        self.xhat.len()
    }

    /// Writes the estimate for this sample into `out` and advances with the measurement of the
    /// truth state `x` (θ already as measured) and the input of the previous sample.
    pub(crate) fn estimate(&mut self, x: &[f64], out: &mut [f64]) {
        let x = crate::state::one_link(x);
        let theta = x.hub_angle();
        if !self.started {
            // Start from the first measured angle, at rest and undeflected (the runs start at rest).
            self.xhat[0] = theta;
            self.started = true;
        }
        out.copy_from_slice(self.xhat.as_slice());
        let mut y = 0.0;
        for j in 0..self.n_truth {
            y += self.sensor_row[j] * x.q[j];
        }
        if self.noise > 0.0 {
            y += self.noise * self.rng.next_gaussian();
        }
        // x̂_{k+1} = Φx̂_k + Γ_u τ_k + Γ_y y_k, with τ_k set by `set_input` after the controller ran.
        self.next.gemv(1.0, &self.phi, &self.xhat, 0.0);
        for i in 0..self.next.len() {
            self.next[i] += self.gamma_y[(i, 0)] * theta + self.gamma_y[(i, 1)] * y;
        }
    }

    /// The input the controller computed for this sample: completes the step to the next estimate.
    pub(crate) fn set_input(&mut self, u: f64) {
        for i in 0..self.next.len() {
            self.xhat[i] = self.next[i] + self.gamma_u[i] * u;
        }
    }
}
