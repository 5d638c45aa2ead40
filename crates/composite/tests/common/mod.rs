//! Helpers shared by composite's integration tests.
#![allow(dead_code)]

use nalgebra::DMatrix;

/// Solves AᵀP + PA + W = 0 (A Hurwitz) by a dense LU of the Kronecker form.
pub fn lyapunov(a: &DMatrix<f64>, w: &DMatrix<f64>) -> DMatrix<f64> {
    let n = a.nrows();
    let mut big = DMatrix::zeros(n * n, n * n);
    // vec(AᵀP + PA) = (I ⊗ Aᵀ + Aᵀ ⊗ I) vec(P), column-major vec.
    for i in 0..n {
        for j in 0..n {
            for k in 0..n {
                big[(i + j * n, k + j * n)] += a[(k, i)];
                big[(i + j * n, i + k * n)] += a[(k, j)];
            }
        }
    }
    let rhs = nalgebra::DVector::from_iterator(n * n, (0..n * n).map(|idx| -w[(idx % n, idx / n)]));
    let p = big.lu().solve(&rhs).unwrap();
    DMatrix::from_fn(n, n, |i, j| p[i + j * n])
}
