//! The assumed-modes model (1) of the paper: M, D, S, the full-order dynamics and its energy.

use crate::error::ModelError;
use crate::modes::{Mode, ShapeValues, characteristic_roots};
use crate::params::{ArmParams, Nonlinearity};
use crate::quadrature::CompositeRule;
use crate::sim::Plant;
use nalgebra::{DMatrix, DVector};

/// Quadrature panels over [0, L] and points per panel. With ≤ 20 modes the integrands
/// φ_iφ_j oscillate at most ~2·63/(2π) ≈ 20 times over the link; 64 panels × 12 points
/// integrate them to round-off (checked by the orthonormality tests at 1e-12).
const PANELS: usize = 64;
const POINTS: usize = 12;

/// Modal integrals of one arm (DESIGN.md §3), all in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct ModalIntegrals {
    /// ∫ρφ_i dx \[kg\].
    pub int_rho_phi: Vec<f64>,
    /// ∫ρxφ_i dx \[kg m\].
    pub int_rho_x_phi: Vec<f64>,
    /// Modal mass matrix ∫ρφφᵀ + m_pφ_Lφ_Lᵀ + J_pφ'_Lφ'_Lᵀ (the identity up to quadrature error).
    pub mass: DMatrix<f64>,
    /// Modal stiffness ∫EIφ''φ''ᵀ (diag(ω²) up to quadrature error).
    pub stiffness: DMatrix<f64>,
    /// φ_i(L).
    pub phi_tip: Vec<f64>,
    /// φ_i'(L) \[1/m\].
    pub dphi_tip: Vec<f64>,
}

/// The full-order model (1) of a one-link flexible arm with N clamped-mass modes.
///
/// State x = [θ, q_1..q_N, θ̇, q̇_1..q̇_N]; input τ \[N m\] at the hub.
/// [ J_t + δqᵀNq , mᵀ ; m , I ] [θ̈ ; q̈] + [0 ; Dq] + [S1 ; S2] = [τ ; 0],
/// with δ = 1 only for [`Nonlinearity::Full`]. The mode block of M is exactly I and D = diag(ω²)
/// because the modes are the clamped-mass eigenfunctions normalised to unit modal mass.
#[derive(Debug, Clone)]
pub struct ArmModel {
    params: ArmParams,
    modes: Vec<Mode>,
    integrals: ModalIntegrals,
    total_inertia: f64,
    /// Coupling m_i = ∫ρxφ_i + m_pLφ_i(L) + J_pφ_i'(L).
    coupling: Vec<f64>,
    /// N = ∫ρφφᵀ + m_pφ_Lφ_Lᵀ, row-major.
    centrifugal: Vec<f64>,
    omega2: Vec<f64>,
    damping: Vec<f64>,
    /// m·m, for the Schur-complement solve of the acceleration.
    coupling_sq: f64,
}

