//! The planar n-link flexible arm of De Luca & Siciliano (IEEE Trans. SMC 21(4), 1991; DESIGN.md §12).
//!
//! Joints i = 1..n rotate about vertical axes (horizontal plane, no gravity). Joint i carries a
//! hub of rotor inertia J_hi (spinning with link i's base) and motor mass m_hi (at link i−1's tip);
//! link i is an Euler-Bernoulli beam (L_i, ρ_i, EI_i) with N_i clamped-mass modes whose tip
//! body is *everything beyond it* (the downstream hubs, links and the payload, straight, as one
//! rigid body: mass and inertia about the link tip, parallel-axis terms included), or rigid
//! (N_i = 0). The payload (m_p, J_p) sits at the last tip and turns with the tip slope.
//!
//! Generalised coordinates q = [θ_1..θ_n, δ_1 (N_1), …, δ_n (N_n)], state x = [q, q̇].
//! Kinematics (small deflection, no axial shortening, as DLS): link i's base frame has the
//! absolute angle α_i = Σ_{j≤i} θ_j + Σ_{j<i} φ_j'(L_j)ᵀδ_j, a point at abscissa ξ sits at
//! p_i(ξ) = r_i + R(α_i)[ξ, w_i(ξ)], w_i = φ_iᵀδ_i, and r_{i+1} = p_i(L_i).
//!
//! The equations are Lagrange's, M(q)q̈ + h(q, q̇) + Kq + Dq̇ = Bτ, written in closed form:
//! the generalised inertia forces Σ∫(∂p/∂q)ᵀp̈ dm of every body reduce, per link, to the
//! modal integrals ∫ρφ, ∫ρξφ, ∫ρφφᵀ, φ(L), φ'(L) (the integrals DLS's closed form is built of),
//! with the Jacobians of r_i and α_i propagated along the chain. Nothing is dropped:
//! the centrifugal softening −α̇²∫ρφφᵀδ, the Coriolis 2α̇δᵀ∫ρφφᵀδ̇, the δ-dependent inertia
//! δᵀ∫ρφφᵀδ and every coupling through the rotating frames are kept. For n = 1 this is exactly
//! the one-link model [`crate::ArmModel`] with [`crate::Nonlinearity::Full`].
//!
//! B = [I_n; 0] (joint torques), K = blockdiag(0, ω_{ij}²), D = blockdiag(0, 2ζ_iω_{ij}): the modes
//! have unit modal mass with their tip body, so the strain energy is ½Σω²δ².

use crate::error::{ModelError, non_negative};
use crate::model::{ArmModel, check_len};
use crate::params::{ArmConfig, ArmParams, BeamSection, MAX_MODES, Nonlinearity};
use crate::sim::Plant;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Largest number of links.
pub const MAX_LINKS: usize = 6;
/// Largest number of generalised coordinates n + ΣN_i (the dynamics run on stack arrays of this size).
pub const MAX_COORDS: usize = 24;

/// One link and the joint that drives it (a `[[links]]` table of a scenario file).
///
/// Omitted keys take DLS's example link (L = 0.5 m, ρ = 0.2 kg/m, EI = 1 N m², two modes,
/// J_h = 0.1 kg m², m_h = 1 kg, no damping). A flexible link's beam is given either as
/// `density_kg_per_m` and `flexural_rigidity_n_m2`, or by material and section
/// (`youngs_modulus_pa`, `material_density_kg_m3`, `width_m`, `thickness_m`, all four:
/// [`BeamSection`], ρA = ρ_m·b·t, EI = E·b·t³/12), as `[arm]` is; a table with keys of both
/// forms, or a section on a rigid link (which has no EI), is refused. Serialising writes the
/// form it was read in.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(try_from = "LinkConfigRepr")]
pub struct LinkConfig {
    /// Link length L \[m\].
    pub length_m: f64,
    /// Linear mass density ρ \[kg/m\].
    pub density_kg_per_m: f64,
    /// Flexural rigidity EI \[N m²\] (flexible links; must be absent when `rigid`).
    pub flexural_rigidity_n_m2: Option<f64>,
    /// A rigid link (no modes).
    pub rigid: bool,
    /// Number of clamped-mass modes (1..=20 for a flexible link; 0 or absent for a rigid one).
    pub n_modes: Option<usize>,
    /// Rotor inertia of the joint's hub \[kg m²\] (turns with the link's base).
    pub joint_inertia_kg_m2: f64,
    /// Mass of the joint's motor \[kg\], carried at the tip of the previous link (no effect for joint 1).
    pub joint_mass_kg: f64,
    /// Modal damping ratio ζ.
    pub damping_ratio: f64,
    /// The material and section the beam was given by, if it was (`density_kg_per_m` and
    /// `flexural_rigidity_n_m2` are then its ρA and EI).
    pub section: Option<BeamSection>,
}

/// A `[[links]]` table as written: every key optional, the section's keys beside the others.
#[derive(Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
struct LinkConfigRepr {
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
    rigid: Option<bool>,
    #[serde(skip_serializing_if = "Option::is_none")]
    n_modes: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    joint_inertia_kg_m2: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    joint_mass_kg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    damping_ratio: Option<f64>,
}

