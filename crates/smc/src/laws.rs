//! Sliding surfaces, switching functions and the fast control laws.

use crate::SmcError;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// |GB| must exceed this times ‖G‖‖B‖.
const AUTHORITY_TOL: f64 = 1e-10;

/// A computed value that overflowed (a finite state whose products are not) is an error, never
/// an infinite or NaN control.
#[inline]
fn finite_result(name: &'static str, v: f64) -> Result<f64, SmcError> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(SmcError::InvalidParameter { name, value: v, expected: "a finite result (the state overflows the law)" })
    }
}

fn finite_positive(name: &'static str, v: f64) -> Result<f64, SmcError> {
    if v.is_finite() && v > 0.0 { Ok(v) } else { Err(SmcError::InvalidParameter { name, value: v, expected: "a finite value > 0" }) }
}

/// The switching function sw(s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Switching {
    /// sgn(s) (sgn(0) = 0).
    Sign,
    /// sat(s/Φ) with boundary-layer width Φ > 0.
    Saturation {
        /// Φ.
        width: f64,
    },
    /// tanh(s/Φ).
    Tanh {
        /// Φ.
        width: f64,
    },
}

impl Switching {
    /// Checks the width.
    pub fn validate(&self) -> Result<(), SmcError> {
        match *self {
            Switching::Sign => Ok(()),
            Switching::Saturation { width } | Switching::Tanh { width } => finite_positive("width", width).map(|_| ()),
        }
    }
    /// sw(s).
    #[inline]
    pub fn apply(&self, s: f64) -> f64 {
        match *self {
            Switching::Sign => {
                if s > 0.0 {
                    1.0
                } else if s < 0.0 {
                    -1.0
                } else {
                    0.0
                }
            }
            Switching::Saturation { width } => (s / width).clamp(-1.0, 1.0),
            Switching::Tanh { width } => (s / width).tanh(),
        }
    }
}

/// A sliding surface s = Gx over a fast model (A, B) with one input.
#[derive(Debug, Clone, PartialEq)]
pub struct SlidingSurface {
    G: DVector<f64>,
    A: DMatrix<f64>,
    B: DVector<f64>,
    gb: f64,
    /// AᵀG, so that GAx = (AᵀG)·x costs one dot product.
    ga: DVector<f64>,
}

impl SlidingSurface {
    /// Builds the surface; errors if sizes mismatch, entries are not finite, or GB ≈ 0.
    pub fn new(G: DVector<f64>, A: DMatrix<f64>, B: DVector<f64>) -> Result<Self, SmcError> {
        let n = A.nrows();
        if A.ncols() != n {
            return Err(SmcError::Shape { name: "A (columns)", expected: n, found: A.ncols() });
        }
        if G.len() != n {
            return Err(SmcError::Shape { name: "G", expected: n, found: G.len() });
        }
        if B.len() != n {
            return Err(SmcError::Shape { name: "B", expected: n, found: B.len() });
        }
        if let Some(v) = G.iter().chain(A.iter()).chain(B.iter()).find(|v| !v.is_finite()) {
            return Err(SmcError::InvalidParameter { name: "G/A/B", value: *v, expected: "finite entries" });
        }
        let gb = G.dot(&B);
        let tol = AUTHORITY_TOL * G.norm() * B.norm();
        if !(gb.abs() > tol) {
            return Err(SmcError::NoControlAuthority { value: gb, tolerance: tol });
        }
        let ga = A.transpose() * &G;
        Ok(Self { G, A, B, gb, ga })
    }
    /// s = Gx.
    ///
    /// # Errors
    /// [`SmcError::Shape`] if x is not of the surface's size, [`SmcError::InvalidParameter`]
    /// if an entry is not finite.
    #[inline]
    pub fn s(&self, x: &DVector<f64>) -> Result<f64, SmcError> {
        self.check_state(x)?;
        finite_result("s = Gx", self.G.dot(x))
    }
    /// Checks that x has the fast state's size and finite entries.
    #[inline]
    pub fn check_state(&self, x: &DVector<f64>) -> Result<(), SmcError> {
        if x.len() != self.G.len() {
            return Err(SmcError::Shape { name: "x (fast state)", expected: self.G.len(), found: x.len() });
        }
        match x.iter().find(|v| !v.is_finite()) {
            Some(v) => Err(SmcError::InvalidParameter { name: "x (fast state)", value: *v, expected: "finite entries" }),
            None => Ok(()),
        }
    }
    /// G.
    pub fn G(&self) -> &DVector<f64> {
        &self.G
    }
    /// GB.
    pub fn gb(&self) -> f64 {
        self.gb
    }
    /// GAx.
    ///
    /// # Errors
    /// As [`Self::s`].
    pub fn ga_x(&self, x: &DVector<f64>) -> Result<f64, SmcError> {
        self.check_state(x)?;
        finite_result("GAx", self.ga.dot(x))
    }
    /// A.
    pub fn A(&self) -> &DMatrix<f64> {
        &self.A
    }
    /// B.
    pub fn B(&self) -> &DVector<f64> {
        &self.B
    }
}

