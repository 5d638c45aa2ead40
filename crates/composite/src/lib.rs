#![doc = include_str!("../README.md")]
//!
//! ## In detail
//!
//! The composite controller τ = τ^s + τ^f (the paper's eq. (35); DESIGN.md §7) on the
//! full-order nonlinear arm, as a sampled-data controller (ZOH, explicit sample time):
//! the slow part learned from full-arm data by RADP (no use of A^s, B^s), the fast part a
//! sliding-mode law on the fast state x^f of `sp-decompose`.
//!
//! - [`Scenario`]: the arm, payload, setpoint, horizon, sample time (plain data);
//! - [`learn`]: the learning phase (τ = −K_0x^s + e + τ^f, exact integrals, RADP);
//! - [`run`]: the control phase for any [`ControllerKind`] (RADP composite, LQR composite,
//!   PD, fuzzy + LQ fast in the manner of Kuo & Lin 2002, slow-only, the paper's literal law);
//! - [`Metrics`]: settling, overshoot, errors, vibration decay, chattering, peak torque;
//! - [`run_varying`]: payload switches mid-run with online RADP re-learning ([`RelearningController`]).

#![allow(non_snake_case)]

pub mod budget;
pub mod chain;
pub mod chain_spec;
mod controller;
mod error;
mod fuzzy;
pub mod imperfect;
mod metrics;
pub mod observer;
mod projection;
mod scenario;
mod schedule;
pub mod spec;
mod state;
mod sweep;
mod truth;
mod varying;

pub use controller::{CompositeController, ControllerKind, FastLaw, SlowLaw, Split};
pub use error::CompositeError;
pub use fuzzy::FuzzyPd;
pub use metrics::{Metrics, SETTLING_BAND, SETTLING_BAND_FLOOR_RAD, closed_loop_failure, goal_warnings, relative_gain_error_of};
pub use scenario::{
    DEFAULT_DATA_FILTER, LearnResult, LearningOptions, MAX_DATA_RESIDUAL, RunResult, Scenario, SlowWeights, learn, lqr_gain,
    relative_gain_error, run,
};
pub use sweep::{SweepMetrics, SweepPoint, nominal_arm, sweep_grid, sweep_point};
pub use varying::{
    Adaptation, ChangeDetection, Comparison, Decision, DetectionSample, GainChange, GainCheck, PayloadSwitch, RelearnEvent, RelearnOptions,
    RelearningController, SlowCoordinate, StepMetrics, VaryingResult, VaryingScenario, adaptation, adaptation_table, compare_relearning,
    longest_excess_s, run_schedule, run_varying,
};