impl TryFrom<LinkConfigRepr> for LinkConfig {
    type Error = String;
    fn try_from(r: LinkConfigRepr) -> Result<Self, String> {
        let d = LinkConfig::de_luca_siciliano();
        let section = crate::params::section_of(
            [r.youngs_modulus_pa, r.material_density_kg_m3, r.width_m, r.thickness_m],
            r.density_kg_per_m,
            r.flexural_rigidity_n_m2,
        )?;
        let rigid = r.rigid.unwrap_or(false);
        if rigid && section.is_some() {
            return Err("a material and section on a link marked rigid = true (it has no EI): give density_kg_per_m".into());
        }
        Ok(LinkConfig {
            length_m: r.length_m.unwrap_or(d.length_m),
            density_kg_per_m: section.map_or(r.density_kg_per_m.unwrap_or(d.density_kg_per_m), |s| s.density_kg_per_m()),
            flexural_rigidity_n_m2: section.map(|s| s.flexural_rigidity_n_m2()).or(r.flexural_rigidity_n_m2),
            rigid,
            n_modes: r.n_modes,
            joint_inertia_kg_m2: r.joint_inertia_kg_m2.unwrap_or(d.joint_inertia_kg_m2),
            joint_mass_kg: r.joint_mass_kg.unwrap_or(d.joint_mass_kg),
            damping_ratio: r.damping_ratio.unwrap_or(d.damping_ratio),
            section,
        })
    }
}

impl LinkConfig {
    /// The section in force: the one the beam was given by, while ρA and EI still are its own.
    pub fn section_in_force(&self) -> Option<BeamSection> {
        self.section.and_then(|s| s.matching(self.density_kg_per_m, self.rigidity()))
    }
}

impl Serialize for LinkConfig {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let section = if self.rigid { None } else { self.section_in_force() };
        LinkConfigRepr {
            length_m: Some(self.length_m),
            density_kg_per_m: section.is_none().then_some(self.density_kg_per_m),
            flexural_rigidity_n_m2: if section.is_none() { self.flexural_rigidity_n_m2 } else { None },
            youngs_modulus_pa: section.map(|s| s.youngs_modulus_pa),
            material_density_kg_m3: section.map(|s| s.material_density_kg_m3),
            width_m: section.map(|s| s.width_m),
            thickness_m: section.map(|s| s.thickness_m),
            rigid: Some(self.rigid),
            n_modes: self.n_modes,
            joint_inertia_kg_m2: Some(self.joint_inertia_kg_m2),
            joint_mass_kg: Some(self.joint_mass_kg),
            damping_ratio: Some(self.damping_ratio),
        }
        .serialize(serializer)
    }
}

impl Default for LinkConfig {
    fn default() -> Self {
        Self::de_luca_siciliano()
    }
}

impl LinkConfig {
    /// DLS's example link: L = 0.5 m, ρ = 0.2 kg/m, EI = 1 N m², two modes, J_h = 0.1 kg m², m_h = 1 kg.
    pub fn de_luca_siciliano() -> Self {
        Self {
            length_m: 0.5,
            density_kg_per_m: 0.2,
            flexural_rigidity_n_m2: None,
            rigid: false,
            n_modes: None,
            joint_inertia_kg_m2: 0.1,
            joint_mass_kg: 1.0,
            damping_ratio: 0.0,
            section: None,
        }
    }
    /// The number of modes in force (2 for a flexible link when omitted, 0 for a rigid one).
    pub fn modes(&self) -> usize {
        self.n_modes.unwrap_or(if self.rigid { 0 } else { 2 })
    }
    /// EI in force (1 N m² when omitted).
    pub fn rigidity(&self) -> f64 {
        self.flexural_rigidity_n_m2.unwrap_or(1.0)
    }
}

/// The payload at the last tip (the `[tip]` table).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TipConfig {
    /// Payload mass m_p \[kg\].
    pub payload_kg: f64,
    /// Payload rotary inertia J_p about its centre \[kg m²\].
    pub payload_inertia_kg_m2: f64,
}

impl Default for TipConfig {
    /// DLS's example payload: 0.1 kg, 5e-4 kg m².
    fn default() -> Self {
        Self { payload_kg: 0.1, payload_inertia_kg_m2: 5e-4 }
    }
}

/// A planar serial arm: links from the base outwards and the payload.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChainConfig {
    /// The links, joint 1 first.
    pub links: Vec<LinkConfig>,
    /// The payload.
    #[serde(default)]
    pub tip: TipConfig,
}

impl ChainConfig {
    /// DLS's two-link example (both links as [`LinkConfig::de_luca_siciliano`], payload 0.1 kg / 5e-4 kg m²)
    /// with tip payload `payload_kg` (J_p scaled with it, as a solid of the same shape).
    pub fn de_luca_siciliano(payload_kg: f64) -> Self {
        Self {
            links: vec![LinkConfig::de_luca_siciliano(), LinkConfig::de_luca_siciliano()],
            tip: TipConfig { payload_kg, payload_inertia_kg_m2: 5e-3 * payload_kg },
        }
    }

    /// The one-link chain equivalent to a one-link arm (for the n = 1 checks).
    pub fn from_one_link(arm: &ArmConfig) -> Self {
        Self {
            links: vec![LinkConfig {
                length_m: arm.length_m,
                density_kg_per_m: arm.density_kg_per_m,
                flexural_rigidity_n_m2: Some(arm.flexural_rigidity_n_m2),
                rigid: false,
                n_modes: Some(arm.n_modes),
                joint_inertia_kg_m2: arm.hub_inertia_kg_m2,
                joint_mass_kg: 0.0,
                damping_ratio: arm.damping_ratio,
                section: arm.section_in_force(),
            }],
            tip: TipConfig { payload_kg: arm.payload_kg, payload_inertia_kg_m2: arm.payload_inertia_kg_m2 },
        }
    }
}

/// Modal data of one flexible link, computed once.
#[derive(Debug, Clone)]
struct Link {
    length: f64,
    mass: f64,
    /// ∫ρξ dξ = ρL²/2.
    first_moment: f64,
    /// ∫ρξ² dξ = ρL³/3.
    inertia: f64,
    joint_inertia: f64,
    joint_mass: f64,
    /// Index of δ_i's first entry in q.
    offset: usize,
    n_modes: usize,
    phi_tip: Vec<f64>,
    dphi_tip: Vec<f64>,
    int_phi: Vec<f64>,
    int_xphi: Vec<f64>,
    /// ∫ρφφᵀ over the beam alone, row-major.
    beam_mass: Vec<f64>,
    omega2: Vec<f64>,
    damping: Vec<f64>,
    tip_body: (f64, f64),
    model: Option<ArmModel>,
}

