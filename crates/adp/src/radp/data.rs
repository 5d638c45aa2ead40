//! The RADP data matrices δ_xx, I_xx, I_xu (eqs. (24)-(26), corrected).

use super::filter::{DataFilter, FilterState};
use super::n_quadratic;
use crate::AdpError;
use faer::Mat;

/// Length of the integrand vector carried by a simulation: [x̄ (n(n+1)/2), x⊗u (nm)].
pub fn integrand_len(n: usize, m: usize) -> usize {
    n_quadratic(n) + n * m
}

/// Writes the integrand [x̄, x⊗u] for one (x, u) into `out`; carrying its time integral as
/// extra simulation states makes I_xx and I_xu exact (as in Jiang's own code).
///
/// # Panics
/// If `out.len() != integrand_len(x.len(), u.len())` (internal invariant of the caller).
#[track_caller]
pub fn write_integrand(x: &[f64], u: &[f64], out: &mut [f64]) {
    let (n, m) = (x.len(), u.len());
    // The slow subsystem of one link (n = 2, m = 1), on the RK4 stage chain of every learning run.
    if let ([x0, x1], [u0], [o0, o1, o2, o3, o4]) = (x, u, &mut *out) {
        (*o0, *o1, *o2, *o3, *o4) = (x0 * x0, x0 * x1, x1 * x1, x0 * u0, x1 * u0);
        return;
    }
    assert_eq!(out.len(), integrand_len(n, m), "integrand length");
    let mut k = 0;
    for i in 0..n {
        for j in i..n {
            out[k] = x[i] * x[j];
            k += 1;
        }
    }
    for i in 0..n {
        for j in 0..m {
            out[k] = x[i] * u[j];
            k += 1;
        }
    }
}

/// The data of l intervals: δ_xx (l × n(n+1)/2), Ī_xx (l × n(n+1)/2, the distinct columns of
/// I_xx in x̄ order) and I_xu (l × nm, Kronecker order x⊗u).
#[derive(Debug, Clone)]
pub struct RadpData {
    pub(crate) n: usize,
    pub(crate) m: usize,
    pub(crate) delta_xx: Mat<f64>,
    pub(crate) i_xx: Mat<f64>,
    pub(crate) i_xu: Mat<f64>,
}

fn xbar(x: &[f64], out: &mut [f64]) {
    let n = x.len();
    let mut k = 0;
    for i in 0..n {
        for j in i..n {
            out[k] = x[i] * x[j];
            k += 1;
        }
    }
}

impl RadpData {
    /// From exact integrals: `states` holds x(t_0..t_l) row-major ((l+1) × n) and `integrals`
    /// the running integrals ∫_0^{t_j}[x̄, x⊗u] dt row-major ((l+1) × [`integrand_len`]).
    pub fn from_integrals(n: usize, m: usize, states: &[f64], integrals: &[f64]) -> Result<Self, AdpError> {
        let w = integrand_len(n, m);
        if n == 0 || m == 0 || !states.len().is_multiple_of(n) || states.len() / n < 2 {
            return Err(AdpError::InvalidParameter {
                name: "states",
                value: states.len() as f64,
                expected: "a multiple of n with at least two samples (n, m ≥ 1)",
            });
        }
        let rows = states.len() / n;
        if integrals.len() != rows * w {
            return Err(AdpError::Shape {
                name: "integrals",
                expected_rows: rows,
                expected_cols: w,
                found_rows: integrals.len() / w.max(1),
                found_cols: w,
            });
        }
        // Contiguous intervals are independent rows whose ends are consecutive samples and whose
        // integrals are differences of the running integrals.
        let l = rows - 1;
        let row_integrals: Vec<f64> =
            (0..l).flat_map(|r| (0..w).map(move |c| (r, c))).map(|(r, c)| integrals[(r + 1) * w + c] - integrals[r * w + c]).collect();
        Self::from_interval_rows(n, m, &states[..l * n], &states[n..], &row_integrals)
    }

