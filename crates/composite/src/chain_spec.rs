//! Scenario files of n-link arms (DESIGN.md §12): `[[links]]` and `[tip]` replace `[arm]`.
//!
//! ```toml
//! name = "DLS two-link arm"
//! [[links]]            # flex_model::LinkConfig: length_m, density_kg_per_m, flexural_rigidity_n_m2
//!                      # (or youngs_modulus_pa, material_density_kg_m3, width_m, thickness_m),
//! [[links]]            # or rigid = true, n_modes, joint_inertia_kg_m2, joint_mass_kg, damping_ratio
//! [tip]                # payload_kg, payload_inertia_kg_m2
//! [[payload]]          # time_s, payload_kg, payload_inertia_kg_m2 (a change of the tip payload)
//! [[setpoint]]         # time_s, theta_rad = [θ_1, …, θ_n]
//! [simulation]         # as for one link
//! [controller]         # kind = "composite" | "lqr-composite" | "pd" | "slow-only"; q (2n), r (n), pd_gains
//! [controller.fast]    # law = "reaching" | "super-twisting" | "lq" | "none"; switching, lq_r,
//!                      # torque_bound_n_m, boundary_width, k1, k2
//! [learning]           # k0 (n × 2n, row-major), duration_s, interval_s, rank_tolerance,
//!                      # max_relative_residual, tolerance,
//!                      # max_iterations; [learning.exploration] amplitude_n_m, freq_min_rad_s,
//!                      # freq_max_rad_s, terms, seed
//! ```
//! Omitted keys take DLS's example arm (two links of L = 0.5 m, ρ = 0.2 kg/m, EI = 1 N m², two
//! modes each, J_h = 0.1 kg m², m_h = 1 kg; payload 0.1 kg, 5e-4 kg m²), a step to
//! θ_d = [0.6, 0.4] rad (0.2 rad for any further joint), Q = diag(4 I, 0.4 I), R = I.

use crate::CompositeError;
use crate::chain::{ChainControl, ChainFastLaw, ChainLearning, ChainMetrics, ChainTrajectory, chain_learn_on, chain_lqr_gain, chain_run};
use crate::spec::{LearningSummary, PayloadEntry, SimulationSpec, SpecError, SwitchingKind, check, fmt_value, pair, positive};
use adp::radp::SumOfSines;
use flex_model::sim::Integrator;
use flex_model::{ChainConfig, ChainModel, LinkConfig, ModelError, TipConfig};
use serde::{Deserialize, Serialize};

/// One `[[setpoint]]` of an n-link scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChainSetpointEntry {
    /// From when \[s\].
    pub time_s: f64,
    /// θ_d per joint \[rad\].
    pub theta_rad: Vec<f64>,
}

/// The controller kinds of an n-link scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ChainKindSpec {
    /// RADP-learned slow gain + the fast law.
    Composite,
    /// LQR slow gain of the linearised slow subsystem + the fast law.
    LqrComposite,
    /// Joint PD τ^s = −k_p(ψ − θ_d) − k_dψ̇ per joint + the fast law.
    Pd,
    /// The learned slow gain alone.
    SlowOnly,
}

impl ChainKindSpec {
    /// Whether this controller has a learning phase.
    pub fn learns(self) -> bool {
        matches!(self, ChainKindSpec::Composite | ChainKindSpec::SlowOnly)
    }
}

/// The fast laws of an n-link scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ChainFastKind {
    /// Sliding mode per channel on the LQ surface (the default).
    Reaching,
    /// Super-twisting per channel on the same surface.
    SuperTwisting,
    /// The linear limit −K_f x^f.
    Lq,
    /// No fast control.
    None,
}

/// `[controller.fast]` of an n-link scenario.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChainFastSpec {
    /// Which law.
    pub law: ChainFastKind,
    /// sgn, sat or tanh (reaching law).
    pub switching: SwitchingKind,
    /// R_f of the surface design.
    pub lq_r: f64,
    /// k \[N m\] of the reaching law.
    pub torque_bound_n_m: f64,
    /// Φ \[N m\] of the reaching law's boundary layer.
    pub boundary_width: f64,
    /// Super-twisting k1 (real time).
    pub k1: f64,
    /// Super-twisting k2 (real time).
    pub k2: f64,
}

impl Default for ChainFastSpec {
    fn default() -> Self {
        Self {
            law: ChainFastKind::Reaching,
            switching: SwitchingKind::Sat,
            lq_r: 0.15,
            torque_bound_n_m: 1.0,
            boundary_width: 0.7,
            k1: 1.0,
            k2: 1.0,
        }
    }
}

impl ChainFastSpec {
    /// The law as plain data.
    pub fn law(&self) -> ChainFastLaw {
        match self.law {
            ChainFastKind::None => ChainFastLaw::None,
            ChainFastKind::Lq => ChainFastLaw::Lq { r: self.lq_r },
            ChainFastKind::SuperTwisting => ChainFastLaw::SuperTwisting { r: self.lq_r, k1: self.k1, k2: self.k2 },
            ChainFastKind::Reaching => ChainFastLaw::Reaching {
                r: self.lq_r,
                torque_bound_n_m: self.torque_bound_n_m,
                boundary_width: self.boundary_width,
                switching: match self.switching {
                    SwitchingKind::Sat => 0,
                    SwitchingKind::Tanh => 1,
                    SwitchingKind::Sgn => 2,
                },
            },
        }
    }
}

