//! The one Householder reflector of the kernels (used by the QR factorisations and the
//! Hessenberg reduction), and the unpivoted R factor of a tall narrow matrix.

use super::vector::{dot, sub_scaled};

/// Householder reflector of the column `x` in place: on return x = [α, v_1, …] where the
/// reflector is H = I − vvᵀ/τ with v = [x_0 − α, v_1, …]. Returns (α, v_0, τ), or None if x = 0.
#[inline]
pub(crate) fn reflector(x: &mut [f64]) -> Option<(f64, f64, f64)> {
    let norm = dot(x, x).sqrt();
    if norm == 0.0 {
        return None;
    }
    let alpha = if x[0] > 0.0 { -norm } else { norm };
    // vᵀv = ‖x‖² − 2αx_0 + α² = 2‖x‖(‖x‖ + |x_0|): no second pass, no cancellation.
    let vtv = 2.0 * norm * (norm + x[0].abs());
    x[0] -= alpha;
    Some((alpha, x[0], 0.5 * vtv))
}

/// Overwrites the column-major l × c matrix `a` with the R factor of its Householder QR in its
/// upper trapezoid (the part below is zeroed). Unblocked: for the tall, narrow data matrices of
/// RADP this is several times faster than a blocked factorisation, and it is the same
/// backward-stable algorithm (columnwise: ‖δd_j‖ ≤ O(lε)‖d_j‖).
pub(crate) fn householder_r(a: &mut [f64], l: usize, c: usize) {
    debug_assert_eq!(a.len(), l * c);
    for j in 0..l.min(c) {
        let (head, tail) = a.split_at_mut((j + 1) * l);
        let x = &mut head[j * l + j..];
        let Some((alpha, _, tau)) = reflector(x) else { continue };
        for y in tail.chunks_exact_mut(l) {
            let y = &mut y[j..];
            sub_scaled(dot(x, y) / tau, x, y);
        }
        x[0] = alpha;
        x[1..].iter_mut().for_each(|v| *v = 0.0);
    }
}
