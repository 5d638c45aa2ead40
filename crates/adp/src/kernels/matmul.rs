//! Products of column-major matrices: C = AB and C = AᵀB, unblocked up to [`MAX_SMALL_PRODUCT`],
//! faer's sequential product beyond.

use super::MAX_SMALL_PRODUCT;
use super::vector::{dot, sub_scaled};

/// C ← A·B (or Aᵀ·B with `transpose_a`) for n × n column-major matrices: the kernels below up to
/// [`MAX_SMALL_PRODUCT`], faer's sequential product beyond.
///
/// # Panics
/// If the slice lengths do not match n (internal invariant).
#[track_caller]
pub(crate) fn square_product(c: &mut [f64], a: &[f64], b: &[f64], n: usize, transpose_a: bool) {
    if n <= MAX_SMALL_PRODUCT {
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
                sub_scaled(-f, ap, cj);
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
