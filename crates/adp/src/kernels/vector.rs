//! Level-1 kernels on slices: dot product, y ← y − f·x, the 2-norm, and the column-major
//! copy and symmetrisation every other kernel assumes.

/// Σ a_i b_i over the common length, with four independent partial sums that the compiler
/// keeps in two vector registers (a single running sum would serialise every addition).
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    let (mut a0, mut a1, mut a2, mut a3) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for (x, y) in ca.zip(cb) {
        a0 += x[0] * y[0];
        a1 += x[1] * y[1];
        a2 += x[2] * y[2];
        a3 += x[3] * y[3];
    }
    let mut s = (a0 + a2) + (a1 + a3);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// y ← y − f·x over the common length (BLAS's axpy with −f).
#[inline]
pub(crate) fn sub_scaled(f: f64, x: &[f64], y: &mut [f64]) {
    y.iter_mut().zip(x).for_each(|(yi, xi)| *yi -= f * xi);
}

/// ‖v‖₂ of a slice (a matrix's Frobenius norm), by a plain sum of squares, rescaled by the
/// largest |v_i| only when that sum over- or underflows.
pub(crate) fn norm(v: &[f64]) -> f64 {
    let s = dot(v, v);
    if s.is_finite() && s > 1e-280 {
        return s.sqrt();
    }
    let m = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if m == 0.0 || !m.is_finite() {
        return m;
    }
    let r = 1.0 / m;
    m * v.iter().map(|x| (x * r) * (x * r)).sum::<f64>().sqrt()
}

/// A column-major copy of `m` (the storage of every kernel here).
pub(crate) fn col_major(m: faer::MatRef<'_, f64>) -> Vec<f64> {
    let mut out = Vec::with_capacity(m.nrows() * m.ncols());
    for j in 0..m.ncols() {
        out.extend(m.col(j).iter());
    }
    out
}

/// X ← (X + Xᵀ)/2 for a column-major n × n buffer.
pub(crate) fn symmetrize_in_place(x: &mut [f64], n: usize) {
    for j in 0..n {
        for i in 0..j {
            let m = 0.5 * (x[i + j * n] + x[j + i * n]);
            x[i + j * n] = m;
            x[j + i * n] = m;
        }
    }
}
