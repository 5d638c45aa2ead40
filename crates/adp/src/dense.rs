//! Square dense kernels for the small Riccati and Lyapunov solves (order ≤ [`MAX_SMALL`]), where
//! a general library's per-call set-up and blocking cost more than the arithmetic: the inverse by
//! LU with partial pivoting (LAPACK's getf2, trti2 and getri algorithms), products, and the
//! eigenvalues of a real matrix (balancing, Householder Hessenberg reduction and the Francis
//! double-shift QR of EISPACK's hqr). Column-major storage throughout: entry (i, j) of an
//! n × n matrix is `a[i + j * n]`. Larger problems go to faer.

use crate::small::{axpy, dot};
use faer::linalg::solvers::DenseSolveCore;

/// Largest order handled here (the 2n × 2n Hamiltonian of a CARE with n ≤ 16).
pub(crate) const MAX_SMALL: usize = 32;

/// A column-major copy of `m` (the storage of every kernel here).
pub(crate) fn col_major(m: faer::MatRef<'_, f64>) -> Vec<f64> {
    let mut out = Vec::with_capacity(m.nrows() * m.ncols());
    for j in 0..m.ncols() {
        out.extend(m.col(j).iter());
    }
    out
}

/// X ← (X + Xᵀ)/2 for a column-major n × n buffer.
pub(crate) fn symmetrize_in_place(x: &mut [f64], n: usize) {
    for j in 0..n {
        for i in 0..j {
            let m = 0.5 * (x[i + j * n] + x[j + i * n]);
            x[i + j * n] = m;
            x[j + i * n] = m;
        }
    }
}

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
        axpy(fk, col(k), y);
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
                axpy(f, l, &mut c[k + 1..]);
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
                axpy(-t, &ck[..k], above);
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

/// C ← A·B (or Aᵀ·B with `transpose_a`) for n × n column-major matrices: the kernels below up to
/// [`MAX_SMALL`], faer's sequential product beyond.
///
/// # Panics
/// If the slice lengths do not match n (internal invariant).
#[track_caller]
pub(crate) fn square_product(c: &mut [f64], a: &[f64], b: &[f64], n: usize, transpose_a: bool) {
    if n <= MAX_SMALL {
        if transpose_a {
            matmul_tn(c, a, b, n, n)
        } else {
            matmul(c, a, b, n, n)
        }
        return;
    }
    let (a, b) = (faer::MatRef::from_column_major_slice(a, n, n), faer::MatRef::from_column_major_slice(b, n, n));
    let c = faer::MatMut::from_column_major_slice_mut(c, n, n);
    let a = if transpose_a { a.transpose() } else { a };
    faer::linalg::matmul::matmul(c, faer::Accum::Replace, a, b, 1.0, faer::Par::Seq);
}

/// C ← A·B for column-major A (r × k), B (k × c), C (r × c), as a sum of columns of A.
///
/// # Panics
/// If the slice lengths do not match (internal invariant).
#[track_caller]
pub(crate) fn matmul(c: &mut [f64], a: &[f64], b: &[f64], r: usize, k: usize) {
    assert!(a.len() == r * k && b.len().is_multiple_of(k.max(1)) && c.len() == r * (b.len() / k.max(1)), "matmul shapes");
    for (cj, bj) in c.chunks_exact_mut(r.max(1)).zip(b.chunks_exact(k.max(1))) {
        cj.iter_mut().for_each(|v| *v = 0.0);
        for (ap, &f) in a.chunks_exact(r.max(1)).zip(bj) {
            if f != 0.0 {
                axpy(-f, ap, cj);
            }
        }
    }
}