/// `[controller]` of an n-link scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChainControllerSpec {
    /// Which controller.
    pub kind: ChainKindSpec,
    /// diag(Q) of the slow LQ problem (2n; omitted: 4 per joint angle, 0.4 per rate).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q: Option<Vec<f64>>,
    /// diag(R) (n; omitted: 1 per joint).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub r: Option<Vec<f64>>,
    /// [k_p, k_d] per joint of the `pd` kind.
    #[serde(deserialize_with = "pair")]
    pub pd_gains: [f64; 2],
    /// The fast law.
    pub fast: ChainFastSpec,
}

impl Default for ChainControllerSpec {
    fn default() -> Self {
        Self { kind: ChainKindSpec::Composite, q: None, r: None, pd_gains: [2.0, 1.0], fast: ChainFastSpec::default() }
    }
}

/// `[learning.exploration]` of an n-link scenario: `terms` sines per joint, frequencies drawn per
/// joint from `seed` (distinct frequencies on every joint, which the rank condition needs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChainExplorationSpec {
    /// Total amplitude per joint, split evenly over the terms \[N m\].
    pub amplitude_n_m: f64,
    /// Lowest frequency \[rad/s\].
    pub freq_min_rad_s: f64,
    /// Highest frequency \[rad/s\].
    pub freq_max_rad_s: f64,
    /// Sines per joint.
    pub terms: usize,
    /// Seed of the frequencies.
    pub seed: u64,
}

impl Default for ChainExplorationSpec {
    fn default() -> Self {
        Self { amplitude_n_m: 0.03, freq_min_rad_s: 0.3, freq_max_rad_s: 3.0, terms: 10, seed: 7 }
    }
}

/// `[learning]` of an n-link scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ChainLearningSpec {
    /// K_0 (n × 2n, row-major; omitted: [I, I]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k0: Option<Vec<f64>>,
    /// Data length \[s\].
    pub duration_s: f64,
    /// One data row per interval \[s\].
    pub interval_s: f64,
    /// Relative rank tolerance of the rank test on [I_xx, I_xu] (the one-link default 1e-3,
    /// [`crate::LearningOptions`]: a numerical 1e-10 passes data that carry no slow
    /// information).
    pub rank_tolerance: f64,
    /// Largest accepted relative least-squares residual of the converged RADP iteration (the
    /// data's misfit to ẋ = Ax + Bu; default 1.5e-2 as for one link, [`crate::MAX_DATA_RESIDUAL`];
    /// `inf` switches the check off). Measured on De Luca & Siciliano's arm at 0-0.3 kg:
    /// 1.2e-5 … 1.4e-4 with the fast law, 5.4e-5 … 3.9e-4 without.
    pub max_relative_residual: f64,
    /// Stop when ‖P_k − P_{k−1}‖ is below this.
    pub tolerance: f64,
    /// Iteration cap.
    pub max_iterations: usize,
    /// The exploration.
    pub exploration: ChainExplorationSpec,
}

impl Default for ChainLearningSpec {
    fn default() -> Self {
        // The one-link learning's safeguards (rank tolerance, data-fit bound, tolerances).
        let d = crate::LearningOptions::default().radp;
        Self {
            k0: None,
            duration_s: 10.0,
            interval_s: 0.05,
            rank_tolerance: d.rank_tolerance,
            max_relative_residual: d.max_relative_residual,
            tolerance: d.stop.tolerance,
            max_iterations: d.stop.max_iterations,
            exploration: ChainExplorationSpec::default(),
        }
    }
}

/// A scenario of an n-link arm.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChainSpec {
    /// A label for outputs.
    #[serde(default = "default_name")]
    pub name: String,
    /// The links, joint 1 first.
    pub links: Vec<LinkConfig>,
    /// The payload at the last tip.
    #[serde(default)]
    pub tip: TipConfig,
    /// Payload changes during the control run.
    #[serde(default)]
    pub payload: Vec<PayloadEntry>,
    /// θ_d schedule (omitted: one step at 0 s to [0.6, 0.4, 0.2, …] rad).
    #[serde(default)]
    pub setpoint: Vec<ChainSetpointEntry>,
    /// Sampling, horizon and integrator.
    #[serde(default)]
    pub simulation: SimulationSpec,
    /// The controller.
    #[serde(default)]
    pub controller: ChainControllerSpec,
    /// The learning phase.
    #[serde(default)]
    pub learning: ChainLearningSpec,
    /// The plant the runs are judged on, when it is not the design arm.
    #[serde(default, skip_serializing_if = "ChainTruthSpec::is_design")]
    pub truth: ChainTruthSpec,
}

/// `[truth]` of an n-link scenario: the simulated arm has `n_modes` modes on every flexible
/// link (the design, `[[links]]`, keeps its own); the controller reads the simulated arm's
/// deflections through the design's modes (`chain::ChainMeasurement`), in the learning phase
/// and the control run.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChainTruthSpec {
    /// Modes per flexible link of the simulated arm (`None`: the design's).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub n_modes: Option<usize>,
}

impl ChainTruthSpec {
    fn is_design(&self) -> bool {
        self.n_modes.is_none()
    }
}

fn default_name() -> String {
    "n-link arm".into()
}

