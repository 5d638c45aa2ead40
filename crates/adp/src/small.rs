//! Dense kernels for the tiny problems of RADP with few states (≤ 16 unknowns) and for the
//! definiteness checks of small weights,
//! where a general library's per-call set-up dominates: column-pivoted Householder QR least
//! squares and one-sided Jacobi singular values. Column-major storage throughout.

/// Largest number of columns handled here; larger problems go to faer.
pub(crate) const MAX_COLS: usize = 16;

/// Σ a_i b_i over the common length, with four independent partial sums that the compiler
/// keeps in two vector registers (a single running sum would serialise every addition).
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    let (mut a0, mut a1, mut a2, mut a3) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for (x, y) in ca.zip(cb) {
        a0 += x[0] * y[0];
        a1 += x[1] * y[1];
        a2 += x[2] * y[2];
        a3 += x[3] * y[3];
    }
    let mut s = (a0 + a2) + (a1 + a3);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// y ← y − f·x over the common length.
#[inline]
pub(crate) fn axpy(f: f64, x: &[f64], y: &mut [f64]) {
    y.iter_mut().zip(x).for_each(|(yi, xi)| *yi -= f * xi);
}

/// Householder reflector of the column `x` in place: on return x = [α, v_1, …] where the
/// reflector is H = I − vvᵀ/τ with v = [x_0 − α, v_1, …]. Returns (α, v_0, τ), or None if x = 0.
#[inline]
fn reflector(x: &mut [f64]) -> Option<(f64, f64, f64)> {
    let norm = dot(x, x).sqrt();
    if norm == 0.0 {
        return None;
    }
    let alpha = if x[0] > 0.0 { -norm } else { norm };
    // vᵀv = ‖x‖² − 2αx_0 + α² = 2‖x‖(‖x‖ + |x_0|): no second pass, no cancellation.
    let vtv = 2.0 * norm * (norm + x[0].abs());
    x[0] -= alpha;
    Some((alpha, x[0], 0.5 * vtv))
}

/// Overwrites the column-major l × c matrix `a` with the R factor of its Householder QR in its
/// upper trapezoid (the part below is zeroed). Unblocked: for the tall, narrow data matrices of
/// RADP this is several times faster than a blocked factorisation, and it is the same
/// backward-stable algorithm (columnwise: ‖δd_j‖ ≤ O(lε)‖d_j‖).
pub(crate) fn householder_r(a: &mut [f64], l: usize, c: usize) {
    debug_assert_eq!(a.len(), l * c);
    for j in 0..l.min(c) {
        let (head, tail) = a.split_at_mut((j + 1) * l);
        let x = &mut head[j * l + j..];
        let Some((alpha, _, tau)) = reflector(x) else { continue };
        for y in tail.chunks_exact_mut(l) {
            let y = &mut y[j..];
            axpy(dot(x, y) / tau, x, y);
        }
        x[0] = alpha;
        x[1..].iter_mut().for_each(|v| *v = 0.0);
    }
}

/// Result of [`pivoted_lstsq`], on the stack (these solves run several times per RADP call).
#[derive(Clone, Copy)]
pub(crate) struct SmallLstsq {
    y: [f64; MAX_COLS],
    r_diag: [f64; MAX_COLS],
    perm: [usize; MAX_COLS],
    cols: usize,
    k: usize,
}

impl SmallLstsq {
    /// The solution y (cols).
    pub fn y(&self) -> &[f64] {
        &self.y[..self.cols]
    }
    /// |R_ii| of the pivoted QR, in pivot order (min(rows, cols)).
    pub fn r_diag(&self) -> &[f64] {
        &self.r_diag[..self.k]
    }
    /// Column j of R is column `perm()[j]` of A.
    pub fn perm(&self) -> &[usize] {
        &self.perm[..self.cols]
    }
}

