//! Eigenvalues of a real square matrix: balancing ([`balance`]), Householder reduction to upper
//! Hessenberg form ([`hessenberg`]) and the Francis double-shift QR of EISPACK's hqr
//! ([`hqr`]), up to [`MAX_SMALL`]; faer's eigenvalues beyond, or where hqr does not converge.

mod balance;
mod hessenberg;
mod hqr;

use super::MAX_SMALL;
use super::vector::col_major;

/// Eigenvalues (re, im) of the real n × n matrix `a` (column-major, overwritten), complex ones
/// in conjugate pairs, positive imaginary part first. None if the QR iteration did not converge
/// in 30·n double-shift steps (EISPACK's budget; the caller falls back to faer).
///
/// Method: diagonal balancing by powers of 2 (EISPACK balanc, which changes no entry's
/// mantissa), Householder reduction to upper Hessenberg form, then the implicit double-shift
/// QR of EISPACK's hqr (Martin, Peters & Wilkinson 1970) with its exceptional shifts.
///
/// # Panics
/// If n > [`MAX_SMALL`] or `a.len() != n²` (internal invariant).
#[track_caller]
pub(crate) fn eigenvalues(a: &mut [f64], n: usize) -> Option<Vec<(f64, f64)>> {
    assert!(n <= MAX_SMALL && a.len() == n * n, "eigenvalues shapes");
    balance::balance(a, n);
    hessenberg::hessenberg(a, n);
    hqr::hqr(a, n)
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
