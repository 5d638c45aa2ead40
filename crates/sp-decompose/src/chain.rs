//! The singular-perturbation split of the n-link arm (DESIGN.md §12) and its Tikhonov check.
//!
//! With z = δ/ε, ε = 1/min ω_ij² (the lowest clamped-mass frequency of any link) and H = M⁻¹
//! partitioned into joints (θ) and modes (δ), M q̈ + h + Kq = Bτ reads
//! θ̈ = H_θθ(τ − h_θ) − H_θδ(D̃z + h_δ), εz̈ = H_δθ(τ − h_θ) − H_δδ(D̃z + h_δ), D̃ = εK_δ.
//! At ε = 0 the second row gives the quasi-steady z^s = D̃⁻¹H_δδ⁻¹H_δθτ^s (h = 0 at rest), and
//! by the Schur-complement identity H_θθ − H_θδH_δδ⁻¹H_δθ = M_θθ⁻¹ the first becomes the rigid
//! n-link arm M_θθ(θ)θ̈ + h_θ = τ^s: the slow subsystem, nonlinear. For the LQ design and the
//! RADP comparison it is linearised at the setpoint θ_d (at rest, where h's gradient vanishes):
//! ẋ^s = A^s x^s + B^s τ^s with x^s = [θ − θ_d, θ̇] (2n), A^s = [[0, I], [0, 0]], B^s = [0; M_θθ(θ_d)⁻¹].
//!
//! **The slow coordinate.** The slow state is x^s = [ψ − θ_d, ψ̇] with the rigid-body modal
//! coordinates ψ = θ + M_θθ⁻¹M_θδ δ (at the setpoint), not the joint angles θ. Linearised,
//! ψ is exactly the coordinate of the free arm's rigid-body modes (K[I; 0] = 0, and the flexible
//! modes are M-orthogonal to them), so M_θθψ̈ = τ holds *exactly*: the slow subsystem above
//! with no zeros, whatever ε. The joint angle θ = ψ − M_θθ⁻¹M_θδδ carries the flexible modes'
//! zeros at the clamped-mass frequencies instead: on DLS's arm (lowest clamped mode 0.48 Hz,
//! ε = 0.11 s²) θ/τ deviates from 1/(M_θθs²) by 10 % at 1 rad/s, and RADP on [θ, θ̇] finds
//! no positive definite P_0 at all (measured; see `docs/two_link.md`). ψ = θ as ε → 0 and at
//! rest (δ = 0), so the setpoint is reached in θ; measuring ψ needs the modal coordinates,
//! which the fast law measures anyway. For one link, ψ = θ + mᵀq/J_t.
//!
//! The fast subsystem in ξ = t/√ε, x^f = [z − z^s; dz/dξ] (2ΣN): A^f = [[0, I], [−H_δδD̃, 0]],
//! B^f = [0; H_δθ] (n inputs), H evaluated at the setpoint with δ = 0.

use crate::DecomposeError;
use flex_model::sim::{SimOptions, simulate};
use flex_model::{ArmState, ChainConfig, ChainModel};
use nalgebra::{DMatrix, DVector};

/// The decomposition of an n-link arm linearised at a joint configuration.
#[derive(Debug, Clone)]
pub struct ChainDecomposition {
    epsilon: f64,
    n_links: usize,
    n_modes: usize,
    theta: Vec<f64>,
    h: DMatrix<f64>,
    rigid_mass: DMatrix<f64>,
    /// z^s = qs τ^s (ΣN × n).
    quasi_steady: DMatrix<f64>,
    /// C = M_θθ⁻¹M_θδ (n × ΣN): ψ = θ + Cδ.
    rigid_coupling: DMatrix<f64>,
    slow_a: DMatrix<f64>,
    slow_b: DMatrix<f64>,
    fast_a: DMatrix<f64>,
    fast_b: DMatrix<f64>,
}

