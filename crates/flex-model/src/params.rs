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

/// A beam given by its material and a rectangular section (DESIGN.md §21): ρA = ρ_m·b·t and
/// EI = E·b·t³/12, the section bending about its width (a strip of width b standing across the
/// plane of motion, thickness t in it: the default arm is an aluminium bar of 50 × 4 mm,
/// E = 69 GPa, ρ_m = 2700 kg/m³).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BeamSection {
    /// Young's modulus E \[Pa\].
    pub youngs_modulus_pa: f64,
    /// Density of the material ρ_m \[kg/m³\].
    pub material_density_kg_m3: f64,
    /// Width b of the section, across the plane of motion \[m\].
    pub width_m: f64,
    /// Thickness t of the section, in the plane of motion (the bending direction) \[m\].
    pub thickness_m: f64,
}

impl BeamSection {
    /// ρA = ρ_m·b·t \[kg/m\].
    pub fn density_kg_per_m(&self) -> f64 {
        self.material_density_kg_m3 * self.width_m * self.thickness_m
    }
    /// EI = E·b·t³/12 \[N m²\].
    pub fn flexural_rigidity_n_m2(&self) -> f64 {
        self.youngs_modulus_pa * self.width_m * self.thickness_m.powi(3) / 12.0
    }
    /// Checks each value: finite and > 0, by its key.
    pub fn validate(&self) -> Result<(), ModelError> {
        positive("youngs_modulus_pa", self.youngs_modulus_pa)?;
        positive("material_density_kg_m3", self.material_density_kg_m3)?;
        positive("width_m", self.width_m)?;
        positive("thickness_m", self.thickness_m)?;
        Ok(())
    }
}

/// Plain-data description of a one-link flexible arm; validate it with [`ArmParams::new`].
///
/// Deserialising it (e.g. the `[arm]` table of a scenario file) fills every omitted key from
/// the default arm ([`ArmConfig::default_arm`] with no payload) and rejects unknown keys. The
/// beam is given either as `density_kg_per_m` and `flexural_rigidity_n_m2`, or by material and
/// section (`youngs_modulus_pa`, `material_density_kg_m3`, `width_m`, `thickness_m`, all four:
/// [`BeamSection`]), which sets both; a table with keys of both forms is refused. Serialising
/// writes the form it was read in (a section whose ρA and EI still match the two fields), so
/// that reading the output back gives the same arm.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(try_from = "ArmConfigRepr")]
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
    /// The material and section the beam was given by, if it was (`density_kg_per_m` and
    /// `flexural_rigidity_n_m2` are then its ρA and EI).
    pub section: Option<BeamSection>,
}

/// The `[arm]` table as written: every key optional, the section's keys beside the others.
#[derive(Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
struct ArmConfigRepr {
    #[serde(skip_serializing_if = "Option::is_none")]
    length_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    density_kg_per_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    flexural_rigidity_n_m2: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    youngs_modulus_pa: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    material_density_kg_m3: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    width_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    thickness_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    hub_inertia_kg_m2: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    payload_kg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    payload_inertia_kg_m2: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    n_modes: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    damping_ratio: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    nonlinearity: Option<Nonlinearity>,
}

impl TryFrom<ArmConfigRepr> for ArmConfig {
    type Error = String;
    fn try_from(r: ArmConfigRepr) -> Result<Self, String> {
        let d = ArmConfig::default();
        let section = section_of(
            [r.youngs_modulus_pa, r.material_density_kg_m3, r.width_m, r.thickness_m],
            r.density_kg_per_m,
            r.flexural_rigidity_n_m2,
        )?;
        Ok(ArmConfig {
            length_m: r.length_m.unwrap_or(d.length_m),
            density_kg_per_m: section.map_or(r.density_kg_per_m.unwrap_or(d.density_kg_per_m), |s| s.density_kg_per_m()),
            flexural_rigidity_n_m2: section
                .map_or(r.flexural_rigidity_n_m2.unwrap_or(d.flexural_rigidity_n_m2), |s| s.flexural_rigidity_n_m2()),
            hub_inertia_kg_m2: r.hub_inertia_kg_m2.unwrap_or(d.hub_inertia_kg_m2),
            payload_kg: r.payload_kg.unwrap_or(d.payload_kg),
            payload_inertia_kg_m2: r.payload_inertia_kg_m2.unwrap_or(d.payload_inertia_kg_m2),
            n_modes: r.n_modes.unwrap_or(d.n_modes),
            damping_ratio: r.damping_ratio.unwrap_or(d.damping_ratio),
            nonlinearity: r.nonlinearity.unwrap_or(d.nonlinearity),
            section,
        })
    }
}

