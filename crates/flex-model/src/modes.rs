//! Clamped-mass assumed modes (DESIGN.md §3).
//!
//! The eigenproblem EIφ'''' = ρω²φ on [0, L] with φ(0) = φ'(0) = 0,
//! EIφ''(L) = J_pω²φ'(L) and EIφ'''(L) = −m_pω²φ(L). With λ = βL, ω = β²√(EI/ρ),
//! μ = m_p/(ρL) and j = J_p/(ρL³) its characteristic equation is
//!
//! 1 + cos λ cosh λ + μλ(cos λ sinh λ − sin λ cosh λ) − jλ³(sin λ cosh λ + cos λ sinh λ)
//! + μjλ⁴(1 − cos λ cosh λ) = 0.
//!
//! Numerically the equation is evaluated divided by cosh λ (same roots, no overflow) and the
//! mode shape φ = A(cosh βx − cos βx) + B(sinh βx − sin βx) is carried in the exponential form
//! φ = p̃e^{β(x−L)} + m e^{−βx} − A cos βx − B sin βx, with A = p̃e^{−λ} + m, B = p̃e^{−λ} − m,
//! which stays accurate for high modes where A ≈ −B and cosh − sinh cancels catastrophically.

use crate::error::ModelError;

/// The characteristic function of the clamped-mass beam divided by cosh λ.
///
/// Same roots as the polynomial-trigonometric form in the module docs, bounded for large λ.
pub fn characteristic(lambda: f64, mass_ratio: f64, inertia_ratio: f64) -> f64 {
    let (s, c) = lambda.sin_cos();
    let th = lambda.tanh();
    let sech = 1.0 / lambda.cosh();
    let (mu, j) = (mass_ratio, inertia_ratio);
    sech + c + mu * lambda * (c * th - s) - j * lambda.powi(3) * (s + c * th) + mu * j * lambda.powi(4) * (sech - c)
}

/// Grid step of the bracketing search. Consecutive roots are ≳ 2 apart for a point mass (they
/// interlace with the clamped-pinned roots); a large mass *and* inertia (μ = j = 100) bring the
/// two payload modes down to λ ≈ 0.3 and 0.6, still 30 grid steps apart. The integration tests
/// compare against a 100× finer scan for μ, j ≤ 100.
const GRID_STEP: f64 = 0.01;

/// The first `n` positive roots λ_1 < … < λ_n of [`characteristic`], by bracketing on a fine
/// grid and bisection to full double precision.
pub fn characteristic_roots(n: usize, mass_ratio: f64, inertia_ratio: f64) -> Result<Vec<f64>, ModelError> {
    let f = |l: f64| characteristic(l, mass_ratio, inertia_ratio);
    // Root k lies below (k + 1)π for every μ, j (it is bracketed by the clamped-free root above).
    let lambda_max = (n as f64 + 2.0) * std::f64::consts::PI;
    let mut roots = Vec::with_capacity(n);
    let mut a = 1e-6;
    let mut fa = f(a);
    while roots.len() < n && a < lambda_max {
        let b = a + GRID_STEP;
        let fb = f(b);
        if fa == 0.0 {
            roots.push(a);
        } else if fa.signum() != fb.signum() {
            roots.push(bisect(&f, a, b, fa));
        }
        a = b;
        fa = fb;
    }
    if roots.len() < n {
        return Err(ModelError::RootsNotFound { found: roots.len(), requested: n, lambda_max });
    }
    Ok(roots)
}

