//! Jacobi methods, which compute to high relative accuracy: one-sided (Hestenes) singular
//! values and cyclic symmetric eigenvalues, with Rutishauser's rotation.

use super::vector::dot;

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