/// The material and section of a beam's table (`[arm]` or a `[[links]]` entry) from its four
/// keys, in the order E, ρ_m, b, t: none given, or all four with neither `density_kg_per_m`
/// nor `flexural_rigidity_n_m2` beside them (`density`, `rigidity`); otherwise a message that
/// names the keys given and the ones missing.
pub(crate) fn section_of(keys: [Option<f64>; 4], density: Option<f64>, rigidity: Option<f64>) -> Result<Option<BeamSection>, String> {
    const NAMES: [&str; 4] = ["youngs_modulus_pa", "material_density_kg_m3", "width_m", "thickness_m"];
    let given: Vec<&str> = NAMES.iter().zip(&keys).filter(|(_, v)| v.is_some()).map(|(k, _)| *k).collect();
    match keys {
        _ if given.is_empty() => Ok(None),
        [Some(e), Some(rho), Some(b), Some(t)] => {
            let direct: Vec<&str> = [("density_kg_per_m", density), ("flexural_rigidity_n_m2", rigidity)]
                .iter()
                .filter(|(_, v)| v.is_some())
                .map(|(k, _)| *k)
                .collect();
            if !direct.is_empty() {
                return Err(format!(
                    "the beam is given twice ({} beside the material and section): give either density_kg_per_m and \
                     flexural_rigidity_n_m2, or youngs_modulus_pa, material_density_kg_m3, width_m and thickness_m",
                    direct.join(" and ")
                ));
            }
            Ok(Some(BeamSection { youngs_modulus_pa: e, material_density_kg_m3: rho, width_m: b, thickness_m: t }))
        }
        _ => {
            let missing: Vec<&str> = NAMES.iter().zip(&keys).filter(|(_, v)| v.is_none()).map(|(k, _)| *k).collect();
            Err(format!(
                "an incomplete material and section ({} given): add {} (all four set ρA and EI)",
                given.join(", "),
                missing.join(", ")
            ))
        }
    }
}

impl BeamSection {
    /// This section, if `density` and `rigidity` are still its ρA and EI (to 1e-12 relative):
    /// a description edited field by field afterwards is the two fields' beam.
    pub fn matching(self, density: f64, rigidity: f64) -> Option<Self> {
        let same = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs();
        (same(self.density_kg_per_m(), density) && same(self.flexural_rigidity_n_m2(), rigidity)).then_some(self)
    }
}

impl ArmConfig {
    /// The section in force: the one the beam was given by, while ρA and EI still are its own
    /// (a config edited field by field afterwards is the two fields' arm).
    pub fn section_in_force(&self) -> Option<BeamSection> {
        self.section.and_then(|s| s.matching(self.density_kg_per_m, self.flexural_rigidity_n_m2))
    }
}