impl ChainDecomposition {
    /// Decomposes `model` linearised at the joint angles `theta` (δ = 0, at rest).
    pub fn new(model: &ChainModel, theta: &[f64]) -> Result<Self, DecomposeError> {
        let n = model.n_links();
        let nm = model.n_modes_total();
        if theta.len() != n {
            return Err(DecomposeError::Shape {
                name: "theta",
                expected_rows: n,
                expected_cols: 1,
                found_rows: theta.len(),
                found_cols: 1,
            });
        }
        if let Some(bad) = theta.iter().find(|t| !t.is_finite()) {
            return Err(DecomposeError::InvalidParameter { name: "theta", value: *bad, expected: "finite joint angles" });
        }
        let mut q = vec![0.0; n + nm];
        q[..n].copy_from_slice(theta);
        let m = model.mass_matrix(&q)?;
        let rigid_mass = m.view((0, 0), (n, n)).into_owned();
        let h_tt_inv = rigid_mass.clone().cholesky().ok_or(DecomposeError::Singular { name: "M_θθ", pivot: 0.0 })?.inverse();
        let mut slow_a = DMatrix::zeros(2 * n, 2 * n);
        slow_a.view_mut((0, n), (n, n)).fill_with_identity();
        let mut slow_b = DMatrix::zeros(2 * n, n);
        slow_b.view_mut((n, 0), (n, n)).copy_from(&h_tt_inv);
        if nm == 0 {
            // A rigid arm is its own slow subsystem: no fast part, ε = 0.
            return Ok(Self {
                epsilon: 0.0,
                n_links: n,
                n_modes: 0,
                theta: theta.to_vec(),
                h: h_tt_inv,
                rigid_mass,
                quasi_steady: DMatrix::zeros(0, n),
                rigid_coupling: DMatrix::zeros(n, 0),
                slow_a,
                slow_b,
                fast_a: DMatrix::zeros(0, 0),
                fast_b: DMatrix::zeros(0, n),
            });
        }
        let omegas = model.clamped_omegas_rad_s();
        let min_stiffness = omegas.iter().map(|w| w * w).fold(f64::INFINITY, f64::min);
        let epsilon = 1.0 / min_stiffness;
        if !(epsilon.is_finite() && epsilon > 0.0) {
            return Err(DecomposeError::InvalidEpsilon { epsilon, min_stiffness });
        }
        let h = m.clone().cholesky().ok_or(DecomposeError::Singular { name: "M", pivot: 0.0 })?.inverse();
        let h_dd = h.view((n, n), (nm, nm)).into_owned();
        let h_dt = h.view((n, 0), (nm, n)).into_owned();
        let k = model.stiffness_matrix().view((n, n), (nm, nm)).diagonal();
        let d_tilde = &k * epsilon;
        let h_dd_chol = h_dd.clone().cholesky().ok_or(DecomposeError::Singular { name: "H_δδ", pivot: 0.0 })?;
        let mut quasi_steady = h_dd_chol.solve(&h_dt);
        for i in 0..nm {
            for j in 0..n {
                quasi_steady[(i, j)] /= d_tilde[i];
            }
        }
        let rigid_coupling = &h_tt_inv * m.view((0, n), (n, nm));
        let mut fast_a = DMatrix::zeros(2 * nm, 2 * nm);
        fast_a.view_mut((0, nm), (nm, nm)).fill_with_identity();
        fast_a.view_mut((nm, 0), (nm, nm)).copy_from(&(-(&h_dd * DMatrix::from_diagonal(&d_tilde))));
        let mut fast_b = DMatrix::zeros(2 * nm, n);
        fast_b.view_mut((nm, 0), (nm, n)).copy_from(&h_dt);
        Ok(Self {
            epsilon,
            n_links: n,
            n_modes: nm,
            theta: theta.to_vec(),
            h,
            rigid_mass,
            quasi_steady,
            rigid_coupling,
            slow_a,
            slow_b,
            fast_a,
            fast_b,
        })
    }

