//! Householder reduction to upper Hessenberg form.

use crate::kernels::MAX_SMALL;
use crate::kernels::householder::reflector;
use crate::kernels::vector::{dot, sub_scaled};

/// Householder reduction to upper Hessenberg form in place (entries below the subdiagonal are
/// zeroed): H_k = I − vvᵀ/τ acting on rows and columns k+1..n, from both sides.
pub(super) fn hessenberg(a: &mut [f64], n: usize) {
    let mut v = [0.0; MAX_SMALL];
    for k in 0..n.saturating_sub(2) {
        let m = n - k - 1;
        let v = &mut v[..m];
        v.copy_from_slice(&a[k * n + k + 1..(k + 1) * n]);
        let Some((alpha, _, tau)) = reflector(v) else { continue };
        // Left: rows k+1.. of columns k.. ← (I − vvᵀ/τ)·(·).
        for c in a.chunks_exact_mut(n).skip(k) {
            let y = &mut c[k + 1..];
            let f = dot(v, y) / tau;
            sub_scaled(f, v, y);
        }
        // Right: columns k+1.. of every row ← (·)(I − vvᵀ/τ): A ← A − (A v)vᵀ/τ.
        let mut av = [0.0; MAX_SMALL];
        for (c, &vj) in a.chunks_exact(n).skip(k + 1).zip(v.iter()) {
            for (s, x) in av[..n].iter_mut().zip(c) {
                *s += vj * x;
            }
        }
        for (c, &vj) in a.chunks_exact_mut(n).skip(k + 1).zip(v.iter()) {
            sub_scaled(vj / tau, &av[..n], c);
        }
        let x = &mut a[k * n + k + 1..(k + 1) * n];
        x[0] = alpha;
        x[1..].iter_mut().for_each(|e| *e = 0.0);
    }
}