impl Serialize for ArmConfig {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let section = self.section_in_force();
        ArmConfigRepr {
            length_m: Some(self.length_m),
            density_kg_per_m: section.is_none().then_some(self.density_kg_per_m),
            flexural_rigidity_n_m2: section.is_none().then_some(self.flexural_rigidity_n_m2),
            youngs_modulus_pa: section.map(|s| s.youngs_modulus_pa),
            material_density_kg_m3: section.map(|s| s.material_density_kg_m3),
            width_m: section.map(|s| s.width_m),
            thickness_m: section.map(|s| s.thickness_m),
            hub_inertia_kg_m2: Some(self.hub_inertia_kg_m2),
            payload_kg: Some(self.payload_kg),
            payload_inertia_kg_m2: Some(self.payload_inertia_kg_m2),
            n_modes: Some(self.n_modes),
            damping_ratio: Some(self.damping_ratio),
            nonlinearity: Some(self.nonlinearity),
        }
        .serialize(serializer)
    }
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
            section: None,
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
        if let Some(s) = config.section_in_force() {
            s.validate()?;
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn arm(v: serde_json::Value) -> Result<ArmConfig, String> {
        serde_json::from_value(v).map_err(|e| e.to_string())
    }

    #[test]
    fn a_material_and_section_set_the_beam_and_round_trip() {
        // The default arm is an aluminium bar of 50 × 4 mm: 2700 kg/m³ · 0.05 · 0.004 = 0.54 kg/m,
        // 69 GPa · 0.05 · 0.004³/12 = 18.4 N m².
        let a = arm(serde_json::json!({
            "youngs_modulus_pa": 69e9, "material_density_kg_m3": 2700.0, "width_m": 0.05, "thickness_m": 0.004
        }))
        .unwrap();
        let d = ArmConfig::default();
        assert!((a.density_kg_per_m - d.density_kg_per_m).abs() < 1e-12 * d.density_kg_per_m, "{}", a.density_kg_per_m);
        assert!(
            (a.flexural_rigidity_n_m2 - d.flexural_rigidity_n_m2).abs() < 1e-12 * d.flexural_rigidity_n_m2,
            "{}",
            a.flexural_rigidity_n_m2
        );
        assert_eq!((a.length_m, a.hub_inertia_kg_m2, a.n_modes), (d.length_m, d.hub_inertia_kg_m2, d.n_modes));
        // Written in the form it was read in, and read back to the same arm.
        let v = serde_json::to_value(&a).unwrap();
        assert_eq!(v["thickness_m"], 0.004);
        assert!(v.get("density_kg_per_m").is_none() && v.get("flexural_rigidity_n_m2").is_none(), "{v}");
        assert_eq!(arm(v).unwrap(), a);
        let direct = serde_json::to_value(&d).unwrap();
        assert!(direct.get("youngs_modulus_pa").is_none() && direct["density_kg_per_m"] == 0.54);
        assert_eq!(arm(direct).unwrap(), d);
        // A config edited field by field afterwards is the fields' arm.
        let edited = ArmConfig { flexural_rigidity_n_m2: 9.0, ..a.clone() };
        assert!(edited.section_in_force().is_none());
        let v = serde_json::to_value(&edited).unwrap();
        assert_eq!((v["flexural_rigidity_n_m2"].as_f64(), v.get("width_m")), (Some(9.0), None));
        // The section's own values are checked by their keys.
        let bad = ArmConfig { section: Some(BeamSection { youngs_modulus_pa: -1.0, ..a.section.unwrap() }), ..a.clone() };
        let bad = ArmConfig { flexural_rigidity_n_m2: bad.section.unwrap().flexural_rigidity_n_m2(), ..bad };
        assert!(matches!(ArmParams::new(bad), Err(ModelError::InvalidParameter { name: "youngs_modulus_pa", .. })));
        assert!(ArmParams::new(a).is_ok());
    }

    #[test]
    fn both_forms_or_half_a_section_are_refused_by_name() {
        let e = arm(serde_json::json!({
            "density_kg_per_m": 0.54, "youngs_modulus_pa": 69e9, "material_density_kg_m3": 2700.0, "width_m": 0.05, "thickness_m": 0.004
        }))
        .unwrap_err();
        assert!(e.contains("given twice") && e.contains("density_kg_per_m beside"), "{e}");
        let e = arm(serde_json::json!({ "youngs_modulus_pa": 69e9, "width_m": 0.05 })).unwrap_err();
        assert!(e.contains("add material_density_kg_m3, thickness_m"), "{e}");
        let e = arm(serde_json::json!({ "length_m": 1.0, "stiffness": 3.0 })).unwrap_err();
        assert!(e.contains("unknown field `stiffness`"), "{e}");
        // Omitted keys are the default arm's.
        assert_eq!(arm(serde_json::json!({})).unwrap(), ArmConfig::default());
        assert_eq!(arm(serde_json::json!({ "payload_kg": 0.2 })).unwrap(), ArmConfig::default_arm(0.2));
    }
}
