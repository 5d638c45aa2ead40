//! A finite-element model of the same one-link arm (DESIGN.md §13 `[truth] model =
//! "finite-element"`): a second, independent discretisation of the Euler-Bernoulli link.
//!
//! The link is cut into `elements` equal Hermite-cubic beam elements (nodal deflection and slope,
//! consistent mass matrix ρh/420·[156 22h 54 −13h; …], stiffness EI/h³·[12 6h −12 6h; …]),
//! clamped to the hub (w(0) = w'(0) = 0), with the payload as a point mass m_p and rotary inertia
//! J_p on the last node. With w(x) = N(x)ᵀu the Lagrangian is that of the assumed-modes model
//! with the full nonlinear terms ([`crate::Nonlinearity::Full`]) and the shape functions N in
//! place of the modes:
//! [ J_t + uᵀN_cu , mᵀ ; m , M ] [θ̈ ; ü] + [2θ̇uᵀN_cu̇ ; Ku + Du̇ − θ̇²N_cu] = [τ ; 0],
//! M = ∫ρNNᵀ + m_pN_LN_Lᵀ + J_pN'_LN'_Lᵀ, N_c = ∫ρNNᵀ + m_pN_LN_Lᵀ, m = ∫ρxN + m_pLN_L + J_pN'_L,
//! K = ∫EIN''N''ᵀ, J_t = J_h + ρL³/3 + m_pL² + J_p. The [`nonlinearity`](crate::ArmConfig) key
//! is not used (the model is always the full one). With ζ > 0 every clamped FE mode gets 2ζω
//! (D = MΦ diag(2ζω)ΦᵀM, Φ the M-orthonormal clamped modes).
//!
//! State x = [θ, u (2E), θ̇, u̇ (2E)], u = [w_1, w_1', …, w_E, w_E'] (node 0 is the clamp).

use crate::error::ModelError;
use crate::model::{ArmModel, check_len};
use crate::params::ArmParams;
use crate::sim::Plant;
use nalgebra::DMatrix;

/// Largest number of elements (the dynamics run on stack arrays of 2 × this size).
pub const MAX_ELEMENTS: usize = 100;

/// Gauss-Legendre points and weights on [0, 1] (4 points: exact to degree 7, enough for every
/// element integral here: ρxN is quartic, and the projection integrands are smooth).
const GAUSS: [(f64, f64); 4] = [
    (0.069_431_844_202_973_7, 0.173_927_422_568_726_9),
    (0.330_009_478_207_571_9, 0.326_072_577_431_273_1),
    (0.669_990_521_792_428_1, 0.326_072_577_431_273_1),
    (0.930_568_155_797_026_3, 0.173_927_422_568_726_9),
];

/// Hermite shape functions on an element of length h at ξ ∈ [0, 1]: (N, dN/dx).
fn hermite(xi: f64, h: f64) -> ([f64; 4], [f64; 4]) {
    let (x2, x3) = (xi * xi, xi * xi * xi);
    let n = [1.0 - 3.0 * x2 + 2.0 * x3, h * (xi - 2.0 * x2 + x3), 3.0 * x2 - 2.0 * x3, h * (-x2 + x3)];
    let d = [(-6.0 * xi + 6.0 * x2) / h, 1.0 - 4.0 * xi + 3.0 * x2, (6.0 * xi - 6.0 * x2) / h, -2.0 * xi + 3.0 * x2];
    (n, d)
}

/// The finite-element arm (module docs).
#[derive(Debug, Clone)]
pub struct FeArm {
    params: ArmParams,
    elements: usize,
    n: usize,
    mass: DMatrix<f64>,
    stiffness: DMatrix<f64>,
    /// Row-major K, N_c, D, M⁻¹ for the dynamics.
    k_rm: Vec<f64>,
    nc_rm: Vec<f64>,
    d_rm: Vec<f64>,
    minv_rm: Vec<f64>,
    coupling: Vec<f64>,
    /// M⁻¹m and mᵀM⁻¹m.
    minv_m: Vec<f64>,
    m_minv_m: f64,
    total_inertia: f64,
    max_omega: f64,
}