/// The n-link flexible arm (module docs), with allocation-free dynamics.
#[derive(Debug, Clone)]
pub struct ChainModel {
    config: ChainConfig,
    links: Vec<Link>,
    n_coords: usize,
}

fn link_error(link: usize, name: &'static str, value: f64, expected: &'static str) -> ModelError {
    ModelError::InvalidLinkParameter { link, name, value, expected }
}

impl ChainModel {
    /// Validates `config` and builds each flexible link's clamped-mass modes with its tip body.
    ///
    /// Errors: no links or more than [`MAX_LINKS`]; a non-physical value (lengths, densities,
    /// rigidities not finite and > 0; inertias, masses, damping not finite and ≥ 0); a flexible
    /// link with no modes or a rigid link with modes or a rigidity; more than [`MAX_COORDS`]
    /// coordinates; a first joint with no inertia about the base at all.
    pub fn new(config: &ChainConfig) -> Result<Self, ModelError> {
        let n = config.links.len();
        if n == 0 || n > MAX_LINKS {
            return Err(ModelError::InvalidParameter { name: "links", value: n as f64, expected: "between 1 and 6 links" });
        }
        non_negative("tip.payload_kg", config.tip.payload_kg)?;
        non_negative("tip.payload_inertia_kg_m2", config.tip.payload_inertia_kg_m2)?;
        for (i, l) in config.links.iter().enumerate() {
            let ok = |v: f64| v.is_finite() && v > 0.0;
            let nn = |v: f64| v.is_finite() && v >= 0.0;
            if !ok(l.length_m) {
                return Err(link_error(i, "length_m", l.length_m, "a finite value > 0"));
            }
            // The section's own keys first: they are what the user wrote.
            // The section as given (not only while it matches ρA and EI: a NaN key would
            // otherwise be reported under density_kg_per_m, which the user did not write).
            if let Some(sec) = l.section {
                for (name, v) in [
                    ("youngs_modulus_pa", sec.youngs_modulus_pa),
                    ("material_density_kg_m3", sec.material_density_kg_m3),
                    ("width_m", sec.width_m),
                    ("thickness_m", sec.thickness_m),
                ] {
                    if !ok(v) {
                        return Err(link_error(i, name, v, "a finite value > 0"));
                    }
                }
            }
            if !ok(l.density_kg_per_m) {
                return Err(link_error(i, "density_kg_per_m", l.density_kg_per_m, "a finite value > 0"));
            }
            if !nn(l.joint_inertia_kg_m2) {
                return Err(link_error(i, "joint_inertia_kg_m2", l.joint_inertia_kg_m2, "a finite value >= 0"));
            }
            if !nn(l.joint_mass_kg) {
                return Err(link_error(i, "joint_mass_kg", l.joint_mass_kg, "a finite value >= 0"));
            }
            if !nn(l.damping_ratio) {
                return Err(link_error(i, "damping_ratio", l.damping_ratio, "a finite value >= 0"));
            }
            if l.rigid {
                if let Some(ei) = l.flexural_rigidity_n_m2 {
                    return Err(link_error(i, "flexural_rigidity_n_m2", ei, "no flexural rigidity on a link marked rigid = true"));
                }
                if l.modes() != 0 {
                    return Err(link_error(i, "n_modes", l.modes() as f64, "0 (or no n_modes) on a link marked rigid = true"));
                }
            } else {
                if !ok(l.rigidity()) {
                    return Err(link_error(i, "flexural_rigidity_n_m2", l.rigidity(), "a finite value > 0 (or rigid = true)"));
                }
                if l.modes() == 0 || l.modes() > MAX_MODES {
                    return Err(link_error(i, "n_modes", l.modes() as f64, "1..=20 modes on a flexible link (or rigid = true)"));
                }
            }
        }
        let n_coords = n + config.links.iter().map(LinkConfig::modes).sum::<usize>();
        if n_coords > MAX_COORDS {
            return Err(ModelError::InvalidParameter {
                name: "links",
                value: n_coords as f64,
                expected: "at most 24 coordinates (links + modes) in all",
            });
        }
        let mut links = Vec::with_capacity(n);
        let mut offset = n;
        for (i, l) in config.links.iter().enumerate() {
            let tip_body = tip_body(config, i);
            let nm = l.modes();
            let (rho, len) = (l.density_kg_per_m, l.length_m);
            let mut link = Link {
                length: len,
                mass: rho * len,
                first_moment: rho * len * len / 2.0,
                inertia: rho * len.powi(3) / 3.0,
                joint_inertia: l.joint_inertia_kg_m2,
                joint_mass: l.joint_mass_kg,
                offset,
                n_modes: nm,
                phi_tip: vec![],
                dphi_tip: vec![],
                int_phi: vec![],
                int_xphi: vec![],
                beam_mass: vec![],
                omega2: vec![],
                damping: vec![],
                tip_body,
                model: None,
            };
            if nm > 0 {
                let arm = ArmConfig {
                    length_m: len,
                    density_kg_per_m: rho,
                    flexural_rigidity_n_m2: l.rigidity(),
                    // The clamped-mass modes do not depend on the hub.
                    hub_inertia_kg_m2: 1.0,
                    payload_kg: tip_body.0,
                    payload_inertia_kg_m2: tip_body.1,
                    n_modes: nm,
                    damping_ratio: l.damping_ratio,
                    nonlinearity: Nonlinearity::Full,
                    section: None,
                };
                let model = ArmModel::new(&ArmParams::new(arm)?)?;
                let ints = model.integrals();
                let cf = model.centrifugal_matrix();
                link.phi_tip = ints.phi_tip.clone();
                link.dphi_tip = ints.dphi_tip.clone();
                link.int_phi = ints.int_rho_phi.clone();
                link.int_xphi = ints.int_rho_x_phi.clone();
                // N = ∫ρφφᵀ + m_tipφ_Lφ_Lᵀ; the beam alone is N less the tip mass.
                link.beam_mass =
                    (0..nm * nm).map(|k| cf[(k / nm, k % nm)] - tip_body.0 * ints.phi_tip[k / nm] * ints.phi_tip[k % nm]).collect();
                link.omega2 = model.omegas_rad_s().iter().map(|w| w * w).collect();
                link.damping = model.omegas_rad_s().iter().map(|w| 2.0 * l.damping_ratio * w).collect();
                link.model = Some(model);
            }
            offset += nm;
            links.push(link);
        }
        let model = Self { config: config.clone(), links, n_coords };
        // Joint 1 must have some inertia: M(0) positive definite.
        let m0 = model.mass_matrix(&vec![0.0; n_coords])?;
        if m0.clone().cholesky().is_none() {
            return Err(ModelError::InvalidParameter {
                name: "links",
                value: m0[(0, 0)],
                expected: "a positive definite inertia matrix M(0)",
            });
        }
        Ok(model)
    }