/// Learning and run results of an n-link scenario.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChainRun {
    /// Learned K (n rows of 2n), when the controller learns.
    pub k_learned: Option<Vec<Vec<f64>>>,
    /// LQR gain of the slow subsystem linearised at the first setpoint.
    pub k_lqr: Vec<Vec<f64>>,
    /// ‖K − K_lqr‖_F/‖K_lqr‖_F.
    pub gain_error: Option<f64>,
    /// RADP diagnostics.
    pub learning: Option<LearningSummary>,
    /// Every RADP iterate K_k (n rows of 2n).
    pub iterates: Vec<Vec<Vec<f64>>>,
    /// Per-joint and per-link measures.
    pub metrics: ChainMetrics,
    /// What the run did not reach within its horizon, per joint and link
    /// ([`crate::goal_warnings`]; times from the last setpoint change).
    pub warnings: Vec<String>,
    /// An unstable, limit-cycling or offset joint ([`crate::closed_loop_failure`] per joint,
    /// prefixed "joint i: "), else `None`. `flexarm run` exits 1 on it unless
    /// `simulation.keep_going` is set.
    pub closed_loop_failure: Option<String>,
    /// The recorded run.
    #[serde(skip)]
    pub trajectory: ChainTrajectory,
}

/// Which phase an error of an n-link run came from (for [`ChainSpec::advised`]).
#[derive(Debug, Clone, Copy)]
enum Phase<'a> {
    /// The learning phase.
    Learning,
    /// The control run with this slow gain (n × 2n row-major).
    Control(&'a [f64]),
}

/// The learning phase of an n-link scenario.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChainLearnReport {
    /// Learned K (n rows of 2n).
    pub k_learned: Vec<Vec<f64>>,
    /// LQR gain at the first setpoint.
    pub k_lqr: Vec<Vec<f64>>,
    /// Relative error.
    pub gain_error: f64,
    /// RADP diagnostics.
    pub iterations: usize,
    /// Rank of [I_xx, I_xu].
    pub rank: usize,
    /// Required rank.
    pub required_rank: usize,
    /// Condition of the last Θ_k.
    pub condition: f64,
    /// Every iterate.
    pub iterates: Vec<Vec<Vec<f64>>>,
}

fn rows(k: &[f64], n: usize) -> Vec<Vec<f64>> {
    k.chunks(2 * n).map(<[f64]>::to_vec).collect()
}

impl ChainSpec {
    /// Number of links.
    pub fn n(&self) -> usize {
        self.links.len()
    }

    /// The setpoint schedule with the default filled in.
    pub fn setpoints(&self) -> Vec<(f64, Vec<f64>)> {
        if self.setpoint.is_empty() {
            let theta = (0..self.n()).map(|i| [0.6, 0.4].get(i).copied().unwrap_or(0.2)).collect();
            vec![(0.0, theta)]
        } else {
            self.setpoint.iter().map(|s| (s.time_s, s.theta_rad.clone())).collect()
        }
    }
    /// diag(Q) in force.
    pub fn q(&self) -> Vec<f64> {
        self.controller.q.clone().unwrap_or_else(|| {
            let mut q = vec![4.0; self.n()];
            q.extend(vec![0.4; self.n()]);
            q
        })
    }
    /// diag(R) in force.
    pub fn r(&self) -> Vec<f64> {
        self.controller.r.clone().unwrap_or_else(|| vec![1.0; self.n()])
    }
    /// K_0 in force.
    pub fn k0(&self) -> Vec<f64> {
        self.learning.k0.clone().unwrap_or_else(|| {
            let n = self.n();
            let mut k = vec![0.0; 2 * n * n];
            for i in 0..n {
                k[i * 2 * n + i] = 1.0;
                k[i * 2 * n + n + i] = 1.0;
            }
            k
        })
    }
    /// The arm at t = 0.
    pub fn arm(&self) -> ChainConfig {
        ChainConfig { links: self.links.clone(), tip: self.tip }
    }
    /// The simulated arm: the design arm with `[truth] n_modes` on every flexible link.
    pub fn plant_arm(&self) -> ChainConfig {
        crate::chain::with_link_modes(&self.arm(), self.truth.n_modes)
    }
    /// Modes of link `i` of the simulated arm.
    pub fn plant_link_modes(&self, i: usize) -> usize {
        let l = &self.links[i];
        if l.rigid { 0 } else { self.truth.n_modes.unwrap_or_else(|| l.modes()) }
    }
    /// The stiffest clamped-mass mode of the arm's links \[rad/s\] (`None`: no flexible link, or
    /// an arm that does not build).
    fn stiffest_omega_rad_s(&self) -> Option<f64> {
        ChainModel::new(&self.plant_arm()).ok()?.clamped_omegas_rad_s().into_iter().reduce(f64::max)
    }

    /// The RK4 steps per sample the runs use (`simulation.substeps`, or chosen from the stiffest
    /// mode when omitted); `None` with `dopri5`.
    pub fn substeps_in_force(&self) -> Option<usize> {
        self.integrator().rk4_substeps()
    }

    fn integrator(&self) -> Integrator {
        self.simulation.integrator(|| self.stiffest_omega_rad_s())
    }

