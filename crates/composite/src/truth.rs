//! The plant a run is judged on (DESIGN.md §13 `[truth]`): the assumed-modes arm (with the
//! design's or more modes) or the finite-element arm, behind one type.
//!
//! Both states have the layout [θ, coordinates (N), θ̇, rates (N)], N the modes or the 2E nodal
//! dofs, so the controller's view is the same linear projection either way ([`Projection`]).

use crate::CompositeError;
use crate::projection::Projection;
use flex_model::sim::Plant;
use flex_model::{ArmModel, FeArm};
use nalgebra::{DMatrix, DVector};
use sp_decompose::Decomposition;

/// The true plant.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)] // one per run; boxing the common assumed-modes case buys nothing
pub(crate) enum TruthPlant {
    /// Assumed modes.
    Modes(ArmModel),
    /// Finite elements.
    Fe(Box<FeArm>),
}

/// A plant with a hub torque input and θ̇ at index `rate_index` (for friction).
pub(crate) trait HubPlant: Plant {
    /// Index of θ̇ in the state.
    fn rate_index(&self) -> usize;
    /// ẋ = f(x, τ) with the hub torque τ.
    fn hub_dynamics(&self, x: &[f64], torque: f64, dx: &mut [f64]);
}

impl HubPlant for TruthPlant {
    fn rate_index(&self) -> usize {
        self.n_coords() + 1
    }
    #[inline(always)]
    fn hub_dynamics(&self, x: &[f64], torque: f64, dx: &mut [f64]) {
        match self {
            TruthPlant::Modes(m) => m.dynamics(x, torque, dx),
            TruthPlant::Fe(f) => f.dynamics(x, torque, dx),
        }
    }
}

impl Plant for TruthPlant {
    fn n_states(&self) -> usize {
        2 * (self.n_coords() + 1)
    }
    fn n_inputs(&self) -> usize {
        1
    }
    #[inline(always)]
    fn derivative(&self, _t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
        self.hub_dynamics(x, u[0], dx);
    }
}

impl TruthPlant {
    /// N: modes, or 2E nodal dofs.
    pub(crate) fn n_coords(&self) -> usize {
        match self {
            TruthPlant::Modes(m) => m.n_modes(),
            TruthPlant::Fe(f) => f.n_states() / 2 - 1,
        }
    }
    /// w(L).
    pub(crate) fn tip_deflection(&self, x: &[f64]) -> Result<f64, CompositeError> {
        Ok(match self {
            TruthPlant::Modes(m) => m.tip_deflection(x)?,
            TruthPlant::Fe(f) => f.tip_deflection(x)?,
        })
    }
    /// The deflection sensor as a row over this plant's coordinates: w(L) or w''(0).
    pub(crate) fn sensor_row(&self, measured: crate::observer::Measured) -> Vec<f64> {
        use crate::observer::Measured;
        match (self, measured) {
            (TruthPlant::Modes(m), Measured::Tip) => m.integrals().phi_tip.clone(),
            (TruthPlant::Modes(m), _) => m.modes().iter().map(|md| md.eval(0.0).d2).collect(),
            (TruthPlant::Fe(f), measured) => {
                let n = f.n_states() / 2 - 1;
                let mut row = vec![0.0; n];
                if measured == Measured::Tip {
                    row[n - 2] = 1.0;
                } else {
                    // Element 0 (clamped at x = 0): w''(0) = 6w₁/h² − 2w₁'/h.
                    let h = f.params().length_m() / f.elements() as f64;
                    row[0] = 6.0 / (h * h);
                    row[1] = -2.0 / h;
                }
                row
            }
        }
    }
    /// First clamped-mass frequency \[Hz\].
    pub(crate) fn first_hz(&self) -> Result<f64, CompositeError> {
        Ok(match self {
            TruthPlant::Modes(m) => m.omegas_rad_s()[0] / (2.0 * std::f64::consts::PI),
            TruthPlant::Fe(f) => f.clamped_frequencies_hz(1)?[0],
        })
    }
    /// The projection of this plant's state onto `design`'s modes (`None` when the truth is the
    /// design's own assumed-modes model).
    pub(crate) fn projection_onto(&self, design: &ArmModel) -> Result<Option<Projection>, CompositeError> {
        match self {
            TruthPlant::Modes(m) if m.n_modes() == design.n_modes() => Ok(None),
            TruthPlant::Modes(m) => Ok(Some(Projection::new(design, m)?)),
            TruthPlant::Fe(f) => Ok(Some(Projection::from_matrix(design.n_modes(), f.n_states() / 2 - 1, f.projection_onto(design)?))),
        }
    }
    /// The quasi-static tip deflection of the true arm under the slow torque τ^s at hub rate θ̇,
    /// the vibration metric's reference (the vibration is w(L) minus it).
    pub(crate) fn vibration_reference(&self) -> Result<VibrationReference, CompositeError> {
        Ok(match self {
            TruthPlant::Modes(m) => {
                VibrationReference::Modes { dec: Box::new(Decomposition::new(m)?), phi_tip: m.integrals().phi_tip.clone() }
            }
            TruthPlant::Fe(f) => {
                // At ε → 0 (ü = 0): θ̈ = τ^s/J_t and (K − θ̇²N_c)u^s = −mθ̈ (the FE analogue of
                // eq. (4)); N_c is M without the payload's rotary inertia.
                let n = f.n_states() / 2 - 1;
                let mut nc = f.mass_matrix().clone();
                nc[(n - 1, n - 1)] -= f.params().payload_inertia_kg_m2();
                VibrationReference::Fe {
                    k: f.stiffness_matrix().clone(),
                    nc,
                    m: DVector::from_column_slice(f.coupling()),
                    jt: f.params().total_inertia_kg_m2(),
                }
            }
        })
    }
}

