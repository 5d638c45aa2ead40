//! Input validation shared by the solvers.

use crate::AdpError;
use faer::{Mat, MatRef};

pub(crate) fn shape(name: &'static str, m: MatRef<'_, f64>, rows: usize, cols: usize) -> Result<(), AdpError> {
    if m.nrows() == rows && m.ncols() == cols {
        Ok(())
    } else {
        Err(AdpError::Shape { name, expected_rows: rows, expected_cols: cols, found_rows: m.nrows(), found_cols: m.ncols() })
    }
}

pub(crate) fn finite(name: &'static str, m: MatRef<'_, f64>) -> Result<(), AdpError> {
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            let v = m[(i, j)];
            if !v.is_finite() {
                return Err(AdpError::NonFinite { name, row: i, col: j, value: v });
            }
        }
    }
    Ok(())
}

/// Square, finite matrix of size n ≥ 1 (an empty system has nothing to solve: an error, so that no
/// solver meets a zero size).
pub(crate) fn square(name: &'static str, m: MatRef<'_, f64>) -> Result<usize, AdpError> {
    let n = m.nrows().max(1);
    shape(name, m, n, n)?;
    finite(name, m)?;
    Ok(n)
}

fn symmetry_tolerance(m: MatRef<'_, f64>) -> f64 {
    100.0 * f64::EPSILON * m.norm_max().max(f64::MIN_POSITIVE) * m.nrows() as f64
}

/// Symmetric to 100·n·ε·max|M_ij|.
pub(crate) fn symmetric(name: &'static str, m: MatRef<'_, f64>) -> Result<(), AdpError> {
    let n = m.nrows();
    let tol = symmetry_tolerance(m);
    let mut asym: f64 = 0.0;
    for i in 0..n {
        for j in 0..i {
            asym = asym.max((m[(i, j)] - m[(j, i)]).abs());
        }
    }
    if asym > tol {
        return Err(AdpError::NotSymmetric { name, asymmetry: asym, tolerance: tol });
    }
    Ok(())
}

/// Symmetric and positive (semi-)definite, both to 100·n·ε·max|M_ij|.
pub(crate) fn symmetric_definite(name: &'static str, m: MatRef<'_, f64>, strict: bool) -> Result<(), AdpError> {
    symmetric(name, m)?;
    let tol = symmetry_tolerance(m);
    let min = min_symmetric_eigenvalue(name, m)?;
    let ok = if strict { min > tol } else { min >= -tol };
    if ok {
        Ok(())
    } else {
        Err(AdpError::NotDefinite { name, kind: if strict { "definite" } else { "semi-definite" }, min_eigenvalue: min })
    }
}

/// The smallest eigenvalue of the symmetric part of a square matrix.
pub(crate) fn min_symmetric_eigenvalue(name: &'static str, m: MatRef<'_, f64>) -> Result<f64, AdpError> {
    let n = m.nrows();
    let sym = symmetrize(m);
    Ok(if n <= crate::kernels::MAX_COLS {
        // Cyclic Jacobi on small matrices: faer's eigensolver set-up costs more than the work.
        crate::kernels::symmetric_eigenvalues(&mut crate::kernels::col_major(sym.as_ref()), n).into_iter().fold(f64::INFINITY, f64::min)
    } else {
        let ev = sym.self_adjoint_eigenvalues(faer::Side::Lower).map_err(|_| AdpError::Decomposition { what: name })?;
        ev.iter().copied().fold(f64::INFINITY, f64::min)
    })
}

/// 100·n·ε·max|M_ij|: the round-off level of a symmetric check on `m`.
pub(crate) fn roundoff_level(m: MatRef<'_, f64>) -> f64 {
    symmetry_tolerance(m)
}

pub(crate) fn symmetrize(m: MatRef<'_, f64>) -> Mat<f64> {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| 0.5 * (m[(i, j)] + m[(j, i)]))
}

/// Max real part of the eigenvalues of a square matrix.
pub(crate) fn max_real_eig(m: MatRef<'_, f64>) -> Result<f64, AdpError> {
    let ev = crate::kernels::eigenvalues_of(m, "eigenvalues")?;
    Ok(ev.iter().map(|z| z.0).fold(f64::NEG_INFINITY, f64::max))
}

/// The weights and initial gain of a policy iteration: Q (n×n, symmetric PSD), R (m×m, symmetric
/// PD), K_0 (m×n), all finite.
pub(crate) fn weights_and_gain(Q: MatRef<'_, f64>, R: MatRef<'_, f64>, K0: MatRef<'_, f64>, n: usize, m: usize) -> Result<(), AdpError> {
    shape("Q", Q, n, n)?;
    shape("R", R, m, m)?;
    shape("K0", K0, m, n)?;
    finite("Q", Q)?;
    finite("R", R)?;
    finite("K0", K0)?;
    symmetric_definite("Q", Q, false)?;
    symmetric_definite("R", R, true)
}
