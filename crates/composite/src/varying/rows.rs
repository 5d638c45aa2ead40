//! The data rows of the re-learning window: moments of the full state, their projection on a
//! slow coordinate, and the Bellman residual of a row under a value (P, K).

use crate::scenario::SlowWeights;
use adp::radp::{sym_index, write_integrand};
use faer::linalg::solvers::SolveLstsq;
use std::collections::VecDeque;

/// The Bellman residual of one row (or of merged rows) under (P, K), and the sum of its terms'
/// magnitudes: δ(xᵀPx) + ∫xᵀQx − ∫xᵀKᵀRKx − 2∫uᵀRKx, which vanishes on data of the plant whose
/// value P is.
pub(crate) fn bellman_terms(w: SlowWeights, p: &[f64; 3], k: &[f64; 2], row: &SlowRow) -> (f64, f64) {
    let quad = |x: &[f64; 2]| p[0] * x[0] * x[0] + 2.0 * p[1] * x[0] * x[1] + p[2] * x[1] * x[1];
    let d = quad(&row.x1) - quad(&row.x0);
    let i = &row.ints; // ∫x1², ∫x1x2, ∫x2², ∫x1u, ∫x2u
    let (q, r) = (w.q, w.r);
    let xqx = q[0] * i[0] + q[1] * i[2];
    let xkrkx = r * (k[0] * k[0] * i[0] + 2.0 * k[0] * k[1] * i[1] + k[1] * k[1] * i[2]);
    let urkx = r * (k[0] * i[3] + k[1] * i[4]);
    (d + xqx - xkrkx - 2.0 * urkx, d.abs() + xqx.abs() + xkrkx.abs() + 2.0 * urkx.abs())
}

/// |Σ residual| / Σ scale of merged rows (0 for no scale): the relative residual of the
/// merged interval, whose end-point noise does not grow with its length.
pub(crate) fn merged_rho(terms: impl Iterator<Item = (f64, f64)>) -> f64 {
    let (res, scale) = terms.fold((0.0, 0.0), |(a, b), (r, s)| (a + r, b + s));
    if scale > 0.0 { res.abs() / scale } else { 0.0 }
}

/// One data row as moments of the full state z = [θ − θ_d, q, θ̇, q̇] (filtered), enough to
/// form the row of any angle ψ = θ + cᵀq afterwards ([`Row::project`]): c can then be
/// identified from the same rows.
#[derive(Debug, Clone)]
pub(crate) struct Row {
    /// Start time \[s\].
    pub(crate) t0: f64,
    pub(crate) z0: Vec<f64>,
    pub(crate) z1: Vec<f64>,
    /// ∫zzᵀ (the distinct products in `adp::radp::write_integrand`'s order), ∫z u, ∫u.
    pub(crate) ints: Vec<f64>,
}

/// A data row of RADP on x = [ψ − θ_d, ψ̇]: the ends and ∫[x̄, x⊗u].
#[derive(Debug, Clone, Copy)]
pub(crate) struct SlowRow {
    pub(crate) x0: [f64; 2],
    pub(crate) x1: [f64; 2],
    pub(crate) ints: [f64; 5],
}

impl Row {
    /// The row of ψ = θ + cᵀq.
    pub(crate) fn project(&self, c: &[f64]) -> SlowRow {
        let nz = self.z0.len();
        // The weights of ψ = θ + cᵀq (w0) and of ψ̇ = θ̇ + cᵀq̇ (w1) on the state's layout.
        let (mut w0, mut w1) = (vec![0.0; nz], vec![0.0; nz]);
        let v0 = crate::state::one_link_mut(&mut w0);
        v0.theta[0] = 1.0;
        v0.q.copy_from_slice(&c[..v0.q.len()]);
        let v1 = crate::state::one_link_mut(&mut w1);
        v1.theta_dot[0] = 1.0;
        v1.q_dot.copy_from_slice(&c[..v1.q_dot.len()]);
        let dot = |w: &[f64], z: &[f64]| w.iter().zip(z).map(|(a, b)| a * b).sum::<f64>();
        let quad = |a: &[f64], b: &[f64]| {
            let mut s = 0.0;
            for i in 0..nz {
                if a[i] == 0.0 {
                    continue;
                }
                for j in 0..nz {
                    if b[j] != 0.0 {
                        s += a[i] * b[j] * self.ints[sym_index(nz, i, j)];
                    }
                }
            }
            s
        };
        let nzz = nz * (nz + 1) / 2;
        let zu = &self.ints[nzz..nzz + nz];
        SlowRow {
            x0: [dot(&w0, &self.z0), dot(&w1, &self.z0)],
            x1: [dot(&w0, &self.z1), dot(&w1, &self.z1)],
            ints: [quad(&w0, &w0), quad(&w0, &w1), quad(&w1, &w1), dot(&w0, zu), dot(&w1, zu)],
        }
    }