/// See [`TruthPlant::vibration_reference`].
pub(crate) enum VibrationReference {
    Modes { dec: Box<Decomposition>, phi_tip: Vec<f64> },
    Fe { k: DMatrix<f64>, nc: DMatrix<f64>, m: DVector<f64>, jt: f64 },
}

impl VibrationReference {
    /// w(L) − w^s(L) at state `x` under slow torque `slow_torque`.
    pub(crate) fn vibration(&self, x: &[f64], slow_torque: f64) -> Result<f64, CompositeError> {
        match self {
            VibrationReference::Modes { dec, phi_tip } => {
                let n = phi_tip.len();
                let x = flex_model::ArmState::one_link(x, n)?;
                let zs = dec.quasi_steady_z(slow_torque, x.hub_rate())?;
                Ok((0..n).map(|i| phi_tip[i] * (x.q[i] - dec.epsilon() * zs[i])).sum())
            }
            VibrationReference::Fe { k, nc, m, jt } => {
                let x = flex_model::ArmState::one_link(x, m.len())?;
                let thd = x.hub_rate();
                let op = k - nc * (thd * thd);
                let rhs = m * (-slow_torque / jt);
                let us = op.lu().solve(&rhs).ok_or(CompositeError::InvalidParameter {
                    name: "K − θ̇²N_c",
                    value: thd,
                    expected: "a hub rate below the finite-element arm's centrifugal buckling",
                })?;
                // The tip's transverse displacement: the last node's first degree of freedom.
                let n = m.len();
                Ok(x.q[n - 2] - us[n - 2])
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flex_model::{ArmConfig, ArmParams};

    /// The vibration metric's reference, the quasi-static tip deflection under a slow torque at
    /// a hub rate, is the same beam's by two discretisations: 8 clamped-mass modes
    /// (sp-decompose's z^s) and 24 cubic finite elements. At θ̇ = 10 rad/s the term θ̇²N
    /// changes the deflection under 1 N m from −1.92e-3 to −3.29e-3 m (measured), so both
    /// methods must carry it the same way.
    #[test]
    fn the_quasi_static_deflection_agrees_between_modes_and_finite_elements() {
        let params = ArmParams::new(ArmConfig { n_modes: 8, ..ArmConfig::default_arm(0.1) }).unwrap();
        let modes = TruthPlant::Modes(ArmModel::new(&params).unwrap());
        let fe = TruthPlant::Fe(Box::new(FeArm::new(&params, 24).unwrap()));
        // At rest in the coordinates (q = 0): the vibration is minus the quasi-static deflection.
        let at = |plant: &TruthPlant, rate: f64, torque: f64| {
            let n = plant.n_coords();
            let mut x = vec![0.0; 2 * (n + 1)];
            x[n + 1] = rate;
            -plant.vibration_reference().unwrap().vibration(&x, torque).unwrap()
        };
        let (slow, fast) = (at(&modes, 0.0, 1.0), at(&modes, 10.0, 1.0));
        let (slow_fe, fast_fe) = (at(&fe, 0.0, 1.0), at(&fe, 10.0, 1.0));
        assert!((fast - slow).abs() > 0.5 * slow.abs(), "{slow:e} {fast:e}");
        // Measured agreement 7.7e-9 and 7.8e-9 relative (both discretisations converged); held
        // to 1e-6.
        for (m, f) in [(slow, slow_fe), (fast, fast_fe)] {
            assert!(m.abs() > 1e-4 && (m - f).abs() < 1e-6 * m.abs(), "modes {m:e} against finite elements {f:e}");
        }
    }
}

#[cfg(test)]
mod sensor_tests {
    use super::*;
    use flex_model::{ArmConfig, ArmParams};

    /// The finite-element sensor rows on a deflection the cubic elements represent exactly,
    /// w = a x² (nodal w_i = a x_i², w_i' = 2a x_i): the tip row reads aL², the root-strain row
    /// w''(0) = 2a.
    #[test]
    fn finite_element_sensor_rows_read_a_quadratic_deflection_exactly() {
        let params = ArmParams::new(ArmConfig::default_arm(0.0)).unwrap();
        let (e, len) = (10, params.length_m());
        let fe = TruthPlant::Fe(Box::new(FeArm::new(&params, e).unwrap()));
        let a = 0.003;
        let h = len / e as f64;
        let q: Vec<f64> = (1..=e).flat_map(|i| [a * (i as f64 * h).powi(2), 2.0 * a * i as f64 * h]).collect();
        let read = |m| fe.sensor_row(m).iter().zip(&q).map(|(r, v)| r * v).sum::<f64>();
        let (tip, strain) = (read(crate::observer::Measured::Tip), read(crate::observer::Measured::RootStrain));
        assert!((tip - a * len * len).abs() < 1e-14, "{tip}");
        assert!((strain - 2.0 * a).abs() < 1e-12, "{strain}");
    }
}
