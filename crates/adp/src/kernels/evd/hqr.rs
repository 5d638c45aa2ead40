//! Eigenvalues of an upper Hessenberg matrix by the Francis double-shift QR iteration, derived
//! from EISPACK's `hqr` (B. T. Smith et al., *Matrix Eigensystem Routines — EISPACK Guide*,
//! Springer 1976; a translation of the Algol procedure hqr of Martin, Peters & Wilkinson,
//! Numer. Math. 14 (1970) 219-231). EISPACK is distributed by netlib without restriction. The
//! steps keep EISPACK's labels in comments so that the code can be checked against its text;
//! the indices are 0-based and the storage column-major.

use crate::kernels::MAX_SMALL;

/// Fortran's SIGN(a, b): |a| with the sign of b (+ for b = ±0).
fn sign(a: f64, b: f64) -> f64 {
    if b >= 0.0 { a.abs() } else { -a.abs() }
}

/// Eigenvalues (re, im) of the upper Hessenberg n × n matrix `h` (column-major, destroyed),
/// complex pairs consecutive with the positive imaginary part first. None if 30·n double-shift
/// steps in all (EISPACK's budget) did not isolate every eigenvalue.
///
/// The steps, as EISPACK's labels: 60 the next block's bottom row `en`; 70 its top row `l`
/// ([`small_subdiagonal`]); 270 and 280 one or two roots split off ([`two_roots`]); otherwise a
/// shift (exceptional at 10 and 20 iterations), 140 the row `m` where the bulge starts
/// ([`bulge_start`]) and 150-260 one double QR step ([`double_qr_step`]).
///
/// # Panics
/// If n > [`MAX_SMALL`] or `h.len() != n²` (internal invariant).
#[track_caller]
pub(super) fn hqr(h: &mut [f64], n: usize) -> Option<Vec<(f64, f64)>> {
    assert!(n <= MAX_SMALL && h.len() == n * n, "hqr shapes");
    let at = |i: usize, j: usize| i + j * n;
    let (mut wr, mut wi) = ([0.0; MAX_SMALL], [0.0; MAX_SMALL]);
    // The norm of the Hessenberg part, the scale of the negligibility test of a zero block
    // (balance does not permute, so EISPACK's low = 1, igh = n: no roots isolated beforehand).
    let mut norm = 0.0;
    for j in 0..n {
        for i in 0..n.min(j + 2) {
            norm += h[at(i, j)].abs();
        }
    }
    let mut t = 0.0;
    let mut itn = 30 * n;
    // 60: search for the next eigenvalues, at the bottom of the active block rows ..=en.
    let mut remaining = n;
    while remaining > 0 {
        let en = remaining - 1;
        let mut its = 0;
        loop {
            let l = small_subdiagonal(h, n, en, norm);
            // 100: form the shift.
            let mut x = h[at(en, en)];
            if l == en {
                // 270: one root found.
                wr[en] = x + t;
                wi[en] = 0.0;
                remaining -= 1;
                break;
            }
            let na = en - 1;
            let mut y = h[at(na, na)];
            let mut w = h[at(en, na)] * h[at(na, en)];
            if l == na {
                // 280: two roots found, a real or a complex pair.
                [(wr[na], wi[na]), (wr[en], wi[en])] = two_roots(x + t, y, x, w);
                remaining -= 2;
                break;
            }
            if itn == 0 {
                // 1000: no convergence.
                return None;
            }
            let enm2 = na - 1;
            if its == 10 || its == 20 {
                // Exceptional shift.
                t += x;
                for i in 0..=en {
                    h[at(i, i)] -= x;
                }
                let s = h[at(en, na)].abs() + h[at(na, enm2)].abs();
                x = 0.75 * s;
                y = x;
                w = -0.4375 * s * s;
            }
            // 130.
            its += 1;
            itn -= 1;
            let (m, pqr) = bulge_start(h, n, l, enm2, [x, y, w]);
            double_qr_step(h, n, l, m, en, pqr);
        }
    }
    Some((0..n).map(|i| (wr[i], wi[i])).collect())
}

/// 70: the top row `l` of the active block ending at row `en`: the last row whose subdiagonal
/// entry is negligible against its diagonal neighbours (or against `norm` when both are zero).
fn small_subdiagonal(h: &[f64], n: usize, en: usize, norm: f64) -> usize {
    let at = |i: usize, j: usize| i + j * n;
    let mut l = en;
    while l > 0 {
        let mut s = h[at(l - 1, l - 1)].abs() + h[at(l, l)].abs();
        if s == 0.0 {
            s = norm;
        }
        if s + h[at(l, l - 1)].abs() == s {
            break;
        }
        l -= 1;
    }
    l
}