    /// Checks every value and returns the first that is out of range, with its key path.
    pub fn validate(&self) -> Result<(), SpecError> {
        let n = self.n();
        match ChainModel::new(&self.arm()) {
            Ok(_) => {}
            Err(ModelError::InvalidLinkParameter { link, name, value, expected }) => {
                return Err(SpecError::new(format!("links[{link}].{name}"), fmt_value(value), expected));
            }
            Err(ModelError::InvalidParameter { name, value, expected }) => {
                return Err(SpecError::new(name.to_string(), fmt_value(value), expected));
            }
            Err(e) => return Err(SpecError::new("links", "an arm the model refuses", e.to_string())),
        }
        let sim = &self.simulation;
        sim.validate()?;
        let on_grid = |t: f64| sim.on_grid(t);
        let mut last = f64::NEG_INFINITY;
        for (i, s) in self.setpoint.iter().enumerate() {
            let p = format!("setpoint[{i}].time_s");
            check(&p, s.time_s, s.time_s.is_finite() && s.time_s >= 0.0, "a finite time >= 0")?;
            if i == 0 {
                check(&p, s.time_s, s.time_s == 0.0, "0 for the first setpoint (the run starts on it)")?;
            }
            check(&p, s.time_s, s.time_s > last, &format!("a time after the previous entry's ({})", fmt_value(last)))?;
            check(&p, s.time_s, s.time_s < sim.horizon_s, &format!("a time inside the horizon (< {})", sim.horizon_s))?;
            check(&p, s.time_s, on_grid(s.time_s), "a whole number of sample times (simulation.sample_time_s)")?;
            let path = format!("setpoint[{i}].theta_rad");
            if s.theta_rad.len() != n {
                return Err(SpecError::new(path, format!("{} angles", s.theta_rad.len()), format!("one angle per link ({n})")));
            }
            for (j, v) in s.theta_rad.iter().enumerate() {
                check(&format!("setpoint[{i}].theta_rad[{j}]"), *v, v.is_finite(), "a finite angle")?;
            }
            last = s.time_s;
        }
        crate::spec::validate_payloads(&self.payload, sim)?;
        let c = &self.controller;
        let vector = |path: &str, v: &Option<Vec<f64>>, len: usize, ok: &dyn Fn(f64) -> bool, expected: &str| -> Result<(), SpecError> {
            if let Some(v) = v {
                if v.len() != len {
                    return Err(SpecError::new(path, format!("{} numbers", v.len()), format!("{len} numbers")));
                }
                for (i, x) in v.iter().enumerate() {
                    check(&format!("{path}[{i}]"), *x, ok(*x), expected)?;
                }
            }
            Ok(())
        };
        vector("controller.q", &c.q, 2 * n, &|x| x.is_finite() && x > 0.0, "a finite weight > 0")?;
        vector("controller.r", &c.r, n, &|x| x.is_finite() && x > 0.0, "a finite weight > 0")?;
        for (i, g) in c.pd_gains.iter().enumerate() {
            check(&format!("controller.pd_gains[{i}]"), *g, g.is_finite() && *g > 0.0, "a finite gain > 0")?;
        }
        let f = &c.fast;
        positive("controller.fast.lq_r", f.lq_r)?;
        positive("controller.fast.torque_bound_n_m", f.torque_bound_n_m)?;
        positive("controller.fast.boundary_width", f.boundary_width)?;
        positive("controller.fast.k1", f.k1)?;
        positive("controller.fast.k2", f.k2)?;
        let l = &self.learning;
        vector("learning.k0", &l.k0, 2 * n * n, &|x| x.is_finite(), "a finite gain")?;
        self.validate_learning()?;
        if let Some(m) = self.truth.n_modes {
            if !(1..=20).contains(&m) {
                return Err(SpecError::new("truth.n_modes", m.to_string(), "1..=20 modes on every flexible link of the simulated arm"));
            }
            if self.model_free_links() {
                return Err(SpecError::new(
                    "truth.n_modes",
                    m.to_string(),
                    "no [truth] on an arm whose links are all rigid (it has no modes)",
                ));
            }
            if let Err(e) = ChainModel::new(&self.plant_arm()) {
                return Err(SpecError::new("truth.n_modes", m.to_string(), format!("a simulated arm the model takes ({e})")));
            }
        }
        sim.check_substeps(|| self.stiffest_omega_rad_s())?;
        if self.model_free_links() && !matches!(c.fast.law, ChainFastKind::None) {
            return Err(SpecError::new(
                "controller.fast.law",
                format!("{:?}", c.fast.law).to_lowercase(),
                "\"none\" on an arm whose links are all rigid",
            ));
        }
        Ok(())
    }

    /// The `[learning]` checks after K_0's (in the file's order).
    fn validate_learning(&self) -> Result<(), SpecError> {
        let (l, sim) = (&self.learning, &self.simulation);
        positive("learning.duration_s", l.duration_s)?;
        check("learning.duration_s", l.duration_s, l.duration_s <= 1e4, "at most 1e4 s of data")?;
        positive("learning.interval_s", l.interval_s)?;
        check("learning.interval_s", l.interval_s, l.interval_s <= l.duration_s, "an interval <= learning.duration_s")?;
        check(
            "learning.interval_s",
            l.interval_s,
            l.interval_s >= sim.sample_time_s && sim.on_grid(l.interval_s),
            "a whole number (>= 1) of sample times",
        )?;
        check("learning.rank_tolerance", l.rank_tolerance, l.rank_tolerance > 0.0 && l.rank_tolerance < 1.0, "a value in (0, 1)")?;
        check("learning.max_relative_residual", l.max_relative_residual, l.max_relative_residual > 0.0, "a bound > 0 (inf: no check)")?;
        positive("learning.tolerance", l.tolerance)?;
        if l.max_iterations == 0 {
            return Err(SpecError::new("learning.max_iterations", "0", "an integer >= 1"));
        }
        let e = &l.exploration;
        check(
            "learning.exploration.amplitude_n_m",
            e.amplitude_n_m,
            e.amplitude_n_m.is_finite() && e.amplitude_n_m >= 0.0,
            "a finite amplitude >= 0",
        )?;
        positive("learning.exploration.freq_min_rad_s", e.freq_min_rad_s)?;
        check(
            "learning.exploration.freq_max_rad_s",
            e.freq_max_rad_s,
            e.freq_max_rad_s.is_finite() && e.freq_max_rad_s >= e.freq_min_rad_s,
            "a finite frequency >= freq_min_rad_s",
        )?;
        if !(1..=1000).contains(&e.terms) {
            return Err(SpecError::new("learning.exploration.terms", e.terms.to_string(), "an integer in 1..=1000"));
        }
        Ok(())
    }

