//! The RADP policy iteration on data (Steps 2-5 of the paper, corrected).

use super::data::{RadpData, sym_index};
use super::n_quadratic;
use crate::AdpError;
use crate::kernels;
use crate::kernels::col_major;
use crate::kleinman::{KleinmanOptions, KleinmanResult};
use faer::prelude::*;
use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

/// Options of [`radp`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RadpOptions {
    /// Stopping rule ‖P_k − P_{k−1}‖_F ≤ α and iteration cap.
    pub stop: KleinmanOptions,
    /// Relative tolerance of the rank test of [I_xx, I_xu]: after scaling every column to unit
    /// norm, a pivot |R_ii| ≤ `rank_tolerance`·|R_00| of the column-pivoted QR counts as zero.
    pub rank_tolerance: f64,
    /// Largest accepted relative residual ‖Θ_k y − Ξ_k‖/‖Ξ_k‖ of the converged iteration: above
    /// it the data do not fit ẋ = Ax + Bu with the recorded input closely enough for the gain to
    /// be trusted ([`AdpError::DataMismatch`]). Default ∞ (no bound): exact data of a linear
    /// plant sit at round-off, data of a real plant at its model error, which only the caller
    /// knows (`composite` bounds the flexible arm's at 1.5e-2).
    #[serde(default = "no_bound")]
    pub max_relative_residual: f64,
}

fn no_bound() -> f64 {
    f64::INFINITY
}

impl Default for RadpOptions {
    fn default() -> Self {
        Self { stop: KleinmanOptions { tolerance: 1e-8, max_iterations: 50 }, rank_tolerance: 1e-10, max_relative_residual: f64::INFINITY }
    }
}

/// Everything a RADP run measured.
#[derive(Debug, Clone)]
pub struct RadpResult {
    /// K_0 … K_{k+1}, P_0 … P_k and the changes, as for [`crate::kleinman`].
    pub iterates: KleinmanResult,
    /// Numerical rank of [I_xx, I_xu].
    pub rank: usize,
    /// Required rank n(n+1)/2 + mn.
    pub required_rank: usize,
    /// Smallest relative pivot min|R_ii|/|R_00| of the unit-column-scaled [I_xx, I_xu]: how far
    /// the data are from the rank test's threshold.
    pub excitation_ratio: f64,
    /// 2-norm condition number of the last Θ_k.
    pub condition: f64,
    /// 2-norm condition number of the last Θ_k after unit-column scaling (what the solve sees).
    pub scaled_condition: f64,
    /// ‖Θ_k y − Ξ_k‖_2 of each iteration.
    pub residuals: Vec<f64>,
    /// ‖Θ_k y − Ξ_k‖_2 / ‖Ξ_k‖_2 of each iteration: how well the data fit ẋ = Ax + Bu with the
    /// recorded input (round-off level for exact data of a linear plant).
    pub relative_residuals: Vec<f64>,
    /// Number of data rows l.
    pub n_rows: usize,
}

impl RadpResult {
    /// The learned gain.
    pub fn K(&self) -> &Mat<f64> {
        self.iterates.K()
    }
    /// The learned value matrix.
    pub fn P(&self) -> &Mat<f64> {
        self.iterates.P()
    }
}

/// Relative slack of the Loewner-order check P_k ⪯ P_(k−1) of [`radp`] (see its comment).
pub const MONOTONE_SLACK: f64 = 5e-2;