    /// From independent interval rows (for sliding windows, where rows need not be contiguous):
    /// `x_start`, `x_end` (l × n, row-major) the states at each interval's ends and `integrals`
    /// (l × [`integrand_len`]) the integrals ∫[x̄, x⊗u] over each interval.
    pub fn from_interval_rows(n: usize, m: usize, x_start: &[f64], x_end: &[f64], integrals: &[f64]) -> Result<Self, AdpError> {
        let s = n_quadratic(n);
        let w = integrand_len(n, m);
        if n == 0 || m == 0 || !x_start.len().is_multiple_of(n) || x_start.is_empty() {
            return Err(AdpError::InvalidParameter {
                name: "x_start",
                value: x_start.len() as f64,
                expected: "a non-empty multiple of n (n, m ≥ 1)",
            });
        }
        let l = x_start.len() / n;
        if x_end.len() != l * n {
            return Err(AdpError::Shape { name: "x_end", expected_rows: l, expected_cols: n, found_rows: x_end.len() / n, found_cols: n });
        }
        if integrals.len() != l * w {
            return Err(AdpError::Shape {
                name: "integrals",
                expected_rows: l,
                expected_cols: w,
                found_rows: integrals.len() / w,
                found_cols: w,
            });
        }
        if let Some(v) = x_start.iter().chain(x_end).chain(integrals).find(|v| !v.is_finite()) {
            return Err(AdpError::NonFinite { name: "x_start/x_end/integrals", row: 0, col: 0, value: *v });
        }
        let (mut a, mut b) = (vec![0.0; s], vec![0.0; s]);
        let mut d = Mat::zeros(l, s);
        let mut ixx = Mat::zeros(l, s);
        let mut ixu = Mat::zeros(l, n * m);
        for r in 0..l {
            xbar(&x_start[r * n..(r + 1) * n], &mut a);
            xbar(&x_end[r * n..(r + 1) * n], &mut b);
            let row = &integrals[r * w..(r + 1) * w];
            for c in 0..s {
                d[(r, c)] = b[c] - a[c];
                ixx[(r, c)] = row[c];
            }
            for c in 0..n * m {
                ixu[(r, c)] = row[s + c];
            }
        }
        Ok(Self { n, m, delta_xx: d, i_xx: ixx, i_xu: ixu })
    }

    /// From sampled data by the trapezoidal rule (the fallback for recorded data): `times` (N,
    /// strictly increasing), `states` (N × n), `inputs` (N × m, the total applied input, held
    /// from each sample to the next: zero-order hold), `boundaries` the sample indices
    /// t_0 < t_1 < … < t_l. On [t_{k−1}, t_k] the input is `inputs[k−1]` at both ends, so ∫x⊗u
    /// is the trapezoid of x times the held input: error O(h²) per unit time for smooth x (h the
    /// sampling step), like ∫x⊗x.
    pub fn from_samples(n: usize, m: usize, times: &[f64], states: &[f64], inputs: &[f64], boundaries: &[usize]) -> Result<Self, AdpError> {
        check_samples(n, m, times, states, inputs, boundaries)?;
        let len = times.len();
        let w = integrand_len(n, m);
        let mut running = vec![0.0; w];
        let mut g0 = vec![0.0; w];
        let mut g1 = vec![0.0; w];
        let mut cumulative = Vec::with_capacity(boundaries.len() * w);
        let mut sampled_states = Vec::with_capacity(boundaries.len() * n);
        let mut next = 0;
        for k in 0..len {
            if k > 0 {
                let h = times[k] - times[k - 1];
                write_integrand(&states[(k - 1) * n..k * n], &inputs[(k - 1) * m..k * m], &mut g0);
                // Zero-order hold: the input of [t_{k−1}, t_k] is the one held from t_{k−1}.
                write_integrand(&states[k * n..(k + 1) * n], &inputs[(k - 1) * m..k * m], &mut g1);
                for c in 0..w {
                    running[c] += 0.5 * h * (g0[c] + g1[c]);
                }
            }
            if next < boundaries.len() && boundaries[next] == k {
                cumulative.extend_from_slice(&running);
                sampled_states.extend_from_slice(&states[k * n..(k + 1) * n]);
                next += 1;
            }
        }
        Self::from_integrals(n, m, &sampled_states, &cumulative)
    }

    /// [`Self::from_samples`] on the data passed through `filter` (see [`super::filter`]): the
    /// state and the held input are filtered alike, sample by sample, from rest at the first
    /// sample (the state there, with no input before it: data that start at rest), and the
    /// integrals are the trapezoid of the filtered signals (the filtered input is continuous).
    /// The rows satisfy the same ẋ = Ax + Bu as the raw data, with measurement noise and
    /// components above the cutoff attenuated; a start away from equilibrium leaves a residual
    /// that decays as e^(−ω_c t).
    pub fn from_filtered_samples(
        n: usize,
        m: usize,
        times: &[f64],
        states: &[f64],
        inputs: &[f64],
        boundaries: &[usize],
        filter: DataFilter,
    ) -> Result<Self, AdpError> {
        check_samples(n, m, times, states, inputs, boundaries)?;
        let mut f = FilterState::new(filter, &states[..n], &vec![0.0; m])?;
        let w = integrand_len(n, m);
        let mut running = vec![0.0; w];
        let (mut g0, mut g1) = (vec![0.0; w], vec![0.0; w]);
        let mut cumulative = Vec::with_capacity(boundaries.len() * w);
        let mut sampled_states = Vec::with_capacity(boundaries.len() * n);
        let mut next = 0;
        write_integrand(f.state(), f.input(), &mut g0);
        for k in 0..times.len() {
            if k > 0 {
                f.step(times[k] - times[k - 1], &states[k * n..(k + 1) * n], &inputs[(k - 1) * m..k * m])?;
                write_integrand(f.state(), f.input(), &mut g1);
                let h = times[k] - times[k - 1];
                for c in 0..w {
                    running[c] += 0.5 * h * (g0[c] + g1[c]);
                }
                std::mem::swap(&mut g0, &mut g1);
            }
            if next < boundaries.len() && boundaries[next] == k {
                cumulative.extend_from_slice(&running);
                sampled_states.extend_from_slice(f.state());
                next += 1;
            }
        }
        Self::from_integrals(n, m, &sampled_states, &cumulative)
    }

