//! Multi-input sliding mode: S = Gx with G m × n, GB m × m invertible (checked by its singular
//! values), and the vector laws of the single-input laws applied per channel (the n-link arm, DESIGN.md §12).
//!
//! - [`MultiReachingLaw`]: u = −(GB)⁻¹ k ∘ sw(S) (the corrected reaching law per channel: on
//!   S = 0 it vanishes, inside a boundary layer it is the linear feedback −(GB)⁻¹(k/Φ)S).
//! - [`MultiSuperTwisting`]: u = (GB)⁻¹[−k1 |S|^½ ∘ sgn S + v], v̇ = −k2 sgn S, per channel.
//!
//! Decoupling by (GB)⁻¹ makes Ṡ = GAx + GBu = GAx − k ∘ sw(S): each channel reaches its own
//! surface with the single-input law's guarantees when k_i bounds |(GAx)_i| plus the matched disturbance.

use crate::{SmcError, Switching};
use nalgebra::DMatrix;

/// Smallest accepted reciprocal condition number σ_min/σ_max of GB.
const AUTHORITY_RCOND: f64 = 1e-10;

/// A multi-input sliding surface S = Gx for ẋ = Ax + Bu.
#[derive(Debug, Clone, PartialEq)]
pub struct MultiSurface {
    G: DMatrix<f64>,
    A: DMatrix<f64>,
    B: DMatrix<f64>,
    gb_inv: DMatrix<f64>,
    rcond: f64,
}

impl MultiSurface {
    /// Checks the shapes (A n × n, B n × m, G m × n), finiteness, and that GB is invertible with
    /// σ_min(GB)/σ_max(GB) > 1e-10 ([`SmcError::NoControlAuthority`] otherwise, with that ratio).
    pub fn new(G: DMatrix<f64>, A: DMatrix<f64>, B: DMatrix<f64>) -> Result<Self, SmcError> {
        let n = A.nrows();
        if A.ncols() != n {
            return Err(SmcError::Shape { name: "A (columns)", expected: n, found: A.ncols() });
        }
        if B.nrows() != n {
            return Err(SmcError::Shape { name: "B (rows)", expected: n, found: B.nrows() });
        }
        let m = B.ncols();
        if m == 0 {
            return Err(SmcError::Shape { name: "B (columns)", expected: 1, found: 0 });
        }
        if G.nrows() != m {
            return Err(SmcError::Shape { name: "G (rows)", expected: m, found: G.nrows() });
        }
        if G.ncols() != n {
            return Err(SmcError::Shape { name: "G (columns)", expected: n, found: G.ncols() });
        }
        if let Some(v) = G.iter().chain(A.iter()).chain(B.iter()).find(|v| !v.is_finite()) {
            return Err(SmcError::InvalidParameter { name: "G/A/B", value: *v, expected: "finite entries" });
        }
        let gb = &G * &B;
        let sv = gb.singular_values();
        let (smax, smin) = (sv.max(), sv.min());
        let rcond = if smax > 0.0 { smin / smax } else { 0.0 };
        if !(rcond > AUTHORITY_RCOND) {
            return Err(SmcError::NoControlAuthority { value: rcond, tolerance: AUTHORITY_RCOND });
        }
        let gb_inv = gb.try_inverse().ok_or(SmcError::NoControlAuthority { value: rcond, tolerance: AUTHORITY_RCOND })?;
        Ok(Self { G, A, B, gb_inv, rcond })
    }
    /// Number of channels m.
    pub fn channels(&self) -> usize {
        self.G.nrows()
    }
    /// Number of states n.
    pub fn n_states(&self) -> usize {
        self.G.ncols()
    }
    /// S = Gx into `out` (length m).
    pub fn s_into(&self, x: &[f64], out: &mut [f64]) -> Result<(), SmcError> {
        self.check(x, out)?;
        for (i, o) in out.iter_mut().enumerate() {
            *o = (0..x.len()).map(|j| self.G[(i, j)] * x[j]).sum();
        }
        Ok(())
    }
    /// G.
    pub fn G(&self) -> &DMatrix<f64> {
        &self.G
    }
    /// (GB)⁻¹.
    pub fn gb_inverse(&self) -> &DMatrix<f64> {
        &self.gb_inv
    }
    /// σ_min(GB)/σ_max(GB).
    pub fn reciprocal_condition(&self) -> f64 {
        self.rcond
    }
    /// Eigenvalues (re, im) of the equivalent-control sliding motion (I − B(GB)⁻¹G)A restricted
    /// to S = 0: m of the n eigenvalues are 0 (the directions across the surface) and are dropped.
    pub fn sliding_motion_eigenvalues(&self) -> Vec<(f64, f64)> {
        let n = self.n_states();
        let p = DMatrix::identity(n, n) - &self.B * &self.gb_inv * &self.G;
        let a_eq = p * &self.A;
        let mut ev: Vec<(f64, f64)> = a_eq.complex_eigenvalues().iter().map(|z| (z.re, z.im)).collect();
        ev.sort_by(|a, b| (a.0 * a.0 + a.1 * a.1).total_cmp(&(b.0 * b.0 + b.1 * b.1)));
        ev.split_off(self.channels())
    }
    fn check(&self, x: &[f64], out: &[f64]) -> Result<(), SmcError> {
        if x.len() != self.n_states() {
            return Err(SmcError::Shape { name: "x", expected: self.n_states(), found: x.len() });
        }
        if out.len() != self.channels() {
            return Err(SmcError::Shape { name: "out", expected: self.channels(), found: out.len() });
        }
        Ok(())
    }
    fn decouple(&self, v: &[f64], out: &mut [f64]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = (0..v.len()).map(|j| self.gb_inv[(i, j)] * v[j]).sum();
        }
    }
}

