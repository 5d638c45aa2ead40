//! Data-driven discrete-time policy iteration (DESIGN.md §19): Hewer's iteration learned from
//! sampled data x_0 … x_N, u_0 … u_{N−1} (u_k held over each sample, x_{k+1} = Ax_k + Bu_k),
//! off-policy, with no knowledge of A or B.
//!
//! With A_j = A − BK_j and v_k = u_k + K_jx_k, x_{k+1} = A_jx_k + Bv_k, and P_j solving the
//! Stein equation A_jᵀP_jA_j = P_j − Q − K_jᵀRK_j, every sample gives one linear equation in
//! (P_j, H_1 = BᵀP_jA, H_2 = BᵀP_jB):
//!
//! x_{k+1}ᵀP_jx_{k+1} − x_kᵀP_jx_k − 2v_kᵀ(H_1 − H_2K_j)x_k − v_kᵀH_2v_k = −x_kᵀ(Q + K_jᵀRK_j)x_k,
//!
//! solved by column-pivoted QR (never the normal equations), and K_{j+1} = (R + H_2)⁻¹H_1 is
//! Hewer's update (K = (R + BᵀPB)⁻¹BᵀPA). On exact data every iterate is Hewer's.
//! Unknowns n(n+1)/2 + mn + m(m+1)/2; the rank test needs as many independent samples.

use super::{RadpOptions, n_quadratic};
use crate::check::{finite, min_symmetric_eigenvalue, symmetrize};
use crate::{AdpError, KleinmanResult};
use faer::linalg::solvers::{Solve, SolveLstsq};
use faer::{Mat, MatRef};

/// Sampled data of a discrete-time (or sampled, ZOH) system.
#[derive(Debug, Clone)]
pub struct DiscreteData {
    n: usize,
    m: usize,
    /// x_0 … x_N, row-major ((N + 1) × n).
    states: Vec<f64>,
    /// u_0 … u_{N−1}, row-major (N × m): the input applied over [t_k, t_{k+1}).
    inputs: Vec<f64>,
}

impl DiscreteData {
    /// Checks and keeps the samples: `states` (N + 1) × n and `inputs` N × m, row-major, finite.
    ///
    /// # Errors
    /// `InvalidParameter` for n = 0, m = 0 or N = 0, `Shape` for lengths that do not fit,
    /// `NonFinite` for a non-finite sample.
    pub fn new(n: usize, m: usize, states: &[f64], inputs: &[f64]) -> Result<Self, AdpError> {
        if n == 0 || m == 0 {
            return Err(AdpError::InvalidParameter { name: "n, m", value: 0.0, expected: "n >= 1 states and m >= 1 inputs" });
        }
        if !inputs.len().is_multiple_of(m) || inputs.is_empty() {
            return Err(AdpError::Shape {
                name: "inputs",
                expected_rows: 1,
                expected_cols: m,
                found_rows: inputs.len() / m,
                found_cols: inputs.len() % m,
            });
        }
        let samples = inputs.len() / m;
        if states.len() != (samples + 1) * n {
            return Err(AdpError::Shape {
                name: "states",
                expected_rows: samples + 1,
                expected_cols: n,
                found_rows: states.len() / n,
                found_cols: n,
            });
        }
        for (name, v) in [("states", states), ("inputs", inputs)] {
            if let Some(k) = v.iter().position(|x| !x.is_finite()) {
                let cols = if name == "states" { n } else { m };
                return Err(AdpError::NonFinite { name, value: v[k], row: k / cols, col: k % cols });
            }
        }
        Ok(Self { n, m, states: states.to_vec(), inputs: inputs.to_vec() })
    }

    /// N, the number of sample intervals.
    pub fn samples(&self) -> usize {
        self.inputs.len() / self.m
    }

    fn x(&self, k: usize) -> &[f64] {
        &self.states[k * self.n..(k + 1) * self.n]
    }

    fn u(&self, k: usize) -> &[f64] {
        &self.inputs[k * self.m..(k + 1) * self.m]
    }
}

/// The result of [`discrete_policy_iteration`].
#[derive(Debug, Clone)]
pub struct DiscreteResult {
    /// K_0 … K_{j+1} and P_0 … P_j.
    pub iterates: KleinmanResult,
    /// Numerical rank of the first iteration's data matrix (that of every iteration is tested).
    pub rank: usize,
    /// The unknowns n(n+1)/2 + mn + m(m+1)/2.
    pub required_rank: usize,
    /// |R_11|/|R_rr| of the pivoted QR of the last iteration's data matrix.
    pub condition: f64,
    /// Relative least-squares residual of each iteration.
    pub relative_residuals: Vec<f64>,
}

impl DiscreteResult {
    /// The final gain.
    pub fn K(&self) -> &Mat<f64> {
        self.iterates.K()
    }
}

/// x̄ of xᵀPx = x̄ᵀvech(P): x_i x_j, doubled off the diagonal (i ≤ j, row-major upper triangle).
fn quad(x: &[f64], out: &mut Vec<f64>) {
    out.clear();
    for i in 0..x.len() {
        for j in i..x.len() {
            out.push(if i == j { x[i] * x[j] } else { 2.0 * x[i] * x[j] });
        }
    }
}

fn unvech(v: &[f64], n: usize) -> Mat<f64> {
    let mut p = Mat::zeros(n, n);
    let mut k = 0;
    for i in 0..n {
        for j in i..n {
            p[(i, j)] = v[k];
            p[(j, i)] = v[k];
            k += 1;
        }
    }
    p
}