/// Eigenvalues (re, im) of the equivalent-control sliding motion ẋ = (I − B(GB)⁻¹G)A x on s = 0:
/// one is always 0 (the direction s itself); the others are the sliding dynamics. For the
/// paper's velocity-only G on the arm, more zeros appear: the positions are not regulated.
pub fn sliding_motion_eigenvalues(surface: &SlidingSurface) -> Vec<(f64, f64)> {
    let n = surface.A.nrows();
    let proj = DMatrix::identity(n, n) - &surface.B * surface.G.transpose() / surface.gb;
    (proj * &surface.A).complex_eigenvalues().iter().map(|z| (z.re, z.im)).collect()
}

/// The paper's law (32): u = −(GB)⁻¹[GAx + (η + G·F) sw(s)].
#[derive(Debug, Clone, PartialEq)]
pub struct PaperLaw {
    surface: SlidingSurface,
    eta: f64,
    gf: f64,
    switching: Switching,
}

impl PaperLaw {
    /// The paper's parameters for a 2-mode fast state: G = [0 0 0.5 1], η = 0.5, F = [0 0 50 50].
    pub fn paper_parameters() -> (DVector<f64>, f64, DVector<f64>) {
        (DVector::from_vec(vec![0.0, 0.0, 0.5, 1.0]), 0.5, DVector::from_vec(vec![0.0, 0.0, 50.0, 50.0]))
    }
    /// Builds the law; η > 0, F of the state's size, a valid switching function.
    pub fn new(surface: SlidingSurface, eta: f64, F: &DVector<f64>, switching: Switching) -> Result<Self, SmcError> {
        finite_positive("eta", eta)?;
        switching.validate()?;
        if F.len() != surface.G.len() {
            return Err(SmcError::Shape { name: "F", expected: surface.G.len(), found: F.len() });
        }
        let gf = surface.G.dot(F);
        if !gf.is_finite() {
            return Err(SmcError::InvalidParameter { name: "F", value: gf, expected: "finite entries" });
        }
        Ok(Self { surface, eta, gf, switching })
    }
    /// u(x).
    ///
    /// # Errors
    /// As [`SlidingSurface::s`].
    pub fn control(&self, x: &DVector<f64>) -> Result<f64, SmcError> {
        self.control_and_s(x).map(|(u, _)| u)
    }
    /// (u(x), s(x)) from one check of x and one evaluation of s.
    ///
    /// # Errors
    /// As [`SlidingSurface::s`].
    pub fn control_and_s(&self, x: &DVector<f64>) -> Result<(f64, f64), SmcError> {
        let s = self.surface.s(x)?;
        let ga_x = finite_result("GAx", self.surface.ga.dot(x))?;
        Ok((finite_result("u", -(ga_x + (self.eta + self.gf) * self.switching.apply(s)) / self.surface.gb)?, s))
    }
    /// The surface.
    pub fn surface(&self) -> &SlidingSurface {
        &self.surface
    }
}