    /// The configuration.
    pub fn config(&self) -> &ChainConfig {
        &self.config
    }
    /// Number of links n.
    pub fn n_links(&self) -> usize {
        self.links.len()
    }
    /// Number of generalised coordinates n + ΣN_i.
    pub fn n_coords(&self) -> usize {
        self.n_coords
    }
    /// Number of states 2(n + ΣN_i).
    pub fn n_states(&self) -> usize {
        2 * self.n_coords
    }
    /// Total number of modes ΣN_i.
    pub fn n_modes_total(&self) -> usize {
        self.n_coords - self.links.len()
    }
    /// Link `i`, or the error that names the index out of range.
    fn link(&self, i: usize) -> Result<&Link, ModelError> {
        self.links.get(i).ok_or(ModelError::InvalidParameter {
            name: "link index",
            value: i as f64,
            expected: "a 0-based link index below the number of links",
        })
    }
    /// N_i of link `i` (0-based).
    ///
    /// # Errors
    /// `InvalidParameter { name: "link index" }` for an index past the last link.
    pub fn link_modes(&self, i: usize) -> Result<usize, ModelError> {
        Ok(self.link(i)?.n_modes)
    }
    /// Index of link `i`'s first modal coordinate in the generalised coordinates [θ_1..θ_n, δ] (so ≥ n).
    ///
    /// # Errors
    /// `InvalidParameter { name: "link index" }` for an index past the last link.
    pub fn link_offset(&self, i: usize) -> Result<usize, ModelError> {
        Ok(self.link(i)?.offset)
    }
    /// The clamped-mass one-link model of link `i` (its modes and modal integrals with its tip
    /// body as the payload), `None` for a rigid link.
    pub fn link_model(&self, i: usize) -> Option<&ArmModel> {
        self.links.get(i).and_then(|l| l.model.as_ref())
    }
    /// The tip body (mass \[kg\], inertia about the link tip \[kg m²\]) of link `i`'s modes.
    ///
    /// # Errors
    /// `InvalidParameter { name: "link index" }` for an index past the last link.
    pub fn tip_body(&self, i: usize) -> Result<(f64, f64), ModelError> {
        Ok(self.link(i)?.tip_body)
    }
    /// All clamped-mass frequencies ω_ij \[rad/s\] in the order of q's modal coordinates.
    pub fn clamped_omegas_rad_s(&self) -> Vec<f64> {
        self.links.iter().flat_map(|l| l.omega2.iter().map(|w| w.sqrt())).collect()
    }

    /// M(q), (n + ΣN)², for the coordinates `q`.
    pub fn mass_matrix(&self, q: &[f64]) -> Result<DMatrix<f64>, ModelError> {
        check_len("q", q.len(), self.n_coords)?;
        let nc = self.n_coords;
        let mut m = [0.0; MAX_COORDS * MAX_COORDS];
        let mut h = [0.0; MAX_COORDS];
        let zeros = [0.0; MAX_COORDS];
        self.assemble(q, &zeros[..nc], Some(&mut m[..nc * nc]), &mut h[..nc]);
        Ok(DMatrix::from_row_slice(nc, nc, &m[..nc * nc]))
    }

    /// The Coriolis and centrifugal terms h(q, q̇) at state `x` (length n + ΣN).
    pub fn nonlinear_terms(&self, x: &[f64]) -> Result<DVector<f64>, ModelError> {
        check_len("x", x.len(), self.n_states())?;
        let nc = self.n_coords;
        let mut h = [0.0; MAX_COORDS];
        self.assemble(&x[..nc], &x[nc..], None, &mut h[..nc]);
        Ok(DVector::from_column_slice(&h[..nc]))
    }

    /// K = blockdiag(0_n, diag(ω_ij²)).
    pub fn stiffness_matrix(&self) -> DMatrix<f64> {
        let mut k = DMatrix::zeros(self.n_coords, self.n_coords);
        for l in &self.links {
            for (j, w2) in l.omega2.iter().enumerate() {
                k[(l.offset + j, l.offset + j)] = *w2;
            }
        }
        k
    }

    /// D = blockdiag(0_n, diag(2ζ_iω_ij)).
    pub fn damping_matrix(&self) -> DMatrix<f64> {
        let mut d = DMatrix::zeros(self.n_coords, self.n_coords);
        for l in &self.links {
            for (j, c) in l.damping.iter().enumerate() {
                d[(l.offset + j, l.offset + j)] = *c;
            }
        }
        d
    }