/// Hewer's iteration from data (module docs), from a Schur-stabilising K_0 (not checked: no
/// model; a K_0 that does not stabilise shows as a P_j that is not positive definite).
///
/// # Errors
/// Shapes, non-finite or indefinite weights (as [`crate::kleinman()`]); `InsufficientExcitation`
/// below full rank; `PolicyIteration` for an iterate P_j that is not positive definite; the
/// relative residual of the converged iteration above `options.max_relative_residual`
/// (`DataMismatch`); `NotConverged` at the cap.
pub fn discrete_policy_iteration(
    data: &DiscreteData,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    K0: MatRef<'_, f64>,
    options: &RadpOptions,
) -> Result<DiscreteResult, AdpError> {
    options.validate()?;
    let (n, m) = (data.n, data.m);
    crate::check::weights_and_gain(Q, R, K0, n, m)?;
    let (sp, s2) = (n_quadratic(n), n_quadratic(m));
    let unknowns = sp + m * n + s2;
    let rows = data.samples();
    if rows < unknowns {
        return Err(AdpError::InsufficientExcitation { rank: rows, required: unknowns, tolerance: options.rank_tolerance });
    }
    let mut iterates = KleinmanResult { gains: vec![K0.to_owned()], values: vec![], changes: vec![] };
    let (mut rank0, mut relative_residuals) = (None, vec![]);
    let (mut q0, mut q1) = (Vec::with_capacity(sp), Vec::with_capacity(sp));
    for it in 0..options.stop.max_iterations {
        let k = iterates.K().clone();
        let qk = Q + k.transpose() * R * &k;
        let mut theta = Mat::<f64>::zeros(rows, unknowns);
        let mut rhs = Mat::<f64>::zeros(rows, 1);
        for r in 0..rows {
            let (x, x1, u) = (data.x(r), data.x(r + 1), data.u(r));
            quad(x, &mut q0);
            quad(x1, &mut q1);
            for c in 0..sp {
                theta[(r, c)] = q1[c] - q0[c];
            }
            // w = K_j x, v = u + w.
            let w: Vec<f64> = (0..m).map(|a| (0..n).map(|b| k[(a, b)] * x[b]).sum()).collect();
            let v: Vec<f64> = (0..m).map(|a| u[a] + w[a]).collect();
            for a in 0..m {
                for b in 0..n {
                    theta[(r, sp + a * n + b)] = -2.0 * v[a] * x[b];
                }
            }
            let mut c = sp + m * n;
            for a in 0..m {
                for b in a..m {
                    theta[(r, c)] = if a == b { 2.0 * v[a] * w[a] - v[a] * v[a] } else { 2.0 * (v[a] * w[b] + v[b] * w[a] - v[a] * v[b]) };
                    c += 1;
                }
            }
            rhs[(r, 0)] = -(0..n).map(|i| (0..n).map(|j| x[i] * qk[(i, j)] * x[j]).sum::<f64>()).sum::<f64>();
        }
        finite("the data matrix", theta.as_ref())?;
        let qr = theta.col_piv_qr();
        let rdiag: Vec<f64> = (0..unknowns).map(|i| qr.R()[(i, i)].abs()).collect();
        let top = rdiag.first().copied().unwrap_or(0.0);
        let rank = rdiag.iter().filter(|d| **d > options.rank_tolerance * top).count();
        if rank < unknowns {
            return Err(AdpError::InsufficientExcitation { rank, required: unknowns, tolerance: options.rank_tolerance });
        }
        rank0.get_or_insert(rank);
        let condition = top / rdiag[unknowns - 1];
        let mut y = rhs.clone();
        qr.solve_lstsq_in_place(y.as_mut());
        let y: Vec<f64> = (0..unknowns).map(|i| y[(i, 0)]).collect();
        let res = &theta * Mat::from_fn(unknowns, 1, |i, _| y[i]) - &rhs;
        relative_residuals.push(res.norm_l2() / rhs.norm_l2().max(f64::MIN_POSITIVE));
        let p = symmetrize(unvech(&y[..sp], n).as_ref());
        let min_ev = min_symmetric_eigenvalue("P_j", p.as_ref())?;
        if !(min_ev > 0.0) {
            return Err(AdpError::PolicyIteration {
                method: "discrete policy iteration",
                iteration: it,
                what: "P_k is not positive definite",
                min_eigenvalue: min_ev,
            });
        }
        let h1 = Mat::from_fn(m, n, |a, b| y[sp + a * n + b]);
        let h2 = symmetrize(unvech(&y[sp + m * n..], m).as_ref());
        let gain = (R + &h2).partial_piv_lu().solve(&h1);
        finite("K_(j+1)", gain.as_ref())?;
        let change = iterates.values.last().map(|prev| (&p - prev).norm_l2());
        iterates.gains.push(gain);
        iterates.values.push(p);
        if let Some(c) = change {
            iterates.changes.push(c);
            if c <= options.stop.tolerance {
                let last = relative_residuals.last().copied().unwrap_or(0.0);
                if !(last <= options.max_relative_residual) {
                    return Err(AdpError::DataMismatch { relative_residual: last, bound: options.max_relative_residual });
                }
                return Ok(DiscreteResult {
                    iterates,
                    rank: rank0.unwrap_or(rank),
                    required_rank: unknowns,
                    condition,
                    relative_residuals,
                });
            }
        }
    }
    Err(AdpError::NotConverged {
        method: "discrete policy iteration",
        iterations: options.stop.max_iterations,
        residual: iterates.changes.last().copied().unwrap_or(f64::NAN),
        tolerance: options.stop.tolerance,
    })
}