/// The corrected fast law: u = −(GB)⁻¹ k sw(s), k = η + G·F, without the GAx term.
///
/// It vanishes on the slow manifold (x = 0 ⇒ s = 0), so τ^s keeps charge of tracking; with
/// sat(s/Φ) it is, inside the boundary layer, the linear feedback u = −(k/(ΦGB))s: for the arm's
/// velocity-weighted G, modal velocity feedback, which damps the modes.
#[derive(Debug, Clone, PartialEq)]
pub struct ReachingLaw {
    surface: SlidingSurface,
    gain: f64,
    switching: Switching,
}

impl ReachingLaw {
    /// Builds the law with switching gain k > 0.
    pub fn new(surface: SlidingSurface, gain: f64, switching: Switching) -> Result<Self, SmcError> {
        finite_positive("gain", gain)?;
        switching.validate()?;
        Ok(Self { surface, gain, switching })
    }
    /// Boundary-layer width Φ = k/ω_r that gives the reaching bandwidth ω_r (in the model's
    /// time unit) inside the layer, where GBu = −(k/Φ)s so that ṡ ≈ −ω_r s.
    pub fn width_for_bandwidth(gain: f64, bandwidth: f64) -> Result<f64, SmcError> {
        finite_positive("gain", gain)?;
        finite_positive("bandwidth", bandwidth)?;
        Ok(gain / bandwidth)
    }
    /// u(x).
    ///
    /// # Errors
    /// As [`SlidingSurface::s`].
    pub fn control(&self, x: &DVector<f64>) -> Result<f64, SmcError> {
        self.control_and_s(x).map(|(u, _)| u)
    }
    /// (u(x), s(x)) from one check of x and one evaluation of s.
    ///
    /// # Errors
    /// As [`SlidingSurface::s`].
    #[inline]
    pub fn control_and_s(&self, x: &DVector<f64>) -> Result<(f64, f64), SmcError> {
        let s = self.surface.s(x)?;
        Ok((finite_result("u", -self.gain * self.switching.apply(s) / self.surface.gb)?, s))
    }
    /// The switching function (its boundary-layer width Φ for sat and tanh).
    pub fn switching(&self) -> Switching {
        self.switching
    }
    /// The surface.
    pub fn surface(&self) -> &SlidingSurface {
        &self.surface
    }
}

/// Super-twisting: u = (GB)⁻¹[−k1|s|^½ sgn(s) + v], v̇ = −k2 sgn(s), integrated at the sample time.
#[derive(Debug, Clone, PartialEq)]
pub struct SuperTwisting {
    surface: SlidingSurface,
    k1: f64,
    k2: f64,
    v: f64,
}