/// C ← Aᵀ·B for column-major A (k × r), B (k × c), C (r × c), by dot products of columns.
///
/// # Panics
/// If the slice lengths do not match (internal invariant).
#[track_caller]
pub(crate) fn matmul_tn(c: &mut [f64], a: &[f64], b: &[f64], r: usize, k: usize) {
    assert!(a.len() == r * k && b.len().is_multiple_of(k.max(1)) && c.len() == r * (b.len() / k.max(1)), "matmul_tn shapes");
    for (cj, bj) in c.chunks_exact_mut(r.max(1)).zip(b.chunks_exact(k.max(1))) {
        for (v, ai) in cj.iter_mut().zip(a.chunks_exact(k.max(1))) {
            *v = dot(ai, bj);
        }
    }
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
pub(crate) fn pivoted_lstsq(a: &mut [f64], b: &mut [f64], y: &mut [f64], rows: usize, cols: usize) -> (f64, f64) {
    assert!(rows <= MAX_SMALL && cols <= rows, "pivoted_lstsq shapes");
    let (mut perm, mut r_diag) = ([0usize; MAX_SMALL], [0.0; MAX_SMALL]);
    if !crate::small::pivoted_qr_solve(a, b, y, rows, cols, &mut perm[..cols], &mut r_diag[..cols]) {
        return (0.0, 0.0);
    }
    r_diag[..cols].iter().fold((0.0f64, f64::INFINITY), |(x, m), &d| (x.max(d), m.min(d)))
}

/// ‖v‖₂ of a slice (a matrix's Frobenius norm), by a plain sum of squares, rescaled by the
/// largest |v_i| only when that sum over- or underflows.
pub(crate) fn norm(v: &[f64]) -> f64 {
    let s = dot(v, v);
    if s.is_finite() && s > 1e-280 {
        return s.sqrt();
    }
    let m = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if m == 0.0 || !m.is_finite() {
        return m;
    }
    let r = 1.0 / m;
    m * v.iter().map(|x| (x * r) * (x * r)).sum::<f64>().sqrt()
}

/// Eigenvalues (re, im) of the real n × n matrix `a` (column-major, overwritten), complex ones
/// in conjugate pairs, positive imaginary part first. None if the QR iteration did not converge
/// in 30 iterations per eigenvalue (EISPACK's limit; the caller falls back to faer).
///
/// Method: diagonal balancing by powers of 2 (EISPACK balanc, which changes no entry's
/// mantissa), Householder reduction to upper Hessenberg form, then the implicit double-shift
/// QR of hqr with the exceptional shifts at iterations 10 and 20 (Numerical Recipes §11.6).
///
/// # Panics
/// If n > [`MAX_SMALL`] or `a.len() != n²` (internal invariant).
#[track_caller]
pub(crate) fn eigenvalues(a: &mut [f64], n: usize) -> Option<Vec<(f64, f64)>> {
    assert!(n <= MAX_SMALL && a.len() == n * n, "eigenvalues shapes");
    balance(a, n);
    hessenberg(a, n);
    hqr(a, n)
}

/// Eigenvalues (re, im) of a square faer matrix: [`eigenvalues`] up to [`MAX_SMALL`] (faer if
/// its QR iteration does not converge), faer's beyond; `what` names the matrix in the error.
pub(crate) fn eigenvalues_of(a: faer::MatRef<'_, f64>, what: &'static str) -> Result<Vec<(f64, f64)>, crate::AdpError> {
    let n = a.nrows();
    // A product of finite data can overflow (A − BK with entries near 1e300): no spectrum then.
    crate::check::finite(what, a)?;
    if n <= MAX_SMALL
        && let Some(ev) = eigenvalues(&mut col_major(a), n)
    {
        return Ok(ev);
    }
    let ev = a.eigenvalues().map_err(|_| crate::AdpError::Decomposition { what })?;
    Ok(ev.iter().map(|z| (z.re, z.im)).collect())
}

/// EISPACK balanc without permutations (radix 2): scales row i by 1/f and column i by f until
/// every row and column norm pair is within a factor 2 (the eigenvalues are unchanged exactly).
fn balance(a: &mut [f64], n: usize) {
    const RADIX: f64 = 2.0;
    let mut done = false;
    while !done {
        done = true;
        for i in 0..n {
            let (mut c, mut r) = (0.0, 0.0);
            for j in (0..n).filter(|&j| j != i) {
                c += a[j + i * n].abs();
                r += a[i + j * n].abs();
            }
            // A zero row or column needs no scaling; an overflowed norm admits none (and its
            // scaling loops below would not end).
            if c == 0.0 || r == 0.0 || !(c + r).is_finite() {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let g = r / RADIX;
            while c < g {
                f *= RADIX;
                c *= RADIX * RADIX;
            }
            let g = r * RADIX;
            while c > g {
                f /= RADIX;
                c /= RADIX * RADIX;
            }
            if (c + r) / f < 0.95 * s {
                done = false;
                let g = 1.0 / f;
                for j in 0..n {
                    a[i + j * n] *= g;
                }
                for v in &mut a[i * n..(i + 1) * n] {
                    *v *= f;
                }
            }
        }
    }
}

/// Householder reduction to upper Hessenberg form in place (entries below the subdiagonal are
/// zeroed): H_k = I − vvᵀ/τ acting on rows and columns k+1..n, from both sides.
fn hessenberg(a: &mut [f64], n: usize) {
    let mut v = [0.0; MAX_SMALL];
    for k in 0..n.saturating_sub(2) {
        let m = n - k - 1;
        let x = &a[k * n + k + 1..(k + 1) * n];
        let norm = dot(x, x).sqrt();
        if norm == 0.0 {
            continue;
        }
        let alpha = if x[0] > 0.0 { -norm } else { norm };
        let v = &mut v[..m];
        v.copy_from_slice(x);
        v[0] -= alpha;
        let tau = norm * (norm + x[0].abs());
        // Left: rows k+1.. of columns k.. ← (I − vvᵀ/τ)·(·).
        for c in a.chunks_exact_mut(n).skip(k) {
            let y = &mut c[k + 1..];
            let f = dot(v, y) / tau;
            axpy(f, v, y);
        }
        // Right: columns k+1.. of every row ← (·)(I − vvᵀ/τ): A ← A − (A v)vᵀ/τ.
        let mut av = [0.0; MAX_SMALL];
        for (c, &vj) in a.chunks_exact(n).skip(k + 1).zip(v.iter()) {
            for (s, x) in av[..n].iter_mut().zip(c) {
                *s += vj * x;
            }
        }
        for (c, &vj) in a.chunks_exact_mut(n).skip(k + 1).zip(v.iter()) {
            axpy(vj / tau, &av[..n], c);
        }
        let x = &mut a[k * n + k + 1..(k + 1) * n];
        x[0] = alpha;
        x[1..].iter_mut().for_each(|e| *e = 0.0);
    }
}

/// Eigenvalues of the upper Hessenberg matrix `h` by the double-shift QR of hqr (Numerical
/// Recipes §11.6) on a 1-based row-major copy, so that the code keeps to the published text.
#[allow(clippy::many_single_char_names)]
fn hqr(h: &[f64], n: usize) -> Option<Vec<(f64, f64)>> {
    // 1-based, row-major copy: a[i][j] = H_ij.
    let mut a = [[0.0f64; MAX_SMALL + 1]; MAX_SMALL + 1];
    for (j, col) in h.chunks_exact(n.max(1)).enumerate() {
        for (i, v) in col.iter().enumerate() {
            a[i + 1][j + 1] = *v;
        }
    }
    let mut wr = [0.0; MAX_SMALL + 1];
    let mut wi = [0.0; MAX_SMALL + 1];
    let mut anorm = 0.0;
    for i in 1..=n {
        for j in i.saturating_sub(1).max(1)..=n {
            anorm += a[i][j].abs();
        }
    }
    let mut nn = n;
    let mut t = 0.0;
    let sign = |a: f64, b: f64| if b >= 0.0 { a.abs() } else { -a.abs() };
    while nn >= 1 {
        let mut its = 0;
        loop {
            let mut l = nn;
            while l >= 2 {
                let mut s = a[l - 1][l - 1].abs() + a[l][l].abs();
                if s == 0.0 {
                    s = anorm;
                }
                if a[l][l - 1].abs() + s == s {
                    a[l][l - 1] = 0.0;
                    break;
                }
                l -= 1;
            }
            let mut x = a[nn][nn];
            if l == nn {
                wr[nn] = x + t;
                wi[nn] = 0.0;
                nn -= 1;
            } else {
                let mut y = a[nn - 1][nn - 1];
                let mut w = a[nn][nn - 1] * a[nn - 1][nn];
                if l == nn - 1 {
                    let p = 0.5 * (y - x);
                    let q = p * p + w;
                    let z = q.abs().sqrt();
                    x += t;
                    if q >= 0.0 {
                        let z = p + sign(z, p);
                        wr[nn - 1] = x + z;
                        wr[nn] = if z != 0.0 { x - w / z } else { x + z };
                        wi[nn - 1] = 0.0;
                        wi[nn] = 0.0;
                    } else {
                        wr[nn - 1] = x + p;
                        wr[nn] = x + p;
                        wi[nn - 1] = z;
                        wi[nn] = -z;
                    }
                    nn = nn.saturating_sub(2);
                } else {
                    if its == 30 {
                        return None;
                    }
                    if its == 10 || its == 20 {
                        t += x;
                        for i in 1..=nn {
                            a[i][i] -= x;
                        }
                        let s = a[nn][nn - 1].abs() + a[nn - 1][nn - 2].abs();
                        x = 0.75 * s;
                        y = x;
                        w = -0.4375 * s * s;
                    }
                    its += 1;
                    let (mut p, mut q, mut r): (f64, f64, f64);
                    let mut m = nn - 2;
                    loop {
                        let z = a[m][m];
                        let rr = x - z;
                        let ss = y - z;
                        p = (rr * ss - w) / a[m + 1][m] + a[m][m + 1];
                        q = a[m + 1][m + 1] - z - rr - ss;
                        r = a[m + 2][m + 1];
                        let s = p.abs() + q.abs() + r.abs();
                        p /= s;
                        q /= s;
                        r /= s;
                        if m == l {
                            break;
                        }
                        let u = a[m][m - 1].abs() * (q.abs() + r.abs());
                        let v = p.abs() * (a[m - 1][m - 1].abs() + z.abs() + a[m + 1][m + 1].abs());
                        if u + v == v {
                            break;
                        }
                        m -= 1;
                    }
                    for i in m + 2..=nn {
                        a[i][i - 2] = 0.0;
                        if i != m + 2 {
                            a[i][i - 3] = 0.0;
                        }
                    }
                    let mut k = m;
                    while k < nn {
                        if k != m {
                            p = a[k][k - 1];
                            q = a[k + 1][k - 1];
                            r = if k != nn - 1 { a[k + 2][k - 1] } else { 0.0 };
                            x = p.abs() + q.abs() + r.abs();
                            if x != 0.0 {
                                p /= x;
                                q /= x;
                                r /= x;
                            }
                        }
                        let s = sign((p * p + q * q + r * r).sqrt(), p);
                        if s != 0.0 {
                            if k == m {
                                if l != m {
                                    a[k][k - 1] = -a[k][k - 1];
                                }
                            } else {
                                a[k][k - 1] = -s * x;
                            }
                            p += s;
                            x = p / s;
                            y = q / s;
                            let z = r / s;
                            q /= p;
                            r /= p;
                            for j in k..=nn {
                                let mut pp = a[k][j] + q * a[k + 1][j];
                                if k != nn - 1 {
                                    pp += r * a[k + 2][j];
                                    a[k + 2][j] -= pp * z;
                                }
                                a[k + 1][j] -= pp * y;
                                a[k][j] -= pp * x;
                            }
                            let mmin = nn.min(k + 3);
                            for i in l..=mmin {
                                let mut pp = x * a[i][k] + y * a[i][k + 1];
                                if k != nn - 1 {
                                    pp += z * a[i][k + 2];
                                    a[i][k + 2] -= pp * r;
                                }
                                a[i][k + 1] -= pp * q;
                                a[i][k] -= pp;
                            }
                        }
                        k += 1;
                    }
                }
            }
            if nn < 2 || l >= nn - 1 {
                break;
            }
        }
    }
    Some((1..=n).map(|i| (wr[i], wi[i])).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::radp::SplitMix64;
    use faer::Mat;
    use faer::linalg::solvers::DenseSolveCore;
    use faer::prelude::SolveLstsq;

    fn random(rng: &mut SplitMix64, n: usize) -> Vec<f64> {
        (0..n * n).map(|_| rng.next_f64() - 0.5).collect()
    }

    fn to_faer(a: &[f64], n: usize) -> Mat<f64> {
        Mat::from_fn(n, n, |i, j| a[i + j * n])
    }

    #[test]
    fn inverse_matches_faer_and_the_identity() {
        // Second method: faer's LU inverse. Both are backward stable, so each differs from the
        // exact inverse by ~κ·ε relative; with κ up to ~1e4 for these seeded random matrices
        // (and up to ~1e7 for the graded ones) 1e-16·κ·n bounds both the gap and ‖AX − I‖.
        let mut rng = SplitMix64::new(21);
        let mut work = vec![0.0; 2 * MAX_SMALL];
        for n in 1..=MAX_SMALL {
            for graded in [false, true] {
                let mut a = random(&mut rng, n);
                if graded {
                    for (k, v) in a.iter_mut().enumerate() {
                        *v *= 10f64.powf(-3.0 * (k % n) as f64 / n as f64);
                    }
                }
                let fa = to_faer(&a, n);
                let reference = fa.partial_piv_lu().inverse();
                let kappa = fa.norm_l2() * reference.norm_l2();
                let mut ours = a.clone();
                let s = invert_in_place(&mut ours, n, &mut work);
                assert!(s.umin > 0.0 && s.umax >= s.umin);
                let det = fa.determinant().abs().ln();
                assert!((s.log_abs_det - det).abs() < 1e-10 * (1.0 + det.abs()), "n = {n}: log|det| {} vs {det}", s.log_abs_det);
                let x = to_faer(&ours, n);
                let tol = 1e-16 * kappa * n as f64 * 10.0;
                assert!((&x - &reference).norm_l2() <= tol * reference.norm_l2(), "n = {n}, graded {graded}: gap to faer");
                let id = Mat::<f64>::identity(n, n);
                assert!((&fa * &x - &id).norm_l2() <= tol * (n as f64).sqrt(), "n = {n}: ‖AX − I‖");
            }
        }
    }

    #[test]
    fn singular_matrix_reports_a_zero_pivot() {
        // Rank 1 (every column a multiple of the first): elimination hits an exact zero.
        let n = 4;
        let a: Vec<f64> = (0..n * n).map(|k| ((k % n) + 1) as f64 * ((k / n) + 1) as f64).collect();
        let s = invert_in_place(&mut a.clone(), n, &mut [0.0; 8]);
        assert_eq!(s.umin, 0.0);
        assert_eq!(s.log_abs_det, f64::NEG_INFINITY);
    }

    #[test]
    fn products_match_faer() {
        // Second method: faer's products; exact up to the order of summation (1e-14 on O(1) data).
        let mut rng = SplitMix64::new(4);
        let (r, k, c) = (7, 5, 3);
        let a: Vec<f64> = (0..r * k).map(|_| rng.next_f64()).collect();
        let b: Vec<f64> = (0..k * c).map(|_| rng.next_f64()).collect();
        let at: Vec<f64> = (0..r * k).map(|i| a[(i % k) * r + i / k]).collect();
        let fa = Mat::from_fn(r, k, |i, j| a[i + j * r]);
        let fb = Mat::from_fn(k, c, |i, j| b[i + j * k]);
        let reference = &fa * &fb;
        let mut ours = vec![0.0; r * c];
        let mut ours_tn = vec![0.0; r * c];
        matmul(&mut ours, &a, &b, r, k);
        matmul_tn(&mut ours_tn, &at, &b, r, k);
        for j in 0..c {
            for i in 0..r {
                assert!((ours[i + j * r] - reference[(i, j)]).abs() < 1e-14);
                assert!((ours_tn[i + j * r] - reference[(i, j)]).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn pivoted_lstsq_matches_faer_with_many_right_hand_sides() {
        // Second method: faer's column-pivoted QR on the same seeded 20 × 10 system with 10
        // right-hand sides and columns graded over 4 decades (κ ~ 1e4): both backward stable,
        // so the solutions agree to ~κε relative (1e-10 leaves a factor 100), and the extreme
        // |R_ii| are those of faer's R (unique up to sign given the same pivot order) to 1e-12.
        let mut rng = SplitMix64::new(17);
        let (rows, cols) = (20, 10);
        let a: Vec<f64> = (0..rows * cols).map(|k| (rng.next_f64() - 0.5) * 10f64.powf(-4.0 * (k / rows) as f64 / cols as f64)).collect();
        let b: Vec<f64> = (0..rows * cols).map(|_| rng.next_f64() - 0.5).collect();
        let fa = Mat::from_fn(rows, cols, |i, j| a[i + j * rows]);
        let fb = Mat::from_fn(rows, cols, |i, j| b[i + j * rows]);
        let qr = fa.col_piv_qr();
        let reference = qr.solve_lstsq(&fb);
        let rd = qr.thin_R();
        let (fmax, fmin) = (0..cols).fold((0.0f64, f64::INFINITY), |(x, y), i| (x.max(rd[(i, i)].abs()), y.min(rd[(i, i)].abs())));
        let (mut a1, mut b1, mut y) = (a.clone(), b.clone(), vec![0.0; cols * cols]);
        let (rmax, rmin) = pivoted_lstsq(&mut a1, &mut b1, &mut y, rows, cols);
        assert!((rmax - fmax).abs() < 1e-12 * fmax && (rmin - fmin).abs() < 1e-12 * fmax, "{rmax} {rmin} vs {fmax} {fmin}");
        let ours = Mat::from_fn(cols, cols, |i, j| y[i + j * cols]);
        assert!((&ours - &reference).norm_l2() < 1e-10 * reference.norm_l2());
        // A zero column is reported, not divided by.
        let mut z = vec![0.0; rows * 2];
        z[..rows].copy_from_slice(&a[..rows]);
        let (_, zmin) = pivoted_lstsq(&mut z, &mut b[..rows].to_vec(), &mut [0.0; 2], rows, 2);
        assert_eq!(zmin, 0.0);
    }

    #[test]
    fn norm_is_the_frobenius_norm_without_overflow() {
        // Analytic: ‖(3, 4)‖ = 5 at any power-of-two scale (exact), including scales where the
        // squares over- or underflow.
        for s in [1.0, 2f64.powi(600), 2f64.powi(-600), 2f64.powi(1000)] {
            assert_eq!(norm(&[3.0 * s, -4.0 * s]), 5.0 * s);
        }
        assert_eq!(norm(&[]), 0.0);
        assert_eq!(norm(&[0.0, 0.0]), 0.0);
    }

    /// Sorted (re, im) for comparing spectra.
    fn sorted(mut v: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
        v.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.total_cmp(&y.1)));
        v
    }

    #[test]
    fn eigenvalues_of_known_spectra() {
        // Analytic reference: S·blockdiag(λ_i or [[a, b], [−b, a]])·S⁻¹ with a seeded
        // well-conditioned S (I + 0.3·random). The eigenvalues are then known exactly; a backward
        // stable method errs by ~κ(V)·ε‖A‖ for these simple eigenvalues, κ(V) ≲ 1e2 here, so
        // 1e-11·‖A‖ has two orders of margin.
        let mut rng = SplitMix64::new(8);
        for n in 1..=MAX_SMALL {
            let mut d = vec![0.0; n * n];
            let mut exact = vec![];
            let mut i = 0;
            while i < n {
                let re = -3.0 + 6.0 * rng.next_f64();
                if i + 1 < n && i % 3 == 0 {
                    let im = 0.2 + 2.0 * rng.next_f64();
                    d[i + i * n] = re;
                    d[i + 1 + (i + 1) * n] = re;
                    d[i + (i + 1) * n] = im;
                    d[i + 1 + i * n] = -im;
                    exact.extend([(re, im), (re, -im)]);
                    i += 2;
                } else {
                    d[i + i * n] = re;
                    exact.push((re, 0.0));
                    i += 1;
                }
            }
            let s = Mat::from_fn(n, n, |i, j| if i == j { 1.0 } else { 0.0 } + 0.3 * (rng.next_f64() - 0.5));
            let a = &s * to_faer(&d, n) * s.partial_piv_lu().inverse();
            let mut buf = col_major(a.as_ref());
            let ours = sorted(eigenvalues(&mut buf, n).expect("converged"));
            let exact = sorted(exact);
            let tol = 1e-11 * a.norm_l2();
            for (x, y) in ours.iter().zip(&exact) {
                assert!((x.0 - y.0).abs() < tol && (x.1 - y.1).abs() < tol, "n = {n}: {ours:?} vs {exact:?}");
            }
        }
    }

    #[test]
    fn eigenvalues_match_faer_on_random_and_special_matrices() {
        // Second method: faer's eigenvalues (LAPACK-style Schur). Random matrices have simple,
        // well separated eigenvalues, so both agree to ~1e-12·‖A‖ (κ of the eigenvalues ≲ 1e2).
        // Special cases: the zero matrix, a diagonal with repeats, a badly scaled companion-like
        // matrix (balancing matters), and a nilpotent shift (exact answer 0, computed ~ε^{1/n}).
        let mut rng = SplitMix64::new(13);
        for n in 1..=MAX_SMALL {
            let a = random(&mut rng, n);
            let reference = sorted(to_faer(&a, n).eigenvalues().unwrap().iter().map(|z| (z.re, z.im)).collect());
            let ours = sorted(eigenvalues(&mut a.clone(), n).expect("converged"));
            let tol = 1e-12 * to_faer(&a, n).norm_l2();
            for (x, y) in ours.iter().zip(&reference) {
                assert!((x.0 - y.0).abs() < tol && (x.1 - y.1).abs() < tol, "n = {n}: {ours:?} vs {reference:?}");
            }
        }
        let zero = eigenvalues(&mut [0.0; 9], 3).unwrap();
        assert!(zero.iter().all(|z| *z == (0.0, 0.0)));
        let mut diag = [0.0; 16];
        for (i, v) in [2.0, -1.0, 2.0, 5.0].iter().enumerate() {
            diag[i * 5] = *v;
        }
        assert_eq!(sorted(eigenvalues(&mut diag, 4).unwrap()), vec![(-1.0, 0.0), (2.0, 0.0), (2.0, 0.0), (5.0, 0.0)]);
        // Companion matrix of (s + 1e-3)(s + 1)(s + 1e3): entries spanning 1e0..1e3.
        // Characteristic polynomial s³ + a2 s² + a1 s + a0 with roots −1e-3, −1, −1e3.
        let (a2, a1, a0) = (1e-3 + 1.0 + 1e3, 1e-3 * 1.0 + 1e-3 * 1e3 + 1.0 * 1e3, 1e-3 * 1.0 * 1e3);
        let mut comp = [0.0, 1.0, 0.0, 0.0, 0.0, 1.0, -a0, -a1, -a2];
        let ev = sorted(eigenvalues(&mut comp, 3).unwrap());
        for (z, root) in ev.iter().zip([-1e3, -1.0, -1e-3]) {
            assert!((z.0 - root).abs() < 1e-9 * root.abs().max(1.0) && z.1.abs() < 1e-9, "{ev:?}");
        }
        let n = 6;
        let mut shift = vec![0.0; n * n];
        for i in 1..n {
            shift[i + (i - 1) * n] = 1.0;
        }
        let ev = eigenvalues(&mut shift, n).unwrap();
        assert!(ev.iter().all(|z| z.0.abs() < 1e-2 && z.1.abs() < 1e-2), "{ev:?}");
    }
}