/// min ‖Ay − b‖ by Householder QR with column pivoting (Businger-Golub) on the column-major
/// rows × cols matrix `a` (overwritten by R in its upper trapezoid, zeros below) and `b`
/// (overwritten by Qᵀb). Returns None if a pivot is exactly zero (rank deficiency is judged by
/// the caller from `r_diag`).
///
/// # Panics
/// If cols > [`MAX_COLS`] or the slice lengths do not match (internal invariant).
#[track_caller]
pub(crate) fn pivoted_lstsq(a: &mut [f64], b: &mut [f64], rows: usize, cols: usize) -> Option<SmallLstsq> {
    assert!(cols <= MAX_COLS && a.len() == rows * cols && b.len() == rows, "pivoted_lstsq shapes");
    let mut out = SmallLstsq { y: [0.0; MAX_COLS], r_diag: [0.0; MAX_COLS], perm: [0; MAX_COLS], cols, k: rows.min(cols) };
    let ok = pivoted_qr_solve(a, b, &mut out.y[..cols], rows, cols, &mut out.perm[..cols], &mut out.r_diag[..cols]);
    ok.then_some(out)
}

/// Largest number of columns of [`pivoted_qr_solve`].
pub(crate) const MAX_QR_COLS: usize = 32;

/// The pivoted QR least squares shared by the small solvers: Householder QR with column pivoting
/// (Businger-Golub, the remaining norms recomputed: exact, and cheap at these sizes) of the
/// column-major rows × cols `a` (overwritten by R, zeros below), applied to every column of the
/// rows × nrhs `b` (overwritten by QᵀB); then back substitution on the leading k × k triangle,
/// k = min(rows, cols), into `y` (cols × nrhs, in the original column order, zero beyond k).
/// `perm[j]` is the column of A that became column j of R and `r_diag[j]` = |R_jj|. Returns
/// false, with `y` not written, if a pivot column is exactly zero.
///
/// # Panics
/// If cols > [`MAX_QR_COLS`] or the slice lengths do not match (internal invariant).
#[track_caller]
pub(crate) fn pivoted_qr_solve(
    a: &mut [f64],
    b: &mut [f64],
    y: &mut [f64],
    rows: usize,
    cols: usize,
    perm: &mut [usize],
    r_diag: &mut [f64],
) -> bool {
    let nrhs = b.len() / rows.max(1);
    assert!(
        cols <= MAX_QR_COLS
            && a.len() == rows * cols
            && b.len() == rows * nrhs
            && y.len() == cols * nrhs
            && perm.len() == cols
            && r_diag.len() >= rows.min(cols),
        "pivoted_qr_solve shapes"
    );
    let k = rows.min(cols);
    perm.iter_mut().enumerate().for_each(|(j, p)| *p = j);
    for j in 0..k {
        let mut p = j;
        let mut best = -1.0;
        for (c, col) in a.chunks_exact(rows).enumerate().skip(j) {
            let nrm2 = dot(&col[j..], &col[j..]);
            if nrm2 > best {
                (p, best) = (c, nrm2);
            }
        }
        if p != j {
            let (lo, hi) = a.split_at_mut(p * rows);
            lo[j * rows..(j + 1) * rows].swap_with_slice(&mut hi[..rows]);
            perm.swap(j, p);
        }
        let (head, tail) = a.split_at_mut((j + 1) * rows);
        let x = &mut head[j * rows + j..];
        let Some((alpha, _, tau)) = reflector(x) else { return false };
        for c in tail.chunks_exact_mut(rows).chain(b.chunks_exact_mut(rows)) {
            let c = &mut c[j..];
            axpy(dot(x, c) / tau, x, c);
        }
        x[0] = alpha;
        x[1..].iter_mut().for_each(|v| *v = 0.0);
        r_diag[j] = alpha.abs();
    }
    let mut z = [0.0; MAX_QR_COLS];
    for (bc, yc) in b.chunks_exact(rows).zip(y.chunks_exact_mut(cols.max(1))) {
        for i in (0..k).rev() {
            let mut v = bc[i];
            for jj in i + 1..k {
                v -= a[jj * rows + i] * z[jj];
            }
            z[i] = v / a[i * rows + i];
        }
        for j in 0..cols {
            yc[perm[j]] = z[j];
        }
    }
    true
}