impl SuperTwisting {
    /// Gains k1, k2 for a perturbation with |ḋ| ≤ `bound` (L): Levant's condition
    /// k2 > L, k1² ≥ 4L(k2 + L)/(k2 − L) is checked.
    pub fn new(surface: SlidingSurface, k1: f64, k2: f64, bound: f64) -> Result<Self, SmcError> {
        finite_positive("k1", k1)?;
        finite_positive("k2", k2)?;
        if !(bound.is_finite() && bound >= 0.0) {
            return Err(SmcError::InvalidParameter { name: "bound", value: bound, expected: "a finite value >= 0" });
        }
        if !(k2 > bound && k1 * k1 >= 4.0 * bound * (k2 + bound) / (k2 - bound)) {
            return Err(SmcError::SuperTwistingGains { k1, k2, bound });
        }
        Ok(Self { surface, k1, k2, v: 0.0 })
    }
    /// u(x), advancing the integral state by `dt` (explicit Euler of v̇ = −k2 sgn s).
    ///
    /// # Errors
    /// As [`SlidingSurface::s`]; [`SmcError::InvalidParameter`] if dt is negative or not
    /// finite. The integral state is not advanced then.
    pub fn control(&mut self, x: &DVector<f64>, dt: f64) -> Result<f64, SmcError> {
        self.control_and_s(x, dt).map(|(u, _)| u)
    }
    /// (u(x), s(x)) from one check of x and one evaluation of s, advancing v by `dt`.
    ///
    /// # Errors
    /// As [`Self::control`].
    pub fn control_and_s(&mut self, x: &DVector<f64>, dt: f64) -> Result<(f64, f64), SmcError> {
        if !(dt >= 0.0 && dt.is_finite()) {
            return Err(SmcError::InvalidParameter { name: "dt", value: dt, expected: "a finite step >= 0" });
        }
        let s = self.surface.s(x)?;
        let sg = Switching::Sign.apply(s);
        let u = finite_result("u", (-self.k1 * s.abs().sqrt() * sg + self.v) / self.surface.gb)?;
        let v = finite_result("v (super-twisting integral state)", self.v - self.k2 * sg * dt)?;
        self.v = v;
        Ok((u, s))
    }
    /// Resets the integral state.
    pub fn reset(&mut self) {
        self.v = 0.0;
    }
    /// The surface.
    pub fn surface(&self) -> &SlidingSurface {
        &self.surface
    }
}

#[cfg(test)]
mod tests {
    //! Hand-computed values on ẋ = [[0, 1], [−2, −3]]x + [0, 2]u with s = [2, 1]x (GB = 2, so a
    //! law that multiplies by GB instead of dividing differs by 4×; AᵀG = [−2, −1]). At
    //! x = [1, 2]: s = 4, GAx = −4. Every expected value is exact in binary or a library value
    //! (tanh); the tolerance 1e-15 is a few units of rounding of these O(1) sums.
    use super::*;
    use approx::assert_abs_diff_eq;

    const TOL: f64 = 1e-15;