impl ArmModel {
    /// Builds the modes and modal integrals of `params`.
    pub fn new(params: &ArmParams) -> Result<Self, ModelError> {
        let n = params.n_modes();
        let (l, rho, ei) = (params.length_m(), params.density_kg_per_m(), params.flexural_rigidity_n_m2());
        let (mp, jp) = (params.payload_kg(), params.payload_inertia_kg_m2());
        let (mu, j) = (params.mass_ratio(), params.inertia_ratio());
        let roots = characteristic_roots(n, mu, j)?;
        let mut modes: Vec<Mode> = roots.iter().map(|&lam| Mode::new(lam, l, ei, rho, mu, j)).collect();
        let rule = CompositeRule::new(PANELS, POINTS);
        // Normalise to unit modal mass.
        for mode in &mut modes {
            let tip = mode.eval(l);
            let int: f64 = rule.nodes.iter().zip(&rule.weights).map(|(&xi, &w)| w * mode.eval(xi * l).phi.powi(2)).sum();
            let mass = rho * l * int + mp * tip.phi.powi(2) + jp * tip.d1.powi(2);
            mode.rescale(1.0 / mass.sqrt());
        }
        let values: Vec<Vec<ShapeValues>> = modes.iter().map(|mode| rule.nodes.iter().map(|&xi| mode.eval(xi * l)).collect()).collect();
        let tips: Vec<ShapeValues> = modes.iter().map(|m| m.eval(l)).collect();
        let quad = |f: &dyn Fn(usize) -> f64| -> f64 { rule.weights.iter().enumerate().map(|(k, w)| w * f(k)).sum::<f64>() };
        let int_rho_phi: Vec<f64> = (0..n).map(|i| rho * l * quad(&|k| values[i][k].phi)).collect();
        let int_rho_x_phi: Vec<f64> = (0..n).map(|i| rho * l * l * quad(&|k| rule.nodes[k] * values[i][k].phi)).collect();
        let mut mass = DMatrix::zeros(n, n);
        let mut stiffness = DMatrix::zeros(n, n);
        let mut centrifugal = vec![0.0; n * n];
        for a in 0..n {
            for b in 0..n {
                let rpp = rho * l * quad(&|k| values[a][k].phi * values[b][k].phi);
                let tip_mass = mp * tips[a].phi * tips[b].phi;
                mass[(a, b)] = rpp + tip_mass + jp * tips[a].d1 * tips[b].d1;
                stiffness[(a, b)] = ei * l * quad(&|k| values[a][k].d2 * values[b][k].d2);
                centrifugal[a * n + b] = rpp + tip_mass;
            }
        }
        let coupling: Vec<f64> = (0..n).map(|i| int_rho_x_phi[i] + mp * l * tips[i].phi + jp * tips[i].d1).collect();
        let omega2: Vec<f64> = modes.iter().map(|m| m.omega_rad_s().powi(2)).collect();
        let zeta = params.damping_ratio();
        let damping = modes.iter().map(|m| 2.0 * zeta * m.omega_rad_s()).collect();
        let coupling_sq = coupling.iter().map(|c| c * c).sum();
        let integrals = ModalIntegrals {
            int_rho_phi,
            int_rho_x_phi,
            mass,
            stiffness,
            phi_tip: tips.iter().map(|t| t.phi).collect(),
            dphi_tip: tips.iter().map(|t| t.d1).collect(),
        };
        tracing::debug!(n_modes = n, ?roots, "built clamped-mass modes");
        Ok(Self {
            total_inertia: params.total_inertia_kg_m2(),
            params: params.clone(),
            modes,
            integrals,
            coupling,
            centrifugal,
            omega2,
            damping,
            coupling_sq,
        })
    }

    /// The parameters this model was built from.
    pub fn params(&self) -> &ArmParams {
        &self.params
    }
    /// Number of modes N.
    pub fn n_modes(&self) -> usize {
        self.modes.len()
    }
    /// Number of states 2(1 + N).
    pub fn n_states(&self) -> usize {
        2 * (1 + self.modes.len())
    }
    /// The clamped-mass modes.
    pub fn modes(&self) -> &[Mode] {
        &self.modes
    }
    /// Clamped-mass natural frequencies ω_i \[rad/s\].
    pub fn omegas_rad_s(&self) -> Vec<f64> {
        self.modes.iter().map(Mode::omega_rad_s).collect()
    }
    /// The modal integrals.
    pub fn integrals(&self) -> &ModalIntegrals {
        &self.integrals
    }
    /// J_t \[kg m²\].
    pub fn total_inertia_kg_m2(&self) -> f64 {
        self.total_inertia
    }
    /// Rigid-flexible coupling vector m (the M12 block).
    pub fn coupling(&self) -> &[f64] {
        &self.coupling
    }
    /// The centrifugal matrix N = ∫ρφφᵀ + m_pφ_Lφ_Lᵀ.
    pub fn centrifugal_matrix(&self) -> DMatrix<f64> {
        let n = self.n_modes();
        DMatrix::from_row_slice(n, n, &self.centrifugal)
    }

    /// The inertia matrix M(q) of model (1), size (1+N)²; q enters only for [`Nonlinearity::Full`].
    pub fn mass_matrix(&self, q: &[f64]) -> Result<DMatrix<f64>, ModelError> {
        let n = self.n_modes();
        check_len("q", q.len(), n)?;
        let mut m = DMatrix::identity(n + 1, n + 1);
        m[(0, 0)] = self.m11(q);
        for i in 0..n {
            m[(0, i + 1)] = self.coupling[i];
            m[(i + 1, 0)] = self.coupling[i];
        }
        Ok(m)
    }

