//! ε, the slow and fast subsystems and the state maps.

use crate::DecomposeError;
use flex_model::{ArmModel, ArmState, SlowState};
use nalgebra::{DMatrix, DVector};

/// The slow (rigid) subsystem of eq. (11): ẋ^s = A^s x^s + B^s τ^s, x^s = [e_1, e_2].
#[derive(Debug, Clone, PartialEq)]
pub struct SlowSubsystem {
    /// A^s = [[0, 1], [0, 0]].
    pub A: DMatrix<f64>,
    /// B^s = [0; G], G = H11 − H12H22⁻¹H21 = 1/J_t.
    pub B: DMatrix<f64>,
}

/// The fast (boundary-layer) subsystem of eqs. (8)/(30) in fast time ξ = t/√ε:
/// dx^f/dξ = A^f x^f + B^f τ^f, x^f = [z_1^f; z_2^f] = [z − z^s; √ε ż], 2N states.
#[derive(Debug, Clone, PartialEq)]
pub struct FastSubsystem {
    /// A^f = [[0, I], [−H22D̃, 0]].
    pub A: DMatrix<f64>,
    /// B^f = [0; H21].
    pub B: DMatrix<f64>,
}

/// The singular-perturbation decomposition of one arm (DESIGN.md §4).
#[derive(Debug, Clone)]
pub struct Decomposition {
    epsilon: f64,
    n_modes: usize,
    h: DMatrix<f64>,
    d: DVector<f64>,
    centrifugal: DMatrix<f64>,
    /// Whether any entry of N is non-zero (S2 ≠ 0), set once.
    has_centrifugal: bool,
    slow_gain: f64,
    /// H22⁻¹H21 (N).
    h22_inv_h21: DVector<f64>,
    rigid_coupling: DVector<f64>,
    slow: SlowSubsystem,
    fast: FastSubsystem,
}

impl Decomposition {
    /// Decomposes an arm model (M at q = 0, D = diag(ω²), N for the quasi-static S2 term).
    pub fn new(model: &ArmModel) -> Result<Self, DecomposeError> {
        let n = model.n_modes();
        let mass = model.mass_matrix(&vec![0.0; n])?;
        let d = model.modal_stiffness().diagonal();
        let nl = model.params().nonlinearity();
        let centrifugal = if nl == flex_model::Nonlinearity::SmallDeflection { DMatrix::zeros(n, n) } else { model.centrifugal_matrix() };
        Self::from_matrices(&mass, &d, &centrifugal)
    }