    fn model_free_links(&self) -> bool {
        self.links.iter().all(|l| l.rigid)
    }

    /// The learning options this scenario resolves to.
    pub fn learning_options(&self) -> ChainLearning {
        let n = self.n();
        let l = &self.learning;
        let e = &l.exploration;
        let mut o = ChainLearning::default_for(n);
        o.k0 = self.k0();
        o.q = self.q();
        o.r = self.r();
        o.duration_s = l.duration_s;
        o.interval_s = l.interval_s;
        o.exploration = SumOfSines::seeded(n, e.terms, e.amplitude_n_m / e.terms as f64, e.freq_min_rad_s, e.freq_max_rad_s, e.seed);
        o.fast = self.controller.fast.law();
        o.radp.rank_tolerance = l.rank_tolerance;
        o.radp.max_relative_residual = l.max_relative_residual;
        o.radp.stop.tolerance = l.tolerance;
        o.radp.stop.max_iterations = l.max_iterations;
        o.sample_time_s = self.simulation.sample_time_s;
        o.integrator = self.integrator();
        o
    }

    /// The learning phase (from rest at the first setpoint, on the arm at t = 0), within
    /// [`crate::budget::DEFAULT_MAX_MEMORY_BYTES`].
    pub fn learn(&self) -> Result<ChainLearnReport, CompositeError> {
        self.learn_with_limit(crate::budget::DEFAULT_MAX_MEMORY_BYTES)
    }

    /// [`Self::learn`] with a memory limit of `max_memory_bytes`.
    pub fn learn_with_limit(&self, max_memory_bytes: u64) -> Result<ChainLearnReport, CompositeError> {
        self.validate()?;
        self.learning_resources().check(max_memory_bytes)?;
        let model = ChainModel::new(&self.arm())?;
        let plant = ChainModel::new(&self.plant_arm())?;
        let sp = self.setpoints()[0].1.clone();
        let l = chain_learn_on(&model, &plant, &sp, &self.learning_options()).map_err(|e| self.advised(e, Phase::Learning))?;
        let n = self.n();
        Ok(ChainLearnReport {
            k_learned: rows(&l.k_learned, n),
            k_lqr: rows(&l.k_lqr, n),
            gain_error: l.relative_error,
            iterations: l.radp.iterates.iterations(),
            rank: l.radp.rank,
            required_rank: l.radp.required_rank,
            condition: l.radp.condition,
            iterates: l
                .radp
                .iterates
                .gains
                .iter()
                .map(|g| (0..g.nrows()).map(|i| (0..g.ncols()).map(|j| g[(i, j)]).collect()).collect())
                .collect(),
        })
    }

    /// The control run of this scenario's schedules, sampling and integrator with slow gain
    /// `gain` (n × 2n row-major) and fast law `fast`.
    pub fn control(&self, gain: Vec<f64>, fast: ChainFastLaw) -> ChainControl {
        ChainControl {
            gain,
            fast,
            setpoints: self.setpoints(),
            payloads: self.payload.iter().map(|p| (p.time_s, p.payload_kg, p.payload_inertia_kg_m2)).collect(),
            sample_time_s: self.simulation.sample_time_s,
            horizon_s: self.simulation.horizon_s,
            integrator: self.integrator(),
            record_every: self.simulation.record_every,
            truth_modes: self.truth.n_modes,
        }
    }

    /// Learning (when the controller learns), then the control run, within
    /// [`crate::budget::DEFAULT_MAX_MEMORY_BYTES`].
    pub fn run(&self) -> Result<ChainRun, CompositeError> {
        self.run_with_limit(crate::budget::DEFAULT_MAX_MEMORY_BYTES)
    }

    /// [`Self::run`] with a memory limit of `max_memory_bytes`.
    pub fn run_with_limit(&self, max_memory_bytes: u64) -> Result<ChainRun, CompositeError> {
        self.validate()?;
        self.resources().check(max_memory_bytes)?;
        let n = self.n();
        let model = ChainModel::new(&self.arm())?;
        let setpoints = self.setpoints();
        let k_lqr = chain_lqr_gain(&model, &setpoints[0].1, &self.q(), &self.r())?;
        let learns = self.controller.kind.learns();
        let learned = if learns { Some(self.learn()?) } else { None };
        let gain: Vec<f64> = match self.controller.kind {
            ChainKindSpec::Composite | ChainKindSpec::SlowOnly => learned.as_ref().map(|l| l.k_learned.concat()).unwrap_or_default(),
            ChainKindSpec::LqrComposite => k_lqr.clone(),
            ChainKindSpec::Pd => {
                let mut k = vec![0.0; 2 * n * n];
                for i in 0..n {
                    k[i * 2 * n + i] = self.controller.pd_gains[0];
                    k[i * 2 * n + n + i] = self.controller.pd_gains[1];
                }
                k
            }
        };
        let fast = if self.controller.kind == ChainKindSpec::SlowOnly { ChainFastLaw::None } else { self.controller.fast.law() };
        let control = self.control(gain, fast);
        let (metrics, trajectory) = chain_run(&self.arm(), &control).map_err(|e| self.advised(e, Phase::Control(&control.gain)))?;
        let closed_loop_failure = self.closed_loop_failure(&metrics, &trajectory)?;
        Ok(ChainRun {
            closed_loop_failure,
            gain_error: learned.as_ref().map(|l| l.gain_error),
            k_learned: learned.as_ref().map(|l| l.k_learned.clone()),
            k_lqr: rows(&k_lqr, n),
            learning: learned.as_ref().map(|l| LearningSummary {
                iterations: l.iterations,
                rank: l.rank,
                required_rank: l.required_rank,
                condition: l.condition,
            }),
            iterates: learned.map(|l| l.iterates).unwrap_or_default(),
            warnings: chain_warnings(&metrics, &trajectory, self.setpoints().last().map_or(0.0, |s| s.0)),
            metrics,
            trajectory,
        })
    }