    /// Kinetic energy ½q̇ᵀM(q)q̇ \[J\].
    pub fn kinetic_energy(&self, x: &[f64]) -> Result<f64, ModelError> {
        check_len("x", x.len(), self.n_states())?;
        let nc = self.n_coords;
        let m = self.mass_matrix(&x[..nc])?;
        let v = DVector::from_column_slice(&x[nc..]);
        Ok(0.5 * v.dot(&(&m * &v)))
    }

    /// Strain energy ½Σω_ij²δ_ij² \[J\].
    pub fn potential_energy(&self, x: &[f64]) -> Result<f64, ModelError> {
        check_len("x", x.len(), self.n_states())?;
        Ok(0.5
            * self.links.iter().map(|l| l.omega2.iter().enumerate().map(|(j, w2)| w2 * x[l.offset + j].powi(2)).sum::<f64>()).sum::<f64>())
    }

    /// Each link's tip deflection w_i(L_i) = φ_i(L_i)ᵀδ_i \[m\] in its own base frame (0 for rigid links).
    pub fn tip_deflections(&self, x: &[f64]) -> Result<Vec<f64>, ModelError> {
        if x.len() != self.n_states() && x.len() != self.n_coords {
            return Err(ModelError::ShapeMismatch { name: "x", expected: self.n_states(), found: x.len() });
        }
        Ok(self.links.iter().map(|l| dot(&l.phi_tip, &x[l.offset..l.offset + l.n_modes])).collect())
    }

    /// Positions \[m\] of every link tip in the base frame (the last is the payload).
    pub fn tip_positions(&self, q: &[f64]) -> Result<Vec<[f64; 2]>, ModelError> {
        if q.len() != self.n_states() && q.len() != self.n_coords {
            return Err(ModelError::ShapeMismatch { name: "q", expected: self.n_coords, found: q.len() });
        }
        let (mut alpha, mut r) = (0.0, [0.0, 0.0]);
        let mut out = Vec::with_capacity(self.links.len());
        for (i, l) in self.links.iter().enumerate() {
            alpha += q[i];
            let d = &q[l.offset..l.offset + l.n_modes];
            let (s, c) = alpha.sin_cos();
            let w = dot(&l.phi_tip, d);
            r = [r[0] + c * l.length - s * w, r[1] + s * l.length + c * w];
            out.push(r);
            alpha += dot(&l.dphi_tip, d);
        }
        Ok(out)
    }

    /// The inertia matrix of the rigid arm (all δ = 0) restricted to the joints, M_θθ(θ, 0), n².
    pub fn rigid_mass_matrix(&self, theta: &[f64]) -> Result<DMatrix<f64>, ModelError> {
        let n = self.links.len();
        check_len("theta", theta.len(), n)?;
        let mut q = vec![0.0; self.n_coords];
        q[..n].copy_from_slice(theta);
        Ok(self.mass_matrix(&q)?.view((0, 0), (n, n)).into_owned())
    }

    /// Free-joint frequencies \[Hz\] of the arm linearised at rest in configuration `theta`
    /// (δ = 0): the joints are eliminated by the Schur complement of M, and
    /// K_δ v = ω²(M_δδ − M_δθM_θθ⁻¹M_θδ)v is solved by a Cholesky factor. Rayleigh-Ritz: they
    /// bound the exact ones from above and fall as modes are added.
    pub fn free_frequencies_hz(&self, theta: &[f64]) -> Result<Vec<f64>, ModelError> {
        let n = self.links.len();
        let nm = self.n_coords - n;
        let mut q = vec![0.0; self.n_coords];
        check_len("theta", theta.len(), n)?;
        q[..n].copy_from_slice(theta);
        let m = self.mass_matrix(&q)?;
        if nm == 0 {
            return Ok(vec![]);
        }
        let mtt = m.view((0, 0), (n, n)).into_owned();
        let mtd = m.view((0, n), (n, nm)).into_owned();
        let mdd = m.view((n, n), (nm, nm)).into_owned();
        let singular = ModelError::InvalidParameter { name: "links", value: 0.0, expected: "a positive definite inertia matrix" };
        let red = &mdd - mtd.transpose() * mtt.cholesky().ok_or(singular.clone())?.solve(&mtd);
        let red = (&red + red.transpose()) * 0.5;
        let l = red.cholesky().ok_or(singular.clone())?.l();
        let linv = l.try_inverse().ok_or(singular)?;
        let k = self.stiffness_matrix().view((n, n), (nm, nm)).into_owned();
        let a = &linv * k * linv.transpose();
        let a = (&a + a.transpose()) * 0.5;
        let mut w2: Vec<f64> = a.symmetric_eigen().eigenvalues.iter().copied().collect();
        w2.sort_by(f64::total_cmp);
        crate::modes::frequencies_hz_of_squared(&w2)
    }