/// Learns the optimal gain from `data` by off-policy Kleinman iteration (module docs of
/// [`crate::radp`]). Uses only the data, Q, R and K_0: never A or B.
pub fn radp(
    data: &RadpData,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    K0: MatRef<'_, f64>,
    options: &RadpOptions,
) -> Result<RadpResult, AdpError> {
    options.validate()?;
    let (n, m) = (data.n, data.m);
    crate::check::weights_and_gain(Q, R, K0, n, m)?;
    let s = n_quadratic(n);
    let nm = n * m;
    let unknowns = s + nm;
    let l = data.n_rows();

    // One QR of the data D = [δ_xx, Ī_xx, I_xu]; iterate on its R factor (kr_rows × cd,
    // column-major in `rdv`).
    let cd = 2 * s + nm;
    let kr_rows = l.min(cd);
    let rdv = data_r_factor(data, s, nm);

    // Rank condition (23) on the unit-column-scaled [Ī_xx, I_xu]. Since D = Q_D R_D with
    // orthonormal Q_D, these columns of D and of R_D have the same Gram matrix, hence the same
    // rank, column norms and singular values: the test runs on the small R_D block.
    let mut block = rdv[s * kr_rows..].to_vec();
    unit_columns(&mut block, kr_rows);
    let (rank, excitation_ratio) = numerical_rank(&block, kr_rows, unknowns, options.rank_tolerance);
    if rank < unknowns {
        return Err(AdpError::InsufficientExcitation { rank, required: unknowns, tolerance: options.rank_tolerance });
    }

    let mut system = StepSystem::new(n, m, R);
    let rd = (unknowns > kernels::MAX_COLS).then(|| Mat::from_fn(kr_rows, cd, |i, j| rdv[j * kr_rows + i]));
    let mut theta = vec![0.0f64; kr_rows * unknowns];
    let mut rhs = vec![0.0f64; kr_rows];
    let mut work = LstsqWork::new(kr_rows, unknowns);
    let mut iterates = KleinmanResult { gains: vec![K0.to_owned()], values: vec![], changes: vec![] };
    let mut residuals = vec![];
    let mut relative_residuals = vec![];
    for _ in 0..options.stop.max_iterations {
        system.update(iterates.K(), Q, R);
        let (t, ck) = (&system.t, &system.ck);
        if let Some(rd) = &rd {
            let tm = MatRef::from_column_major_slice(t, cd, unknowns);
            let cm = MatRef::from_column_major_slice(ck, cd, 1);
            theta = col_major((rd * tm).as_ref());
            rhs = col_major((rd * cm).as_ref());
        } else {
            // R_D is upper trapezoidal: (R_D T)_{ic} = Σ_{j ≥ i} R_ij T_jc (plain loops; at these
            // sizes a general matmul's dispatch costs more than the products).
            let rdot = |i: usize, col: &[f64]| -> f64 { (i..cd).map(|j| rdv[j * kr_rows + i] * col[j]).sum() };
            for c in 0..unknowns {
                for i in 0..kr_rows {
                    theta[c * kr_rows + i] = rdot(i, &t[c * cd..(c + 1) * cd]);
                }
            }
            for (i, v) in rhs.iter_mut().enumerate() {
                *v = rdot(i, ck);
            }
        }
        let rhs_norm = kernels::dot(&rhs, &rhs).sqrt();
        // The first evaluation is K_0's: a failure there names K_0.
        let first = iterates.values.is_empty();
        let initial = |e: AdpError| match (first, &e) {
            (true, AdpError::Singular { rcond, .. }) => AdpError::InitialGainNotStabilising {
                method: "RADP",
                why: format!("the least-squares matrix Θ_0 is singular, reciprocal condition {rcond:e}"),
            },
            (true, AdpError::PolicyIteration { min_eigenvalue, .. }) => AdpError::InitialGainNotStabilising {
                method: "RADP",
                why: format!("P_0 is not positive definite, smallest eigenvalue {min_eigenvalue:e}"),
            },
            _ => e,
        };
        let (y, residual) = scaled_lstsq(&theta, kr_rows, unknowns, &rhs, &mut work).map_err(initial)?;
        residuals.push(residual);
        relative_residuals.push(if rhs_norm > 0.0 { residual / rhs_norm } else { residual });
        let p = value_matrix(&y, n);
        let k_index = iterates.values.len();
        kleinman_theory_check(&p, iterates.values.last(), k_index).map_err(initial)?;
        let k_next = Mat::from_fn(m, n, |c, j| y[s + c + j * m]);
        let change = iterates.values.last().map(|prev| {
            let mut d2 = 0.0;
            for j in 0..n {
                for i in 0..n {
                    d2 += (p[(i, j)] - prev[(i, j)]).powi(2);
                }
            }
            d2.sqrt()
        });
        iterates.gains.push(k_next);
        iterates.values.push(p);
        tracing::trace!(iteration = iterates.values.len(), ?change, residual, "RADP iteration");
        if let Some(c) = change {
            iterates.changes.push(c);
            if c <= options.stop.tolerance {
                let fit = relative_residuals.last().copied().unwrap_or(0.0);
                if !(fit <= options.max_relative_residual) {
                    return Err(AdpError::DataMismatch { relative_residual: fit, bound: options.max_relative_residual });
                }
                let (condition, scaled_condition) = conditions(&theta, kr_rows, unknowns, &work)?;
                return Ok(RadpResult {
                    iterates,
                    rank,
                    required_rank: unknowns,
                    excitation_ratio,
                    condition,
                    scaled_condition,
                    residuals,
                    relative_residuals,
                    n_rows: l,
                });
            }
        }
    }
    Err(AdpError::NotConverged {
        method: "RADP",
        iterations: options.stop.max_iterations,
        residual: iterates.changes.last().copied().unwrap_or(f64::NAN),
        tolerance: options.stop.tolerance,
    })
}