    /// ε = 1/min ω_ij² \[s²\] (0 for an arm without modes, which is its own slow subsystem).
    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }
    /// n.
    pub fn n_links(&self) -> usize {
        self.n_links
    }
    /// ΣN_i.
    pub fn n_modes(&self) -> usize {
        self.n_modes
    }
    /// The linearisation point θ_d.
    pub fn theta(&self) -> &[f64] {
        &self.theta
    }
    /// H = M⁻¹ at (θ_d, δ = 0).
    pub fn H(&self) -> &DMatrix<f64> {
        &self.h
    }
    /// M_θθ(θ_d): the rigid arm's inertia at the setpoint.
    pub fn rigid_mass(&self) -> &DMatrix<f64> {
        &self.rigid_mass
    }
    /// (A^s, B^s) of the linearised slow subsystem, 2n states, n inputs.
    pub fn slow(&self) -> (&DMatrix<f64>, &DMatrix<f64>) {
        (&self.slow_a, &self.slow_b)
    }
    /// (A^f, B^f) of the fast subsystem, 2ΣN states, n inputs.
    pub fn fast(&self) -> (&DMatrix<f64>, &DMatrix<f64>) {
        (&self.fast_a, &self.fast_b)
    }

    /// The quasi-steady map z^s = Q_s τ^s (ΣN × n), Q_s = D̃⁻¹H_δδ⁻¹H_δθ.
    pub fn quasi_steady_map(&self) -> &DMatrix<f64> {
        &self.quasi_steady
    }
    /// C = M_θθ⁻¹M_θδ at the setpoint (n × ΣN): ψ = θ + Cδ.
    pub fn rigid_coupling(&self) -> &DMatrix<f64> {
        &self.rigid_coupling
    }

    /// x^s = [ψ − θ_d, ψ̇] (module docs) of a full state (length 2(n + ΣN)) into `out` (2n).
    pub fn slow_state_into(&self, x: &[f64], theta_d: &[f64], out: &mut [f64]) -> Result<(), DecomposeError> {
        let (n, nc) = (self.n_links, self.n_links + self.n_modes);
        self.check("x", x.len(), 2 * nc)?;
        self.check("theta_d", theta_d.len(), n)?;
        self.check("out", out.len(), 2 * n)?;
        let nm = self.n_modes;
        let x = ArmState::new(x, n, nm)?;
        for i in 0..n {
            let (mut p, mut v) = (x.theta[i] - theta_d[i], x.theta_dot[i]);
            for j in 0..nm {
                let c = self.rigid_coupling[(i, j)];
                p += c * x.q[j];
                v += c * x.q_dot[j];
            }
            out[i] = p;
            out[n + i] = v;
        }
        Ok(())
    }

    /// x^f = [δ/ε − z^s(τ^s); √ε δ̇] of a full state under the slow torque `slow_torque` into `out` (2ΣN).
    pub fn fast_state_into(&self, x: &[f64], slow_torque: &[f64], out: &mut [f64]) -> Result<(), DecomposeError> {
        let (n, nm) = (self.n_links, self.n_modes);
        let nc = n + nm;
        self.check("x", x.len(), 2 * nc)?;
        self.check("slow_torque", slow_torque.len(), n)?;
        self.check("out", out.len(), 2 * nm)?;
        let sq = self.epsilon.sqrt();
        let x = ArmState::new(x, n, nm)?;
        for i in 0..nm {
            let zs: f64 = (0..n).map(|j| self.quasi_steady[(i, j)] * slow_torque[j]).sum();
            out[i] = x.q[i] / self.epsilon - zs;
            out[nm + i] = sq * x.q_dot[i];
        }
        Ok(())
    }

    fn check(&self, name: &'static str, found: usize, expected: usize) -> Result<(), DecomposeError> {
        if found == expected {
            Ok(())
        } else {
            Err(DecomposeError::Shape { name, expected_rows: expected, expected_cols: 1, found_rows: found, found_cols: 1 })
        }
    }
}

/// One point of [`chain_tikhonov`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainTikhonovPoint {
    /// Factor on every link's EI.
    pub rigidity_scale: f64,
    /// ε of the scaled arm \[s²\].
    pub epsilon: f64,
    /// max over joints and time of |θ_i − θ_i^s| \[rad\].
    pub max_theta_error: f64,
}