    /// The stiffness matrix of model (1), blockdiag(0, D) with D = diag(ω_i²).
    pub fn stiffness_matrix(&self) -> DMatrix<f64> {
        let n = self.n_modes();
        let mut k = DMatrix::zeros(n + 1, n + 1);
        for i in 0..n {
            k[(i + 1, i + 1)] = self.omega2[i];
        }
        k
    }

    /// D = diag(ω_i²).
    pub fn modal_stiffness(&self) -> DMatrix<f64> {
        DMatrix::from_diagonal(&DVector::from_vec(self.omega2.clone()))
    }

    /// The nonlinear terms [S1; S2] at state `x` (length 1 + N).
    pub fn nonlinear_terms(&self, x: &[f64]) -> Result<DVector<f64>, ModelError> {
        check_len("x", x.len(), self.n_states())?;
        let n = self.n_modes();
        let mut s = DVector::zeros(n + 1);
        let (q, qd, thd) = (&x[1..=n], &x[n + 2..], x[n + 1]);
        match self.params.nonlinearity() {
            Nonlinearity::SmallDeflection => {}
            Nonlinearity::Paper | Nonlinearity::Full => {
                for i in 0..n {
                    let nq: f64 = (0..n).map(|k| self.centrifugal[i * n + k] * q[k]).sum();
                    s[i + 1] = -thd * thd * nq;
                }
                if self.params.nonlinearity() == Nonlinearity::Full {
                    s[0] = 2.0 * thd * self.quad_form(q, qd);
                }
            }
        }
        Ok(s)
    }

    fn quad_form(&self, a: &[f64], b: &[f64]) -> f64 {
        let n = a.len();
        let mut s = 0.0;
        for i in 0..n {
            let row = &self.centrifugal[i * n..(i + 1) * n];
            s += a[i] * row.iter().zip(b).map(|(r, b)| r * b).sum::<f64>();
        }
        s
    }

    fn m11(&self, q: &[f64]) -> f64 {
        match self.params.nonlinearity() {
            Nonlinearity::Full => self.total_inertia + self.quad_form(q, q),
            _ => self.total_inertia,
        }
    }

    /// Kinetic energy ½[θ̇ q̇ᵀ] M(q) [θ̇; q̇] \[J\].
    pub fn kinetic_energy(&self, x: &[f64]) -> Result<f64, ModelError> {
        check_len("x", x.len(), self.n_states())?;
        let n = self.n_modes();
        let (q, thd, qd) = (&x[1..=n], x[n + 1], &x[n + 2..]);
        let cross: f64 = self.coupling.iter().zip(qd).map(|(m, v)| m * v).sum();
        let modal: f64 = qd.iter().map(|v| v * v).sum();
        Ok(0.5 * (self.m11(q) * thd * thd + 2.0 * thd * cross + modal))
    }

    /// Potential (strain) energy ½qᵀDq \[J\].
    pub fn potential_energy(&self, x: &[f64]) -> Result<f64, ModelError> {
        check_len("x", x.len(), self.n_states())?;
        let n = self.n_modes();
        Ok(0.5 * x[1..=n].iter().zip(&self.omega2).map(|(q, w2)| w2 * q * q).sum::<f64>())
    }

    /// Tip deflection w(L) = Σφ_i(L)q_i \[m\], in the frame rotating with the hub.
    pub fn tip_deflection(&self, x: &[f64]) -> Result<f64, ModelError> {
        check_len("x", x.len(), self.n_states())?;
        Ok(self.integrals.phi_tip.iter().zip(&x[1..=self.n_modes()]).map(|(p, q)| p * q).sum())
    }

    /// Deflection w(x) at `x_m` along the link for the modal coordinates `q`.
    pub fn deflection_at(&self, x_m: f64, q: &[f64]) -> Result<f64, ModelError> {
        check_len("q", q.len(), self.n_modes())?;
        Ok(self.modes.iter().zip(q).map(|(m, q)| m.eval(x_m).phi * q).sum())
    }