impl RadpOptions {
    /// Checks the stopping rule, the data-fit bound and the rank tolerance.
    pub(crate) fn validate(&self) -> Result<(), AdpError> {
        self.stop.validate()?;
        if !(self.max_relative_residual > 0.0) {
            return Err(AdpError::InvalidParameter {
                name: "max_relative_residual",
                value: self.max_relative_residual,
                expected: "a bound > 0 (∞: none)",
            });
        }
        if !(self.rank_tolerance > 0.0 && self.rank_tolerance < 1.0) {
            return Err(AdpError::InvalidParameter { name: "rank_tolerance", value: self.rank_tolerance, expected: "a value in (0, 1)" });
        }
        Ok(())
    }
}

/// The R factor (min(l, cd) × cd, column-major) of the data matrix D = [δ_xx, Ī_xx, I_xu]
/// (l rows, cd = 2s + nm columns): unblocked Householder for the narrow data matrices of small n
/// (several times faster there), faer's blocked QR beyond [`kernels::MAX_UNBLOCKED_QR_COLS`].
fn data_r_factor(data: &RadpData, s: usize, nm: usize) -> Vec<f64> {
    let l = data.n_rows();
    let cd = 2 * s + nm;
    let mut cols: Vec<f64> = Vec::with_capacity(l * cd);
    for c in 0..s {
        cols.extend(data.delta_xx.col(c).iter());
    }
    for c in 0..s {
        cols.extend(data.i_xx.col(c).iter());
    }
    for c in 0..nm {
        cols.extend(data.i_xu.col(c).iter());
    }
    let kr_rows = l.min(cd);
    if cd <= kernels::MAX_UNBLOCKED_QR_COLS {
        kernels::householder_r(&mut cols, l, cd);
        (0..kr_rows * cd).map(|k| cols[(k / kr_rows) * l + k % kr_rows]).collect()
    } else {
        col_major(Mat::from_fn(l, cd, |i, j| cols[j * l + i]).qr().thin_R())
    }
}

/// The policy-evaluation system of one iteration in terms of the data: T (cd × unknowns) and
/// c_k (cd), column-major, with Θ_k = D T and Ξ_k = D c_k.
struct StepSystem {
    n: usize,
    m: usize,
    s: usize,
    t: Vec<f64>,
    ck: Vec<f64>,
    /// K_kᵀR (n × m, column-major).
    kr: Vec<f64>,
}

impl StepSystem {
    /// The parts of T independent of k: the identity on δ_xx and −2(I_n ⊗ R) on I_xu.
    fn new(n: usize, m: usize, R: MatRef<'_, f64>) -> Self {
        let s = n_quadratic(n);
        let (cd, unknowns) = (2 * s + n * m, s + n * m);
        let mut t = vec![0.0f64; cd * unknowns];
        for c in 0..s {
            t[c * cd + c] = 1.0;
        }
        for j in 0..n {
            for r in 0..m {
                for c in 0..m {
                    t[(s + c + j * m) * cd + 2 * s + j * m + r] = -2.0 * R[(r, c)];
                }
            }
        }
        Self { n, m, s, t, ck: vec![0.0; cd], kr: vec![0.0; n * m] }
    }