    /// The hub row's velocity relation over the row, Δθ̇ + cᵀΔq̇ = G∫u (M_θθθ̈ + M_θqq̈ = τ of
    /// the linearised arm, G = 1/M_θθ): its coefficients [Δq̇, −∫u] and right side −Δθ̇.
    pub(crate) fn hub_relation(&self) -> (Vec<f64>, f64) {
        let nz = self.z0.len();
        let (z0, z1) = (crate::state::one_link(&self.z0), crate::state::one_link(&self.z1));
        let mut a: Vec<f64> = z1.q_dot.iter().zip(z0.q_dot).map(|(b, a)| b - a).collect();
        a.push(-self.ints[nz * (nz + 1) / 2 + nz]);
        (a, -(z1.hub_rate() - z0.hub_rate()))
    }
}

/// c of ψ = θ + cᵀq identified from the rows' hub relation: the first mode's coefficient and
/// G = 1/M_θθ by column-pivoted QR least squares (columns scaled to unit norm first), the higher
/// modes' coefficients kept at `design` (their coordinates are too small at the slow band to
/// determine them: measured, c_2 came out 100× off on 1.5 s of rows while c_1 and G were right
/// to 1e-3). None if the rows do not determine it (fewer than 10 rows, a scaled pivot below
/// 1e-6 of the largest, or G ≤ 0).
pub(crate) fn identify_coupling(rows: &VecDeque<Row>, design: &[f64]) -> Option<Vec<f64>> {
    let first = rows.front()?;
    let n = (first.z0.len() - 2) / 2;
    let l = rows.len();
    if n == 0 || l < 10 {
        return None;
    }
    let mut a = faer::Mat::<f64>::zeros(l, 2);
    let mut y = faer::Mat::<f64>::zeros(l, 1);
    for (r, row) in rows.iter().enumerate() {
        let (coef, rhs) = row.hub_relation();
        // Δθ̇ + c_1Δq̇_1 + Σ_(i>1) c_i^design Δq̇_i = G∫u.
        a[(r, 0)] = coef[0];
        a[(r, 1)] = coef[n];
        y[(r, 0)] = rhs - (1..n).map(|i| design[i] * coef[i]).sum::<f64>();
    }
    let scale: Vec<f64> = (0..2).map(|c| (0..l).map(|r| a[(r, c)].powi(2)).sum::<f64>().sqrt()).collect();
    if scale.iter().any(|s| !(*s > 0.0 && s.is_finite())) {
        return None;
    }
    for c in 0..2 {
        for r in 0..l {
            a[(r, c)] /= scale[c];
        }
    }
    let qr = a.col_piv_qr();
    let rd = qr.thin_R();
    let (rmax, rmin) = (0..2).fold((0.0f64, f64::INFINITY), |(x, y), i| (x.max(rd[(i, i)].abs()), y.min(rd[(i, i)].abs())));
    if !(rmin > 1e-6 * rmax) {
        return None;
    }
    let sol = qr.solve_lstsq(&y);
    let (c1, g) = (sol[(0, 0)] / scale[0], sol[(1, 0)] / scale[1]);
    if !(g > 0.0 && c1.is_finite()) {
        return None;
    }
    let mut c = design.to_vec();
    c[0] = c1;
    Some(c)
}

/// The data row being accumulated.
#[derive(Debug, Clone, Default)]
pub(crate) struct RowAccumulator {
    /// z at the row's start (None before the first sample).
    pub(crate) start: Option<Vec<f64>>,
    /// ∫zzᵀ (packed), ∫z u, ∫u so far.
    pub(crate) ints: Vec<f64>,
    /// Samples so far.
    pub(crate) samples: usize,
    /// False once the row spans a setpoint change.
    pub(crate) valid: bool,
    /// Start time \[s\].
    pub(crate) start_time_s: f64,
}