    /// Projects the deflection w = Σφ_j^{from} q_j of another model of the same link (e.g. before a
    /// payload change) onto this model's modes in this model's mass inner product:
    /// q_i = ∫ρφ_i w dx + m_pφ_i(L)w(L) + J_pφ_i'(L)w'(L). Exact when w lies in the span of these
    /// modes, the mass-norm best approximation otherwise. Use it for q and for q̇ alike.
    pub fn project_deflection(&self, from: &ArmModel, q_from: &[f64]) -> Result<Vec<f64>, ModelError> {
        check_len("q_from", q_from.len(), from.n_modes())?;
        if (self.params.length_m() - from.params.length_m()).abs() > 1e-12 * self.params.length_m() {
            return Err(ModelError::InvalidParameter {
                name: "from.length_m",
                value: from.params.length_m(),
                expected: "the same link length as this model",
            });
        }
        let l = self.params.length_m();
        let rho = self.params.density_kg_per_m();
        let (mp, jp) = (self.params.payload_kg(), self.params.payload_inertia_kg_m2());
        let rule = CompositeRule::new(PANELS, POINTS);
        let w = |x: f64| -> (f64, f64) {
            from.modes.iter().zip(q_from).fold((0.0, 0.0), |(a, b), (m, q)| {
                let v = m.eval(x);
                (a + v.phi * q, b + v.d1 * q)
            })
        };
        let (wl, dwl) = w(l);
        Ok(self
            .modes
            .iter()
            .map(|m| {
                let int: f64 = rule.nodes.iter().zip(&rule.weights).map(|(&xi, &wt)| wt * m.eval(xi * l).phi * w(xi * l).0).sum();
                let tip = m.eval(l);
                rho * l * int + mp * tip.phi * wl + jp * tip.d1 * dwl
            })
            .collect())
    }

    /// First-order dynamics ẋ = f(x, τ), allocation-free. `x` and `dx` have length 2(1+N).
    ///
    /// The acceleration is solved by the Schur complement of the identity mode block:
    /// θ̈ = (f_θ − mᵀf_q)/(M11 − mᵀm), q̈ = f_q − mθ̈, exact for the block structure of M.
    ///
    /// # Panics
    /// If `x` or `dx` do not have length 2(1+N) (an internal invariant of the simulator, which
    /// checks the sizes once at its entry).
    #[track_caller]
    #[inline(always)]
    pub fn dynamics(&self, x: &[f64], torque: f64, dx: &mut [f64]) {
        let n = self.modes.len();
        assert!(x.len() == 2 * (n + 1) && dx.len() == 2 * (n + 1), "state and derivative lengths must be 2(1 + N)");
        // Fixed-size kernels for the common mode counts (fully unrolled), a general one otherwise.
        // Dispatched on the slice length (= 2(1 + N) by the assertion): a caller whose length is a
        // compile-time constant (the simulator's stack-array RK4) gets the kernel inlined with
        // the dispatch folded away.
        match x.len() / 2 - 1 {
            1 => self.dynamics_n::<1>(x, torque, dx),
            2 => self.dynamics_n::<2>(x, torque, dx),
            3 => self.dynamics_n::<3>(x, torque, dx),
            4 => self.dynamics_n::<4>(x, torque, dx),
            _ => self.dynamics_general(x, torque, dx),
        }
    }