/// 280-320: the two eigenvalues of the trailing 2 × 2 block [[y, ·], [·, x]] with product of the
/// off-diagonal entries `w`, shifted back by the accumulated shift (`xt` = x + t): a real pair
/// or a complex pair (positive imaginary part first).
fn two_roots(xt: f64, y: f64, x: f64, w: f64) -> [(f64, f64); 2] {
    let p = (y - x) / 2.0;
    let q = p * p + w;
    let zz = q.abs().sqrt();
    if q >= 0.0 {
        let zz = p + sign(zz, p);
        let first = xt + zz;
        [(first, 0.0), (if zz != 0.0 { xt - w / zz } else { first }, 0.0)]
    } else {
        // 320.
        [(xt + p, zz), (xt + p, -zz)]
    }
}

/// 140: the row m (from enm2 down to l) where two consecutive subdiagonal entries are small
/// enough to start the bulge, with the first column (p, q, r) of the double-shifted product,
/// scaled, for the shift (x, y, w).
fn bulge_start(h: &[f64], n: usize, l: usize, enm2: usize, [x, y, w]: [f64; 3]) -> (usize, [f64; 3]) {
    let at = |i: usize, j: usize| i + j * n;
    let mut m = enm2;
    loop {
        let zz = h[at(m, m)];
        let (rr, ss) = (x - zz, y - zz);
        let mut p = (rr * ss - w) / h[at(m + 1, m)] + h[at(m, m + 1)];
        let mut q = h[at(m + 1, m + 1)] - zz - rr - ss;
        let mut r = h[at(m + 2, m + 1)];
        let s = p.abs() + q.abs() + r.abs();
        p /= s;
        q /= s;
        r /= s;
        if m == l {
            return (m, [p, q, r]);
        }
        let s1 = p.abs() * (h[at(m - 1, m - 1)].abs() + zz.abs() + h[at(m + 1, m + 1)].abs());
        let s2 = s1 + h[at(m, m - 1)].abs() * (q.abs() + r.abs());
        if s2 == s1 {
            return (m, [p, q, r]);
        }
        m -= 1;
    }
}

/// 150-260: one Francis double QR step on rows l..=en and columns m..=en, chasing the bulge
/// that the first column (p, q, r) of the shifted product starts.
fn double_qr_step(h: &mut [f64], n: usize, l: usize, m: usize, en: usize, [mut p, mut q, mut r]: [f64; 3]) {
    let at = |i: usize, j: usize| i + j * n;
    let na = en - 1;
    // 150-160: clear the entries below the subdiagonal that the bulge will fill.
    for i in m + 2..=en {
        h[at(i, i - 2)] = 0.0;
        if i != m + 2 {
            h[at(i, i - 3)] = 0.0;
        }
    }
    for k in m..=na {
        let notlas = k != na;
        let mut scale = 0.0;
        if k != m {
            p = h[at(k, k - 1)];
            q = h[at(k + 1, k - 1)];
            r = if notlas { h[at(k + 2, k - 1)] } else { 0.0 };
            scale = p.abs() + q.abs() + r.abs();
            if scale == 0.0 {
                continue;
            }
            p /= scale;
            q /= scale;
            r /= scale;
        }
        // 170.
        let s = sign((p * p + q * q + r * r).sqrt(), p);
        if s == 0.0 {
            // Only at k = m with a zero first column of the shifted product: no
            // reflection to apply (EISPACK would divide by zero here).
            continue;
        }
        if k != m {
            h[at(k, k - 1)] = -s * scale;
        } else if l != m {
            // 180.
            h[at(k, k - 1)] = -h[at(k, k - 1)];
        }
        // 190: the reflector I − u uᵀ/… as the multipliers x, y, zz and q, r.
        p += s;
        let (x, y, zz) = (p / s, q / s, r / s);
        q /= p;
        r /= p;
        // Row modification (210).
        for j in k..=en {
            let mut pp = h[at(k, j)] + q * h[at(k + 1, j)];
            if notlas {
                pp += r * h[at(k + 2, j)];
                h[at(k + 2, j)] -= pp * zz;
            }
            h[at(k + 1, j)] -= pp * y;
            h[at(k, j)] -= pp * x;
        }
        // Column modification (230).
        for i in l..=en.min(k + 3) {
            let mut pp = x * h[at(i, k)] + y * h[at(i, k + 1)];
            if notlas {
                pp += zz * h[at(i, k + 2)];
                h[at(i, k + 2)] -= pp * r;
            }
            h[at(i, k + 1)] -= pp * q;
            h[at(i, k)] -= pp;
        }
    }
}