/// Tikhonov's theorem on the n-link arm: the full arm and the slow subsystem (the nonlinear rigid
/// arm, every link made rigid) under the same joint PD law τ = −K[θ − θ_d; θ̇] (K n × 2n,
/// row-major), from rest at θ = 0, with every link's EI multiplied by each of `scales`.
/// The error should fall as O(ε) (Kokotović, Khalil & O'Reilly, Thm 5.1 of ch. 1 for the
/// slow variables with the boundary layer excited only through τ).
pub fn chain_tikhonov(
    config: &ChainConfig,
    gain: &[f64],
    theta_d: &[f64],
    scales: &[f64],
    horizon_s: f64,
) -> Result<Vec<ChainTikhonovPoint>, DecomposeError> {
    let n = config.links.len();
    if gain.len() != 2 * n * n {
        return Err(DecomposeError::Shape { name: "gain", expected_rows: n, expected_cols: 2 * n, found_rows: gain.len(), found_cols: 1 });
    }
    if theta_d.len() != n {
        return Err(DecomposeError::Shape {
            name: "theta_d",
            expected_rows: n,
            expected_cols: 1,
            found_rows: theta_d.len(),
            found_cols: 1,
        });
    }
    let mut rigid = config.clone();
    for l in &mut rigid.links {
        l.rigid = true;
        l.n_modes = None;
        l.flexural_rigidity_n_m2 = None;
    }
    let slow = ChainModel::new(&rigid)?;
    let opts = SimOptions { sample_time_s: 1e-4, horizon_s, record_every: 10, ..Default::default() };
    let law = |nc: usize| {
        move |_t: f64, x: &[f64], u: &mut [f64]| {
            for i in 0..n {
                let mut v = 0.0;
                for j in 0..n {
                    v += gain[i * 2 * n + j] * (x[j] - theta_d[j]) + gain[i * 2 * n + n + j] * x[nc + j];
                }
                u[i] = -v;
            }
        }
    };
    let slow_traj = simulate(&slow, &mut law(n), &vec![0.0; 2 * n], &opts)?;
    let mut out = Vec::with_capacity(scales.len());
    for &s in scales {
        if !(s.is_finite() && s > 0.0) {
            return Err(DecomposeError::InvalidParameter { name: "scales", value: s, expected: "finite factors > 0" });
        }
        let mut cfg = config.clone();
        for l in &mut cfg.links {
            if !l.rigid {
                l.flexural_rigidity_n_m2 = Some(l.rigidity() * s);
            }
        }
        let full = ChainModel::new(&cfg)?;
        let nc = full.n_coords();
        let opts_full = SimOptions { integrator: flex_model::sim::Integrator::Rk4 { substeps: (s.sqrt().ceil() as usize).max(1) }, ..opts };
        let traj = simulate(&full, &mut law(nc), &vec![0.0; 2 * nc], &opts_full)?;
        let mut err: f64 = 0.0;
        for k in 0..traj.len().min(slow_traj.len()) {
            for i in 0..n {
                err = err.max((traj.state(k)[i] - slow_traj.state(k)[i]).abs());
            }
        }
        let epsilon = ChainDecomposition::new(&full, theta_d)?.epsilon();
        out.push(ChainTikhonovPoint { rigidity_scale: s, epsilon, max_theta_error: err });
    }
    Ok(out)
}

/// The least-squares slope of log y against log x (the convergence order), or `None` when the
/// x values do not spread (fewer than two distinct) or any value is not positive.
pub fn loglog_slope_of(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.len() != y.len() || x.len() < 2 || x.iter().chain(y).any(|v| !(v.is_finite() && *v > 0.0)) {
        return None;
    }
    let lx: DVector<f64> = DVector::from_iterator(x.len(), x.iter().map(|v| v.ln()));
    let ly: DVector<f64> = DVector::from_iterator(y.len(), y.iter().map(|v| v.ln()));
    let (mx, my) = (lx.mean(), ly.mean());
    let sxx: f64 = lx.iter().map(|v| (v - mx).powi(2)).sum();
    if !(sxx > 1e-12) {
        return None;
    }
    Some(lx.iter().zip(ly.iter()).map(|(a, b)| (a - mx) * (b - my)).sum::<f64>() / sxx)
}