    /// First-order dynamics ẋ = f(x, τ) without allocation: M(q) and h(q, q̇) in closed form,
    /// q̈ by a Cholesky factorisation on the stack.
    ///
    /// # Panics
    /// If `x`, `dx` are not of length 2(n + ΣN) or `torque` not of length n (an internal invariant of
    /// the simulator, which checks the sizes at its entry).
    ///
    /// Where M(q) is not positive definite (it is for every q of a model [`ChainModel::new`]
    /// accepted, up to deflections far beyond the model's validity, or a non-finite state or
    /// torque), `dx` is filled with NaN, which the simulator reports as
    /// [`ModelError::Diverged`] at that sample.
    #[track_caller]
    pub fn dynamics(&self, x: &[f64], torque: &[f64], dx: &mut [f64]) {
        let nc = self.n_coords;
        assert!(x.len() == 2 * nc && dx.len() == 2 * nc && torque.len() == self.links.len(), "state, derivative or torque length");
        let (q, qd) = x.split_at(nc);
        let mut m = [0.0; MAX_COORDS * MAX_COORDS];
        let mut f = [0.0; MAX_COORDS];
        let m = &mut m[..nc * nc];
        let f = &mut f[..nc];
        self.assemble(q, qd, Some(m), f);
        // f ← Bτ − h − Kq − Dq̇.
        for v in f.iter_mut() {
            *v = -*v;
        }
        for (fi, t) in f.iter_mut().zip(torque) {
            *fi += t;
        }
        for l in &self.links {
            for j in 0..l.n_modes {
                let k = l.offset + j;
                f[k] -= l.omega2[j] * q[k] + l.damping[j] * qd[k];
            }
        }
        if !cholesky_solve(m, f, nc) {
            dx.fill(f64::NAN);
            return;
        }
        dx[..nc].copy_from_slice(qd);
        dx[nc..].copy_from_slice(f);
    }

    /// The closed-form M(q) (row-major, when asked) and h(q, q̇) (module docs). The inertia
    /// forces of each body are ∫(∂p/∂q)ᵀp̈ dm with p̈ = J q̈ + b(q, q̇); per link, in its base
    /// frame with A = Rᵀr̈ and c = [ρL²/2, ∫ρw]:
    ///
    /// - f_r = mA + α̈Sc − α̇²c − 2α̇[∫ρẇ, 0] + e₂∫ρẅ,
    /// - f_α = (Sc)ᵀA + α̈(ρL³/3 + δᵀM_bδ) + 2α̇δᵀM_bδ̇ + ∫ρξẅ,
    /// - f_δ = ∫ρφ A_y + α̈∫ρξφ − α̇²M_bδ + M_bδ̈,
    ///
    /// with M_b = ∫ρφφᵀ and S the quarter turn; point bodies (hubs, payload) add mJ_rᵀr̈ and Jα̈.
    fn assemble(&self, q: &[f64], qd: &[f64], mut mass: Option<&mut [f64]>, h: &mut [f64]) {
        let nc = self.n_coords;
        if let Some(m) = mass.as_deref_mut() {
            m.fill(0.0);
        }
        h.fill(0.0);
        // World-frame Jacobian of the current base point r (rows x, y), of the absolute angle α,
        // the bias acceleration of r (q̈ = 0) and α, α̇ themselves.
        let mut jx = [0.0; MAX_COORDS];
        let mut jy = [0.0; MAX_COORDS];
        let mut ja = [0.0; MAX_COORDS];
        let (mut bx, mut by) = (0.0, 0.0);
        let (mut alpha, mut alpha_d) = (0.0, 0.0);
        let mut lx = [0.0; MAX_COORDS];
        let mut ly = [0.0; MAX_COORDS];
        let mut md = [0.0; MAX_MODES];
        for (i, l) in self.links.iter().enumerate() {
            ja[i] += 1.0;
            alpha += q[i];
            alpha_d += qd[i];
            // Joint i's hub: motor mass at r (carried by link i−1), rotor turning with α.
            point_body(
                &PointBody { m: l.joint_mass, inertia: l.joint_inertia, jx: &jx[..nc], jy: &jy[..nc], ja: &ja[..nc], bx, by },
                mass.as_deref_mut(),
                h,
            );
            let (s, c) = alpha.sin_cos();
            for k in 0..nc {
                lx[k] = c * jx[k] + s * jy[k];
                ly[k] = -s * jx[k] + c * jy[k];
            }
            let (abx, aby) = (c * bx + s * by, -s * bx + c * by);
            let nm = l.n_modes;
            let (o, d, dd) = (l.offset, &q[l.offset..l.offset + nm], &qd[l.offset..l.offset + nm]);
            for a in 0..nm {
                md[a] = dot(&l.beam_mass[a * nm..(a + 1) * nm], d);
            }
            let md = &md[..nm];
            let cw = dot(&l.int_phi, d);
            let cx = l.first_moment;
            let vdd = dot(&l.int_phi, dd);
            let dmd = dot(md, d);
            let ddmd = dot(md, dd);
            // h: f_r, f_α, f_δ of the bias acceleration.
            let frx = l.mass * abx - alpha_d * alpha_d * cx - 2.0 * alpha_d * vdd;
            let fry = l.mass * aby - alpha_d * alpha_d * cw;
            let fa = -cw * abx + cx * aby + 2.0 * alpha_d * ddmd;
            for k in 0..nc {
                h[k] += lx[k] * frx + ly[k] * fry + ja[k] * fa;
            }
            for a in 0..nm {
                h[o + a] += l.int_phi[a] * aby - alpha_d * alpha_d * md[a];
            }
            if let Some(m) = mass.as_deref_mut() {
                let inertia = l.inertia + dmd;
                for j in 0..nc {
                    // Row j of Jᵀ(…)J: m(lxlx + lyly) + sym((−c_w lx + c_x ly) ja) + I ja ja.
                    let sj = -cw * lx[j] + cx * ly[j];
                    let row = &mut m[j * nc..(j + 1) * nc];
                    for k in 0..nc {
                        let sk = -cw * lx[k] + cx * ly[k];
                        row[k] += l.mass * (lx[j] * lx[k] + ly[j] * ly[k]) + sj * ja[k] + ja[j] * sk + inertia * ja[j] * ja[k];
                    }
                }
                for a in 0..nm {
                    let ra = o + a;
                    for k in 0..nc {
                        // sym(ly ⊗ ∫ρφ) + sym(ja ⊗ ∫ρξφ).
                        let v = l.int_phi[a] * ly[k] + l.int_xphi[a] * ja[k];
                        m[ra * nc + k] += v;
                        m[k * nc + ra] += v;
                    }
                    for b in 0..nm {
                        m[ra * nc + o + b] += l.beam_mass[a * nm + b];
                    }
                }
            }
            // Propagate r, its Jacobian and bias to the link tip: r' = r + R u_L, u_L = [L, w_L].
            let wl = dot(&l.phi_tip, d);
            let wdl = dot(&l.phi_tip, dd);
            // ∂(R u_L)/∂α = R S u_L = R[−w_L, L]; ∂/∂δ = R e₂ φ_L = [−s, c]φ_L.
            let (sux, suy) = (-c * wl - s * l.length, -s * wl + c * l.length);
            for k in 0..nc {
                jx[k] += sux * ja[k];
                jy[k] += suy * ja[k];
            }
            for a in 0..nm {
                jx[o + a] += -s * l.phi_tip[a];
                jy[o + a] += c * l.phi_tip[a];
            }
            // Bias: R(−α̇²u_L + 2α̇ S e₂ ẇ_L) = R[−α̇²L − 2α̇ẇ_L, −α̇²w_L].
            let (ux, uy) = (-alpha_d * alpha_d * l.length - 2.0 * alpha_d * wdl, -alpha_d * alpha_d * wl);
            bx += c * ux - s * uy;
            by += s * ux + c * uy;
            for a in 0..nm {
                ja[o + a] += l.dphi_tip[a];
            }
            alpha += dot(&l.dphi_tip, d);
            alpha_d += dot(&l.dphi_tip, dd);
        }
        let tip = self.config.tip;
        point_body(
            &PointBody { m: tip.payload_kg, inertia: tip.payload_inertia_kg_m2, jx: &jx[..nc], jy: &jy[..nc], ja: &ja[..nc], bx, by },
            mass,
            h,
        );
    }
}