    /// The parts that depend on K_k: −2 K_kᵀR on the Ī_xx rows of the gain's columns, and
    /// Q_k = Q + K_kᵀRK_k entered in c_k as −(Q_k)_aa and −2(Q_k)_ab (a < b) of x̄ order.
    fn update(&mut self, k: &Mat<f64>, Q: MatRef<'_, f64>, R: MatRef<'_, f64>) {
        let (n, m, s) = (self.n, self.m, self.s);
        let cd = 2 * s + n * m;
        let kr = &mut self.kr;
        for c in 0..m {
            for j in 0..n {
                kr[c * n + j] = (0..m).map(|r| k[(r, j)] * R[(r, c)]).sum();
            }
        }
        for u in 0..n * m {
            self.t[(s + u) * cd + s..(s + u) * cd + 2 * s].iter_mut().for_each(|v| *v = 0.0);
        }
        for j in 0..n {
            for r in 0..n {
                for cc in 0..m {
                    self.t[(s + cc + j * m) * cd + s + sym_index(n, j, r)] += -2.0 * kr[cc * n + r];
                }
            }
        }
        for a in 0..n {
            for b in a..n {
                let qk = 0.5 * (Q[(a, b)] + Q[(b, a)]) + (0..m).map(|c| kr[c * n + a] * k[(c, b)]).sum::<f64>();
                self.ck[s + sym_index(n, a, b)] = if a == b { -qk } else { -2.0 * qk };
            }
        }
    }
}

/// P (n × n, symmetric) from the x̄-ordered unknowns y (off-diagonal entries carry the factor 2).
fn value_matrix(y: &[f64], n: usize) -> Mat<f64> {
    let mut p = Mat::<f64>::zeros(n, n);
    for a in 0..n {
        for b in a..n {
            let v = y[sym_index(n, a, b)];
            let v = if a == b { v } else { 0.5 * v };
            p[(a, b)] = v;
            p[(b, a)] = v;
        }
    }
    p
}

/// Kleinman's theory (Kleinman 1968; Jiang & Jiang 2012, Thm. 7): P_k ≻ 0 and P_k ⪯ P_(k−1).
/// Positive definiteness is required to round-off. The Loewner order gets a slack of
/// MONOTONE_SLACK·max|P_(k−1)|: measured on the default arm, exact data are monotone to
/// 2e-13, 1e-4 rad of θ noise breaks the order by up to 1.4 % (gains still within 9.4 %),
/// 0.01 N m of Coulomb friction by 1e-4; the broken iterations measured (0.05 N m Coulomb
/// friction, 0.02 N m of band-limited torque noise) end in an indefinite P_k, which the
/// first test refuses.
fn kleinman_theory_check(p: &Mat<f64>, prev: Option<&Mat<f64>>, k_index: usize) -> Result<(), AdpError> {
    let min_p = crate::check::min_symmetric_eigenvalue("P_k", p.as_ref())?;
    if !(min_p > crate::check::roundoff_level(p.as_ref())) {
        return Err(AdpError::PolicyIteration {
            method: "RADP",
            iteration: k_index,
            what: "P_k is not positive definite",
            min_eigenvalue: min_p,
        });
    }
    if let Some(prev) = prev {
        let diff = prev - p;
        let min_d = crate::check::min_symmetric_eigenvalue("P_(k-1) - P_k", diff.as_ref())?;
        let n = p.nrows();
        let scale = (0..n).flat_map(|i| (0..n).map(move |j| (i, j))).map(|(i, j)| prev[(i, j)].abs()).fold(0.0, f64::max);
        if !(min_d >= -MONOTONE_SLACK * scale) {
            return Err(AdpError::PolicyIteration {
                method: "RADP",
                iteration: k_index,
                what: "P_k is not below P_(k-1) in the Loewner order",
                min_eigenvalue: min_d,
            });
        }
    }
    Ok(())
}

