//! Diagonal balancing by powers of 2 (EISPACK balanc without the permutations).

/// EISPACK balanc without permutations (radix 2): scales row i by 1/f and column i by f until
/// every row and column norm pair is within a factor 2 (the eigenvalues are unchanged exactly).
pub(super) fn balance(a: &mut [f64], n: usize) {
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