fn bisect(f: &impl Fn(f64) -> f64, mut a: f64, mut b: f64, mut fa: f64) -> f64 {
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        let fm = f(m);
        if fm == 0.0 {
            return m;
        }
        if fm.signum() == fa.signum() {
            a = m;
            fa = fm;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

/// Values of a mode shape and its first three x-derivatives at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShapeValues {
    /// φ(x).
    pub phi: f64,
    /// φ'(x) \[1/m\].
    pub d1: f64,
    /// φ''(x) \[1/m²\].
    pub d2: f64,
    /// φ'''(x) \[1/m³\].
    pub d3: f64,
}

/// One clamped-mass mode, normalised to unit modal mass with φ''(0) > 0 (DESIGN.md §2).
#[derive(Debug, Clone, PartialEq)]
pub struct Mode {
    lambda: f64,
    beta: f64,
    omega: f64,
    length: f64,
    // Coefficients of the exponential form (see module docs), already scaled.
    pt: f64,
    m: f64,
    a: f64,
    b: f64,
}

impl Mode {
    /// Builds the mode of root `lambda`; `scale` = 1 gives the un-normalised shape.
    pub(crate) fn new(lambda: f64, length: f64, ei: f64, rho: f64, mu: f64, j: f64) -> Self {
        let e = (-lambda).exp();
        let (s, c) = lambda.sin_cos();
        let l3 = j * lambda.powi(3);
        let ml = mu * lambda;
        let r11 = 1.0 + e * (c + s) - l3 * (1.0 + e * (s - c));
        let r12 = e + (c - s) - l3 * (-e + s + c);
        let r21 = 1.0 + e * (c - s) + ml * (1.0 - e * (c + s));
        let r22 = -e - (s + c) + ml * (e - (c - s));
        // Null vector from the row of larger norm (the other is then dependent at a root).
        let (pt, m) = if r11.hypot(r12) >= r21.hypot(r22) { (r12, -r11) } else { (r22, -r21) };
        let beta = lambda / length;
        let omega = beta * beta * (ei / rho).sqrt();
        let mut mode = Self { lambda, beta, omega, length, pt, m, a: pt * e + m, b: pt * e - m };
        if mode.eval(0.0).d2 < 0.0 {
            mode.rescale(-1.0);
        }
        mode
    }

    pub(crate) fn rescale(&mut self, k: f64) {
        self.pt *= k;
        self.m *= k;
        self.a *= k;
        self.b *= k;
    }

    /// λ_i = β_iL, the root of the characteristic equation.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }
    /// β_i \[1/m\].
    pub fn beta(&self) -> f64 {
        self.beta
    }
    /// Clamped-mass natural frequency ω_i \[rad/s\].
    pub fn omega_rad_s(&self) -> f64 {
        self.omega
    }

    /// φ and its derivatives at `x_m` ∈ [0, L].
    pub fn eval(&self, x_m: f64) -> ShapeValues {
        let xi = x_m / self.length;
        let e1 = (self.lambda * (xi - 1.0)).exp();
        let e2 = (-self.lambda * xi).exp();
        let (s, c) = (self.lambda * xi).sin_cos();
        let (pe, me) = (self.pt * e1, self.m * e2);
        let (ac, as_, bc, bs) = (self.a * c, self.a * s, self.b * c, self.b * s);
        let b = self.beta;
        ShapeValues {
            phi: pe + me - ac - bs,
            d1: b * (pe - me + as_ - bc),
            d2: b * b * (pe + me + ac + bs),
            d3: b * b * b * (pe - me - as_ + bc),
        }
    }
}

/// Natural frequencies \[Hz\] from the eigenvalues ω² of a symmetric (mass-normalised) stiffness,
/// in the order given.
///
/// A free (rigid-body) mode has ω² = 0, which round-off turns into a tiny value of either sign:
/// |ω²| at or below 1e-9 of the largest |ω²| reads as 0. A squared frequency more negative than
/// that is not round-off (an indefinite stiffness or mass) and is an error, never clamped.
///
/// # Errors
/// `InvalidParameter { name: "omega_squared" }` with the offending value.
pub fn frequencies_hz_of_squared(omega_squared: &[f64]) -> Result<Vec<f64>, ModelError> {
    let scale = omega_squared.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    omega_squared
        .iter()
        .map(|&v| {
            if !v.is_finite() || v < -1e-9 * scale {
                Err(ModelError::InvalidParameter {
                    name: "omega_squared",
                    value: v,
                    expected: "a finite squared frequency >= 0 (a positive semidefinite stiffness over a positive definite mass)",
                })
            } else {
                Ok(v.max(0.0).sqrt() / (2.0 * std::f64::consts::PI))
            }
        })
        .collect()
}

#[cfg(test)]
mod squared_frequency_tests {
    use super::*;

    #[test]
    fn round_off_of_a_rigid_mode_is_zero_and_a_negative_stiffness_is_an_error() {
        let two_pi = 2.0 * std::f64::consts::PI;
        let f = frequencies_hz_of_squared(&[-1e-12, two_pi * two_pi]).expect("round-off");
        assert_eq!(f[0], 0.0);
        assert!((f[1] - 1.0).abs() < 1e-15);
        assert!(frequencies_hz_of_squared(&[-1e-3, 1.0]).is_err());
        assert!(frequencies_hz_of_squared(&[f64::NAN, 1.0]).is_err());
    }
}