/// Rank from the pivots of a column-pivoted QR of the column-major rows × cols matrix `a`:
/// |R_ii| > tol·|R_00|; also min|R_ii|/|R_00| (0 if rows < cols).
fn numerical_rank(a: &[f64], rows: usize, cols: usize, tol: f64) -> (usize, f64) {
    if cols <= kernels::MAX_COLS && rows >= cols {
        let mut data = a.to_vec();
        let (mut perm, mut r_diag) = (vec![0; cols], vec![0.0; cols]);
        // No right-hand side: only |R_ii| is needed. A pivot column that is exactly zero stops
        // the factorisation there (every later column is zero too, the pivot being the largest),
        // leaving the remaining |R_ii| at 0: the rank found so far stands.
        let _ = kernels::pivoted_qr_solve(&mut data, &mut [], &mut [], rows, cols, &mut perm, &mut r_diag);
        let r0 = r_diag[0];
        if !(r0 > 0.0) {
            return (0, 0.0);
        }
        let ratio = r_diag.iter().copied().fold(f64::INFINITY, f64::min) / r0;
        return (r_diag.iter().filter(|&&d| d > tol * r0).count(), ratio);
    }
    let qr = to_mat(a, rows, cols).col_piv_qr();
    let r = qr.thin_R();
    let k = r.nrows().min(r.ncols());
    if k == 0 {
        return (0, 0.0);
    }
    let r0 = r[(0, 0)].abs();
    let ratio = (0..k).map(|i| r[(i, i)].abs()).fold(f64::INFINITY, f64::min) / r0;
    ((0..k).filter(|&i| r[(i, i)].abs() > tol * r0).count(), if k < cols { 0.0 } else { ratio })
}

/// The column-major rows × cols slice `a` as a faer matrix.
fn to_mat(a: &[f64], rows: usize, cols: usize) -> Mat<f64> {
    Mat::from_fn(rows, cols, |i, j| a[j * rows + i])
}

/// Scales every column of the column-major matrix `a` (`rows` rows) to unit 2-norm (zero columns
/// stay zero); writes the factors applied into `scale` (one per column).
fn unit_columns_into(a: &mut [f64], rows: usize, scale: &mut [f64]) {
    for (col, sc) in a.chunks_exact_mut(rows.max(1)).zip(scale.iter_mut()) {
        let nrm = kernels::dot(col, col).sqrt();
        *sc = if nrm > 0.0 { 1.0 / nrm } else { 1.0 };
        col.iter_mut().for_each(|v| *v *= *sc);
    }
}

/// [`unit_columns_into`] where the factors are not needed.
fn unit_columns(a: &mut [f64], rows: usize) {
    let mut scale = vec![0.0; a.len() / rows.max(1)];
    unit_columns_into(a, rows, &mut scale);
}

/// Buffers of [`scaled_lstsq`], allocated once per RADP call; after a solve they hold the pivoted
/// QR of the scaled Θ_k for [`conditions`]: R in the upper triangle of `data`, column j of R
/// from column `perm[j]` of Θ_k, the scaling in `scale`.
struct LstsqWork {
    data: Vec<f64>,
    scale: Vec<f64>,
    rhs: Vec<f64>,
    perm: Vec<usize>,
    r_ready: bool,
}

impl LstsqWork {
    /// Buffers for rows × cols problems.
    fn new(rows: usize, cols: usize) -> Self {
        Self { data: vec![0.0; rows * cols], scale: vec![0.0; cols], rhs: vec![0.0; rows], perm: vec![0; cols], r_ready: false }
    }
}