/// The reaching law per channel: u = −(GB)⁻¹ k ∘ sw(S).
#[derive(Debug, Clone, PartialEq)]
pub struct MultiReachingLaw {
    surface: MultiSurface,
    gain: Vec<f64>,
    switching: Switching,
    /// (GB)⁻¹ for the decoupled law, I for the unit-vector law.
    decoupling: DMatrix<f64>,
}

impl MultiReachingLaw {
    /// `gain` k_i > 0 per channel; `switching` (sgn, sat or tanh with width Φ) applied to each S_i.
    pub fn new(surface: MultiSurface, gain: Vec<f64>, switching: Switching) -> Result<Self, SmcError> {
        if gain.len() != surface.channels() {
            return Err(SmcError::Shape { name: "gain", expected: surface.channels(), found: gain.len() });
        }
        if let Some(g) = gain.iter().find(|g| !(g.is_finite() && **g > 0.0)) {
            return Err(SmcError::InvalidParameter { name: "gain", value: *g, expected: "finite gains > 0" });
        }
        switching.validate()?;
        let decoupling = surface.gb_inv.clone();
        Ok(Self { surface, gain, switching, decoupling })
    }
    /// The law without decoupling, u = −k ∘ sw(S) (Utkin's unit-vector form per channel): for a
    /// surface S = K_fx whose rows are already torques (an LQ gain), the layer gain k/Φ = 1
    /// reproduces u = −K_fx inside the layer. The reaching condition then needs GB ≻ 0 (checked).
    pub fn unit_vector(surface: MultiSurface, gain: Vec<f64>, switching: Switching) -> Result<Self, SmcError> {
        let mut law = Self::new(surface, gain, switching)?;
        let gb = law.surface.G() * &law.surface.B;
        let sym = (&gb + gb.transpose()) * 0.5;
        let min = sym.symmetric_eigen().eigenvalues.min();
        if !(min > 0.0) {
            return Err(SmcError::NoControlAuthority { value: min, tolerance: 0.0 });
        }
        law.decoupling = DMatrix::identity(law.gain.len(), law.gain.len());
        Ok(law)
    }
    /// (GB)⁻¹, or I for [`Self::unit_vector`].
    pub fn decoupling(&self) -> &DMatrix<f64> {
        &self.decoupling
    }
    /// u(x) into `u` (length m), and S into `s` (length m).
    pub fn control_into(&self, x: &[f64], s: &mut [f64], u: &mut [f64]) -> Result<(), SmcError> {
        self.surface.s_into(x, s)?;
        if u.len() != s.len() {
            return Err(SmcError::Shape { name: "u", expected: s.len(), found: u.len() });
        }
        if s.len() > 16 {
            return Err(SmcError::Shape { name: "channels", expected: 16, found: s.len() });
        }
        let mut v = [0.0; 16];
        let v = &mut v[..s.len()];
        for i in 0..s.len() {
            v[i] = -self.gain[i] * self.switching.apply(s[i]);
        }
        for (i, o) in u.iter_mut().enumerate() {
            *o = (0..v.len()).map(|j| self.decoupling[(i, j)] * v[j]).sum();
        }
        Ok(())
    }
    /// The surface.
    pub fn surface(&self) -> &MultiSurface {
        &self.surface
    }
    /// k per channel.
    pub fn gain(&self) -> &[f64] {
        &self.gain
    }
    /// The switching function.
    pub fn switching(&self) -> Switching {
        self.switching
    }
}

