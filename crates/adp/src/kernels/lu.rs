//! The inverse by LU with partial pivoting: LAPACK's getf2, trti2 and getri algorithms,
//! unblocked, up to [`MAX_SMALL`]; faer's LU beyond.

use super::MAX_SMALL;
use super::vector::sub_scaled;
use faer::linalg::solvers::DenseSolveCore;

/// What the LU factorisation measured of U.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LuSummary {
    /// Σ ln|u_ii| (−∞ if a pivot is exactly zero).
    pub log_abs_det: f64,
    /// max |u_ii|.
    pub umax: f64,
    /// min |u_ii| (0 if a pivot is exactly zero).
    pub umin: f64,
}

/// y ← y − Σ_k f_k·a[row0.., k] for the columns of the column-major `a` (leading dimension
/// `ld`) and the coefficients `f`, four columns per pass over y (so y is loaded and stored once
/// per four columns instead of once per column).
#[inline]
fn gemv_sub(y: &mut [f64], a: &[f64], ld: usize, row0: usize, f: &[f64]) {
    let len = y.len();
    let col = |k: usize| &a[k * ld + row0..k * ld + row0 + len];
    let mut quads = f.chunks_exact(4);
    let mut k = 0;
    for q in quads.by_ref() {
        let (c0, c1, c2, c3) = (col(k), col(k + 1), col(k + 2), col(k + 3));
        for ((((yv, a0), a1), a2), a3) in y.iter_mut().zip(c0).zip(c1).zip(c2).zip(c3) {
            *yv -= (q[0] * a0 + q[1] * a1) + (q[2] * a2 + q[3] * a3);
        }
        k += 4;
    }
    for &fk in quads.remainder() {
        sub_scaled(fk, col(k), y);
        k += 1;
    }
}

/// Overwrites the n × n matrix `a` by its inverse: LU with partial pivoting (right-looking,
/// unblocked: getf2), then U⁻¹ in place (trti2), then A⁻¹ from A⁻¹L = U⁻¹ with the column
/// interchanges undone (getri). That is LAPACK's dgetri algorithm. If a pivot is exactly zero,
/// the function stops with `a` partly overwritten and reports `umin` = 0. The caller must check
/// the summary before it uses `a`.
///
/// # Panics
/// If `a.len() != n²` or `work.len() < 2n` (internal invariant).
#[track_caller]
pub(crate) fn invert_in_place(a: &mut [f64], n: usize, work: &mut [f64]) -> LuSummary {
    assert!(a.len() == n * n && work.len() >= 2 * n, "invert_in_place shapes");
    let (piv, w) = work.split_at_mut(n);
    // getf2. The pivot rows are kept as f64 (exact at these sizes) so that one work slice does.
    let (mut log_abs_det, mut umax, mut umin) = (0.0, 0.0f64, f64::INFINITY);
    for k in 0..n {
        let col = &a[k * n..(k + 1) * n];
        let (mut p, mut best) = (k, col[k].abs());
        for (i, v) in col.iter().enumerate().skip(k + 1) {
            if v.abs() > best {
                (p, best) = (i, v.abs());
            }
        }
        piv[k] = p as f64;
        if p != k {
            for c in a.chunks_exact_mut(n) {
                c.swap(k, p);
            }
        }
        log_abs_det += best.ln();
        umax = umax.max(best);
        umin = umin.min(best);
        if best == 0.0 {
            return LuSummary { log_abs_det: f64::NEG_INFINITY, umax, umin: 0.0 };
        }
        let (head, tail) = a.split_at_mut((k + 1) * n);
        let colk = &mut head[k * n..];
        let r = 1.0 / colk[k];
        let l = &mut colk[k + 1..];
        l.iter_mut().for_each(|v| *v *= r);
        for c in tail.chunks_exact_mut(n) {
            let f = c[k];
            if f != 0.0 {
                sub_scaled(f, l, &mut c[k + 1..]);
            }
        }
    }
    // trti2: U ← U⁻¹ column by column, x ← −u_jj⁻¹·(U⁻¹)_{0..j,0..j}·x for x = U_{0..j, j}.
    for j in 0..n {
        let (head, tail) = a.split_at_mut(j * n);
        let colj = &mut tail[..n];
        colj[j] = 1.0 / colj[j];
        let ajj = -colj[j];
        for (k, ck) in head.chunks_exact(n).enumerate() {
            let t = colj[k];
            if t != 0.0 {
                let (above, rest) = colj.split_at_mut(k);
                sub_scaled(-t, &ck[..k], above);
                rest[0] = t * ck[k];
            }
        }
        colj[..j].iter_mut().for_each(|v| *v *= ajj);
    }
    // getri: for j from the right, A⁻¹_{:,j} = U⁻¹_{:,j} − Σ_{k>j} A⁻¹_{:,k} l_kj.
    for j in (0..n).rev() {
        let (head, tail) = a.split_at_mut((j + 1) * n);
        let colj = &mut head[j * n..];
        for (wi, v) in w[j + 1..n].iter_mut().zip(&mut colj[j + 1..]) {
            *wi = *v;
            *v = 0.0;
        }
        gemv_sub(colj, tail, n, 0, &w[j + 1..n]);
    }
    for j in (0..n.saturating_sub(1)).rev() {
        let p = piv[j] as usize;
        if p != j {
            let (lo, hi) = a.split_at_mut(p * n);
            lo[j * n..(j + 1) * n].swap_with_slice(&mut hi[..n]);
        }
    }
    LuSummary { log_abs_det, umax, umin }
}

/// Z⁻¹ of the n × n column-major `z` into `zinv`, with what the LU measured of U: the kernel
/// above up to [`MAX_SMALL`], faer's LU beyond. `zinv` is unspecified when `umin` is 0.
///
/// # Panics
/// If the slice lengths do not match n (internal invariant).
#[track_caller]
pub(crate) fn inverse_into(z: &[f64], n: usize, zinv: &mut [f64], work: &mut Vec<f64>) -> LuSummary {
    assert!(z.len() == n * n && zinv.len() == n * n, "inverse_into shapes");
    zinv.copy_from_slice(z);
    if n <= MAX_SMALL {
        work.resize(2 * n, 0.0);
        return invert_in_place(zinv, n, work);
    }
    let lu = faer::MatRef::from_column_major_slice(z, n, n).partial_piv_lu();
    let u = lu.U();
    let (mut log_abs_det, mut umax, mut umin) = (0.0, 0.0f64, f64::INFINITY);
    for i in 0..n {
        let d = u[(i, i)].abs();
        log_abs_det += d.ln();
        umax = umax.max(d);
        umin = umin.min(d);
    }
    if umin > 0.0 {
        faer::MatMut::from_column_major_slice_mut(zinv, n, n).copy_from(lu.inverse());
    }
    LuSummary { log_abs_det, umax, umin }
}