    #[inline(always)]
    fn dynamics_n<const N: usize>(&self, x: &[f64], torque: f64, dx: &mut [f64]) {
        // One length check per slice, then constant-index access the compiler can unroll.
        let x: &[f64] = &x[..2 * N + 2];
        let dx: &mut [f64] = &mut dx[..2 * N + 2];
        let omega2: &[f64; N] = self.omega2[..N].try_into().expect("N modes");
        let damping: &[f64; N] = self.damping[..N].try_into().expect("N modes");
        let coupling: &[f64; N] = self.coupling[..N].try_into().expect("N modes");
        let cf = &self.centrifugal[..N * N];
        let q: [f64; N] = std::array::from_fn(|i| x[1 + i]);
        let qd: [f64; N] = std::array::from_fn(|i| x[N + 2 + i]);
        let thd = x[N + 1];
        let nl = self.params.config().nonlinearity;
        // Every sum starts from its first term, not from 0.0: 0.0 + a is not a no-op in IEEE
        // arithmetic (−0.0), so a zero start costs an instruction per sum in this hot kernel.
        let (mut nq, mut qnq, mut qdnq) = ([0.0f64; N], 0.0, 0.0);
        if nl != Nonlinearity::SmallDeflection {
            for i in 0..N {
                let mut v = cf[i * N] * q[0];
                for k in 1..N {
                    v += cf[i * N + k] * q[k];
                }
                nq[i] = v;
            }
            qnq = q[0] * nq[0];
            qdnq = qd[0] * nq[0];
            for i in 1..N {
                qnq += q[i] * nq[i];
                qdnq += qd[i] * nq[i];
            }
        }
        let (s1, m11, scale2) = match nl {
            Nonlinearity::SmallDeflection => (0.0, self.total_inertia, 0.0),
            Nonlinearity::Paper => (0.0, self.total_inertia, thd * thd),
            Nonlinearity::Full => (2.0 * thd * qdnq, self.total_inertia + qnq, thd * thd),
        };
        let fq: [f64; N] = std::array::from_fn(|i| scale2 * nq[i] - (omega2[i] * q[i] + damping[i] * qd[i]));
        let mut mf = coupling[0] * fq[0];
        for i in 1..N {
            mf += coupling[i] * fq[i];
        }
        // The reciprocal of the Schur complement depends on q only, so the out-of-order core
        // computes it while θ̇ and q̇ of this RK4 stage are still arriving: the division leaves the
        // stage-to-stage dependency chain (which a multiplication replaces) at the cost of one
        // extra rounding (θ̈ to 1.5 ulp instead of 0.5).
        let inv_schur = 1.0 / (m11 - self.coupling_sq);
        let thdd = (torque - s1 - mf) * inv_schur;
        dx[0] = thd;
        for i in 0..N {
            dx[1 + i] = qd[i];
            dx[N + 2 + i] = fq[i] - coupling[i] * thdd;
        }
        dx[N + 1] = thdd;
    }

    fn dynamics_general(&self, x: &[f64], torque: f64, dx: &mut [f64]) {
        let n = self.modes.len();
        let (q, rest) = x[1..].split_at(n);
        let (thd, qd) = (rest[0], &rest[1..]);
        let nl = self.params.config().nonlinearity;
        // Nq once (N symmetric): S2 = −θ̇²Nq, qᵀNq = q·Nq, qᵀNq̇ = q̇·Nq.
        let mut nq_buf = [0.0f64; crate::params::MAX_MODES];
        let nq = &mut nq_buf[..n];
        let (mut qnq, mut qdnq) = (0.0, 0.0);
        if nl != Nonlinearity::SmallDeflection {
            for i in 0..n {
                let row = &self.centrifugal[i * n..(i + 1) * n];
                let v: f64 = row.iter().zip(q).map(|(r, q)| r * q).sum();
                nq[i] = v;
                qnq += q[i] * v;
                qdnq += qd[i] * v;
            }
        }
        let (s1, m11, scale2) = match nl {
            Nonlinearity::SmallDeflection => (0.0, self.total_inertia, 0.0),
            Nonlinearity::Paper => (0.0, self.total_inertia, thd * thd),
            Nonlinearity::Full => (2.0 * thd * qdnq, self.total_inertia + qnq, thd * thd),
        };
        dx[..=n].copy_from_slice(&x[n + 1..]);
        let mut mf = 0.0;
        let acc = &mut dx[n + 2..];
        for i in 0..n {
            let fq = -self.omega2[i] * q[i] - self.damping[i] * qd[i] + scale2 * nq[i];
            acc[i] = fq;
            mf += self.coupling[i] * fq;
        }
        let thdd = (torque - s1 - mf) / (m11 - self.coupling_sq);
        for i in 0..n {
            acc[i] -= self.coupling[i] * thdd;
        }
        dx[n + 1] = thdd;
    }
}

impl Plant for ArmModel {
    fn n_states(&self) -> usize {
        ArmModel::n_states(self)
    }
    fn n_inputs(&self) -> usize {
        1
    }
    #[inline(always)]
    fn derivative(&self, _t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
        self.dynamics(x, u[0], dx);
    }
}

pub(crate) fn check_len(name: &'static str, found: usize, expected: usize) -> Result<(), ModelError> {
    if found == expected { Ok(()) } else { Err(ModelError::ShapeMismatch { name, expected, found }) }
}