/// Singular values of the column-major rows × cols matrix `a` (overwritten) by one-sided Jacobi
/// (Hestenes), which computes them to high relative accuracy; sweeps until every column pair is
/// orthogonal to working precision.
pub(crate) fn singular_values(a: &mut [f64], rows: usize, cols: usize) -> Vec<f64> {
    debug_assert_eq!(a.len(), rows * cols);
    // Rotation threshold √rows·ε of LAPACK's dgesvj: below it the pair is orthogonal to working
    // precision (a smaller one only adds sweeps that rotate rounding noise).
    let tol = (rows as f64).sqrt() * f64::EPSILON;
    for _sweep in 0..60 {
        let mut rotated = false;
        for j in 1..cols {
            let (head, tail) = a.split_at_mut(j * rows);
            let yj = &mut tail[..rows];
            for xi in head.chunks_exact_mut(rows) {
                let (mut al, mut be, mut ga) = (0.0, 0.0, 0.0);
                for (x, y) in xi.iter().zip(yj.iter()) {
                    al += x * x;
                    be += y * y;
                    ga += x * y;
                }
                if ga == 0.0 || ga.abs() <= tol * (al * be).sqrt() {
                    continue;
                }
                rotated = true;
                let (c, s) = jacobi_rotation((be - al) / (2.0 * ga));
                for (x, y) in xi.iter_mut().zip(yj.iter_mut()) {
                    let (u, v) = (*x, *y);
                    *x = c * u - s * v;
                    *y = s * u + c * v;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    a.chunks_exact(rows.max(1)).map(|col| dot(col, col).sqrt()).collect()
}

/// Rutishauser's Jacobi rotation (c, s) for ζ = (a_qq − a_pp)/(2a_pq): t = sign(ζ)/(|ζ| + √(1+ζ²)),
/// the smaller of the two angles, c = 1/√(1+t²), s = ct.
#[inline]
fn jacobi_rotation(zeta: f64) -> (f64, f64) {
    let t = if zeta == 0.0 { 1.0 } else { zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt()) };
    let c = 1.0 / (1.0 + t * t).sqrt();
    (c, c * t)
}

/// Eigenvalues of the symmetric n × n matrix `a` (column-major, overwritten) by the cyclic Jacobi
/// method, which computes them to high accuracy (small relative to ‖A‖); sweeps until every
/// off-diagonal entry is negligible against its diagonal pair.
pub(crate) fn symmetric_eigenvalues(a: &mut [f64], n: usize) -> Vec<f64> {
    debug_assert_eq!(a.len(), n * n);
    for _sweep in 0..60 {
        let mut rotated = false;
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[q * n + p];
                let (app, aqq) = (a[p * n + p], a[q * n + q]);
                if apq == 0.0 || apq.abs() <= f64::EPSILON * (app.abs() * aqq.abs()).sqrt() {
                    continue;
                }
                rotated = true;
                let (c, s) = jacobi_rotation((aqq - app) / (2.0 * apq));
                for k in 0..n {
                    let (akp, akq) = (a[p * n + k], a[q * n + k]);
                    a[p * n + k] = c * akp - s * akq;
                    a[q * n + k] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[k * n + p], a[k * n + q]);
                    a[k * n + p] = c * apk - s * aqk;
                    a[k * n + q] = s * apk + c * aqk;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    (0..n).map(|i| a[i * n + i]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lstsq_and_singular_values_match_faer() {
        // A second method: faer's column-pivoted QR and SVD on the same seeded 12 × 5 problem,
        // graded so that its condition is ~1e6; agreement to 1e-9 relative (κ·ε ≈ 1e-10).
        let mut rng = crate::radp::SplitMix64::new(3);
        let (rows, cols) = (12, 5);
        let a: Vec<f64> = (0..rows * cols).map(|i| (rng.next_f64() - 0.5) * 10f64.powi(-((i / rows) as i32) * 3 / 2)).collect();
        let b: Vec<f64> = (0..rows).map(|_| rng.next_f64()).collect();
        let fa = faer::Mat::from_fn(rows, cols, |i, j| a[j * rows + i]);
        let fb = faer::Mat::from_fn(rows, 1, |i, _| b[i]);
        use faer::prelude::*;
        let reference = fa.col_piv_qr().solve_lstsq(&fb);
        let (mut a1, mut b1) = (a.clone(), b.clone());
        let ours = pivoted_lstsq(&mut a1, &mut b1, rows, cols).unwrap();
        let scale = (0..cols).map(|j| reference[(j, 0)].abs()).fold(0.0, f64::max);
        for j in 0..cols {
            assert!((ours.y()[j] - reference[(j, 0)]).abs() < 1e-9 * scale, "{j}: {} vs {}", ours.y()[j], reference[(j, 0)]);
        }
        let mut sv = singular_values(&mut a.clone(), rows, cols);
        sv.sort_by(|x, y| y.total_cmp(x));
        let mut svr = fa.singular_values().unwrap();
        svr.sort_by(|x, y| y.total_cmp(x));
        for (x, y) in sv.iter().zip(&svr) {
            assert!((x - y).abs() < 1e-12 * y.max(1e-300) + 1e-15 * svr[0], "{sv:?} vs {svr:?}");
        }
    }

    #[test]
    fn householder_r_matches_faer() {
        // Second method: faer's blocked QR of the same seeded 37 × 6 matrix; R is unique up to
        // the signs of its rows, so |R_ij| agree to a few ε·‖A‖ (1e-13 is ~100ε with ‖A‖ ~ 3).
        let mut rng = crate::radp::SplitMix64::new(5);
        let (rows, cols) = (37, 6);
        let a: Vec<f64> = (0..rows * cols).map(|_| rng.next_f64() - 0.5).collect();
        let mut ours = a.clone();
        householder_r(&mut ours, rows, cols);
        let fa = faer::Mat::from_fn(rows, cols, |i, j| a[j * rows + i]);
        let reference = fa.qr().thin_R().to_owned();
        for j in 0..cols {
            for i in 0..rows {
                let r = if i < cols { reference[(i, j)].abs() } else { 0.0 };
                assert!((ours[j * rows + i].abs() - r).abs() < 1e-13, "R[{i},{j}]: {} vs {r}", ours[j * rows + i]);
            }
        }
    }

    #[test]
    fn symmetric_eigenvalues_match_faer() {
        // Second method: faer's symmetric eigensolver on seeded symmetric matrices of sizes 1-9,
        // one of them indefinite with a tiny eigenvalue; agreement to 1e-13·‖A‖ (backward
        // stable methods on both sides: errors ~ nε‖A‖).
        let mut rng = crate::radp::SplitMix64::new(9);
        for n in 1..10 {
            let b: Vec<f64> = (0..n * n).map(|_| rng.next_f64() - 0.5).collect();
            let mut a = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    a[j * n + i] = 0.5 * (b[j * n + i] + b[i * n + j]);
                }
            }
            let fa = faer::Mat::from_fn(n, n, |i, j| a[j * n + i]);
            let mut reference = fa.self_adjoint_eigenvalues(faer::Side::Lower).unwrap();
            let mut ours = symmetric_eigenvalues(&mut a.clone(), n);
            reference.sort_by(f64::total_cmp);
            ours.sort_by(f64::total_cmp);
            let scale = reference.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (x, y) in ours.iter().zip(&reference) {
                assert!((x - y).abs() < 1e-13 * scale, "n = {n}: {ours:?} vs {reference:?}");
            }
        }
    }
}