/// Super-twisting per channel, integrated at the sample time.
#[derive(Debug, Clone, PartialEq)]
pub struct MultiSuperTwisting {
    surface: MultiSurface,
    k1: f64,
    k2: f64,
    v: Vec<f64>,
    decouple: bool,
}

impl MultiSuperTwisting {
    /// Gains for a per-channel perturbation with |ḋ| ≤ `bound` (Levant's condition checked, as the single-input law).
    pub fn new(surface: MultiSurface, k1: f64, k2: f64, bound: f64) -> Result<Self, SmcError> {
        for (name, v) in [("k1", k1), ("k2", k2)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SmcError::InvalidParameter { name, value: v, expected: "a finite value > 0" });
            }
        }
        if !(bound.is_finite() && bound >= 0.0) {
            return Err(SmcError::InvalidParameter { name: "bound", value: bound, expected: "a finite value >= 0" });
        }
        if !(k2 > bound && k1 * k1 >= 4.0 * bound * (k2 + bound) / (k2 - bound)) {
            return Err(SmcError::SuperTwistingGains { k1, k2, bound });
        }
        let m = surface.channels();
        Ok(Self { surface, k1, k2, v: vec![0.0; m], decouple: true })
    }
    /// Without the (GB)⁻¹ decoupling (see [`MultiReachingLaw::unit_vector`]).
    pub fn unit_vector(surface: MultiSurface, k1: f64, k2: f64, bound: f64) -> Result<Self, SmcError> {
        let mut law = Self::new(surface, k1, k2, bound)?;
        law.decouple = false;
        Ok(law)
    }
    /// u(x) into `u`, S into `s`, advancing the integral states by `dt`.
    pub fn control_into(&mut self, x: &[f64], dt: f64, s: &mut [f64], u: &mut [f64]) -> Result<(), SmcError> {
        self.surface.s_into(x, s)?;
        if u.len() != s.len() {
            return Err(SmcError::Shape { name: "u", expected: s.len(), found: u.len() });
        }
        if !(dt.is_finite() && dt >= 0.0) {
            return Err(SmcError::InvalidParameter { name: "dt", value: dt, expected: "a finite step >= 0" });
        }
        let mut w = [0.0; 16];
        if s.len() > 16 {
            return Err(SmcError::Shape { name: "channels", expected: 16, found: s.len() });
        }
        let w = &mut w[..s.len()];
        for i in 0..s.len() {
            let sg = Switching::Sign.apply(s[i]);
            w[i] = -self.k1 * s[i].abs().sqrt() * sg + self.v[i];
            self.v[i] -= self.k2 * sg * dt;
        }
        if self.decouple {
            self.surface.decouple(w, u);
        } else {
            u.copy_from_slice(w);
        }
        Ok(())
    }
    /// Resets the integral states.
    pub fn reset(&mut self) {
        self.v.iter_mut().for_each(|v| *v = 0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plant() -> (DMatrix<f64>, DMatrix<f64>) {
        // Two decoupled double integrators.
        let a = DMatrix::from_row_slice(4, 4, &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(4, 2, &[0.0, 0.0, 0.0, 0.0, 1.0, 0.5, 0.0, 2.0]);
        (a, b)
    }

    #[test]
    fn decoupled_reaching_drives_each_channel_to_its_surface() {
        let (a, b) = plant();
        // S_i = λ x_i + ẋ_i: sliding motion ẋ_i = −λx_i, eigenvalues −λ (twice).
        let lam = 2.0;
        let g = DMatrix::from_row_slice(2, 4, &[lam, 0.0, 1.0, 0.0, 0.0, lam, 0.0, 1.0]);
        let surface = MultiSurface::new(g, a.clone(), b.clone()).unwrap();
        let ev = surface.sliding_motion_eigenvalues();
        for (re, im) in &ev {
            assert!((re + lam).abs() < 1e-10 && im.abs() < 1e-10, "{ev:?}");
        }
        let law = MultiReachingLaw::new(surface, vec![3.0, 3.0], Switching::Saturation { width: 0.05 }).unwrap();
        // Euler at 1e-4 s for 5 s from x = [1, −1, 0, 0].
        let mut x = [1.0, -1.0, 0.0, 0.0];
        let (mut s, mut u) = ([0.0; 2], [0.0; 2]);
        for _ in 0..50_000 {
            law.control_into(&x, &mut s, &mut u).unwrap();
            let dx = [x[2], x[3], b[(2, 0)] * u[0] + b[(2, 1)] * u[1], b[(3, 0)] * u[0] + b[(3, 1)] * u[1]];
            for i in 0..4 {
                x[i] += 1e-4 * dx[i];
            }
        }
        // Reaching in |S(0)|/k ≈ 0.7 s, then e^{−2(5 − 0.7)} ≈ 2e-4 of the position: 1e-3.
        assert!(x[0].abs() < 1e-3 && x[1].abs() < 1e-3, "{x:?}");
    }

    #[test]
    fn no_authority_and_shapes_are_errors() {
        let (a, b) = plant();
        // G orthogonal to B's range: GB = 0.
        let g = DMatrix::from_row_slice(2, 4, &[1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
        assert!(matches!(MultiSurface::new(g, a.clone(), b.clone()), Err(SmcError::NoControlAuthority { .. })));
        let g = DMatrix::from_row_slice(1, 4, &[1.0, 0.0, 1.0, 0.0]);
        assert!(matches!(MultiSurface::new(g, a.clone(), b.clone()), Err(SmcError::Shape { name: "G (rows)", .. })));
        let g = DMatrix::from_row_slice(2, 4, &[2.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 1.0]);
        let s = MultiSurface::new(g, a, b).unwrap();
        let mut out = [0.0; 2];
        assert!(s.s_into(&[0.0; 3], &mut out).is_err());
        assert!(MultiReachingLaw::new(s.clone(), vec![1.0], Switching::Sign).is_err());
        assert!(MultiReachingLaw::new(s.clone(), vec![1.0, f64::NAN], Switching::Sign).is_err());
        assert!(MultiSuperTwisting::new(s, 1.0, 0.5, 1.0).is_err());
    }

    /// S = [2x₁ + ẋ₁, 2x₂ + ẋ₂] on [`plant`]: GB = [[1, 0.5], [0, 2]], (GB)⁻¹ = [[1, −0.25], [0, 0.5]].
    fn surface() -> MultiSurface {
        let (a, b) = plant();
        MultiSurface::new(DMatrix::from_row_slice(2, 4, &[2.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 1.0]), a, b).unwrap()
    }

    /// At x = [1, −1, 0.5, 1]: S = [2.5, −1]. The expected values below are exact in binary or
    /// one square root; 1e-15 is a few roundings of these O(1) sums.
    const X: [f64; 4] = [1.0, -1.0, 0.5, 1.0];
    const TOL: f64 = 1e-15;

    #[test]
    fn surface_values_and_accessors() {
        let s = surface();
        assert_eq!((s.channels(), s.n_states()), (2, 4));
        let mut out = [0.0; 2];
        s.s_into(&X, &mut out).unwrap();
        assert_eq!(out, [2.5, -1.0]);
        assert_eq!(s.G()[(1, 3)], 1.0);
        assert_eq!(s.gb_inverse().as_slice(), &[1.0, 0.0, -0.25, 0.5]);
        // σ(GB)² are the eigenvalues of GBᵀGB = [[1, 0.5], [0.5, 4.25]]: (5.25 ± √11.5625)/2.
        let (hi, lo) = ((5.25 + 11.5625f64.sqrt()) / 2.0, (5.25 - 11.5625f64.sqrt()) / 2.0);
        approx::assert_relative_eq!(s.reciprocal_condition(), (lo / hi).sqrt(), max_relative = 1e-14);
        let ev = s.sliding_motion_eigenvalues();
        assert_eq!(ev.len(), 2);
        for (re, im) in &ev {
            approx::assert_abs_diff_eq!(*re, -2.0, epsilon = 1e-12);
            approx::assert_abs_diff_eq!(*im, 0.0, epsilon = 1e-12);
        }
        assert!(matches!(s.s_into(&X, &mut [0.0; 3]), Err(SmcError::Shape { name: "out", expected: 2, found: 3 })));
        assert!(matches!(s.s_into(&X[..3], &mut out), Err(SmcError::Shape { name: "x", expected: 4, found: 3 })));
    }

    #[test]
    fn every_bad_design_is_named() {
        let (a, b) = plant();
        let g = DMatrix::from_row_slice(2, 4, &[2.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 1.0]);
        let shape = |r: Result<MultiSurface, SmcError>, n: &str| matches!(r, Err(SmcError::Shape { name, .. }) if name == n);
        assert!(shape(MultiSurface::new(g.clone(), DMatrix::zeros(4, 3), b.clone()), "A (columns)"));
        assert!(shape(MultiSurface::new(g.clone(), a.clone(), DMatrix::zeros(3, 2)), "B (rows)"));
        assert!(shape(MultiSurface::new(DMatrix::zeros(0, 4), a.clone(), DMatrix::zeros(4, 0)), "B (columns)"));
        assert!(shape(MultiSurface::new(DMatrix::zeros(2, 3), a.clone(), b.clone()), "G (columns)"));
        let mut bad = b.clone();
        bad[(2, 0)] = f64::INFINITY;
        assert!(matches!(MultiSurface::new(g.clone(), a.clone(), bad), Err(SmcError::InvalidParameter { .. })));
        // σ_min/σ_max of GB = diag(1, δ) is δ: 1e-11 is refused, 1e-9 accepted (the bound is 1e-10).
        let gi = DMatrix::from_row_slice(2, 4, &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        let diag = |d: f64| DMatrix::from_row_slice(4, 2, &[0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, d]);
        assert!(matches!(MultiSurface::new(gi.clone(), a.clone(), diag(1e-11)), Err(SmcError::NoControlAuthority { .. })));
        approx::assert_relative_eq!(
            MultiSurface::new(gi.clone(), a.clone(), diag(1e-9)).unwrap().reciprocal_condition(),
            1e-9,
            max_relative = 1e-12
        );
        assert!(matches!(MultiSurface::new(DMatrix::zeros(2, 4), a.clone(), b.clone()), Err(SmcError::NoControlAuthority { .. })));
        // The unit-vector law needs GB ≻ 0: GB = diag(1, −1) is invertible but not positive.
        let s = MultiSurface::new(gi, a, diag(-1.0)).unwrap();
        assert!(MultiReachingLaw::new(s.clone(), vec![1.0, 1.0], Switching::Sign).is_ok());
        assert!(matches!(MultiReachingLaw::unit_vector(s, vec![1.0, 1.0], Switching::Sign), Err(SmcError::NoControlAuthority { .. })));
        assert!(MultiReachingLaw::new(surface(), vec![1.0, 0.0], Switching::Sign).is_err());
        assert!(MultiReachingLaw::new(surface(), vec![1.0, 1.0], Switching::Tanh { width: 0.0 }).is_err());
        for (k1, k2, l, name) in [(0.0, 1.0, 0.0, "k1"), (1.0, f64::NAN, 0.0, "k2"), (1.0, 1.0, -1.0, "bound")] {
            assert!(matches!(MultiSuperTwisting::new(surface(), k1, k2, l), Err(SmcError::InvalidParameter { name: n, .. }) if n == name));
        }
        // Levant with L = 1, k2 = 5: k1² ≥ 4·6/4 = 6.
        assert!(matches!(MultiSuperTwisting::new(surface(), 2.4, 5.0, 1.0), Err(SmcError::SuperTwistingGains { .. })));
        assert!(MultiSuperTwisting::new(surface(), 2.45, 5.0, 1.0).is_ok());
    }

    #[test]
    fn reaching_laws_by_value() {
        let law = MultiReachingLaw::new(surface(), vec![3.0, 4.0], Switching::Sign).unwrap();
        assert_eq!((law.gain(), law.switching()), (&[3.0, 4.0][..], Switching::Sign));
        assert_eq!(law.surface().channels(), 2);
        assert_eq!(law.decoupling(), law.surface().gb_inverse());
        let (mut s, mut u) = ([0.0; 2], [0.0; 2]);
        law.control_into(&X, &mut s, &mut u).unwrap();
        // v = −k ∘ sgn S = [−3, 4]; u = (GB)⁻¹v = [−3 − 1, 2] (GBu = v).
        assert_eq!((s, u), ([2.5, -1.0], [-4.0, 2.0]));
        let sat = MultiReachingLaw::new(surface(), vec![3.0, 4.0], Switching::Saturation { width: 5.0 }).unwrap();
        sat.control_into(&X, &mut s, &mut u).unwrap();
        assert_eq!(u, [-1.5 - 0.2, 0.4]); // v = [−1.5, 0.8]
        let unit = MultiReachingLaw::unit_vector(surface(), vec![3.0, 4.0], Switching::Sign).unwrap();
        assert_eq!(unit.decoupling(), &DMatrix::<f64>::identity(2, 2));
        unit.control_into(&X, &mut s, &mut u).unwrap();
        assert_eq!(u, [-3.0, 4.0]);
        assert!(matches!(law.control_into(&X, &mut s, &mut [0.0; 3]), Err(SmcError::Shape { name: "u", .. })));
    }

    #[test]
    fn complex_sliding_modes_are_kept_and_the_zero_dropped() {
        // A triple integrator with S = 4x₁ + x₂ + x₃: on S = 0 the motion is ẍ₁ + ẋ₁ + 4x₁ = 0,
        // eigenvalues −1/2 ± i√15/2; the equivalent-control matrix adds the zero across S,
        // which is the one dropped (the smallest in modulus, not in any other order).
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(3, 1, &[0.0, 0.0, 1.0]);
        let s = MultiSurface::new(DMatrix::from_row_slice(1, 3, &[4.0, 1.0, 1.0]), a, b).unwrap();
        let ev = s.sliding_motion_eigenvalues();
        assert_eq!(ev.len(), 2, "{ev:?}");
        for (re, im) in &ev {
            approx::assert_abs_diff_eq!(*re, -0.5, epsilon = 1e-12);
            approx::assert_abs_diff_eq!(im.abs(), 15f64.sqrt() / 2.0, epsilon = 1e-12);
        }
    }

    #[test]
    fn sixteen_channels_and_no_more() {
        for (m, ok) in [(16, true), (17, false)] {
            let surface = MultiSurface::new(DMatrix::identity(m, m), DMatrix::zeros(m, m), DMatrix::identity(m, m)).unwrap();
            let x = vec![1.0; m];
            let (mut s, mut u) = (vec![0.0; m], vec![0.0; m]);
            let law = MultiReachingLaw::new(surface.clone(), vec![2.0; m], Switching::Sign).unwrap();
            assert_eq!(law.control_into(&x, &mut s, &mut u).is_ok(), ok, "{m} channels");
            let mut st = MultiSuperTwisting::new(surface, 1.0, 1.0, 0.0).unwrap();
            assert_eq!(st.control_into(&x, 0.1, &mut s, &mut u).is_ok(), ok, "{m} channels");
            if ok {
                assert_eq!(u, vec![-1.0; m]);
            }
        }
    }

    #[test]
    fn super_twisting_by_value() {
        let mut st = MultiSuperTwisting::new(surface(), 3.0, 5.0, 1.0).unwrap();
        let (mut s, mut u) = ([0.0; 2], [0.0; 2]);
        // w = −k1 |S|^½ sgn S + v = [−3√2.5, 3] with v = 0; then v = −k2 sgn S · dt = [−0.5, 0.5].
        let r = 3.0 * 2.5f64.sqrt();
        st.control_into(&X, 0.1, &mut s, &mut u).unwrap();
        approx::assert_abs_diff_eq!(u[0], -r - 0.75, epsilon = TOL);
        approx::assert_abs_diff_eq!(u[1], 1.5, epsilon = TOL);
        st.control_into(&X, 0.1, &mut s, &mut u).unwrap();
        let w = [-r - 0.5, 3.5];
        approx::assert_abs_diff_eq!(u[0], w[0] - 0.25 * w[1], epsilon = TOL);
        approx::assert_abs_diff_eq!(u[1], 0.5 * w[1], epsilon = TOL);
        // A refused step leaves v alone: at S = 0 (x = 0) u = (GB)⁻¹v with v = [−1, 1].
        assert!(matches!(st.control_into(&X, -0.1, &mut s, &mut u), Err(SmcError::InvalidParameter { name: "dt", .. })));
        assert!(st.control_into(&X, f64::INFINITY, &mut s, &mut u).is_err());
        assert!(matches!(st.control_into(&X, 0.1, &mut s, &mut [0.0; 1]), Err(SmcError::Shape { name: "u", .. })));
        st.control_into(&[0.0; 4], 0.0, &mut s, &mut u).unwrap();
        assert_eq!(u, [-1.0 - 0.25, 0.5]);
        st.reset();
        st.control_into(&[0.0; 4], 0.0, &mut s, &mut u).unwrap();
        assert_eq!(u, [0.0, 0.0]);
        let mut unit = MultiSuperTwisting::unit_vector(surface(), 3.0, 5.0, 1.0).unwrap();
        unit.control_into(&X, 0.1, &mut s, &mut u).unwrap();
        assert_eq!(u, [-r, 3.0]);
    }
}