impl FeArm {
    /// Builds the model of `params`'s arm with `elements` elements (2 ..= [`MAX_ELEMENTS`]).
    pub fn new(params: &ArmParams, elements: usize) -> Result<Self, ModelError> {
        if !(2..=MAX_ELEMENTS).contains(&elements) {
            return Err(ModelError::InvalidParameter { name: "truth.elements", value: elements as f64, expected: "an integer in 2..=100" });
        }
        let (l, rho, ei) = (params.length_m(), params.density_kg_per_m(), params.flexural_rigidity_n_m2());
        let (mp, jp) = (params.payload_kg(), params.payload_inertia_kg_m2());
        let h = l / elements as f64;
        let n = 2 * elements;
        let me = [
            [156.0, 22.0 * h, 54.0, -13.0 * h],
            [22.0 * h, 4.0 * h * h, 13.0 * h, -3.0 * h * h],
            [54.0, 13.0 * h, 156.0, -22.0 * h],
            [-13.0 * h, -3.0 * h * h, -22.0 * h, 4.0 * h * h],
        ];
        let ke = [
            [12.0, 6.0 * h, -12.0, 6.0 * h],
            [6.0 * h, 4.0 * h * h, -6.0 * h, 2.0 * h * h],
            [-12.0, -6.0 * h, 12.0, -6.0 * h],
            [6.0 * h, 2.0 * h * h, -6.0 * h, 4.0 * h * h],
        ];
        let mut beam: DMatrix<f64> = DMatrix::zeros(n, n);
        let mut k: DMatrix<f64> = DMatrix::zeros(n, n);
        let mut coupling = vec![0.0; n];
        for e in 0..elements {
            // Global dofs of the element's [w_e, w_e', w_{e+1}, w_{e+1}']; node 0 is clamped.
            let dofs: [Option<usize>; 4] =
                if e == 0 { [None, None, Some(0), Some(1)] } else { [Some(2 * e - 2), Some(2 * e - 1), Some(2 * e), Some(2 * e + 1)] };
            for a in 0..4 {
                let Some(ga) = dofs[a] else { continue };
                for b in 0..4 {
                    let Some(gb) = dofs[b] else { continue };
                    beam[(ga, gb)] += rho * h / 420.0 * me[a][b];
                    k[(ga, gb)] += ei / h.powi(3) * ke[a][b];
                }
                let x0 = e as f64 * h;
                coupling[ga] += GAUSS.iter().map(|&(xi, w)| w * h * rho * (x0 + xi * h) * hermite(xi, h).0[a]).sum::<f64>();
            }
        }
        let (wl, sl) = (n - 2, n - 1);
        let mut nc = beam.clone();
        nc[(wl, wl)] += mp;
        let mut mass = nc.clone();
        mass[(sl, sl)] += jp;
        coupling[wl] += mp * l;
        coupling[sl] += jp;
        let chol = mass.clone().cholesky().ok_or(ModelError::InvalidParameter {
            name: "truth.elements",
            value: elements as f64,
            expected: "a positive definite finite-element mass matrix",
        })?;
        let minv = chol.inverse();
        // Clamped modes: K v = ω² M v via the Cholesky factor.
        let linv: DMatrix<f64> = chol.l().try_inverse().ok_or(ModelError::InvalidParameter {
            name: "truth.elements",
            value: elements as f64,
            expected: "an invertible Cholesky factor of M",
        })?;
        let sym = &linv * &k * linv.transpose();
        let sym = (&sym + sym.transpose()) * 0.5;
        let eig = sym.symmetric_eigen();
        let max_omega = eig.eigenvalues.iter().fold(0.0f64, |a, v| a.max(v.max(0.0).sqrt()));
        let zeta = params.damping_ratio();
        let d = if zeta > 0.0 {
            // Φ = L⁻ᵀV (M-orthonormal); D = MΦ diag(2ζω) ΦᵀM.
            let phi = linv.transpose() * &eig.eigenvectors;
            let diag = DMatrix::from_diagonal(&eig.eigenvalues.map(|v| 2.0 * zeta * v.max(0.0).sqrt()));
            &mass * &phi * diag * phi.transpose() * &mass
        } else {
            DMatrix::zeros(n, n)
        };
        let rm = |m: &DMatrix<f64>| (0..n * n).map(|i| m[(i / n, i % n)]).collect::<Vec<f64>>();
        let minv_m: Vec<f64> = (0..n).map(|i| (0..n).map(|j| minv[(i, j)] * coupling[j]).sum()).collect();
        let m_minv_m = coupling.iter().zip(&minv_m).map(|(a, b)| a * b).sum();
        let total_inertia = params.total_inertia_kg_m2();
        Ok(Self {
            params: params.clone(),
            elements,
            n,
            k_rm: rm(&k),
            nc_rm: rm(&nc),
            d_rm: rm(&d),
            minv_rm: rm(&minv),
            mass,
            stiffness: k,
            coupling,
            minv_m,
            m_minv_m,
            total_inertia,
            max_omega,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &ArmParams {
        &self.params
    }
    /// Number of elements.
    pub fn elements(&self) -> usize {
        self.elements
    }
    /// Number of states 2(1 + 2E).
    pub fn n_states(&self) -> usize {
        2 * (1 + self.n)
    }
    /// The FE mass matrix M (2E × 2E, payload included).
    pub fn mass_matrix(&self) -> &DMatrix<f64> {
        &self.mass
    }
    /// The FE stiffness matrix K.
    pub fn stiffness_matrix(&self) -> &DMatrix<f64> {
        &self.stiffness
    }
    /// The coupling vector m.
    pub fn coupling(&self) -> &[f64] {
        &self.coupling
    }
    /// Highest clamped FE frequency \[rad/s\] (it sets the explicit step: see [`Self::rk4_substeps`]).
    pub fn max_omega_rad_s(&self) -> f64 {
        self.max_omega
    }
    /// RK4 steps per sample of `sample_time_s` that keep ωh ≤ 2.5 for the stiffest FE mode
    /// (RK4's stability limit on the imaginary axis is 2√2).
    pub fn rk4_substeps(&self, sample_time_s: f64) -> usize {
        crate::sim::rk4_substeps_for(self.max_omega, sample_time_s, 2.5)
    }

    /// The lowest `count` clamped-mass frequencies \[Hz\] (hub held).
    pub fn clamped_frequencies_hz(&self, count: usize) -> Result<Vec<f64>, ModelError> {
        self.frequencies(&self.mass, count)
    }

    /// The lowest `count` free-hub frequencies \[Hz\] (hub of inertia J_h free to rotate):
    /// K v = ω²(M − mmᵀ/J_t)v.
    pub fn free_frequencies_hz(&self, count: usize) -> Result<Vec<f64>, ModelError> {
        let n = self.n;
        let red = DMatrix::from_fn(n, n, |i, j| self.mass[(i, j)] - self.coupling[i] * self.coupling[j] / self.total_inertia);
        self.frequencies(&red, count)
    }

    fn frequencies(&self, mass: &DMatrix<f64>, count: usize) -> Result<Vec<f64>, ModelError> {
        let bad =
            ModelError::InvalidParameter { name: "truth.elements", value: self.elements as f64, expected: "a positive definite mass" };
        let l = mass.clone().cholesky().ok_or(bad.clone())?.l();
        let linv = l.try_inverse().ok_or(bad)?;
        let sym = &linv * &self.stiffness * linv.transpose();
        let sym = (&sym + sym.transpose()) * 0.5;
        let mut w2: Vec<f64> = sym.symmetric_eigenvalues().iter().copied().collect();
        w2.sort_by(f64::total_cmp);
        // The round-off of a free mode scales with the largest ω², so all of them are read.
        let mut f = crate::modes::frequencies_hz_of_squared(&w2)?;
        f.truncate(count);
        Ok(f)
    }

    /// Tip deflection w(L) (the last node's deflection) \[m\].
    pub fn tip_deflection(&self, x: &[f64]) -> Result<f64, ModelError> {
        check_len("x", x.len(), self.n_states())?;
        Ok(x[self.n - 1])
    }

    /// Kinetic energy ½[θ̇ u̇ᵀ]M(u)[θ̇; u̇] \[J\].
    pub fn kinetic_energy(&self, x: &[f64]) -> Result<f64, ModelError> {
        check_len("x", x.len(), self.n_states())?;
        let n = self.n;
        let (u, thd, ud) = (&x[1..=n], x[n + 1], &x[n + 2..]);
        let quad =
            |m: &[f64], a: &[f64], b: &[f64]| -> f64 { (0..n).map(|i| a[i] * (0..n).map(|j| m[i * n + j] * b[j]).sum::<f64>()).sum() };
        let mm: Vec<f64> = (0..n * n).map(|i| self.mass[(i / n, i % n)]).collect();
        let cross: f64 = self.coupling.iter().zip(ud).map(|(a, b)| a * b).sum();
        Ok(0.5 * ((self.total_inertia + quad(&self.nc_rm, u, u)) * thd * thd + 2.0 * thd * cross + quad(&mm, ud, ud)))
    }

    /// Strain energy ½uᵀKu \[J\].
    pub fn potential_energy(&self, x: &[f64]) -> Result<f64, ModelError> {
        check_len("x", x.len(), self.n_states())?;
        let n = self.n;
        let u = &x[1..=n];
        Ok(0.5 * (0..n).map(|i| u[i] * (0..n).map(|j| self.k_rm[i * n + j] * u[j]).sum::<f64>()).sum::<f64>())
    }

    /// The projection of the FE deflection onto the modes of `design` (an assumed-modes model of
    /// the same link) in the design's mass inner product, P (N_d × 2E, row-major):
    /// q_i = ∫ρφ_iw + m_pφ_i(L)w(L) + J_pφ_i'(L)w'(L) (unit modal mass).
    pub fn projection_onto(&self, design: &ArmModel) -> Result<Vec<f64>, ModelError> {
        let dp = design.params();
        if (dp.length_m() - self.params.length_m()).abs() > 1e-12 * dp.length_m() {
            return Err(ModelError::InvalidParameter {
                name: "length_m",
                value: dp.length_m(),
                expected: "the finite-element link's length",
            });
        }
        let (nd, n) = (design.n_modes(), self.n);
        let (l, rho) = (dp.length_m(), dp.density_kg_per_m());
        let h = l / self.elements as f64;
        let mut p = vec![0.0; nd * n];
        for (i, mode) in design.modes().iter().enumerate() {
            for e in 0..self.elements {
                for &(xi, w) in &GAUSS {
                    let phi = mode.eval(e as f64 * h + xi * h).phi;
                    let (nn, _) = hermite(xi, h);
                    for a in 0..4 {
                        let g = if e == 0 { if a < 2 { continue } else { a - 2 } } else { 2 * e - 2 + a };
                        p[i * n + g] += w * h * rho * phi * nn[a];
                    }
                }
            }
            let tip = mode.eval(l);
            p[i * n + n - 2] += dp.payload_kg() * tip.phi;
            p[i * n + n - 1] += dp.payload_inertia_kg_m2() * tip.d1;
        }
        Ok(p)
    }

    /// First-order dynamics, allocation-free (stack arrays; Schur complement of the constant M).
    ///
    /// # Panics
    /// If `x` or `dx` do not have length 2(1 + 2E) (an internal invariant of the simulator).
    #[track_caller]
    pub fn dynamics(&self, x: &[f64], torque: f64, dx: &mut [f64]) {
        let n = self.n;
        assert!(x.len() == 2 * (n + 1) && dx.len() == 2 * (n + 1), "state and derivative lengths must be 2(1 + 2E)");
        let (u, thd, ud) = (&x[1..=n], x[n + 1], &x[n + 2..]);
        let mut ncu = [0.0; 2 * MAX_ELEMENTS];
        let mut fu = [0.0; 2 * MAX_ELEMENTS];
        let (ncu, fu) = (&mut ncu[..n], &mut fu[..n]);
        let (mut unu, mut udnu) = (0.0, 0.0);
        for i in 0..n {
            let (nrow, krow, drow) = (&self.nc_rm[i * n..(i + 1) * n], &self.k_rm[i * n..(i + 1) * n], &self.d_rm[i * n..(i + 1) * n]);
            let (mut a, mut ku, mut du) = (0.0, 0.0, 0.0);
            for j in 0..n {
                a += nrow[j] * u[j];
                ku += krow[j] * u[j];
                du += drow[j] * ud[j];
            }
            ncu[i] = a;
            unu += u[i] * a;
            udnu += ud[i] * a;
            fu[i] = -ku - du + thd * thd * a;
        }
        // θ̈ = (τ − S1 − mᵀM⁻¹f)/(J_t + uᵀN_cu − mᵀM⁻¹m), ü = M⁻¹f − (M⁻¹m)θ̈.
        let s1 = 2.0 * thd * udnu;
        let mf: f64 = self.minv_m.iter().zip(fu.iter()).map(|(a, b)| a * b).sum();
        let thdd = (torque - s1 - mf) / (self.total_inertia + unu - self.m_minv_m);
        dx[0] = thd;
        dx[1..=n].copy_from_slice(ud);
        dx[n + 1] = thdd;
        for i in 0..n {
            let row = &self.minv_rm[i * n..(i + 1) * n];
            let v: f64 = row.iter().zip(fu.iter()).map(|(a, b)| a * b).sum();
            dx[n + 2 + i] = v - self.minv_m[i] * thdd;
        }
    }
}

impl Plant for FeArm {
    fn n_states(&self) -> usize {
        FeArm::n_states(self)
    }
    fn n_inputs(&self) -> usize {
        1
    }
    fn derivative(&self, _t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
        self.dynamics(x, u[0], dx);
    }
}