/// min ‖Ay − b‖ by column-pivoted QR after unit-column scaling of the column-major rows × cols
/// matrix `a`; returns y and the residual.
fn scaled_lstsq(a: &[f64], rows: usize, cols: usize, b: &[f64], w: &mut LstsqWork) -> Result<(Vec<f64>, f64), AdpError> {
    let singular = |rcond: f64| AdpError::Singular { what: "the RADP least-squares matrix Θ_k", rcond };
    w.data.copy_from_slice(a);
    w.r_ready = false;
    unit_columns_into(&mut w.data, rows, &mut w.scale);
    let z: Vec<f64> = if cols <= kernels::MAX_COLS && rows >= cols {
        w.rhs.copy_from_slice(b);
        let res = kernels::pivoted_lstsq(&mut w.data, &mut w.rhs, rows, cols).ok_or(singular(0.0))?;
        let r0 = res.r_diag()[0];
        let rmin = res.r_diag().iter().copied().fold(f64::INFINITY, f64::min);
        if !(rmin > r0 * 1e2 * f64::EPSILON) {
            return Err(singular(rmin / r0));
        }
        w.perm.copy_from_slice(res.perm());
        w.r_ready = true;
        res.y().to_vec()
    } else {
        let qr = to_mat(&w.data, rows, cols).col_piv_qr();
        let r = qr.thin_R();
        let r0 = r[(0, 0)].abs();
        let rmin = (0..cols.min(rows)).map(|i| r[(i, i)].abs()).fold(f64::INFINITY, f64::min);
        if rows < cols || !(rmin > r0 * 1e2 * f64::EPSILON) {
            return Err(singular(rmin / r0));
        }
        let z = qr.solve_lstsq(to_mat(b, rows, 1));
        // AP⊤ = QR: column j of R comes from column fwd[j] of A.
        w.perm.copy_from_slice(qr.P().arrays().0);
        for j in 0..cols {
            for i in 0..=j {
                w.data[j * rows + i] = r[(i, j)];
            }
        }
        w.r_ready = true;
        (0..cols).map(|j| z[(j, 0)]).collect()
    };
    let y: Vec<f64> = z.iter().zip(&w.scale).map(|(z, s)| z * s).collect();
    let mut r2 = 0.0;
    for i in 0..rows {
        let mut ri = b[i];
        for (j, yj) in y.iter().enumerate() {
            ri -= a[j * rows + i] * yj;
        }
        r2 += ri * ri;
    }
    Ok((y, r2.sqrt()))
}

