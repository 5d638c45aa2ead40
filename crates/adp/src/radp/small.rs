//! Dense kernels for the tiny least-squares problems of RADP with few states (≤ 16 unknowns),
//! where a general library's per-call set-up dominates: column-pivoted Householder QR least
//! squares and one-sided Jacobi singular values. Column-major storage throughout.

/// Largest number of columns handled here; larger problems go to faer.
pub(crate) const MAX_COLS: usize = 16;

/// Result of [`pivoted_lstsq`].
pub(crate) struct SmallLstsq {
    /// The solution y.
    pub y: Vec<f64>,
    /// |R_ii| of the pivoted QR, in pivot order.
    pub r_diag: Vec<f64>,
}

/// min ‖Ay − b‖ by Householder QR with column pivoting (Businger-Golub) on the column-major
/// rows × cols matrix `a` (overwritten) and `b` (overwritten). Returns None if a pivot is exactly
/// zero (rank deficiency is judged by the caller from `r_diag`).
pub(crate) fn pivoted_lstsq(a: &mut [f64], b: &mut [f64], rows: usize, cols: usize) -> Option<SmallLstsq> {
    debug_assert!(cols <= MAX_COLS && a.len() == rows * cols && b.len() == rows);
    let k = rows.min(cols);
    let mut perm: Vec<usize> = (0..cols).collect();
    let mut r_diag = Vec::with_capacity(k);
    for j in 0..k {
        // Pivot: the remaining column of largest norm below row j (recomputed: exact, cheap here).
        let norm2 = |c: usize, a: &[f64]| a[c * rows + j..(c + 1) * rows].iter().map(|v| v * v).sum::<f64>();
        let p = (j..cols).max_by(|&x, &y| norm2(x, a).total_cmp(&norm2(y, a))).unwrap_or(j);
        if p != j {
            for i in 0..rows {
                a.swap(j * rows + i, p * rows + i);
            }
            perm.swap(j, p);
        }
        let (head, tail) = a.split_at_mut((j + 1) * rows);
        let x = &mut head[j * rows + j..];
        let norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm == 0.0 {
            return None;
        }
        let alpha = if x[0] > 0.0 { -norm } else { norm };
        x[0] -= alpha;
        let vtv: f64 = x.iter().map(|v| v * v).sum();
        for jj in 0..cols - j - 1 {
            let y = &mut tail[jj * rows + j..(jj + 1) * rows];
            let f = 2.0 * x.iter().zip(y.iter()).map(|(a, b)| a * b).sum::<f64>() / vtv;
            y.iter_mut().zip(x.iter()).for_each(|(yi, xi)| *yi -= f * xi);
        }
        let bj = &mut b[j..];
        let f = 2.0 * x.iter().zip(bj.iter()).map(|(a, b)| a * b).sum::<f64>() / vtv;
        bj.iter_mut().zip(x.iter()).for_each(|(yi, xi)| *yi -= f * xi);
        x[0] = alpha;
        r_diag.push(alpha.abs());
    }
    // Back substitution on the leading k × k triangle (cols ≤ rows here).
    let mut z = vec![0.0; cols];
    for i in (0..k).rev() {
        let mut v = b[i];
        for jj in i + 1..k {
            v -= a[jj * rows + i] * z[jj];
        }
        z[i] = v / a[i * rows + i];
    }
    let mut y = vec![0.0; cols];
    for (j, &pj) in perm.iter().enumerate() {
        y[pj] = z[j];
    }
    Some(SmallLstsq { y, r_diag })
}

/// Singular values of the column-major rows × cols matrix `a` (overwritten) by one-sided Jacobi
/// (Hestenes), which computes them to high relative accuracy; sweeps until every column pair is
/// orthogonal to working precision.
pub(crate) fn singular_values(a: &mut [f64], rows: usize, cols: usize) -> Vec<f64> {
    for _sweep in 0..60 {
        let mut rotated = false;
        for i in 0..cols {
            for j in i + 1..cols {
                let (ci, cj) = (i * rows, j * rows);
                let (mut al, mut be, mut ga) = (0.0, 0.0, 0.0);
                for r in 0..rows {
                    let (x, y) = (a[ci + r], a[cj + r]);
                    al += x * x;
                    be += y * y;
                    ga += x * y;
                }
                if ga == 0.0 || ga.abs() <= f64::EPSILON * (al * be).sqrt() {
                    continue;
                }
                rotated = true;
                let zeta = (be - al) / (2.0 * ga);
                let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                let t = if zeta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = c * t;
                for r in 0..rows {
                    let (x, y) = (a[ci + r], a[cj + r]);
                    a[ci + r] = c * x - s * y;
                    a[cj + r] = s * x + c * y;
                }
            }
        }
        if !rotated {
            break;
        }
    }
    (0..cols).map(|j| a[j * rows..(j + 1) * rows].iter().map(|v| v * v).sum::<f64>().sqrt()).collect()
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
            assert!((ours.y[j] - reference[(j, 0)]).abs() < 1e-9 * scale, "{j}: {} vs {}", ours.y[j], reference[(j, 0)]);
        }
        let mut sv = singular_values(&mut a.clone(), rows, cols);
        sv.sort_by(|x, y| y.total_cmp(x));
        let mut svr = fa.singular_values().unwrap();
        svr.sort_by(|x, y| y.total_cmp(x));
        for (x, y) in sv.iter().zip(&svr) {
            assert!((x - y).abs() < 1e-12 * y.max(1e-300) + 1e-15 * svr[0], "{sv:?} vs {svr:?}");
        }
    }
}