    /// Number of intervals l.
    pub fn n_rows(&self) -> usize {
        self.delta_xx.nrows()
    }
    /// State dimension n.
    pub fn n_states(&self) -> usize {
        self.n
    }
    /// Input dimension m.
    pub fn n_inputs(&self) -> usize {
        self.m
    }
    /// δ_xx (l × n(n+1)/2).
    pub fn delta_xx(&self) -> &Mat<f64> {
        &self.delta_xx
    }
    /// I_xu (l × nm).
    pub fn i_xu(&self) -> &Mat<f64> {
        &self.i_xu
    }
    /// The full I_xx (l × n², rows ∫x⊗x), expanded from its distinct columns.
    pub fn i_xx(&self) -> Mat<f64> {
        let n = self.n;
        Mat::from_fn(self.n_rows(), n * n, |r, c| self.i_xx[(r, sym_index(n, c / n, c % n))])
    }
}

/// The shape and order checks of sampled data.
fn check_samples(n: usize, m: usize, times: &[f64], states: &[f64], inputs: &[f64], boundaries: &[usize]) -> Result<(), AdpError> {
    let len = times.len();
    if states.len() != len * n {
        return Err(AdpError::Shape {
            name: "states",
            expected_rows: len,
            expected_cols: n,
            found_rows: states.len() / n.max(1),
            found_cols: n,
        });
    }
    if inputs.len() != len * m {
        return Err(AdpError::Shape {
            name: "inputs",
            expected_rows: len,
            expected_cols: m,
            found_rows: inputs.len() / m.max(1),
            found_cols: m,
        });
    }
    if boundaries.len() < 2 || boundaries.windows(2).any(|w| w[1] <= w[0]) || *boundaries.last().unwrap() >= len {
        return Err(AdpError::InvalidParameter {
            name: "boundaries",
            value: boundaries.len() as f64,
            expected: "at least two strictly increasing sample indices within the data",
        });
    }
    if let Some(k) = (1..len).find(|&k| !(times[k] > times[k - 1]) || !times[k].is_finite()) {
        return Err(AdpError::InvalidParameter { name: "times", value: times[k], expected: "finite, strictly increasing sample times" });
    }
    Ok(())
}

/// Position of x_i x_j (any order) in x̄ (the order of [`write_integrand`]).
pub fn sym_index(n: usize, i: usize, j: usize) -> usize {
    let (a, b) = if i <= j { (i, j) } else { (j, i) };
    a * n - a * (a + 1) / 2 + b
}

#[cfg(test)]
mod tests {
    use super::*;

    /// x(t) = sin t and a held input u_k = cos t_k: the exact integrals on [0, 1] are
    /// ∫x² = 1/2 − sin 2/4 and ∫xu = Σ_k u_k (cos t_k − cos t_{k+1}).
    fn errors(h_count: usize) -> (f64, f64) {
        let times: Vec<f64> = (0..=h_count).map(|k| k as f64 / h_count as f64).collect();
        let states: Vec<f64> = times.iter().map(|t| t.sin()).collect();
        let inputs: Vec<f64> = times.iter().map(|t| t.cos()).collect();
        let d = RadpData::from_samples(1, 1, &times, &states, &inputs, &[0, h_count]).unwrap();
        let ixx_exact = 0.5 - (2.0f64).sin() / 4.0;
        let ixu_exact: f64 = (0..h_count).map(|k| inputs[k] * (times[k].cos() - times[k + 1].cos())).sum();
        ((d.i_xx()[(0, 0)] - ixx_exact).abs(), (d.i_xu()[(0, 0)] - ixu_exact).abs())
    }

    #[test]
    fn sampled_integrals_converge_at_second_order_under_zero_order_hold() {
        // Halving h divides both errors by 4 (measured 3.99-4.01); with the input taken at the
        // right end of each interval (the rule before), ∫xu's error only halves.
        let (xx1, xu1) = errors(100);
        let (xx2, xu2) = errors(200);
        for (name, a, b) in [("I_xx", xx1, xx2), ("I_xu", xu1, xu2)] {
            let ratio = a / b;
            assert!((3.8..4.2).contains(&ratio), "{name}: error ratio {ratio} ({a:e} → {b:e})");
        }
    }

    #[test]
    fn sample_times_must_increase() {
        let r = RadpData::from_samples(1, 1, &[0.0, 0.1, 0.1, 0.3], &[0.0; 4], &[0.0; 4], &[0, 3]);
        assert!(matches!(r, Err(AdpError::InvalidParameter { name: "times", .. })), "{r:?}");
    }
}