/// 2-norm condition numbers of the last Θ_k (column-major rows × cols `a`), unscaled and after
/// unit-column scaling, from the R factor that [`scaled_lstsq`] left in `w`: with S = Θ diag(s)
/// and SP = QR, σ(S) = σ(R) and σ(Θ) = σ(R diag(1/s_{perm})). So the SVDs run on the two
/// cols × cols triangles, not on the rows × cols Θ: by one-sided Jacobi up to 16 columns
/// (transposed, after Drmač-Veselić, for few sweeps), by faer beyond.
fn conditions(a: &[f64], rows: usize, cols: usize, w: &LstsqWork) -> Result<(f64, f64), AdpError> {
    let ratio = |sv: &[f64]| {
        let max = sv.iter().copied().fold(0.0, f64::max);
        let min = sv.iter().copied().fold(f64::INFINITY, f64::min);
        if min > 0.0 && sv.len() == cols { max / min } else { f64::INFINITY }
    };
    // faer's SVD of a column-major m_rows × cols matrix.
    let cond = |m: &[f64], m_rows: usize| -> Result<f64, AdpError> {
        let sv = to_mat(m, m_rows, cols).singular_values().map_err(|_| AdpError::Decomposition { what: "singular values of Θ_k" })?;
        Ok(ratio(&sv))
    };
    if w.r_ready && rows >= cols {
        // Rᵀ column i = row i of R (cols × cols); the unscaled one divides R's column j by s_{perm j}.
        let mut rt = vec![0.0; cols * cols];
        let mut rt_unscaled = vec![0.0; cols * cols];
        for i in 0..cols {
            for j in i..cols {
                let v = w.data[j * rows + i];
                rt[i * cols + j] = v;
                rt_unscaled[i * cols + j] = v / w.scale[w.perm[j]];
            }
        }
        if cols <= kernels::MAX_COLS {
            let scaled = ratio(&kernels::singular_values(&mut rt, cols, cols));
            let unscaled = ratio(&kernels::singular_values(&mut rt_unscaled, cols, cols));
            return Ok((unscaled, scaled));
        }
        return Ok((cond(&rt_unscaled, cols)?, cond(&rt, cols)?));
    }
    let mut scaled = a.to_vec();
    unit_columns(&mut scaled, rows);
    Ok((cond(a, rows)?, cond(&scaled, rows)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kleinman_theory_check_names_the_iteration() {
        let d = |a: f64, b: f64| {
            Mat::from_fn(2, 2, |i, j| {
                if i != j {
                    0.0
                } else if i == 0 {
                    a
                } else {
                    b
                }
            })
        };
        // P_k ≻ 0 and below P_(k−1): accepted.
        assert!(kleinman_theory_check(&d(9.0, 5.0), Some(&d(10.0, 10.0)), 3).is_ok());
        assert!(kleinman_theory_check(&d(9.0, 5.0), None, 0).is_ok());
        // Not positive definite (an eigenvalue −1, and one exactly 0).
        for p in [d(1.0, -1.0), d(1.0, 0.0)] {
            assert!(matches!(
                kleinman_theory_check(&p, None, 2),
                Err(AdpError::PolicyIteration { iteration: 2, what: "P_k is not positive definite", .. })
            ));
        }
        // Above P_(k−1) by 0.3 = 3 % of max|P_(k−1)| = 10: within the 5 % slack; by 1 (10 %): refused.
        assert!(kleinman_theory_check(&d(10.3, 5.0), Some(&d(10.0, 10.0)), 4).is_ok());
        let e = kleinman_theory_check(&d(11.0, 5.0), Some(&d(10.0, 10.0)), 4);
        assert!(
            matches!(e, Err(AdpError::PolicyIteration { iteration: 4, what: "P_k is not below P_(k-1) in the Loewner order", min_eigenvalue, .. }) if (min_eigenvalue + 1.0).abs() < 1e-12),
            "{e:?}"
        );
    }

    #[test]
    fn numerical_rank_keeps_the_rank_found_before_an_exactly_zero_pivot() {
        // Columns e1, e1 + e2, 2·e3 and two zero columns: rank 3 with the small kernel and with
        // faer's (more columns than kernels::MAX_COLS, zero-padded); an all-zero matrix has rank 0.
        for cols in [5, kernels::MAX_COLS + 3] {
            let rows = cols + 2;
            let mut a = vec![0.0; rows * cols];
            a[0] = 1.0;
            a[rows] = 1.0;
            a[rows + 1] = 1.0;
            a[2 * rows + 2] = 2.0;
            let (rank, ratio) = numerical_rank(&a, rows, cols, 1e-10);
            assert_eq!((rank, ratio), (3, 0.0), "cols {cols}");
            assert_eq!(numerical_rank(&vec![0.0; rows * cols], rows, cols, 1e-10).0, 0);
        }
    }

    #[test]
    fn conditions_from_the_r_factor_match_faer_svd() {
        // Second method: faer's SVD of Θ and of its unit-column-scaled copy, on seeded graded
        // 12 × 7 (small path) and 45 × 20 (faer path) matrices (conditions from ~4 to ~2e9);
        // 1e-12 relative: both sides are backward stable on graded columns (measured agreement
        // ~1e-15 at every grade).
        let mut rng = crate::radp::SplitMix64::new(17);
        for (grade, (rows, cols)) in [0i32, 1, 3].into_iter().flat_map(|g| [(g, (12, 7)), (g, (45, 20))]) {
            let a: Vec<f64> = (0..rows * cols).map(|i| (rng.next_f64() - 0.5) * 10f64.powi(-((i / rows) as i32) * grade / 2)).collect();
            let b: Vec<f64> = (0..rows).map(|_| rng.next_f64()).collect();
            let mut w = LstsqWork::new(rows, cols);
            scaled_lstsq(&a, rows, cols, &b, &mut w).unwrap();
            let (cond, scaled) = conditions(&a, rows, cols, &w).unwrap();
            let reference = |m: &[f64]| {
                let sv = to_mat(m, rows, cols).singular_values().unwrap();
                sv.iter().copied().fold(0.0, f64::max) / sv.iter().copied().fold(f64::INFINITY, f64::min)
            };
            let mut sa = a.clone();
            unit_columns(&mut sa, rows);
            let (rc, rs) = (reference(&a), reference(&sa));
            // Past 16 columns both sides use faer's (normwise backward stable) SVD, one on R and
            // one on Θ, so σ_min agrees only to ~κε relative: 10κε there (measured 1e-9 at κ 2e9).
            let tol = |k: f64| if cols <= kernels::MAX_COLS { 1e-12 } else { (10.0 * k * f64::EPSILON).max(1e-12) };
            assert!((cond / rc - 1.0).abs() < tol(rc), "{rows}×{cols}, grade {grade}: cond {cond} vs {rc}");
            assert!((scaled / rs - 1.0).abs() < tol(rs), "{rows}×{cols}, grade {grade}: scaled cond {scaled} vs {rs}");
        }
    }
}