    fn surface() -> SlidingSurface {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -2.0, -3.0]);
        SlidingSurface::new(DVector::from_vec(vec![2.0, 1.0]), a, DVector::from_vec(vec![0.0, 2.0])).unwrap()
    }

    fn x(a: f64, b: f64) -> DVector<f64> {
        DVector::from_vec(vec![a, b])
    }

    #[test]
    fn switching_functions_by_value() {
        assert_eq!(Switching::Sign.apply(3.0), 1.0);
        assert_eq!(Switching::Sign.apply(-1e-300), -1.0);
        assert_eq!(Switching::Sign.apply(0.0), 0.0);
        assert_eq!(Switching::Sign.apply(-0.0), 0.0);
        let sat = Switching::Saturation { width: 2.0 };
        assert_eq!(sat.apply(1.0), 0.5);
        assert_eq!(sat.apply(5.0), 1.0);
        assert_eq!(sat.apply(-5.0), -1.0);
        assert_eq!(Switching::Tanh { width: 4.0 }.apply(2.0), 0.5f64.tanh());
        assert!(Switching::Sign.validate().is_ok());
        assert!(sat.validate().is_ok());
        for w in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            for sw in [Switching::Saturation { width: w }, Switching::Tanh { width: w }] {
                assert!(matches!(sw.validate(), Err(SmcError::InvalidParameter { name: "width", .. })), "{sw:?}");
            }
        }
    }

    #[test]
    fn surface_values_and_accessors() {
        let s = surface();
        assert_eq!(s.s(&x(1.0, 2.0)).unwrap(), 4.0);
        assert_eq!(s.ga_x(&x(1.0, 2.0)).unwrap(), -4.0);
        assert_eq!(s.ga_x(&x(0.0, 1.0)).unwrap(), -1.0);
        assert_eq!(s.gb(), 2.0);
        assert_eq!(s.G().as_slice(), &[2.0, 1.0]);
        assert_eq!(s.A().as_slice(), &[0.0, -2.0, 1.0, -3.0]);
        assert_eq!(s.B().as_slice(), &[0.0, 2.0]);
        // Sliding motion: (I − B G/GB)A = [[0, 1], [0, −2]], eigenvalues 0 and −2.
        let mut ev = sliding_motion_eigenvalues(&s);
        ev.sort_by(|a, b| a.0.total_cmp(&b.0));
        assert_abs_diff_eq!(ev[0].0, -2.0, epsilon = 1e-14);
        assert_abs_diff_eq!(ev[1].0, 0.0, epsilon = 1e-14);
        assert!(ev.iter().all(|e| e.1 == 0.0));
    }

    #[test]
    fn surface_refuses_bad_designs_and_states() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -2.0, -3.0]);
        let (g, b) = (DVector::from_vec(vec![2.0, 1.0]), DVector::from_vec(vec![0.0, 2.0]));
        let shape = |r: Result<SlidingSurface, SmcError>, n: &str| matches!(r, Err(SmcError::Shape { name, .. }) if name == n);
        assert!(shape(SlidingSurface::new(g.clone(), DMatrix::zeros(2, 3), b.clone()), "A (columns)"));
        assert!(shape(SlidingSurface::new(DVector::zeros(3), a.clone(), b.clone()), "G"));
        assert!(shape(SlidingSurface::new(g.clone(), a.clone(), DVector::zeros(3)), "B"));
        let mut bad = a.clone();
        bad[(1, 1)] = f64::NAN;
        assert!(matches!(SlidingSurface::new(g.clone(), bad, b.clone()), Err(SmcError::InvalidParameter { .. })));
        // GB = 0 with a zero G: 0 is not above the tolerance 0.
        assert!(matches!(SlidingSurface::new(DVector::zeros(2), a.clone(), b.clone()), Err(SmcError::NoControlAuthority { .. })));
        // |GB| relative to ‖G‖‖B‖: 1e-11 is refused, 1e-9 accepted (the tolerance is 1e-10).
        let g1 = DVector::from_vec(vec![1.0, 0.0]);
        assert!(matches!(
            SlidingSurface::new(g1.clone(), a.clone(), DVector::from_vec(vec![1e-11, 1.0])),
            Err(SmcError::NoControlAuthority { .. })
        ));
        assert!(SlidingSurface::new(g1.clone(), a.clone(), DVector::from_vec(vec![1e-9, 1.0])).is_ok());
        assert!(SlidingSurface::new(g1, a, DVector::from_vec(vec![-1e-9, 1.0])).is_ok());
        let s = surface();
        assert!(matches!(s.s(&DVector::zeros(3)), Err(SmcError::Shape { name: "x (fast state)", expected: 2, found: 3 })));
        assert!(matches!(s.ga_x(&x(f64::INFINITY, 0.0)), Err(SmcError::InvalidParameter { .. })));
        // Finite state, overflowing products.
        assert!(matches!(s.s(&x(1e308, 1e308)), Err(SmcError::InvalidParameter { name: "s = Gx", .. })));
        assert!(matches!(s.ga_x(&x(1e308, 1e308)), Err(SmcError::InvalidParameter { name: "GAx", .. })));
    }

    #[test]
    fn paper_law_by_value() {
        let f = DVector::from_vec(vec![0.0, 3.0]); // G·F = 3, η + G·F = 3.5.
        let law = PaperLaw::new(surface(), 0.5, &f, Switching::Sign).unwrap();
        // u = −(GAx + 3.5 sw(s))/GB.
        assert_abs_diff_eq!(law.control(&x(1.0, 2.0)).unwrap(), 0.25, epsilon = TOL);
        assert_abs_diff_eq!(law.control(&x(-1.0, -2.0)).unwrap(), -0.25, epsilon = TOL);
        let (u, s) = law.control_and_s(&x(1.0, 2.0)).unwrap();
        assert_abs_diff_eq!(u, 0.25, epsilon = TOL);
        assert_eq!(s, 4.0);
        let sat = PaperLaw::new(surface(), 0.5, &f, Switching::Saturation { width: 8.0 }).unwrap();
        assert_abs_diff_eq!(sat.control(&x(1.0, 2.0)).unwrap(), (4.0 - 1.75) / 2.0, epsilon = TOL);
        let tanh = PaperLaw::new(surface(), 0.5, &f, Switching::Tanh { width: 4.0 }).unwrap();
        assert_abs_diff_eq!(tanh.control(&x(1.0, 2.0)).unwrap(), (4.0 - 3.5 * 1f64.tanh()) / 2.0, epsilon = TOL);
        assert_eq!(law.surface().gb(), 2.0);
        let (g, eta, f) = PaperLaw::paper_parameters();
        assert_eq!((g.as_slice(), eta, f.as_slice()), (&[0.0, 0.0, 0.5, 1.0][..], 0.5, &[0.0, 0.0, 50.0, 50.0][..]));
        for eta in [0.0, -1.0, f64::NAN] {
            assert!(matches!(
                PaperLaw::new(surface(), eta, &x(0.0, 3.0), Switching::Sign),
                Err(SmcError::InvalidParameter { name: "eta", .. })
            ));
        }
        assert!(matches!(PaperLaw::new(surface(), 0.5, &DVector::zeros(3), Switching::Sign), Err(SmcError::Shape { name: "F", .. })));
        assert!(matches!(
            PaperLaw::new(surface(), 0.5, &x(0.0, f64::INFINITY), Switching::Sign),
            Err(SmcError::InvalidParameter { name: "F", .. })
        ));
        assert!(PaperLaw::new(surface(), 0.5, &f, Switching::Tanh { width: 0.0 }).is_err());
        assert!(law.control(&DVector::zeros(1)).is_err());
        // s and GAx finite, u = −(GAx + η)/GB not (GB = 0.5, η = f64::MAX).
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -2.0, -3.0]);
        let weak = SlidingSurface::new(DVector::from_vec(vec![2.0, 1.0]), a, DVector::from_vec(vec![0.0, 0.5])).unwrap();
        let big = PaperLaw::new(weak, f64::MAX, &x(0.0, 0.0), Switching::Sign).unwrap();
        assert!(matches!(big.control(&x(1.0, 0.0)), Err(SmcError::InvalidParameter { name: "u", .. })));
    }

    #[test]
    fn reaching_law_by_value() {
        let law = ReachingLaw::new(surface(), 3.0, Switching::Sign).unwrap();
        assert_eq!(law.control(&x(1.0, 2.0)).unwrap(), -1.5);
        // The composite loop takes u and s together: s = 4 at x = [1, 2].
        assert_eq!(law.control_and_s(&x(1.0, 2.0)).unwrap(), (-1.5, 4.0));
        assert_eq!(law.control(&x(-1.0, 0.0)).unwrap(), 1.5);
        assert_eq!(law.control(&x(1.0, -2.0)).unwrap(), 0.0); // on the surface
        let sat = ReachingLaw::new(surface(), 3.0, Switching::Saturation { width: 8.0 }).unwrap();
        assert_eq!(sat.control(&x(1.0, 2.0)).unwrap(), -0.75);
        assert_eq!(sat.switching(), Switching::Saturation { width: 8.0 });
        assert_eq!(sat.surface().gb(), 2.0);
        assert_eq!(ReachingLaw::width_for_bandwidth(6.0, 2.0).unwrap(), 3.0);
        assert!(matches!(ReachingLaw::width_for_bandwidth(0.0, 2.0), Err(SmcError::InvalidParameter { name: "gain", .. })));
        assert!(matches!(ReachingLaw::width_for_bandwidth(1.0, -2.0), Err(SmcError::InvalidParameter { name: "bandwidth", .. })));
        assert!(matches!(ReachingLaw::new(surface(), f64::NAN, Switching::Sign), Err(SmcError::InvalidParameter { name: "gain", .. })));
        assert!(ReachingLaw::new(surface(), 1.0, Switching::Saturation { width: -1.0 }).is_err());
        assert!(law.control(&x(f64::NAN, 0.0)).is_err());
        // GB = 0.5: u = −k/GB overflows for k = f64::MAX.
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -2.0, -3.0]);
        let weak = SlidingSurface::new(DVector::from_vec(vec![2.0, 1.0]), a, DVector::from_vec(vec![0.0, 0.5])).unwrap();
        let big = ReachingLaw::new(weak, f64::MAX, Switching::Sign).unwrap();
        assert!(matches!(big.control(&x(1.0, 0.0)), Err(SmcError::InvalidParameter { name: "u", .. })));
    }

    #[test]
    fn super_twisting_by_value_and_levant() {
        // L = 1, k2 = 3: k1² ≥ 4·1·4/2 = 8.
        assert!(SuperTwisting::new(surface(), 8f64.sqrt() * (1.0 + 1e-15), 3.0, 1.0).is_ok());
        assert!(matches!(SuperTwisting::new(surface(), 2.8, 3.0, 1.0), Err(SmcError::SuperTwistingGains { .. })));
        assert!(matches!(SuperTwisting::new(surface(), 100.0, 1.0, 1.0), Err(SmcError::SuperTwistingGains { .. })));
        assert!(SuperTwisting::new(surface(), 1e-3, 1e-3, 0.0).is_ok());
        assert!(matches!(SuperTwisting::new(surface(), 0.0, 1.0, 0.0), Err(SmcError::InvalidParameter { name: "k1", .. })));
        assert!(matches!(SuperTwisting::new(surface(), 1.0, -1.0, 0.0), Err(SmcError::InvalidParameter { name: "k2", .. })));
        for b in [-1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(SuperTwisting::new(surface(), 1.0, 1.0, b), Err(SmcError::InvalidParameter { name: "bound", .. })));
        }
        let mut st = SuperTwisting::new(surface(), 3.0, 5.0, 1.0).unwrap();
        // s = 4: u = (−3·2·1 + v)/2 with v = 0, then v = −5·0.1.
        assert_abs_diff_eq!(st.control(&x(1.0, 2.0), 0.1).unwrap(), -3.0, epsilon = TOL);
        assert_abs_diff_eq!(st.control(&x(1.0, 2.0), 0.1).unwrap(), (-6.0 - 0.5) / 2.0, epsilon = TOL);
        // s = −1 (x = [−1, 1]): u = (3·1 + v)/2 with v = −1, then v rises by 0.5.
        let (u, s) = st.control_and_s(&x(-1.0, 1.0), 0.1).unwrap();
        assert_abs_diff_eq!(u, (3.0 - 1.0) / 2.0, epsilon = TOL);
        assert_eq!(s, -1.0);
        assert_abs_diff_eq!(st.control(&x(1.0, -2.0), 0.0).unwrap(), -0.25, epsilon = TOL); // s = 0, v = −0.5
        // A rejected step leaves the integral state alone.
        assert!(matches!(st.control(&x(1.0, 2.0), -0.1), Err(SmcError::InvalidParameter { name: "dt", .. })));
        assert!(st.control(&x(1.0, 2.0), f64::NAN).is_err());
        assert!(st.control(&DVector::zeros(3), 0.1).is_err());
        assert_abs_diff_eq!(st.control(&x(1.0, -2.0), 0.0).unwrap(), -0.25, epsilon = TOL);
        st.reset();
        assert_eq!(st.control(&x(1.0, -2.0), 0.0).unwrap(), 0.0);
        assert_eq!(st.surface().gb(), 2.0);
        // An integral state that would overflow is refused.
        let mut huge = SuperTwisting::new(surface(), 1.0, f64::MAX, 0.0).unwrap();
        assert!(matches!(
            huge.control(&x(1.0, 2.0), 10.0),
            Err(SmcError::InvalidParameter { name: "v (super-twisting integral state)", .. })
        ));
    }
}