    /// Decomposes from the matrices of model (1): `mass` (1+N)², the modal stiffnesses
    /// `stiffness` (N, diagonal of D), and the centrifugal matrix N (N×N; zeros for S = 0).
    pub fn from_matrices(mass: &DMatrix<f64>, stiffness: &DVector<f64>, centrifugal: &DMatrix<f64>) -> Result<Self, DecomposeError> {
        let n = stiffness.len();
        if n == 0 {
            return Err(DecomposeError::NoModes);
        }
        let shape = |name, m: &DMatrix<f64>, r, c| {
            if m.nrows() == r && m.ncols() == c {
                Ok(())
            } else {
                Err(DecomposeError::Shape { name, expected_rows: r, expected_cols: c, found_rows: m.nrows(), found_cols: m.ncols() })
            }
        };
        shape("mass", mass, n + 1, n + 1)?;
        shape("centrifugal", centrifugal, n, n)?;
        let min_stiffness = stiffness.iter().copied().fold(f64::INFINITY, f64::min);
        let epsilon = 1.0 / min_stiffness;
        if !(epsilon.is_finite() && epsilon > 0.0) || stiffness.iter().any(|v| !v.is_finite()) {
            return Err(DecomposeError::InvalidEpsilon { epsilon, min_stiffness });
        }
        let lu = mass.clone().lu();
        let h = lu.try_inverse().ok_or(DecomposeError::Singular { name: "M", pivot: 0.0 })?;
        if h.iter().any(|v| !v.is_finite()) {
            return Err(DecomposeError::Singular { name: "M", pivot: 0.0 });
        }
        let h22 = h.view((1, 1), (n, n)).into_owned();
        let h21 = h.view((1, 0), (n, 1)).column(0).into_owned();
        let h22_lu = h22.clone().lu();
        let pivot = min_abs_pivot(&h22_lu);
        if !(pivot > 1e-13 * h22.norm()) {
            return Err(DecomposeError::Singular { name: "H22", pivot });
        }
        let h22_inv_h21 = h22_lu.solve(&h21).ok_or(DecomposeError::Singular { name: "H22", pivot })?;
        let h12 = h.view((0, 1), (1, n)).into_owned();
        let slow_gain = h[(0, 0)] - (h12 * &h22_inv_h21)[(0, 0)];
        let slow =
            SlowSubsystem { A: DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]), B: DMatrix::from_row_slice(2, 1, &[0.0, slow_gain]) };
        let d_tilde = DMatrix::from_diagonal(&(stiffness * epsilon));
        let mut af = DMatrix::zeros(2 * n, 2 * n);
        af.view_mut((0, n), (n, n)).copy_from(&DMatrix::identity(n, n));
        af.view_mut((n, 0), (n, n)).copy_from(&(-(&h22 * &d_tilde)));
        let mut bf = DMatrix::zeros(2 * n, 1);
        bf.view_mut((n, 0), (n, 1)).copy_from(&h21);
        Ok(Self {
            epsilon,
            n_modes: n,
            h,
            d: stiffness.clone(),
            centrifugal: centrifugal.clone(),
            has_centrifugal: centrifugal.iter().any(|v| *v != 0.0),
            slow_gain,
            h22_inv_h21,
            rigid_coupling: DVector::from_fn(n, |i, _| mass[(0, 1 + i)] / mass[(0, 0)]),
            slow,
            fast: FastSubsystem { A: af, B: bf },
        })
    }

    /// ε = 1/min eig(D) \[s²\].
    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }
    /// N.
    pub fn n_modes(&self) -> usize {
        self.n_modes
    }
    /// H = M⁻¹ at q = 0.
    pub fn H(&self) -> &DMatrix<f64> {
        &self.h
    }
    /// D̃ = εD (diagonal).
    pub fn d_tilde(&self) -> DVector<f64> {
        &self.d * self.epsilon
    }
    /// G = H11 − H12H22⁻¹H21 (equals 1/J_t).
    pub fn slow_gain(&self) -> f64 {
        self.slow_gain
    }
    /// c = M_θθ⁻¹M_θq at q = 0 (N): the rigid-body angle ψ = θ + cᵀq of the linearised arm obeys
    /// M_θθ ψ̈ = τ exactly, whatever the modes do (the first row of M q̈ + Dq = [τ, 0]ᵀ; damping
    /// and the centrifugal term neglected). M_θθ = 1/G is the slow subsystem's inertia.
    pub fn rigid_body_coupling(&self) -> &DVector<f64> {
        &self.rigid_coupling
    }

    /// The slow subsystem (11).
    pub fn slow(&self) -> &SlowSubsystem {
        &self.slow
    }
    /// The fast subsystem (30).
    pub fn fast(&self) -> &FastSubsystem {
        &self.fast
    }

    /// Quasi-steady z^s of eq. (4) for slow torque τ^s and hub rate θ̇ (which enters through
    /// S2 = −θ̇²Nq; S1 vanishes on the slow manifold because q̇ = 0 there):
    /// (D̃ − εθ̇²N) z^s = H22⁻¹H21 τ^s.
    pub fn quasi_steady_z(&self, slow_torque: f64, theta_dot: f64) -> Result<DVector<f64>, DecomposeError> {
        let mut z = DVector::zeros(self.n_modes);
        self.quasi_steady_z_into(slow_torque, theta_dot, z.as_mut_slice())?;
        Ok(z)
    }

    /// [`Self::quasi_steady_z`] written into `out` (length N) without allocating: the N×N solve
    /// is done by Gaussian elimination with partial pivoting on the stack (N ≤ 20). For the
    /// per-sample use of a controller.
    ///
    /// # Errors
    /// [`DecomposeError::Shape`] for an `out` of the wrong length, [`DecomposeError::InvalidParameter`]
    /// for a non-finite τ^s or θ̇, or a z^s that overflows (|τ^s| near the f64 range).
    #[inline]
    pub fn quasi_steady_z_into(&self, slow_torque: f64, theta_dot: f64, out: &mut [f64]) -> Result<(), DecomposeError> {
        for (name, v) in [("slow_torque", slow_torque), ("theta_dot", theta_dot)] {
            if !v.is_finite() {
                return Err(DecomposeError::InvalidParameter { name, value: v, expected: "a finite value" });
            }
        }
        self.quasi_steady_unchecked(slow_torque, theta_dot, out)?;
        finite_out("z^s", out)
    }

    fn quasi_steady_unchecked(&self, slow_torque: f64, theta_dot: f64, out: &mut [f64]) -> Result<(), DecomposeError> {
        let n = self.n_modes;
        if out.len() != n {
            return Err(DecomposeError::Shape { name: "out", expected_rows: n, expected_cols: 1, found_rows: out.len(), found_cols: 1 });
        }
        let eps = self.epsilon;
        if theta_dot == 0.0 || !self.has_centrifugal {
            for i in 0..n {
                out[i] = self.h22_inv_h21[i] * slow_torque / (self.d[i] * eps);
            }
            return Ok(());
        }
        let w2 = eps * theta_dot * theta_dot;
        if n <= 2 {
            // Closed form for the paper's N ≤ 2 (the per-sample hot path of the composite loop).
            let c = &self.centrifugal;
            let a11 = self.d[0] * eps - c[(0, 0)] * w2;
            let b1 = self.h22_inv_h21[0] * slow_torque;
            if n == 1 {
                if !(a11.abs() > 1e-12) {
                    return Err(DecomposeError::Singular {
                        name: "D̃ − εθ̇²N (centrifugal stiffening has cancelled the stiffness)",
                        pivot: a11.abs(),
                    });
                }
                out[0] = b1 / a11;
                return Ok(());
            }
            let (a12, a21) = (-c[(0, 1)] * w2, -c[(1, 0)] * w2);
            let a22 = self.d[1] * eps - c[(1, 1)] * w2;
            let b2 = self.h22_inv_h21[1] * slow_torque;
            let det = a11 * a22 - a12 * a21;
            if !(det.abs() > 1e-12 * (a11.abs() * a22.abs()).max(1e-300)) {
                return Err(DecomposeError::Singular {
                    name: "D̃ − εθ̇²N (centrifugal stiffening has cancelled the stiffness)",
                    pivot: det.abs(),
                });
            }
            out[0] = (b1 * a22 - a12 * b2) / det;
            out[1] = (a11 * b2 - a21 * b1) / det;
            return Ok(());
        }
        // Stack storage sized for the common small N (no 3 KB zeroing per call), the maximum otherwise.
        let mut small = [0.0f64; 16];
        let mut large;
        let a: &mut [f64] = if n * n <= small.len() {
            &mut small[..n * n]
        } else {
            large = [0.0f64; flex_model::MAX_MODES * flex_model::MAX_MODES];
            &mut large[..n * n]
        };
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = -self.centrifugal[(i, j)] * w2;
            }
            a[i * n + i] += self.d[i] * eps;
            out[i] = self.h22_inv_h21[i] * slow_torque;
        }
        for k in 0..n {
            let p = (k..n).max_by(|&i, &j| a[i * n + k].abs().total_cmp(&a[j * n + k].abs())).unwrap_or(k);
            if p != k {
                for j in 0..n {
                    a.swap(k * n + j, p * n + j);
                }
                out.swap(k, p);
            }
            let piv = a[k * n + k];
            if !(piv.abs() > 1e-12) {
                return Err(DecomposeError::Singular {
                    name: "D̃ − εθ̇²N (centrifugal stiffening has cancelled the stiffness)",
                    pivot: piv.abs(),
                });
            }
            for i in k + 1..n {
                let f = a[i * n + k] / piv;
                for j in k..n {
                    a[i * n + j] -= f * a[k * n + j];
                }
                out[i] -= f * out[k];
            }
        }
        for k in (0..n).rev() {
            let mut v = out[k];
            for j in k + 1..n {
                v -= a[k * n + j] * out[j];
            }
            out[k] = v / a[k * n + k];
        }
        Ok(())
    }

    /// [`Self::fast_state`] written into `out` (length 2N) without allocating.
    #[inline]
    pub fn fast_state_into(&self, x: &[f64], slow_torque: f64, out: &mut DVector<f64>) -> Result<(), DecomposeError> {
        let st = self.check_state(x)?;
        let n = self.n_modes;
        if out.len() != 2 * n {
            return Err(DecomposeError::Shape {
                name: "out",
                expected_rows: 2 * n,
                expected_cols: 1,
                found_rows: out.len(),
                found_cols: 1,
            });
        }
        let (zpart, vpart) = out.as_mut_slice().split_at_mut(n);
        self.quasi_steady_z_into(slow_torque, st.hub_rate(), zpart)?;
        let inv_sqrt = 1.0 / self.epsilon.sqrt();
        for i in 0..n {
            zpart[i] = st.q[i] / self.epsilon - zpart[i];
            vpart[i] = st.q_dot[i] * inv_sqrt;
        }
        finite_out("x^f", out.as_slice())
    }

    /// Slow state x^s = [θ − θ_d, θ̇ − θ̇_d] of a full state x = [θ, q, θ̇, q̇].
    #[inline]
    pub fn slow_state(&self, x: &[f64], theta_d: f64, theta_dot_d: f64) -> Result<[f64; 2], DecomposeError> {
        let xs = SlowState::of(&self.check_state(x)?, theta_d, theta_dot_d).to_array();
        finite_out("x^s (θ − θ_d, θ̇ − θ̇_d)", &xs)?;
        Ok(xs)
    }

    /// Fast state x^f = [z − z^s; √ε ż] (z = q/ε) of a full state under slow torque τ^s.
    pub fn fast_state(&self, x: &[f64], slow_torque: f64) -> Result<DVector<f64>, DecomposeError> {
        let mut xf = DVector::zeros(2 * self.n_modes);
        self.fast_state_into(x, slow_torque, &mut xf)?;
        Ok(xf)
    }

    /// Reconstruction q ≈ ε(z^s + z_1^f) of eq. (9).
    pub fn reconstruct_q(&self, zs: &DVector<f64>, xf: &DVector<f64>) -> Result<DVector<f64>, DecomposeError> {
        let n = self.n_modes;
        if zs.len() != n || xf.len() != 2 * n {
            return Err(DecomposeError::Shape {
                name: "z^s / x^f",
                expected_rows: n,
                expected_cols: 2 * n,
                found_rows: zs.len(),
                found_cols: xf.len(),
            });
        }
        let q = DVector::from_fn(n, |i, _| self.epsilon * (zs[i] + xf[i]));
        finite_out("q", q.as_slice())?;
        Ok(q)
    }

    /// The view of a full state x = [θ, q, θ̇, q̇] of this decomposition's arm, with finite entries.
    #[inline]
    fn check_state<'a>(&self, x: &'a [f64]) -> Result<ArmState<'a>, DecomposeError> {
        let len = 2 * (self.n_modes + 1);
        if x.len() != len {
            return Err(DecomposeError::Shape { name: "x", expected_rows: len, expected_cols: 1, found_rows: x.len(), found_cols: 1 });
        }
        if let Some(v) = x.iter().find(|v| !v.is_finite()) {
            return Err(DecomposeError::InvalidParameter { name: "x (state)", value: *v, expected: "finite entries" });
        }
        Ok(ArmState::one_link(x, self.n_modes)?)
    }
}

/// A result computed from finite data that overflowed (or met NaN in the data) is an error.
#[inline]
fn finite_out(name: &'static str, v: &[f64]) -> Result<(), DecomposeError> {
    match v.iter().find(|v| !v.is_finite()) {
        Some(bad) => Err(DecomposeError::InvalidParameter { name, value: *bad, expected: "finite entries (the inputs overflow this map)" }),
        None => Ok(()),
    }
}

fn min_abs_pivot(lu: &nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>) -> f64 {
    let u = lu.u();
    (0..u.nrows()).map(|i| u[(i, i)].abs()).fold(f64::INFINITY, f64::min)
}
