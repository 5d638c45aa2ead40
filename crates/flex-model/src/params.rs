//! Arm parameters (DESIGN.md §3) and their validation.

use crate::error::{ModelError, non_negative, positive};
use serde::{Deserialize, Serialize};

/// Largest number of assumed modes supported. Beyond ~20 modes the Euler-Bernoulli beam itself
/// stops being a credible model of a real link, and the quadrature rule is sized for this bound.
pub const MAX_MODES: usize = 20;

/// Which Coriolis/centrifugal terms `S = [S1; S2]` of model (1) are kept (DESIGN.md §3).
///
/// In files: `"small-deflection"`, `"paper"`, `"full"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Nonlinearity {
    /// Linear small-deflection model: S = 0, constant M. Energy is conserved.
    SmallDeflection,
    /// The paper's model (1): S1 = 0, S2 = −θ̇²Nq, constant M. This truncation is not Lagrangian:
    /// the total energy is *not* conserved (measured in the crate tests).
    Paper,
    /// Full second-order model: M11 = J_t + qᵀNq, S1 = 2θ̇qᵀNq̇, S2 = −θ̇²Nq. Energy is conserved.
    #[default]
    Full,
}

/// Plain-data description of a one-link flexible arm; validate it with [`ArmParams::new`].
///
/// Deserialising it (e.g. the `[arm]` table of a scenario file) fills every omitted key from
/// the default arm ([`ArmConfig::default_arm`] with no payload) and rejects unknown keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ArmConfig {
    /// Link length L \[m\].
    pub length_m: f64,
    /// Linear mass density ρ \[kg/m\].
    pub density_kg_per_m: f64,
    /// Flexural rigidity EI \[N m²\].
    pub flexural_rigidity_n_m2: f64,
    /// Hub (motor + gear) inertia J_h \[kg m²\].
    pub hub_inertia_kg_m2: f64,
    /// Tip payload mass m_p \[kg\].
    pub payload_kg: f64,
    /// Tip payload rotary inertia J_p about its centre \[kg m²\].
    pub payload_inertia_kg_m2: f64,
    /// Number of assumed modes N (1 ..= [`MAX_MODES`]).
    pub n_modes: usize,
    /// Modal damping ratio ζ (each mode gets 2ζω_i q̇_i); 0 for none.
    pub damping_ratio: f64,
    /// Which nonlinear terms are kept.
    pub nonlinearity: Nonlinearity,
}

impl Default for ArmConfig {
    fn default() -> Self {
        Self::default_arm(0.0)
    }
}

impl ArmConfig {
    /// The default arm of DESIGN.md §3 with tip payload `payload_kg`.
    ///
    /// The paper gives no arm parameters. These are *inferred*: an aluminium bar
    /// L = 1.0 m, 50 × 4 mm (ρ = 0.54 kg/m, EI = 18.4 N m²), and the hub inertia
    /// J_h = 2.0611 kg m² (a geared motor's reflected inertia) is chosen so that
    /// J_t(m_p = 0) = J_h + ρL³/3 = 2.2411 kg m², which is what the paper's printed LQR gain
    /// K^sd = [1, 2.1406] for Q = diag(1, 0.1), R = 1 forces (K_2 = √(q2/r + 2√(q1/r) J_t)).
    /// J_p = 0, N = 2 modes, no damping, full nonlinear terms.
    pub fn default_arm(payload_kg: f64) -> Self {
        Self {
            length_m: 1.0,
            density_kg_per_m: 0.54,
            flexural_rigidity_n_m2: 18.4,
            hub_inertia_kg_m2: 2.0611,
            payload_kg,
            payload_inertia_kg_m2: 0.0,
            n_modes: 2,
            damping_ratio: 0.0,
            nonlinearity: Nonlinearity::Full,
        }
    }
}

/// Validated arm parameters. Construct with [`ArmParams::new`]; fields are read through getters.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArmParams {
    config: ArmConfig,
}

impl ArmParams {
    /// Validates `config`: every physical parameter finite, lengths/densities/rigidity/hub inertia
    /// strictly positive, payload mass and inertia and damping non-negative, 1 ≤ N ≤ [`MAX_MODES`].
    pub fn new(config: ArmConfig) -> Result<Self, ModelError> {
        positive("length_m", config.length_m)?;
        positive("density_kg_per_m", config.density_kg_per_m)?;
        positive("flexural_rigidity_n_m2", config.flexural_rigidity_n_m2)?;
        positive("hub_inertia_kg_m2", config.hub_inertia_kg_m2)?;
        non_negative("payload_kg", config.payload_kg)?;
        non_negative("payload_inertia_kg_m2", config.payload_inertia_kg_m2)?;
        non_negative("damping_ratio", config.damping_ratio)?;
        if config.n_modes == 0 || config.n_modes > MAX_MODES {
            return Err(ModelError::InvalidParameter {
                name: "n_modes",
                value: config.n_modes as f64,
                expected: "an integer in 1..=20 (MAX_MODES)",
            });
        }
        Ok(Self { config })
    }

    /// The default arm of DESIGN.md §3 (see [`ArmConfig::default_arm`]).
    pub fn default_arm(payload_kg: f64) -> Result<Self, ModelError> {
        Self::new(ArmConfig::default_arm(payload_kg))
    }

    /// The plain-data configuration.
    pub fn config(&self) -> &ArmConfig {
        &self.config
    }
    /// L \[m\].
    pub fn length_m(&self) -> f64 {
        self.config.length_m
    }
    /// ρ \[kg/m\].
    pub fn density_kg_per_m(&self) -> f64 {
        self.config.density_kg_per_m
    }
    /// EI \[N m²\].
    pub fn flexural_rigidity_n_m2(&self) -> f64 {
        self.config.flexural_rigidity_n_m2
    }
    /// J_h \[kg m²\].
    pub fn hub_inertia_kg_m2(&self) -> f64 {
        self.config.hub_inertia_kg_m2
    }
    /// m_p \[kg\].
    pub fn payload_kg(&self) -> f64 {
        self.config.payload_kg
    }
    /// J_p \[kg m²\].
    pub fn payload_inertia_kg_m2(&self) -> f64 {
        self.config.payload_inertia_kg_m2
    }
    /// N.
    pub fn n_modes(&self) -> usize {
        self.config.n_modes
    }
    /// ζ.
    pub fn damping_ratio(&self) -> f64 {
        self.config.damping_ratio
    }
    /// Nonlinear terms kept.
    pub fn nonlinearity(&self) -> Nonlinearity {
        self.config.nonlinearity
    }
    /// Mass ratio μ = m_p/(ρL).
    pub fn mass_ratio(&self) -> f64 {
        self.payload_kg() / (self.density_kg_per_m() * self.length_m())
    }
    /// Inertia ratio j = J_p/(ρL³).
    pub fn inertia_ratio(&self) -> f64 {
        self.payload_inertia_kg_m2() / (self.density_kg_per_m() * self.length_m().powi(3))
    }
    /// Total rigid inertia about the hub J_t = J_h + ρL³/3 + m_pL² + J_p.
    pub fn total_inertia_kg_m2(&self) -> f64 {
        let l = self.length_m();
        self.hub_inertia_kg_m2() + self.density_kg_per_m() * l.powi(3) / 3.0 + self.payload_kg() * l * l + self.payload_inertia_kg_m2()
    }
}