/// Tip body of link `i`'s modes: everything beyond it, straight, as one rigid body (mass, inertia about the link tip).
fn tip_body(config: &ChainConfig, i: usize) -> (f64, f64) {
    let (mut m, mut j, mut d) = (0.0, 0.0, 0.0);
    for l in &config.links[i + 1..] {
        // The hub at distance d, then the link over [d, d + L].
        m += l.joint_mass_kg;
        j += l.joint_inertia_kg_m2 + l.joint_mass_kg * d * d;
        let rho = l.density_kg_per_m;
        m += rho * l.length_m;
        j += rho * ((d + l.length_m).powi(3) - d.powi(3)) / 3.0;
        d += l.length_m;
    }
    m += config.tip.payload_kg;
    j += config.tip.payload_inertia_kg_m2 + config.tip.payload_kg * d * d;
    (m, j)
}

/// A point mass `m` at r (Jacobian jx, jy; bias bx, by) with rotary inertia `inertia` turning
/// with α (Jacobian ja).
struct PointBody<'a> {
    m: f64,
    inertia: f64,
    jx: &'a [f64],
    jy: &'a [f64],
    ja: &'a [f64],
    bx: f64,
    by: f64,
}

/// Adds a point body's terms to the bias forces `h` and, when given, to the mass matrix.
fn point_body(body: &PointBody<'_>, mass: Option<&mut [f64]>, h: &mut [f64]) {
    let PointBody { m, inertia, jx, jy, ja, bx, by } = *body;
    let nc = jx.len();
    if m != 0.0 {
        for k in 0..nc {
            h[k] += m * (jx[k] * bx + jy[k] * by);
        }
    }
    if let Some(mm) = mass {
        for j in 0..nc {
            let row = &mut mm[j * nc..(j + 1) * nc];
            for k in 0..nc {
                row[k] += m * (jx[j] * jx[k] + jy[j] * jy[k]) + inertia * ja[j] * ja[k];
            }
        }
    }
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Solves M y = f in place (M symmetric positive definite, row-major n², overwritten by its factor);
/// false, with `f` unusable, where a pivot is not positive (or not a number).
fn cholesky_solve(m: &mut [f64], f: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut d = m[j * n + j];
        for k in 0..j {
            d -= m[j * n + k] * m[j * n + k];
        }
        if !(d > 0.0 && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        m[j * n + j] = d;
        for i in j + 1..n {
            let mut v = m[i * n + j];
            for k in 0..j {
                v -= m[i * n + k] * m[j * n + k];
            }
            m[i * n + j] = v / d;
        }
    }
    for i in 0..n {
        let mut v = f[i];
        for k in 0..i {
            v -= m[i * n + k] * f[k];
        }
        f[i] = v / m[i * n + i];
    }
    for i in (0..n).rev() {
        let mut v = f[i];
        for k in i + 1..n {
            v -= m[k * n + i] * f[k];
        }
        f[i] = v / m[i * n + i];
    }
    true
}

impl Plant for ChainModel {
    fn n_states(&self) -> usize {
        ChainModel::n_states(self)
    }
    fn n_inputs(&self) -> usize {
        self.links.len()
    }
    fn derivative(&self, _t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
        self.dynamics(x, u, dx);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `[[links]]` entry by material and section is the link of ρA = ρ_m·b·t and
    /// EI = E·b·t³/12 (hand-computed for a 20 × 1.5 mm aluminium strip: ρA = 0.081 kg/m,
    /// EI = 69e9·0.02·0.0015³/12 = 0.388125 N m²), its clamped modes those of that link, it is
    /// written back in the form it was read in, and the refusals name the keys.
    #[test]
    fn a_link_by_material_and_section_is_the_link_of_its_rho_a_and_ei() {
        let by_section: LinkConfig = serde_json::from_value(serde_json::json!({
            "length_m": 0.5, "youngs_modulus_pa": 69e9, "material_density_kg_m3": 2700.0, "width_m": 0.02, "thickness_m": 0.0015
        }))
        .unwrap();
        assert!((by_section.density_kg_per_m - 0.081).abs() < 1e-15);
        assert!((by_section.rigidity() - 0.388_125).abs() < 1e-13);
        let direct = LinkConfig { density_kg_per_m: 0.081, flexural_rigidity_n_m2: Some(0.388_125), ..LinkConfig::de_luca_siciliano() };
        let model =
            |l: &LinkConfig| ChainModel::new(&ChainConfig { links: vec![l.clone(), LinkConfig::default()], tip: TipConfig::default() });
        let (a, b) = (model(&by_section).unwrap().clamped_omegas_rad_s(), model(&direct).unwrap().clamped_omegas_rad_s());
        for (x, y) in a.iter().zip(&b) {
            // The two ρA, EI differ by the rounding of the products (≤ 1e-15 relative).
            assert!((x - y).abs() <= 1e-12 * y, "{a:?} {b:?}");
        }
        let written = serde_json::to_value(&by_section).unwrap();
        assert!(written.get("density_kg_per_m").is_none() && written["youngs_modulus_pa"] == 69e9, "{written}");
        assert_eq!(serde_json::from_value::<LinkConfig>(written).unwrap(), by_section);
        let written = serde_json::to_value(&direct).unwrap();
        assert!(written.get("youngs_modulus_pa").is_none() && written["density_kg_per_m"] == 0.081, "{written}");
        // Every form comes back as it was: direct, rigid, and with n_modes and EI omitted.
        let rigid = LinkConfig { rigid: true, n_modes: Some(0), ..LinkConfig::de_luca_siciliano() };
        for l in [direct.clone(), rigid, LinkConfig::de_luca_siciliano(), by_section.clone()] {
            assert_eq!(serde_json::from_value::<LinkConfig>(serde_json::to_value(&l).unwrap()).unwrap(), l);
        }
        // A non-finite section key is named as itself.
        let nan =
            LinkConfig { section: by_section.section.map(|s| BeamSection { youngs_modulus_pa: f64::NAN, ..s }), ..by_section.clone() };
        let nan = LinkConfig { flexural_rigidity_n_m2: Some(f64::NAN), ..nan };
        assert!(matches!(model(&nan), Err(ModelError::InvalidLinkParameter { link: 0, name: "youngs_modulus_pa", .. })));
        let refused = |v: serde_json::Value| serde_json::from_value::<LinkConfig>(v).unwrap_err().to_string();
        assert!(
            refused(serde_json::json!({"youngs_modulus_pa": 69e9, "width_m": 0.02})).contains("add material_density_kg_m3, thickness_m")
        );
        assert!(
            refused(serde_json::json!({"youngs_modulus_pa": 69e9, "material_density_kg_m3": 2700.0, "width_m": 0.02, "thickness_m": 0.0015, "density_kg_per_m": 0.1}))
                .contains("the beam is given twice (density_kg_per_m")
        );
        assert!(
            refused(serde_json::json!({"rigid": true, "youngs_modulus_pa": 69e9, "material_density_kg_m3": 2700.0, "width_m": 0.02, "thickness_m": 0.0015}))
                .contains("rigid = true (it has no EI)")
        );
        let negative = LinkConfig { section: by_section.section.map(|s| BeamSection { width_m: -0.02, ..s }), ..by_section.clone() };
        // Edited field by field, the section no longer matches ρA and EI: the two fields hold.
        assert!(negative.section_in_force().is_none());
        let mut bad = by_section.clone();
        bad.section = bad.section.map(|s| BeamSection { width_m: -0.02, ..s });
        bad.density_kg_per_m = bad.section.unwrap().density_kg_per_m();
        bad.flexural_rigidity_n_m2 = Some(bad.section.unwrap().flexural_rigidity_n_m2());
        assert!(matches!(model(&bad), Err(ModelError::InvalidLinkParameter { link: 0, name: "width_m", .. })));
    }

    #[test]
    fn rigid_two_link_inertia_matches_the_textbook_formula() {
        // Two uniform rigid rods (no hubs, no payload): M11 = I1 + I2 + m2 l1² + 2 m2 l1 (l2/2) cos θ2,
        // M12 = I2 + m2 l1 (l2/2) cos θ2, M22 = I2, with I_i = ρ_i l_i³/3 about their own joint.
        let link = |l: f64, rho: f64| LinkConfig {
            length_m: l,
            density_kg_per_m: rho,
            rigid: true,
            joint_inertia_kg_m2: 0.0,
            joint_mass_kg: 0.0,
            ..LinkConfig::default()
        };
        let cfg =
            ChainConfig { links: vec![link(0.7, 1.3), link(0.4, 0.9)], tip: TipConfig { payload_kg: 0.0, payload_inertia_kg_m2: 0.0 } };
        let model = ChainModel::new(&cfg).unwrap();
        let th2 = 0.83_f64;
        let m = model.mass_matrix(&[0.2, th2]).unwrap();
        let (m1, m2, l1, l2) = (1.3 * 0.7, 0.9 * 0.4, 0.7, 0.4);
        let (i1, i2) = (m1 * l1 * l1 / 3.0, m2 * l2 * l2 / 3.0);
        let c = m2 * l1 * l2 / 2.0 * th2.cos();
        // Round-off of a handful of O(1) products.
        assert!((m[(0, 0)] - (i1 + i2 + m2 * l1 * l1 + 2.0 * c)).abs() < 1e-14);
        assert!((m[(0, 1)] - (i2 + c)).abs() < 1e-14 && (m[(1, 0)] - (i2 + c)).abs() < 1e-14);
        assert!((m[(1, 1)] - i2).abs() < 1e-14);
    }
}
