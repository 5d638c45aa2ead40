//! The RADP policy iteration on data (Steps 2-5 of the paper, corrected).

use super::data::{RadpData, sym_index};
use super::n_quadratic;
use super::small;
use crate::AdpError;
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
}

impl Default for RadpOptions {
    fn default() -> Self {
        Self { stop: KleinmanOptions { tolerance: 1e-8, max_iterations: 50 }, rank_tolerance: 1e-10 }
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

/// Learns the optimal gain from `data` by off-policy Kleinman iteration (module docs of
/// [`crate::radp`]). Uses only the data, Q, R and K_0: never A or B.
pub fn radp(
    data: &RadpData,
    Q: MatRef<'_, f64>,
    R: MatRef<'_, f64>,
    K0: MatRef<'_, f64>,
    options: &RadpOptions,
) -> Result<RadpResult, AdpError> {
    options.stop.validate()?;
    if !(options.rank_tolerance > 0.0 && options.rank_tolerance < 1.0) {
        return Err(AdpError::InvalidParameter { name: "rank_tolerance", value: options.rank_tolerance, expected: "a value in (0, 1)" });
    }
    let (n, m) = (data.n, data.m);
    crate::check::weights_and_gain(Q, R, K0, n, m)?;
    let s = n_quadratic(n);
    let nm = n * m;
    let unknowns = s + nm;
    let l = data.n_rows();

    // One QR of the data D = [δ_xx, Ī_xx, I_xu]; iterate on its R factor.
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
    // Unblocked Householder for the narrow data matrices of small n (several times faster there),
    // faer's blocked QR beyond (n ≥ 4 gives ≥ 24 columns).
    let rd = if cd <= 24 { householder_r(&mut cols, l, cd) } else { Mat::from_fn(l, cd, |i, j| cols[j * l + i]).qr().thin_R().to_owned() };

    // Rank condition (23) on the unit-column-scaled [Ī_xx, I_xu]. Since D = Q_D R_D with
    // orthonormal Q_D, these columns of D and of R_D have the same Gram matrix, hence the same
    // rank, column norms and singular values: the test runs on the small R_D block.
    let block = rd.get(.., s..cd);
    let rank_mat = Mat::from_fn(block.nrows(), unknowns, |i, j| block[(i, j)]);
    let (rank, excitation_ratio) = numerical_rank(unit_columns(rank_mat).as_ref(), options.rank_tolerance);
    if rank < unknowns {
        return Err(AdpError::InsufficientExcitation { rank, required: unknowns, tolerance: options.rank_tolerance });
    }

    // T (cd × unknowns) and c_k (cd), column-major plain vectors: Θ_k = D T, Ξ_k = D c_k.
    let mut t = vec![0.0f64; cd * unknowns];
    let ti = |row: usize, col: usize| col * cd + row;
    for c in 0..s {
        t[ti(c, c)] = 1.0;
    }
    // The I_xu block of T is −2(I_n ⊗ R), independent of k.
    for j in 0..n {
        for r in 0..m {
            for c in 0..m {
                t[ti(2 * s + j * m + r, s + c + j * m)] = -2.0 * R[(r, c)];
            }
        }
    }
    let kr_rows = rd.nrows();
    let rdv = col_major(rd.as_ref());
    let mut ck = vec![0.0f64; cd];
    let mut iterates = KleinmanResult { gains: vec![K0.to_owned()], values: vec![], changes: vec![] };
    let mut residuals = vec![];
    let mut last_small = Mat::<f64>::zeros(0, 0);
    for _ in 0..options.stop.max_iterations {
        let k = iterates.K().clone();
        let kr = k.transpose() * R; // n × m
        for u in 0..nm {
            t[ti(s, s + u)..ti(2 * s, s + u)].iter_mut().for_each(|v| *v = 0.0);
        }
        for j in 0..n {
            for r in 0..n {
                for cc in 0..m {
                    t[ti(s + sym_index(n, j, r), s + cc + j * m)] += -2.0 * kr[(r, cc)];
                }
            }
        }
        let qk = Q + k.transpose() * R * &k;
        for a in 0..n {
            for b in a..n {
                ck[s + sym_index(n, a, b)] = if a == b { -qk[(a, a)] } else { -(qk[(a, b)] + qk[(b, a)]) };
            }
        }
        // R_D is upper trapezoidal: (R_D T)_{ic} = Σ_{j ≥ i} R_ij T_jc (plain loops; at these
        // sizes a general matmul's dispatch costs more than the products).
        let (small, rhs) = if unknowns <= small::MAX_COLS {
            let rdot = |i: usize, col: &[f64]| -> f64 { (i..cd).map(|j| rdv[j * kr_rows + i] * col[j]).sum() };
            (Mat::from_fn(kr_rows, unknowns, |i, c| rdot(i, &t[c * cd..(c + 1) * cd])), Mat::from_fn(kr_rows, 1, |i, _| rdot(i, &ck)))
        } else {
            let tm = Mat::from_fn(cd, unknowns, |j, c| t[c * cd + j]);
            let cm = Mat::from_fn(cd, 1, |j, _| ck[j]);
            (&rd * &tm, &rd * &cm)
        };
        let (y, residual) = scaled_lstsq(small.as_ref(), rhs.as_ref())?;
        residuals.push(residual);
        let mut p = Mat::<f64>::zeros(n, n);
        for a in 0..n {
            for b in a..n {
                let v = y[(sym_index(n, a, b), 0)];
                let v = if a == b { v } else { 0.5 * v };
                p[(a, b)] = v;
                p[(b, a)] = v;
            }
        }
        let k_next = Mat::from_fn(m, n, |c, j| y[(s + c + j * m, 0)]);
        let change = iterates.values.last().map(|prev| (&p - prev).norm_l2());
        iterates.gains.push(k_next);
        iterates.values.push(p);
        last_small = small;
        tracing::trace!(iteration = iterates.values.len(), ?change, residual, "RADP iteration");
        if let Some(c) = change {
            iterates.changes.push(c);
            if c <= options.stop.tolerance {
                let (condition, scaled_condition) = conditions(last_small.as_ref())?;
                return Ok(RadpResult {
                    iterates,
                    rank,
                    required_rank: unknowns,
                    excitation_ratio,
                    condition,
                    scaled_condition,
                    residuals,
                    n_rows: l,
                });
            }
        }
    }
    let _ = last_small;
    Err(AdpError::NotConverged {
        method: "RADP",
        iterations: options.stop.max_iterations,
        residual: iterates.changes.last().copied().unwrap_or(f64::NAN),
        tolerance: options.stop.tolerance,
    })
}

/// Rank from the pivots of a column-pivoted QR: |R_ii| > tol·|R_00|; also min|R_ii|/|R_00|.
fn numerical_rank(a: MatRef<'_, f64>, tol: f64) -> (usize, f64) {
    if a.ncols() <= small::MAX_COLS && a.nrows() >= a.ncols() {
        let mut data = col_major(a);
        let mut b = vec![0.0; a.nrows()];
        let Some(res) = small::pivoted_lstsq(&mut data, &mut b, a.nrows(), a.ncols()) else { return (0, 0.0) };
        let r0 = res.r_diag[0];
        let ratio = res.r_diag.iter().copied().fold(f64::INFINITY, f64::min) / r0;
        return (res.r_diag.iter().filter(|&&d| d > tol * r0).count(), ratio);
    }
    let qr = a.col_piv_qr();
    let r = qr.thin_R();
    let k = r.nrows().min(r.ncols());
    if k == 0 {
        return (0, 0.0);
    }
    let r0 = r[(0, 0)].abs();
    let ratio = (0..k).map(|i| r[(i, i)].abs()).fold(f64::INFINITY, f64::min) / r0;
    ((0..k).filter(|&i| r[(i, i)].abs() > tol * r0).count(), if k < a.ncols() { 0.0 } else { ratio })
}

/// The R factor (min(l, c) × c, upper trapezoidal) of a Householder QR of the column-major
/// l × c matrix in `a` (overwritten). Unblocked: for the tall, narrow data matrices of RADP
/// (c ≤ ~60) this is several times faster than a blocked factorisation, and it is the same
/// backward-stable algorithm (columnwise: ‖δd_j‖ ≤ O(lε)‖d_j‖).
fn householder_r(a: &mut [f64], l: usize, c: usize) -> Mat<f64> {
    let k = l.min(c);
    for j in 0..k {
        let (head, tail) = a.split_at_mut((j + 1) * l);
        let col = &mut head[j * l..];
        let x = &mut col[j..];
        let norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm == 0.0 {
            continue;
        }
        let alpha = if x[0] > 0.0 { -norm } else { norm };
        // v = x − αe_1, stored in place; H = I − 2vvᵀ/(vᵀv).
        x[0] -= alpha;
        let vtv = x.iter().map(|v| v * v).sum::<f64>();
        for jj in 0..c - j - 1 {
            let y = &mut tail[jj * l + j..(jj + 1) * l];
            let dot: f64 = x.iter().zip(y.iter()).map(|(a, b)| a * b).sum();
            let f = 2.0 * dot / vtv;
            for (yi, xi) in y.iter_mut().zip(x.iter()) {
                *yi -= f * xi;
            }
        }
        // The column itself becomes αe_1.
        x[0] = alpha;
        x[1..].iter_mut().for_each(|v| *v = 0.0);
    }
    Mat::from_fn(k, c, |i, jj| if i <= jj { a[jj * l + i] } else { 0.0 })
}

/// A column-major copy of `m`.
fn col_major(m: MatRef<'_, f64>) -> Vec<f64> {
    let mut out = Vec::with_capacity(m.nrows() * m.ncols());
    for j in 0..m.ncols() {
        out.extend(m.col(j).iter());
    }
    out
}

/// Scales every column of `m` to unit 2-norm (zero columns stay zero).
fn unit_columns(mut m: Mat<f64>) -> Mat<f64> {
    for j in 0..m.ncols() {
        let nrm = m.col(j).norm_l2();
        if nrm > 0.0 {
            let inv = 1.0 / nrm;
            m.col_mut(j).iter_mut().for_each(|v| *v *= inv);
        }
    }
    m
}

/// min ‖Ay − b‖ by column-pivoted QR after unit-column scaling; returns y and the residual.
fn scaled_lstsq(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Result<(Mat<f64>, f64), AdpError> {
    let c = a.ncols();
    let scale: Vec<f64> = (0..c)
        .map(|j| {
            let nrm = a.col(j).norm_l2();
            if nrm > 0.0 { 1.0 / nrm } else { 1.0 }
        })
        .collect();
    if c <= small::MAX_COLS && a.nrows() >= c {
        let rows = a.nrows();
        let mut data = col_major(a);
        for (j, sc) in scale.iter().enumerate() {
            data[j * rows..(j + 1) * rows].iter_mut().for_each(|v| *v *= sc);
        }
        let mut rhs: Vec<f64> = (0..rows).map(|i| b[(i, 0)]).collect();
        let res = small::pivoted_lstsq(&mut data, &mut rhs, rows, c)
            .ok_or(AdpError::Singular { what: "the RADP least-squares matrix Θ_k", rcond: 0.0 })?;
        let r0 = res.r_diag[0];
        let rmin = res.r_diag.iter().copied().fold(f64::INFINITY, f64::min);
        if !(rmin > r0 * 1e2 * f64::EPSILON) {
            return Err(AdpError::Singular { what: "the RADP least-squares matrix Θ_k", rcond: rmin / r0 });
        }
        let y = Mat::from_fn(c, 1, |j, _| res.y[j] * scale[j]);
        let residual = (a * &y - b).norm_l2();
        return Ok((y, residual));
    }
    let mut scaled = a.to_owned();
    for (j, sc) in scale.iter().enumerate() {
        scaled.col_mut(j).iter_mut().for_each(|v| *v *= sc);
    }
    let qr = scaled.col_piv_qr();
    let r = qr.thin_R();
    let r0 = r[(0, 0)].abs();
    let rmin = (0..c).map(|i| r[(i, i)].abs()).fold(f64::INFINITY, f64::min);
    if !(rmin > r0 * 1e2 * f64::EPSILON) {
        return Err(AdpError::Singular { what: "the RADP least-squares matrix Θ_k", rcond: rmin / r0 });
    }
    let z = qr.solve_lstsq(b);
    let y = Mat::from_fn(c, 1, |j, _| z[(j, 0)] * scale[j]);
    let residual = (a * &y - b).norm_l2();
    Ok((y, residual))
}

fn conditions(a: MatRef<'_, f64>) -> Result<(f64, f64), AdpError> {
    let cond = |m: MatRef<'_, f64>| -> Result<f64, AdpError> {
        let sv = if m.ncols() <= small::MAX_COLS {
            small::singular_values(&mut col_major(m), m.nrows(), m.ncols())
        } else {
            m.singular_values().map_err(|_| AdpError::Decomposition { what: "singular values of Θ_k" })?
        };
        let max = sv.iter().copied().fold(0.0, f64::max);
        let min = sv.iter().copied().fold(f64::INFINITY, f64::min);
        Ok(if min > 0.0 { max / min } else { f64::INFINITY })
    };
    let scaled = unit_columns(a.to_owned());
    Ok((cond(a)?, cond(scaled.as_ref())?))
}
