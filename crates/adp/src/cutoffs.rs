//! Both sides of each size cut-off of the crate's dense kernels, for the `adp/cutoffs` group of
//! the workspace's `cargo bench` only (feature `bench-internals`, off by default; not part of
//! the API). Each pair computes the same thing, by the kernel used up to the cut-off and by the
//! faer routine used beyond it, on column-major input; each returns a number that depends on
//! the whole result, for `black_box`.

use crate::kernels;
use faer::linalg::solvers::DenseSolveCore;
use faer::{Mat, MatRef};

/// The square kernels' cut-off (`kernels::MAX_SMALL`).
pub const MAX_SMALL: usize = kernels::MAX_SMALL;
/// The stack least squares' and Jacobi kernels' cut-off (`kernels::MAX_COLS`).
pub const MAX_COLS: usize = kernels::MAX_COLS;
/// RADP's unblocked R factor's cut-off (`kernels::MAX_UNBLOCKED_QR_COLS`).
pub const MAX_UNBLOCKED_QR_COLS: usize = kernels::MAX_UNBLOCKED_QR_COLS;

fn sum(v: &[f64]) -> f64 {
    v.iter().sum()
}

/// Z⁻¹ by the unblocked LU kernel (n ≤ [`MAX_SMALL`]).
pub fn inverse_kernel(z: &[f64], n: usize) -> f64 {
    let mut zinv = z.to_vec();
    let mut work = vec![0.0; 2 * n];
    kernels::lu::invert_in_place(&mut zinv, n, &mut work);
    sum(&zinv)
}

/// Z⁻¹ by faer's partial-pivoting LU.
pub fn inverse_faer(z: &[f64], n: usize) -> f64 {
    let inv = MatRef::from_column_major_slice(z, n, n).partial_piv_lu().inverse();
    (0..n).map(|j| inv.col(j).iter().sum::<f64>()).sum()
}

/// AB by the unblocked kernel (n ≤ [`MAX_SMALL`]).
pub fn product_kernel(a: &[f64], b: &[f64], n: usize) -> f64 {
    let mut c = vec![0.0; n * n];
    kernels::matmul::matmul(&mut c, a, b, n, n);
    sum(&c)
}

/// AB by faer's sequential product.
pub fn product_faer(a: &[f64], b: &[f64], n: usize) -> f64 {
    let mut c = vec![0.0; n * n];
    let (a, b) = (MatRef::from_column_major_slice(a, n, n), MatRef::from_column_major_slice(b, n, n));
    faer::linalg::matmul::matmul(faer::MatMut::from_column_major_slice_mut(&mut c, n, n), faer::Accum::Replace, a, b, 1.0, faer::Par::Seq);
    sum(&c)
}

/// Eigenvalues by balance + Hessenberg + hqr (n ≤ [`MAX_SMALL`]); NaN if hqr did not converge.
pub fn eigenvalues_kernel(a: &[f64], n: usize) -> f64 {
    kernels::evd::eigenvalues(&mut a.to_vec(), n).map_or(f64::NAN, |ev| ev.iter().map(|e| e.0 + e.1).sum())
}

/// Eigenvalues by faer; NaN if it failed.
pub fn eigenvalues_faer(a: &[f64], n: usize) -> f64 {
    MatRef::from_column_major_slice(a, n, n).eigenvalues().map_or(f64::NAN, |ev| ev.iter().map(|z| z.re + z.im).sum())
}

/// The R factor of an l × c matrix by unblocked Householder (c ≤ [`MAX_UNBLOCKED_QR_COLS`] in
/// RADP).
pub fn r_factor_kernel(a: &[f64], l: usize, c: usize) -> f64 {
    let mut a = a.to_vec();
    kernels::householder_r(&mut a, l, c);
    (0..c).map(|j| a[j * l + j.min(l - 1)].abs()).sum()
}

/// The R factor by faer's blocked QR.
pub fn r_factor_faer(a: &[f64], l: usize, c: usize) -> f64 {
    let r = Mat::from_fn(l, c, |i, j| a[j * l + i]).qr().thin_R().to_owned();
    (0..c.min(l)).map(|j| r[(j, j)].abs()).sum()
}

/// Least squares by the stack column-pivoted QR (cols ≤ [`MAX_COLS`]).
pub fn lstsq_kernel(a: &[f64], b: &[f64], rows: usize, cols: usize) -> f64 {
    let (mut a, mut b) = (a.to_vec(), b.to_vec());
    kernels::pivoted_lstsq(&mut a, &mut b, rows, cols).map_or(f64::NAN, |s| sum(s.y()))
}

/// Least squares by faer's column-pivoted QR.
pub fn lstsq_faer(a: &[f64], b: &[f64], rows: usize, cols: usize) -> f64 {
    use faer::linalg::solvers::SolveLstsq;
    let a = Mat::from_fn(rows, cols, |i, j| a[j * rows + i]);
    let b = Mat::from_fn(rows, 1, |i, _| b[i]);
    let x = a.col_piv_qr().solve_lstsq(&b);
    x.col(0).iter().sum()
}
