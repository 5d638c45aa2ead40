//! Least squares by Householder QR with column pivoting (Businger-Golub): one core,
//! [`pivoted_qr_solve`], for the RADP solve (stack result, [`pivoted_lstsq`]) and for care's
//! stable-subspace solve with many right-hand sides ([`pivoted_lstsq_multi`]).

use super::householder::reflector;
use super::vector::{dot, sub_scaled};
use super::{MAX_COLS, MAX_QR_COLS, MAX_SMALL};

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
            sub_scaled(dot(x, c) / tau, x, c);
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

/// min ‖AY − B‖_F by Householder QR with column pivoting (Businger-Golub, norms recomputed)
/// for the column-major A (rows × cols, rows ≥ cols, overwritten by R), B (rows × nrhs,
/// overwritten by QᵀB) and the solution Y (cols × nrhs). Returns (max, min) of |R_ii|; the
/// condition of the basis is their ratio. If a pivot column is exactly zero, min is 0 and Y is
/// not written.
///
/// # Panics
/// If rows > [`MAX_SMALL`], rows < cols or the slice lengths do not match (internal invariant).
#[track_caller]
pub(crate) fn pivoted_lstsq_multi(a: &mut [f64], b: &mut [f64], y: &mut [f64], rows: usize, cols: usize) -> (f64, f64) {
    assert!(rows <= MAX_SMALL && cols <= rows, "pivoted_lstsq_multi shapes");
    let (mut perm, mut r_diag) = ([0usize; MAX_SMALL], [0.0; MAX_SMALL]);
    if !pivoted_qr_solve(a, b, y, rows, cols, &mut perm[..cols], &mut r_diag[..cols]) {
        return (0.0, 0.0);
    }
    r_diag[..cols].iter().fold((0.0f64, f64::INFINITY), |(x, m), &d| (x.max(d), m.min(d)))
}
