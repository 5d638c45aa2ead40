#![doc = include_str!("../README.md")]
//!
//! ## In detail
//!
//! The one-link flexible manipulator of the paper (Electronics 2022, 11(6), 956, model (1)) by
//! Lagrange's equations and clamped-mass assumed modes, with a tip payload of mass m_p and rotary
//! inertia J_p (DESIGN.md §3), and a sampled-data simulator for any plant and controller.
//!
//! - [`ArmConfig`] / [`ArmParams`]: the arm, validated; [`ArmConfig::default_arm`] is the
//!   project's default arm, whose parameters are *inferred* from the paper's printed LQR gain.
//! - [`modes`]: the clamped-mass characteristic equation, its roots and the mode shapes.
//! - [`ArmModel`]: M, D, S of model (1), the full-order dynamics, energies, tip deflection.
//! - [`sim`]: ZOH sampled-data simulation by RK4 or Dormand-Prince 5(4), with integral states.
//!
//! Conventions: state x = [θ, q_1..q_N, θ̇, q̇_1..q̇_N]; SI units; modes normalised to unit
//! modal mass with φ''(0) > 0, so the mode block of M is I and D = diag(ω_i²).
//!
//! ## Energy and the paper's truncation
//! With τ = 0 and no damping, [`Nonlinearity::SmallDeflection`] and [`Nonlinearity::Full`]
//! conserve the total energy: relative drift 8.2e-13 (small deflection) and 9.2e-13 (full) over
//! 10 s at a 1e-4 s RK4 step, from x0 = [0, 2e-3, −3e-4, 1 rad/s, 0.05, 0] on the default arm with
//! m_p = 0.1 kg. The paper's mixed truncation [`Nonlinearity::Paper`] (S1 = 0, S2 = −θ̇²Nq with a
//! constant M11) is not the Euler-Lagrange system of any energy: from the same state its energy
//! drifts by 3.9e-6 relative, ~4e6 times more (measured by `tests/flex_model.rs`); the terms it
//! drops (qᵀNq in M11, S1) are of the same order as the one it keeps.

#![allow(non_snake_case)]

pub mod chain;
mod error;
pub mod fe;
mod model;
pub mod modes;
mod params;
mod quadrature;
pub mod sim;
mod state;

pub use chain::{ChainConfig, ChainModel, LinkConfig, TipConfig};
pub use error::ModelError;
pub use fe::FeArm;
pub use model::{ArmModel, ModalIntegrals};
pub use params::{ArmConfig, ArmParams, BeamSection, MAX_MODES, Nonlinearity};
pub use state::{ArmState, ArmStateMut, SlowState};