impl RowAccumulator {
    pub(crate) fn start(z: Vec<f64>, len: usize, t: f64) -> Self {
        Self { start: Some(z), ints: vec![0.0; len], samples: 0, valid: true, start_time_s: t }
    }
}

/// Writes [z̄, z u, u] (`adp::radp::write_integrand` of z and u, then u) for z with θ_d
/// subtracted from its first entry; `shifted` is scratch of z's length.
pub(crate) fn write_moments(z: &[f64], setpoint: f64, u: f64, shifted: &mut [f64], out: &mut [f64]) {
    shifted.copy_from_slice(z);
    shifted[0] -= setpoint;
    let (integrand, last) = out.split_at_mut(out.len() - 1);
    write_integrand(shifted, &[u], integrand);
    last[0] = u;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On data of ẋ = Ax + Bu under any input, the Riccati solution P and its gain K = R⁻¹BᵀP
    /// satisfy the off-policy Bellman equation exactly: δ(xᵀPx) = −∫xᵀQx + ∫xᵀKᵀRKx + 2∫uᵀRKx.
    /// P comes from adp's CARE (a Schur-based solver, not the learner); the row's ends and
    /// integrals from RK4 on the state augmented with its moments.
    #[test]
    fn the_riccati_value_has_no_bellman_residual() {
        let w = SlowWeights::PAPER;
        let (a, b) = ([[0.0, 1.0], [0.0, -0.5]], [0.0, 0.8]);
        let am = faer::Mat::from_fn(2, 2, |i, j| a[i][j]);
        let bm = faer::Mat::from_fn(2, 1, |i, _| b[i]);
        let qm = faer::Mat::from_fn(2, 2, |i, j| if i == j { w.q[i] } else { 0.0 });
        let rm = faer::Mat::from_fn(1, 1, |_, _| w.r);
        let sol = adp::care(am.as_ref(), bm.as_ref(), qm.as_ref(), rm.as_ref()).unwrap();
        let p = [sol.X[(0, 0)], sol.X[(0, 1)], sol.X[(1, 1)]];
        let k = [sol.K[(0, 0)], sol.K[(0, 1)]];
        // y = [x1, x2, ∫x1², ∫x1x2, ∫x2², ∫x1u, ∫x2u], u = −K_0x + e(t) with K_0 ≠ K.
        let u_of = |t: f64, x: &[f64]| -(0.7 * x[0] + 1.1 * x[1]) + 0.3 * (2.0 * t).sin() + 0.2 * (5.3 * t).cos();
        let f = |t: f64, y: &[f64; 7]| {
            let u = u_of(t, y);
            let dx = [a[0][0] * y[0] + a[0][1] * y[1] + b[0] * u, a[1][0] * y[0] + a[1][1] * y[1] + b[1] * u];
            [dx[0], dx[1], y[0] * y[0], y[0] * y[1], y[1] * y[1], y[0] * u, y[1] * u]
        };
        let mut y = [0.4, -0.2, 0.0, 0.0, 0.0, 0.0, 0.0];
        let (h, steps) = (1e-3, 2000);
        let add = |y: &[f64; 7], d: &[f64; 7], s: f64| std::array::from_fn::<f64, 7, _>(|i| y[i] + s * d[i]);
        for n in 0..steps {
            let t = n as f64 * h;
            let k1 = f(t, &y);
            let k2 = f(t + h / 2.0, &add(&y, &k1, h / 2.0));
            let k3 = f(t + h / 2.0, &add(&y, &k2, h / 2.0));
            let k4 = f(t + h, &add(&y, &k3, h));
            y = std::array::from_fn(|i| y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        }
        let row = SlowRow { x0: [0.4, -0.2], x1: [y[0], y[1]], ints: [y[2], y[3], y[4], y[5], y[6]] };
        let (res, scale) = bellman_terms(w, &p, &k, &row);
        // RK4 at h = 1e-3 over 2 s: a global error ~1e-12 of the terms (O(0.1)); measured
        // |res|/scale = 6.2e-14; held to 1e-9 (a wrong term is O(1e-1)).
        assert!(scale > 0.1 && res.abs() < 1e-9 * scale, "residual {res:e} of {scale:e}");
        assert!(merged_rho([(res, scale)].into_iter()) < 1e-9);
        // Another value (P scaled, or the initial gain) leaves a residual of the terms' order.
        let (off, s2) = bellman_terms(w, &[1.1 * p[0], 1.1 * p[1], 1.1 * p[2]], &k, &row);
        assert!(off.abs() > 1e-3 * s2, "{off:e} of {s2:e}");
        let (off, s3) = bellman_terms(w, &p, &[0.7, 1.1], &row);
        assert!(off.abs() > 1e-3 * s3, "{off:e} of {s3:e}");
    }

    /// Rows of 0.05 s of the full nonlinear default arm (0.1 kg) under a small torque from
    /// rest: z = x (θ_d = 0), only ∫u filled (the hub relation needs no other moment).
    fn arm_rows() -> (flex_model::ArmModel, VecDeque<Row>) {
        use flex_model::sim::{SimOptions, simulate};
        let model = flex_model::ArmModel::new(&flex_model::ArmParams::default_arm(0.1).unwrap()).unwrap();
        let (dt, per_row) = (1e-4, 500);
        let opts = SimOptions { horizon_s: 1.5, sample_time_s: dt, record_every: 1, ..Default::default() };
        let x0 = vec![0.0; model.n_states()];
        let u_of = |t: f64| 0.05 * (3.0 * t).sin() + 0.03 * (7.0 * t).cos();
        let traj = simulate(&model, &mut |t: f64, _x: &[f64], u: &mut [f64]| u[0] = u_of(t), &x0, &opts).unwrap();
        let nz = model.n_states();
        let rows = (0..(traj.times.len() - 1) / per_row)
            .map(|r| {
                let (a, b) = (r * per_row, (r + 1) * per_row);
                let mut ints = vec![0.0; nz * (nz + 1) / 2 + nz + 1];
                *ints.last_mut().unwrap() = (a..b).map(|k| traj.input(k)[0] * dt).sum();
                Row { t0: traj.times[a], z0: traj.state(a).to_vec(), z1: traj.state(b).to_vec(), ints }
            })
            .collect();
        (model, rows)
    }

    /// The hub row of a real arm's data: J_tθ̈ + mᵀq̈ = τ linearised, so Δθ̇ + cᵀΔq̇ = G∫u with
    /// c = m/J_t, G = 1/J_t (flex-model's coupling and total inertia), on a small motion of the
    /// full nonlinear default arm.
    #[test]
    fn the_hub_relation_holds_on_data_of_the_arm() {
        let (model, rows) = arm_rows();
        let jt = model.total_inertia_kg_m2();
        let mut coef: Vec<f64> = model.coupling().iter().map(|m| m / jt).collect();
        coef.push(1.0 / jt);
        let mut worst = 0.0f64;
        for row in &rows {
            let (a, rhs) = row.hub_relation();
            assert_eq!(a.len(), coef.len());
            let lhs: f64 = a.iter().zip(&coef).map(|(x, y)| x * y).sum();
            assert!(rhs.abs() > 1e-5, "{rhs:e}");
            worst = worst.max((lhs - rhs).abs() / rhs.abs());
        }
        // The neglected terms are quadratic in the motion (|Δθ̇| ≤ 0.03 rad/s here): measured a
        // relative misfit of at most 1.0e-7 over the 30 rows; held to 1e-6.
        assert!(worst < 1e-6, "relative misfit {worst:e}");
    }

    /// c_1 and G identified from those rows (higher modes at their design values) are the
    /// arm's m_1/J_t and 1/J_t; too few rows identify nothing.
    #[test]
    fn the_coupling_is_identified_from_the_rows() {
        let (model, rows) = arm_rows();
        let jt = model.total_inertia_kg_m2();
        let design: Vec<f64> = model.coupling().iter().map(|m| m / jt).collect();
        let mut start = design.clone();
        start[0] *= 3.0;
        let c = identify_coupling(&rows, &start).unwrap();
        // Measured 2.3e-8 relative (the hub relation's misfit); held to 1e-5.
        assert!((c[0] - design[0]).abs() < 1e-5 * design[0].abs(), "{} against {}", c[0], design[0]);
        assert_eq!(&c[1..], &start[1..]);
        let few: VecDeque<Row> = rows.iter().take(9).cloned().collect();
        assert!(identify_coupling(&few, &start).is_none());
    }

    /// The scale of a row's residual is the sum of its terms' magnitudes, so it bounds the
    /// residual whatever the value: ρ ≤ 1 for every (P, K) tried.
    #[test]
    fn the_residual_scale_bounds_the_residual() {
        let w = SlowWeights::PAPER;
        let row = SlowRow { x0: [0.3, -0.1], x1: [0.1, 0.2], ints: [0.05, -0.01, 0.08, 0.02, -0.03] };
        for p in [[1.0, 0.2, 0.5], [0.0, 0.0, 0.0], [-2.0, 1.0, 3.0]] {
            for k in [[0.0, 0.0], [1.0, 2.0], [30.0, -40.0]] {
                let (res, scale) = bellman_terms(w, &p, &k, &row);
                assert!(scale >= res.abs() && merged_rho([(res, scale)].into_iter()) <= 1.0, "P {p:?} K {k:?}: {res} of {scale}");
            }
        }
    }

    /// A row's moments, accumulated sample by sample with [`write_moments`] and projected onto
    /// ψ = θ + cᵀq, equal the moments of ψ computed directly from the same samples (the
    /// projection is linear in the moments, whatever the quadrature).
    #[test]
    fn a_projected_row_is_the_row_of_the_projected_angle() {
        let (n, sp, dt) = (2usize, 0.4, 1e-2);
        let nz = 2 + 2 * n;
        let c = [0.7, -0.3];
        // z = [θ, q1, q2, θ̇, q̇1, q̇2] at t_k, u_k: arbitrary smooth signals.
        let z_at = |t: f64| vec![0.5 + 0.1 * t.sin(), 0.02 * (3.0 * t).cos(), -0.01 * t, 0.1 * t.cos(), -0.06 * (3.0 * t).sin(), -0.01];
        let u_at = |t: f64| 0.3 * (2.0 * t).cos() - 0.1;
        let len = nz * (nz + 1) / 2 + nz + 1;
        let (mut ints, mut out, mut scratch) = (vec![0.0; len], vec![0.0; len], vec![0.0; nz]);
        let mut direct = [0.0; 5];
        let steps = 50;
        for k in 0..steps {
            let t = k as f64 * dt;
            let (z, u) = (z_at(t), u_at(t));
            write_moments(&z, sp, u, &mut scratch, &mut out);
            ints.iter_mut().zip(&out).for_each(|(a, b)| *a += b * dt);
            let psi = z[0] - sp + c[0] * z[1] + c[1] * z[2];
            let rate = z[3] + c[0] * z[4] + c[1] * z[5];
            for (d, v) in direct.iter_mut().zip([psi * psi, psi * rate, rate * rate, psi * u, rate * u]) {
                *d += v * dt;
            }
        }
        // The moments' layout: the last entry is ∫u, before it ∫z u with θ_d subtracted.
        let want_u: f64 = (0..steps).map(|k| u_at(k as f64 * dt) * dt).sum();
        assert!((ints[len - 1] - want_u).abs() < 1e-15);
        let shifted = |t: f64| {
            let mut z = z_at(t);
            z[0] -= sp;
            z
        };
        let (z0, z1) = (shifted(0.0), shifted(steps as f64 * dt));
        // The row's ends are z with θ_d subtracted, as the re-learning controller stores them.
        let row = Row { t0: 0.0, z0: z0.clone(), z1: z1.clone(), ints };
        let slow = row.project(&c);
        let end = |z: &[f64]| [z[0] + c[0] * z[1] + c[1] * z[2], z[3] + c[0] * z[4] + c[1] * z[5]];
        assert_eq!(slow.x0, end(&z0));
        assert_eq!(slow.x1, end(&z1));
        for (i, (a, b)) in slow.ints.iter().zip(&direct).enumerate() {
            // Sums of 50 products in another order: 1e-15 relative.
            assert!((a - b).abs() <= 1e-13 * b.abs().max(1e-6), "moment {i}: {a} against {b}");
        }
        // c = 0 projects onto θ alone.
        let theta_only = row.project(&[0.0, 0.0]);
        assert_eq!(theta_only.x0, [z0[0], z0[3]]);
    }
}