    /// `flexarm modes`: every link's clamped-mass modes (with its tip body) and the free
    /// frequencies of the whole arm linearised at rest, straight (θ = 0), with free joints.
    pub fn modes(&self) -> Result<crate::spec::ModesReport, CompositeError> {
        self.validate()?;
        let model = ChainModel::new(&self.arm())?;
        let hz = |w: f64| w / (2.0 * std::f64::consts::PI);
        let links = (0..self.n())
            .map(|i| {
                let (m, j) = model.tip_body(i)?;
                Ok::<_, CompositeError>(match model.link_model(i) {
                    Some(lm) => {
                        let ints = lm.integrals();
                        crate::spec::LinkModes {
                            frequencies_hz: lm.omegas_rad_s().into_iter().map(hz).collect(),
                            lambda: lm.modes().iter().map(|m| m.lambda()).collect(),
                            phi_tip: ints.phi_tip.clone(),
                            dphi_tip: ints.dphi_tip.clone(),
                            int_rho_phi: ints.int_rho_phi.clone(),
                            int_rho_x_phi: ints.int_rho_x_phi.clone(),
                            tip_body_kg: Some(m),
                            tip_body_inertia_kg_m2: Some(j),
                        }
                    }
                    None => crate::spec::LinkModes {
                        frequencies_hz: vec![],
                        lambda: vec![],
                        phi_tip: vec![],
                        dphi_tip: vec![],
                        int_rho_phi: vec![],
                        int_rho_x_phi: vec![],
                        tip_body_kg: Some(m),
                        tip_body_inertia_kg_m2: Some(j),
                    },
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let free = model.free_frequencies_hz(&vec![0.0; self.n()])?;
        // Two more modes on every flexible link (up to the maximum).
        let mut finer = self.arm();
        let mut grew = false;
        for l in finer.links.iter_mut().filter(|l| !l.rigid) {
            let more = (l.modes() + 2).min(flex_model::MAX_MODES);
            grew |= more > l.modes();
            l.n_modes = Some(more);
        }
        let fine = if grew { ChainModel::new(&finer)?.free_frequencies_hz(&vec![0.0; self.n()])? } else { vec![] };
        let (free_frequencies_change, warnings) =
            crate::spec::frequency_change(&free, &fine, "the flexible links' n_modes (links[i].n_modes)");
        Ok(crate::spec::ModesReport {
            links,
            free_frequencies_hz: free,
            truth_free_frequencies_hz: None,
            free_frequencies_change,
            warnings,
        })
    }
}

impl ChainSpec {
    /// The keys that set the loop of `phase`: the learning loop's, or the control run's slow gain.
    fn loop_gain_keys(&self, phase: Phase<'_>) -> &'static str {
        if let Phase::Learning = phase {
            return "learning.k0, learning.exploration or controller.fast";
        }
        match self.controller.kind {
            ChainKindSpec::Pd => "controller.pd_gains or controller.fast",
            ChainKindSpec::LqrComposite => "controller.q, controller.r or controller.fast",
            ChainKindSpec::Composite | ChainKindSpec::SlowOnly => "controller.q, controller.r, controller.fast or the learning settings",
        }
    }

    /// `error` with what to change attached ([`CompositeError::WithAdvice`]) when there is
    /// something to say: a diverged simulation (the substeps, the integrator or the loop's keys,
    /// as for one link), a refused learning phase ([`Self::learning_advice`]), or a fast law that
    /// could not be designed around the slow gain in force (the fast subsystem is designed with
    /// the slow gain's action on it: a gain far out of scale leaves no finite design).
    fn advised(&self, error: CompositeError, phase: Phase<'_>) -> CompositeError {
        let advice = crate::spec::derive::divergence_advice(
            &error,
            self.substeps_in_force(),
            self.stiffest_omega_rad_s(),
            self.simulation.sample_time_s,
            self.loop_gain_keys(phase),
        )
        .or_else(|| match phase {
            Phase::Learning => self.learning_advice(&error),
            Phase::Control(gain) => self.design_advice(&error, gain),
        });
        match advice {
            Some(advice) => CompositeError::WithAdvice { cause: Box::new(error), advice },
            None => error,
        }
    }

    /// What to change when the fast law's design around the slow gain `gain` failed (an adp
    /// error of the control run): the keys of that gain, with its largest entry.
    fn design_advice(&self, error: &CompositeError, gain: &[f64]) -> Option<String> {
        let CompositeError::Adp(_) = error else { return None };
        let sig = crate::spec::derive::sig;
        let largest = gain.iter().map(|v| v.abs()).fold(0.0, f64::max);
        let what = match self.controller.kind {
            ChainKindSpec::Pd => format!(
                "controller.pd_gains = [{}, {}]: lower them, or check controller.fast (the fast law is designed with the \
                 slow gain's action on the fast subsystem: a gain far out of scale leaves no finite design)",
                sig(self.controller.pd_gains[0]),
                sig(self.controller.pd_gains[1])
            ),
            _ => format!(
                "the slow gain in force (largest entry {}) leaves the fast law no finite design; check {}",
                sig(largest),
                self.loop_gain_keys(Phase::Control(gain))
            ),
        };
        Some(what)
    }

    /// Whether K_0 leaves the design arm's slow subsystem, linearised at the first setpoint,
    /// unstable (false when that linearisation cannot be built).
    fn k0_leaves_the_slow_loop_unstable(&self) -> bool {
        let n = self.n();
        let Ok(model) = ChainModel::new(&self.arm()) else { return false };
        let Some((_, sp)) = self.setpoints().into_iter().next() else { return false };
        let Ok(dec) = sp_decompose::ChainDecomposition::new(&model, &sp) else { return false };
        let (a, b) = dec.slow();
        let k = nalgebra::DMatrix::from_row_slice(n, 2 * n, &self.k0());
        let acl = a - b * k;
        acl.complex_eigenvalues().iter().any(|l| !(l.re < 0.0))
    }

    /// What to change when the n-link learning phase failed with `error` (`None` for errors that
    /// are not about the learning data): too few data rows for the rank (fewer than twice the
    /// unknowns: lengthen `learning.duration_s`), else too little excitation (the exploration's
    /// amplitude and terms); an iteration cap reached (`learning.max_iterations`,
    /// `learning.tolerance`); a K_0 that does not hold the arm (`learning.k0`); else the plant.
    /// (The n-link learning is on the rigid-body coordinate and is not sensitive to the band's
    /// place against the first mode as one link's hub angle is: the DLS arm learns within 0.02 %
    /// with the band's top at 13 times its lowest clamped mode.)
    pub fn learning_advice(&self, error: &CompositeError) -> Option<String> {
        let CompositeError::Adp(e) = error else { return None };
        use adp::AdpError as A;
        if !crate::spec::derive::is_learning_data_error(e) {
            return None;
        }
        let sig = crate::spec::derive::sig;
        let (n, l, x) = (self.n(), &self.learning, &self.learning.exploration);
        let mut tips = vec![];
        if let A::NotConverged { .. } = e {
            tips.push(crate::spec::derive::iteration_cap_tip(l.max_iterations, l.tolerance));
        }
        if let A::DataMismatch { relative_residual, bound } = e
            && *relative_residual < 1e-2
        {
            // A misfit this small is the slow model's own O(ε) error, not bad data: the bound is
            // the setting to change (the default 1.5e-2 lies above it).
            tips.push(format!(
                "learning.max_relative_residual = {}: the data's misfit {} is below the default bound 1.5e-2; raise it (inf: no check)",
                sig(*bound),
                sig(*relative_residual)
            ));
        }
        // A K_0 that does not hold the design arm's linearised slow subsystem spoils whatever
        // the data then show (a diverging run leaves a rank-deficient [I_xx, I_xu], rank 17
        // of 18 for K_0 = [−1, 0, …]): name it first. Only then: data that refuse a K_0 that
        // holds the design arm point at the plant (e.g. a truth with modes the design does not
        // damp). The design model is read for this advice only, never for the learning.
        if self.k0_leaves_the_slow_loop_unstable() {
            tips.push("learning.k0: give a gain that holds the arm at the first setpoint (omitted: [I, I])".to_string());
        }
        if let A::InsufficientExcitation { rank, required, .. } = e {
            let (rank, required) = (*rank, *required);
            let rows = (l.duration_s / l.interval_s).round() as usize;
            if rows < 2 * required {
                tips.push(format!(
                    "learning.duration_s = {} gives {rows} data rows of learning.interval_s = {} (rank {rank}, {required} \
                     needed): at least {} s, or a shorter interval",
                    sig(l.duration_s),
                    sig(l.interval_s),
                    sig(2.0 * required as f64 * l.interval_s)
                ));
            } else {
                let k0 = self.k0();
                let kp = (0..n).map(|i| k0[i * 2 * n + i].abs()).fold(0.0, f64::max);
                tips.push(format!(
                    "learning.exploration.amplitude_n_m = {} (it moves a joint by about {} rad against K_0's position gain) or \
                     learning.exploration.terms = {}: raise them",
                    sig(x.amplitude_n_m),
                    sig(x.amplitude_n_m / kp.max(f64::MIN_POSITIVE)),
                    x.terms
                ));
            }
        }
        if tips.is_empty() {
            tips.push(
                "the learning settings leave nothing to name; the misfit is in the plant (vibration the fast law does not \
                 damp, or an integrator error: see controller.fast and simulation.substeps), or lengthen learning.duration_s"
                    .to_string(),
            );
            if let Some(m) = self.truth.n_modes {
                tips.push(format!(
                    "truth.n_modes = {m}: the simulated arm has modes that the design ([[links]] n_modes) neither sees nor damps; \
                     design with as many modes, or add structural damping (links[i].damping_ratio) if the real arm has it"
                ));
            }
        }
        Some(tips.join("; "))
    }

    /// The closed-loop verdict of an n-link run ([`crate::closed_loop_failure`] per joint that
    /// did not settle), judged only 10/ω_s after the last change, ω_s the slowest closed-loop
    /// pole magnitude of the slow subsystem under its LQR gain at the last setpoint with the
    /// heaviest payload of the run (for one link this is (q1/r)^{1/4}/√J, the one-link rule).
    fn closed_loop_failure(&self, m: &ChainMetrics, t: &ChainTrajectory) -> Result<Option<String>, CompositeError> {
        if m.settling_time_s.iter().all(|s| !s.is_nan()) {
            return Ok(None);
        }
        let setpoints = self.setpoints();
        let last = &setpoints[setpoints.len() - 1].1;
        let before = if setpoints.len() > 1 { setpoints[setpoints.len() - 2].1.clone() } else { vec![0.0; self.n()] };
        let mut arm = self.arm();
        if let Some(p) =
            self.payload.iter().filter(|p| p.payload_kg > arm.tip.payload_kg).reduce(|a, b| if b.payload_kg > a.payload_kg { b } else { a })
        {
            arm.tip.payload_kg = p.payload_kg;
            arm.tip.payload_inertia_kg_m2 = arm.tip.payload_inertia_kg_m2.max(p.payload_inertia_kg_m2);
        }
        // Without a linearised LQR loop to time it by (a model or solver refusal at the
        // heaviest payload), no verdict: the run's outputs and warnings still stand.
        let Some(omega_s) = ChainModel::new(&arm).ok().and_then(|m| slowest_lqr_pole(&m, last, &self.q(), &self.r()).ok()) else {
            return Ok(None);
        };
        let min_segment_s = 10.0 / omega_s;
        for i in 0..self.n() {
            if m.settling_time_s[i].is_nan()
                && let Some(f) =
                    crate::closed_loop_failure(&t.times, &t.theta[i], &t.theta_d[i], &t.payload_kg, last[i] - before[i], min_segment_s)
            {
                return Ok(Some(format!("joint {}: {f}", i + 1)));
            }
        }
        Ok(None)
    }
}

/// min |λ| over the closed-loop poles of the slow subsystem linearised at `theta` under its LQR
/// gain \[rad/s\].
fn slowest_lqr_pole(model: &ChainModel, theta: &[f64], q: &[f64], r: &[f64]) -> Result<f64, CompositeError> {
    let k = chain_lqr_gain(model, theta, q, r)?;
    let dec = sp_decompose::ChainDecomposition::new(model, theta)?;
    let (a, b) = dec.slow();
    let n = b.ncols();
    let km = nalgebra::DMatrix::from_row_slice(n, 2 * n, &k);
    let closed = a - b * km;
    Ok(closed.complex_eigenvalues().iter().map(|l| l.norm()).fold(f64::INFINITY, f64::min))
}

/// The goal warnings of every joint and link of an n-link run (its decay times count from the
/// last setpoint change `t_last_change`).
fn chain_warnings(m: &ChainMetrics, t: &ChainTrajectory, t_last_change: f64) -> Vec<String> {
    let end = t.times.last().copied().unwrap_or(0.0);
    // The n-link decay time counts from the last setpoint change.
    let decayed = |i: usize| m.vibration_decay_time_s.get(i).is_some_and(|d| t_last_change + d < end);
    (0..m.settling_time_s.len())
        .flat_map(|i| crate::goal_warnings(&format!("joint {}", i + 1), m.settling_time_s[i], m.overshoot_percent[i], decayed(i), end))
        .collect()
}

impl ChainSpec {
    /// What the learning phase alone (`flexarm learn`) will cost.
    pub fn learning_resources(&self) -> crate::budget::Resources {
        let sim = &self.simulation;
        crate::budget::Resources::of_run(0.0, self.learning.duration_s, sim.sample_time_s, sim.record_every, self.budget_states(), None)
    }

    /// The state size the estimate counts: the larger of the design's and the simulated arm's.
    fn budget_states(&self) -> usize {
        let modes: usize = (0..self.links.len()).map(|i| self.plant_link_modes(i).max(self.links[i].modes())).sum();
        2 * (self.links.len() + modes)
    }

    /// What this run will cost ([`crate::budget::Resources::of_run`]).
    pub fn resources(&self) -> crate::budget::Resources {
        let learns = self.controller.kind.learns();
        let sim = &self.simulation;
        crate::budget::Resources::of_run(
            sim.horizon_s,
            if learns { self.learning.duration_s } else { 0.0 },
            sim.sample_time_s,
            sim.record_every,
            self.budget_states(),
            None,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The slowest pole of the LQR slow loop: for one link the slow subsystem is J θ̈ = τ with
    /// J the whole arm's inertia about the joint, whose LQR loop has |λ| = (q1/r)^{1/4}/√J for
    /// both poles (the one-link rule of the verdict); on DLS's arm at [0.6, 0.4] rad it puts the
    /// verdict 10/ω_s = 5.8 s after the step (the README's figure).
    #[test]
    fn the_slowest_lqr_pole_is_the_one_link_rule_on_one_link() {
        let link = LinkConfig { joint_inertia_kg_m2: 0.3, joint_mass_kg: 0.0, ..LinkConfig::default() };
        let tip = TipConfig { payload_kg: 0.2, payload_inertia_kg_m2: 1e-3 };
        let model = ChainModel::new(&ChainConfig { links: vec![link.clone()], tip }).unwrap();
        let (l, rho) = (link.length_m, link.density_kg_per_m);
        let j = 0.3 + rho * l.powi(3) / 3.0 + 0.2 * l * l + 1e-3;
        let (q1, r) = (4.0, 0.5);
        let w = slowest_lqr_pole(&model, &[0.3], &[q1, 0.4], &[r]).unwrap();
        let expected = (q1 / r).sqrt().sqrt() / j.sqrt();
        // Both poles have this magnitude; the eigenvalue solver's round-off is ~1e-15.
        assert!((w - expected).abs() <= 1e-10 * expected, "{w} against {expected}");
        let dls: ChainSpec = serde_json::from_value(serde_json::json!({"links": [{}, {}]})).unwrap();
        let w = slowest_lqr_pole(&ChainModel::new(&dls.arm()).unwrap(), &[0.6, 0.4], &dls.q(), &dls.r()).unwrap();
        assert_eq!(format!("{:.1}", 10.0 / w), "5.8");
    }
}
