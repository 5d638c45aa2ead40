//! The composite controller on the n-link arm (DESIGN.md §12): τ = −Kx^s + τ^f with x^s =
//! [θ − θ_d, θ̇] (2n) and the multi-input fast law on x^f (2ΣN), learning K (n × 2n) by RADP
//! from full-arm data with an exploration signal on every joint.
//!
//! The fast laws act on an LQ-designed surface S = K_f x^f ([`ChainFastLaw`]); the paper's G
//! is for one link with two modes and has no n-link analogue.

use crate::CompositeError;
use adp::radp::{RadpData, RadpOptions, RadpResult, SinesTracker, SumOfSines, integrand_len, radp, write_integrand};
use flex_model::sim::{Controller, Integrand, Integrator, SimOptions, simulate, simulate_with_integrals};

use flex_model::{ChainConfig, ChainModel};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};
use smc::{MultiReachingLaw, MultiSuperTwisting, MultiSurface, Switching};
use sp_decompose::ChainDecomposition;

/// The fast law of the n-link composite controller, as plain data.
///
/// Every law acts on one sliding surface S = K_f x^f (n channels, a torque each): K_f =
/// R_f⁻¹B^fᵀP of the CARE of the fast subsystem *with the slow law's fast-time action*
/// (A' = A^f − B^f[K_pCε, K_dC/√ε], module docs of `sp_decompose::chain`), Q_f = I, R_f = `r`·I.
/// Designing on A^f alone leaves the composite loop unstable on DLS's arm (a 16 Hz mode at
/// Re λ = +0.30 for R_f = 1, measured by [`chain_linear_closed_loop`]); on A' it is stable.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ChainFastLaw {
    /// No fast control.
    None,
    /// The sliding-mode law per channel u_i = −k sw(S_i/Φ), k = `torque_bound_n_m`: inside the
    /// boundary layer the linear feedback −(k/Φ)S, outside it the switching action ±k.
    Reaching {
        /// R_f of the surface design.
        r: f64,
        /// k \[N m\] per joint.
        torque_bound_n_m: f64,
        /// Φ \[N m\] (the layer gain k/Φ = 1 reproduces the LQ law inside it).
        boundary_width: f64,
        /// The switching function: 0 sat, 1 tanh, 2 sgn (no layer).
        switching: u8,
    },
    /// Super-twisting per channel on S (gains in real time): u = −k1|S|^½ sgn S + v, v̇ = −k2 sgn S.
    SuperTwisting {
        /// R_f of the surface design.
        r: f64,
        /// k1.
        k1: f64,
        /// k2.
        k2: f64,
    },
    /// The linear limit τ^f = −S = −K_f x^f.
    Lq {
        /// R_f.
        r: f64,
    },
}

impl ChainFastLaw {
    /// The default: the sat reaching law on the R_f = 0.15 surface, k = 1 N m, Φ = 0.7 N m.
    /// Chosen on DLS's arm (0.1 kg) by the step response to [0.6, 0.4] rad among R_f ∈ {0.05,
    /// 0.1, 0.15, 0.2} × Φ ∈ {0.5, 0.7, 1} (`docs/two_link.md`): the only setting with both
    /// links' vibration below 1 % within 3 s and settling within 3 s with margin at 0.1 kg.
    pub const DEFAULT: ChainFastLaw = ChainFastLaw::Reaching { r: 0.15, torque_bound_n_m: 1.0, boundary_width: 0.7, switching: 0 };
}

#[derive(Debug, Clone)]
enum FastImpl {
    None,
    Reaching(MultiReachingLaw),
    SuperTwisting { law: MultiSuperTwisting, last_t: Option<f64> },
    Lq(DMatrix<f64>),
}

/// A^f with the fast-time action of the slow law on the deflections: τ^s ∋ −K_pCδ − K_dCδ̇,
/// i.e. −K_pCεz − K_dCz'/√ε in the fast variables (z = δ/ε, z' = √εδ̇).
pub fn fast_with_slow_action(dec: &ChainDecomposition, slow: &[f64]) -> DMatrix<f64> {
    let (af, bf) = dec.fast();
    let (n, nm) = (dec.n_links(), dec.n_modes());
    let k = DMatrix::from_row_slice(n, 2 * n, slow);
    let (kp, kd) = (k.view((0, 0), (n, n)).into_owned(), k.view((0, n), (n, n)).into_owned());
    let c = dec.rigid_coupling();
    let eps = dec.epsilon();
    let bv = bf.view((nm, 0), (nm, n)).into_owned();
    let mut a = af.clone();
    let lower = a.view((nm, 0), (nm, nm)).into_owned() - (&bv * &kp * c) * eps;
    a.view_mut((nm, 0), (nm, nm)).copy_from(&lower);
    a.view_mut((nm, nm), (nm, nm)).copy_from(&(-(&bv * &kd * c) / eps.sqrt()));
    a
}

/// K_f = R_f⁻¹B^fᵀP of the CARE of (A', B^f) with Q_f = I, R_f = rI (n × 2ΣN).
pub fn chain_fast_gain(dec: &ChainDecomposition, slow: &[f64], r: f64) -> Result<DMatrix<f64>, CompositeError> {
    if !(r.is_finite() && r > 0.0) {
        return Err(CompositeError::InvalidParameter { name: "controller.fast.lq_r", value: r, expected: "a finite R_f > 0" });
    }
    let af = fast_with_slow_action(dec, slow);
    let (_, bf) = dec.fast();
    let (nf, m) = (af.nrows(), bf.ncols());
    let a = faer::Mat::from_fn(nf, nf, |i, j| af[(i, j)]);
    let b = faer::Mat::from_fn(nf, m, |i, j| bf[(i, j)]);
    let q = faer::Mat::<f64>::identity(nf, nf);
    let rm = faer::Mat::from_fn(m, m, |i, j| if i == j { r } else { 0.0 });
    let sol = adp::care(a.as_ref(), b.as_ref(), q.as_ref(), rm.as_ref())?;
    Ok(DMatrix::from_fn(m, nf, |i, j| sol.K[(i, j)]))
}

fn build_fast(dec: &ChainDecomposition, law: ChainFastLaw, slow: &[f64]) -> Result<FastImpl, CompositeError> {
    if dec.n_modes() == 0 && law != ChainFastLaw::None {
        return Err(CompositeError::InvalidParameter {
            name: "controller.fast.law",
            value: 0.0,
            expected: "\"none\" on an arm without flexible links (there is no fast subsystem)",
        });
    }
    let (af, bf) = dec.fast();
    let m = bf.ncols();
    let surface =
        |r: f64| -> Result<MultiSurface, CompositeError> { Ok(MultiSurface::new(chain_fast_gain(dec, slow, r)?, af.clone(), bf.clone())?) };
    Ok(match law {
        ChainFastLaw::None => FastImpl::None,
        ChainFastLaw::Reaching { r, torque_bound_n_m, boundary_width, switching } => {
            let sw = match switching {
                0 => Switching::Saturation { width: boundary_width },
                1 => Switching::Tanh { width: boundary_width },
                2 => Switching::Sign,
                other => {
                    return Err(CompositeError::InvalidParameter {
                        name: "controller.fast.switching",
                        value: other as f64,
                        expected: "0 (sat), 1 (tanh) or 2 (sgn)",
                    });
                }
            };
            FastImpl::Reaching(MultiReachingLaw::unit_vector(surface(r)?, vec![torque_bound_n_m; m], sw)?)
        }
        ChainFastLaw::SuperTwisting { r, k1, k2 } => {
            FastImpl::SuperTwisting { law: MultiSuperTwisting::unit_vector(surface(r)?, k1, k2, 0.0)?, last_t: None }
        }
        ChainFastLaw::Lq { r } => FastImpl::Lq(chain_fast_gain(dec, slow, r)?),
    })
}

/// The slow law of the n-link controller.
#[derive(Debug, Clone, PartialEq)]
pub enum ChainSlowLaw {
    /// τ^s = −K x^s with K n × 2n (row-major).
    Gain(Vec<f64>),
}

/// One sample of the controller's parts.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ChainSplit {
    /// τ^s (exploration included), per joint.
    pub slow: Vec<f64>,
    /// τ^f, per joint.
    pub fast: Vec<f64>,
    /// The sliding variables S (per channel; K_f x^f for the LQ law, 0 without fast law).
    pub s: Vec<f64>,
    /// Per link, the fast part of the tip deflection w^f_i = φ_i(L_i)ᵀ(δ_i − εz^s_i) \[m\].
    pub tip_fast: Vec<f64>,
}

/// The n-link composite controller (a [`Controller`] of [`ChainModel`]).
#[derive(Debug, Clone)]
pub struct ChainController {
    model_n: usize,
    n_modes: usize,
    dec: ChainDecomposition,
    gain: Vec<f64>,
    fast: FastImpl,
    fast_law: ChainFastLaw,
    setpoint: Vec<f64>,
    exploration: Option<SinesTracker>,
    xs: Vec<f64>,
    xf: Vec<f64>,
    e: Vec<f64>,
    last: ChainSplit,
    /// (offset in x^f, φ(L)) per link, for w^f.
    tips: Vec<(usize, Vec<f64>)>,
    /// [τ^s, τ^f, S, w^f] (4n numbers) of every `log_every`-th sample, when recording: one
    /// flat buffer, so that recording allocates nothing per sample.
    log: Option<Vec<f64>>,
    /// (record every, evaluations since the log started).
    log_every: (usize, usize),
    failure: Option<CompositeError>,
}

impl ChainController {
    /// Builds the controller for `model` with slow gain `gain` (n × 2n row-major), the fast law,
    /// the setpoint θ_d (the decomposition is linearised there) and an optional exploration
    /// (one channel per joint).
    pub fn new(
        model: &ChainModel,
        gain: &[f64],
        fast: ChainFastLaw,
        setpoint: &[f64],
        exploration: Option<SumOfSines>,
    ) -> Result<Self, CompositeError> {
        let n = model.n_links();
        check_len("gain", gain.len(), 2 * n * n)?;
        check_len("setpoint", setpoint.len(), n)?;
        if let Some(v) = gain.iter().chain(setpoint).find(|v| !v.is_finite()) {
            return Err(CompositeError::InvalidParameter { name: "gain/setpoint", value: *v, expected: "finite values" });
        }
        if let Some(e) = &exploration {
            check_len("exploration channels", e.channels(), n)?;
        }
        let dec = ChainDecomposition::new(model, setpoint)?;
        let fast_impl = build_fast(&dec, fast, gain)?;
        let nm = model.n_modes_total();
        Ok(Self {
            model_n: n,
            n_modes: nm,
            dec,
            gain: gain.to_vec(),
            fast: fast_impl,
            fast_law: fast,
            setpoint: setpoint.to_vec(),
            exploration: crate::controller::exploration_tracker(exploration, n, "one channel per link")?,
            xs: vec![0.0; 2 * n],
            xf: vec![0.0; 2 * nm],
            e: vec![0.0; n],
            last: ChainSplit { slow: vec![0.0; n], fast: vec![0.0; n], s: vec![0.0; n], tip_fast: vec![0.0; n] },
            tips: (0..n)
                .map(|i| Ok((model.link_offset(i)? - n, model.link_model(i).map_or(vec![], |m| m.integrals().phi_tip.clone()))))
                .collect::<Result<_, flex_model::ModelError>>()?,
            log: None,
            log_every: (1, 0),
            failure: None,
        })
    }

    /// Moves the setpoint; the decomposition and the fast law are rebuilt there.
    pub fn set_setpoint(&mut self, model: &ChainModel, setpoint: &[f64]) -> Result<(), CompositeError> {
        check_len("setpoint", setpoint.len(), self.model_n)?;
        if setpoint != self.setpoint.as_slice() {
            self.dec = ChainDecomposition::new(model, setpoint)?;
            self.fast = build_fast(&self.dec, self.fast_law, &self.gain)?;
            self.setpoint = setpoint.to_vec();
        }
        Ok(())
    }

    /// Records the split of every `every`-th sample from now on (the samples 0, r, 2r, … that
    /// the simulator records with `record_every = r`; 0 is taken as 1).
    pub fn start_log(&mut self, every: usize) {
        self.log = Some(Vec::new());
        self.log_every = (every.max(1), 0);
    }
    /// The recorded samples: logged sample k's [τ^s, τ^f, S, w^f] (n each) at `k·4n..(k + 1)·4n`.
    pub fn take_log(&mut self) -> Vec<f64> {
        self.log.take().unwrap_or_default()
    }
    /// The last evaluation.
    pub fn last_split(&self) -> &ChainSplit {
        &self.last
    }
    /// The decomposition in force.
    pub fn decomposition(&self) -> &ChainDecomposition {
        &self.dec
    }

    /// Evaluates the law at `x` (length 2(n + ΣN)) into `u` (length n).
    pub fn evaluate(&mut self, t: f64, x: &[f64], u: &mut [f64]) -> Result<(), CompositeError> {
        let n = self.model_n;
        check_len("u", u.len(), n)?;
        self.dec.slow_state_into(x, &self.setpoint, &mut self.xs)?;
        if let Some(e) = &mut self.exploration {
            e.eval(t, &mut self.e)?;
        }
        for i in 0..n {
            let row = &self.gain[i * 2 * n..(i + 1) * 2 * n];
            self.last.slow[i] = -row.iter().zip(&self.xs).map(|(k, v)| k * v).sum::<f64>() + self.e[i];
        }
        self.dec.fast_state_into(x, &self.last.slow, &mut self.xf)?;
        let (s, f) = (&mut self.last.s, &mut self.last.fast);
        match &mut self.fast {
            FastImpl::None => {
                f.iter_mut().for_each(|v| *v = 0.0);
                s.iter_mut().for_each(|v| *v = 0.0);
            }
            FastImpl::Reaching(law) => law.control_into(&self.xf, s, f)?,
            FastImpl::SuperTwisting { law, last_t } => {
                let dt = last_t.map_or(0.0, |p| (t - p).max(0.0));
                *last_t = Some(t);
                law.control_into(&self.xf, dt, s, f)?;
            }
            FastImpl::Lq(k) => {
                for i in 0..n {
                    s[i] = (0..2 * self.n_modes).map(|j| k[(i, j)] * self.xf[j]).sum();
                    f[i] = -s[i];
                }
            }
        }
        for i in 0..n {
            u[i] = self.last.slow[i] + self.last.fast[i];
            let (o, phi) = &self.tips[i];
            self.last.tip_fast[i] = self.dec.epsilon() * phi.iter().enumerate().map(|(j, p)| p * self.xf[o + j]).sum::<f64>();
        }
        if let Some(log) = &mut self.log {
            let (every, seen) = &mut self.log_every;
            if (*seen).is_multiple_of(*every) {
                let l = &self.last;
                log.extend(l.slow.iter().chain(&l.fast).chain(&l.s).chain(&l.tip_fast));
            }
            *seen += 1;
        }
        Ok(())
    }
}

impl Controller for ChainController {
    /// A failure of [`ChainController::evaluate`] writes NaN into `u` (the simulator stops
    /// there) and is kept for [`ChainController::take_failure`], which the runners return.
    fn control(&mut self, t: f64, x: &[f64], u: &mut [f64]) {
        if let Err(e) = self.evaluate(t, x, u) {
            u.iter_mut().for_each(|v| *v = f64::NAN);
            self.failure.get_or_insert(e);
        }
    }
}

impl ChainController {
    /// The first error met by [`Controller::control`] since the last call.
    pub fn take_failure(&mut self) -> Option<CompositeError> {
        self.failure.take()
    }
}

fn check_len(name: &'static str, found: usize, expected: usize) -> Result<(), CompositeError> {
    if found == expected {
        Ok(())
    } else {
        Err(CompositeError::InvalidParameter { name, value: found as f64, expected: "the length set by the number of links" })
    }
}

/// The slow LQR gain (n × 2n row-major) of the slow subsystem linearised at `theta`.
pub fn chain_lqr_gain(model: &ChainModel, theta: &[f64], q: &[f64], r: &[f64]) -> Result<Vec<f64>, CompositeError> {
    let n = model.n_links();
    check_len("q", q.len(), 2 * n)?;
    check_len("r", r.len(), n)?;
    let dec = ChainDecomposition::new(model, theta)?;
    let (a, b) = dec.slow();
    let am = faer::Mat::from_fn(2 * n, 2 * n, |i, j| a[(i, j)]);
    let bm = faer::Mat::from_fn(2 * n, n, |i, j| b[(i, j)]);
    let qm = faer::Mat::from_fn(2 * n, 2 * n, |i, j| if i == j { q[i] } else { 0.0 });
    let rm = faer::Mat::from_fn(n, n, |i, j| if i == j { r[i] } else { 0.0 });
    let sol = adp::care(am.as_ref(), bm.as_ref(), qm.as_ref(), rm.as_ref())?;
    Ok((0..n * 2 * n).map(|k| sol.K[(k / (2 * n), k % (2 * n))]).collect())
}

pub use crate::metrics::relative_gain_error_of;

/// Options of the n-link learning phase.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainLearning {
    /// K_0 (n × 2n row-major), stabilising for the slow subsystem.
    pub k0: Vec<f64>,
    /// Q (diagonal, 2n) and R (diagonal, n).
    pub q: Vec<f64>,
    /// R diagonal.
    pub r: Vec<f64>,
    /// Data length \[s\].
    pub duration_s: f64,
    /// One data row per interval \[s\].
    pub interval_s: f64,
    /// The exploration (n channels).
    pub exploration: SumOfSines,
    /// The fast law during learning.
    pub fast: ChainFastLaw,
    /// RADP options.
    pub radp: RadpOptions,
    /// ZOH sample time and integrator of the learning run.
    pub sample_time_s: f64,
    /// Integrator.
    pub integrator: Integrator,
}

impl ChainLearning {
    /// Defaults for `n` joints: K_0 = [I, I], Q = diag(10 I, I), R = I, 10 s of data in
    /// 0.05 s rows, 10 sines per joint of 0.05 N m each in 0.3-3 rad/s (seeded per joint).
    pub fn default_for(n: usize) -> Self {
        let mut k0 = vec![0.0; 2 * n * n];
        for i in 0..n {
            k0[i * 2 * n + i] = 1.0;
            k0[i * 2 * n + n + i] = 1.0;
        }
        let mut q = vec![10.0; n];
        q.extend(vec![1.0; n]);
        Self {
            k0,
            q,
            r: vec![1.0; n],
            duration_s: 10.0,
            interval_s: 0.05,
            exploration: SumOfSines::seeded(n, 10, 0.003, 0.3, 3.0, 7),
            fast: ChainFastLaw::DEFAULT,
            // One link's safeguards (rank tolerance 1e-3, the data-fit bound, 30 iterations).
            radp: crate::LearningOptions::default().radp,
            sample_time_s: 1e-4,
            integrator: Integrator::Rk4 { substeps: 1 },
        }
    }
}

/// What the n-link learning measured.
#[derive(Debug, Clone)]
pub struct ChainLearnResult {
    /// The RADP run.
    pub radp: RadpResult,
    /// Learned K (n × 2n row-major).
    pub k_learned: Vec<f64>,
    /// LQR gain of the slow subsystem linearised at the learning setpoint.
    pub k_lqr: Vec<f64>,
    /// ‖K − K_lqr‖_F/‖K_lqr‖_F.
    pub relative_error: f64,
}

struct ChainIntegrand {
    n: usize,
    dec: ChainDecomposition,
    setpoint: Vec<f64>,
    /// The reading of a plant that is not the design arm.
    reading: Option<ChainMeasurement>,
}

impl Integrand for ChainIntegrand {
    fn n_integrals(&self) -> usize {
        integrand_len(2 * self.n, self.n)
    }
    fn eval(&self, _t: f64, x: &[f64], u: &[f64], out: &mut [f64]) {
        let mut xs = [0.0; 2 * flex_model::chain::MAX_LINKS];
        let xs = &mut xs[..2 * self.n];
        // Lengths fixed at construction; the simulator hands states of the model's size.
        let ok = match &self.reading {
            None => self.dec.slow_state_into(x, &self.setpoint, xs).is_ok(),
            Some(m) => {
                let mut measured = [0.0; 2 * flex_model::chain::MAX_COORDS];
                let measured = &mut measured[..2 * (self.n + self.dec.n_modes())];
                m.read_into(x, measured);
                self.dec.slow_state_into(measured, &self.setpoint, xs).is_ok()
            }
        };
        if !ok {
            xs.fill(f64::NAN);
        }
        write_integrand(xs, u, out);
    }
}

/// The n-link learning phase: the full arm from rest at `setpoint` under
/// τ = −K_0x^s + e + τ^f, the RADP integrals carried exactly as simulation states; K from the
/// data alone, then compared with the LQR gain of the slow subsystem linearised at `setpoint`.
pub fn chain_learn(model: &ChainModel, setpoint: &[f64], options: &ChainLearning) -> Result<ChainLearnResult, CompositeError> {
    chain_learn_on(model, model, setpoint, options)
}

/// [`chain_learn`] with the controller on `design` and the data from `plant`, a truth plant
/// with other mode counts per link, which the controller and the data's slow coordinate read
/// through a [`ChainMeasurement`]; K_lqr is the design arm's.
pub fn chain_learn_on(
    design: &ChainModel,
    plant: &ChainModel,
    setpoint: &[f64],
    options: &ChainLearning,
) -> Result<ChainLearnResult, CompositeError> {
    let n = design.n_links();
    let nc = plant.n_coords();
    // Any other simulated arm (mode counts, payload) is read through the design's modes.
    let differs = plant.config() != design.config();
    check_len("setpoint", setpoint.len(), n)?;
    check_len("q", options.q.len(), 2 * n)?;
    check_len("r", options.r.len(), n)?;
    if !(options.interval_s > 0.0 && options.duration_s >= options.interval_s && options.interval_s >= options.sample_time_s) {
        return Err(CompositeError::InvalidParameter {
            name: "interval_s",
            value: options.interval_s,
            expected: "sample_time_s <= interval_s <= duration_s",
        });
    }
    let mut ctrl = ChainController::new(design, &options.k0, options.fast, setpoint, Some(options.exploration.clone()))?;
    let per = (options.interval_s / options.sample_time_s).round() as usize;
    let sim = SimOptions {
        sample_time_s: options.sample_time_s,
        horizon_s: options.duration_s,
        record_every: per.max(1),
        integrator: options.integrator,
        ..Default::default()
    };
    let dec = ctrl.decomposition().clone();
    let mut reading = if differs { Some(ChainMeasurement::new(design, plant)?) } else { None };
    let integrand = ChainIntegrand { n, dec: dec.clone(), setpoint: setpoint.to_vec(), reading: reading.clone() };
    let mut x0 = vec![0.0; 2 * nc];
    x0[..n].copy_from_slice(setpoint);
    let traj = simulate_with_integrals(plant, &mut Measured { ctrl: &mut ctrl, reading: reading.as_mut() }, Some(&integrand), &x0, &sim);
    if let Some(e) = ctrl.take_failure() {
        return Err(e);
    }
    let traj = traj?;
    let mut xs = vec![0.0; traj.len() * 2 * n];
    let mut measured = vec![0.0; 2 * design.n_coords()];
    for k in 0..traj.len() {
        let x = match &reading {
            Some(m) => {
                m.read_into(traj.state(k), &mut measured);
                &measured[..]
            }
            None => traj.state(k),
        };
        dec.slow_state_into(x, setpoint, &mut xs[k * 2 * n..(k + 1) * 2 * n])?;
    }
    let data = RadpData::from_integrals(2 * n, n, &xs, &traj.integrals)?;
    let diag = |v: &[f64]| faer::Mat::from_fn(v.len(), v.len(), |i, j| if i == j { v[i] } else { 0.0 });
    let k0 = faer::Mat::from_fn(n, 2 * n, |i, j| options.k0[i * 2 * n + j]);
    let res = radp(&data, diag(&options.q).as_ref(), diag(&options.r).as_ref(), k0.as_ref(), &options.radp)?;
    let k_learned: Vec<f64> = (0..2 * n * n).map(|k| res.K()[(k / (2 * n), k % (2 * n))]).collect();
    let k_lqr = chain_lqr_gain(design, setpoint, &options.q, &options.r)?;
    let relative_error = relative_gain_error_of(&k_learned, &k_lqr)?;
    tracing::info!(?k_learned, ?k_lqr, relative_error, "n-link RADP learned");
    Ok(ChainLearnResult { radp: res, k_learned, k_lqr, relative_error })
}

/// Per-joint and per-link measures of an n-link run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChainMetrics {
    /// Per joint: from the last setpoint change until θ_i stays within 2 % of that joint's step
    /// (2 mrad at least) \[s\]; NaN if still outside at the end (the one-link definition,
    /// [`Metrics::settling_time_s`](crate::Metrics::settling_time_s)).
    pub settling_time_s: Vec<f64>,
    /// Per joint: overshoot beyond the setpoint in percent of the step.
    pub overshoot_percent: Vec<f64>,
    /// Per joint: |θ_i(T) − θ_d,i|.
    pub steady_state_error_rad: Vec<f64>,
    /// Per link: max |w_i(L_i)| \[m\].
    pub peak_tip_deflection_m: Vec<f64>,
    /// Per link: max |w^f_i(L_i)| (the vibration, the fast part of the tip deflection) \[m\].
    pub peak_vibration_m: Vec<f64>,
    /// Per link: last time |w^f_i(L_i)| ≥ 1 % of its peak, after the last setpoint change \[s\].
    pub vibration_decay_time_s: Vec<f64>,
    /// Per link: last time the total tip deflection |w_i(L_i)| ≥ 1 % of its peak, after the last setpoint change \[s\].
    pub deflection_decay_time_s: Vec<f64>,
    /// Per joint: max |τ_i| \[N m\].
    pub peak_torque_n_m: Vec<f64>,
    /// Per joint: Σ|τ_i,k+1 − τ_i,k| \[N m\].
    pub torque_total_variation: Vec<f64>,
}

impl ChainMetrics {
    /// The metric names, in the order of the struct's fields.
    pub const NAMES: [&'static str; 9] = [
        "settling_time_s",
        "overshoot_percent",
        "steady_state_error_rad",
        "peak_tip_deflection_m",
        "peak_vibration_m",
        "vibration_decay_time_s",
        "deflection_decay_time_s",
        "peak_torque_n_m",
        "torque_total_variation",
    ];

    /// Every value with its name and 1-based joint (or link) number, field by field:
    /// `settling_time_s_1`, `settling_time_s_2`, …, `torque_total_variation_n` (the columns of
    /// an n-link `sweep.csv`).
    pub fn named(&self) -> Vec<(String, f64)> {
        let fields = [
            &self.settling_time_s,
            &self.overshoot_percent,
            &self.steady_state_error_rad,
            &self.peak_tip_deflection_m,
            &self.peak_vibration_m,
            &self.vibration_decay_time_s,
            &self.deflection_decay_time_s,
            &self.peak_torque_n_m,
            &self.torque_total_variation,
        ];
        Self::NAMES
            .iter()
            .zip(fields)
            .flat_map(|(name, v)| v.iter().enumerate().map(move |(i, x)| (format!("{name}_{}", i + 1), *x)))
            .collect()
    }

    /// The names of [`Self::named`] for `n` joints.
    pub fn names(n: usize) -> Vec<String> {
        Self::NAMES.iter().flat_map(|name| (1..=n).map(move |i| format!("{name}_{i}"))).collect()
    }
}

/// The recorded series of an n-link run (at the recorded samples).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChainTrajectory {
    /// Times \[s\].
    pub times: Vec<f64>,
    /// θ_i, one series per joint.
    pub theta: Vec<Vec<f64>>,
    /// θ_d,i.
    pub theta_d: Vec<Vec<f64>>,
    /// Modal coordinates, one series per mode (link by link).
    pub q: Vec<Vec<f64>>,
    /// w_i(L_i), one series per link.
    pub tip: Vec<Vec<f64>>,
    /// w^f_i(L_i), the fast part (deflection less its quasi-steady part under τ^s), per link.
    pub tip_fast: Vec<Vec<f64>>,
    /// τ_i = τ^s_i + τ^f_i per joint \[N m\].
    pub torque: Vec<Vec<f64>>,
    /// τ^s per joint.
    pub torque_slow: Vec<Vec<f64>>,
    /// τ^f per joint.
    pub torque_fast: Vec<Vec<f64>>,
    /// Sliding variables per channel.
    pub sliding: Vec<Vec<f64>>,
    /// Payload in force \[kg\].
    pub payload_kg: Vec<f64>,
}

impl ChainTrajectory {
    fn empty(n: usize, n_modes: usize) -> Self {
        Self {
            times: vec![],
            theta: vec![vec![]; n],
            theta_d: vec![vec![]; n],
            q: vec![vec![]; n_modes],
            tip: vec![vec![]; n],
            tip_fast: vec![vec![]; n],
            torque: vec![vec![]; n],
            torque_slow: vec![vec![]; n],
            torque_fast: vec![vec![]; n],
            sliding: vec![vec![]; n],
            payload_kg: vec![],
        }
    }

    /// Appends a simulated segment of `model` at setpoint `sp` and payload `payload_kg`, with the
    /// controller's `log` of its samples ([`ChainController::take_log`]) and its `last` split;
    /// the segment's final sample is left out when `skip_last` (the next segment starts there).
    #[allow(clippy::too_many_arguments)]
    fn record_segment(
        &mut self,
        model: &ChainModel,
        seg: &flex_model::sim::Trajectory,
        log: &[f64],
        sp: &[f64],
        payload_kg: f64,
        last_split: &ChainSplit,
        skip_last: bool,
    ) -> Result<(), CompositeError> {
        let (n, nc) = (model.n_links(), model.n_coords());
        let last = seg.len() - 1;
        for k in 0..seg.len() {
            if k == last && skip_last {
                continue;
            }
            let s = seg.state(k);
            self.times.push(seg.times[k]);
            let tips = model.tip_deflections(s)?;
            let st = flex_model::ArmState::new(s, n, nc - n)?;
            for i in 0..n {
                self.theta[i].push(st.theta[i]);
                self.theta_d[i].push(sp[i]);
                self.tip[i].push(tips[i]);
            }
            for (series, q) in self.q.iter_mut().zip(st.q) {
                series.push(*q);
            }
            self.payload_kg.push(payload_kg);
            // The split logged at this record (one log entry per recorded sample from the
            // segment's start, the controller logging the same samples 0, r, 2r, … as the
            // simulator; the final state of the run has none and shows the last evaluation,
            // its held input).
            let rows = log.len() / (4 * n);
            let split = if k >= rows {
                last_split.clone()
            } else {
                let row = &log[k * 4 * n..(k + 1) * 4 * n];
                ChainSplit {
                    slow: row[..n].to_vec(),
                    fast: row[n..2 * n].to_vec(),
                    s: row[2 * n..3 * n].to_vec(),
                    tip_fast: row[3 * n..].to_vec(),
                }
            };
            for i in 0..n {
                self.torque[i].push(split.slow[i] + split.fast[i]);
                self.torque_slow[i].push(split.slow[i]);
                self.torque_fast[i].push(split.fast[i]);
                self.sliding[i].push(split.s[i]);
                self.tip_fast[i].push(split.tip_fast[i]);
            }
        }
        Ok(())
    }
}

/// A control run of the n-link arm.
#[derive(Debug, Clone, PartialEq)]
pub struct ChainControl {
    /// The slow gain K (n × 2n row-major).
    pub gain: Vec<f64>,
    /// Fast law.
    pub fast: ChainFastLaw,
    /// Setpoint schedule (time, θ_d), first at 0.
    pub setpoints: Vec<(f64, Vec<f64>)>,
    /// Payload schedule (time, m_p, J_p) after t = 0 (the arm's own payload before).
    pub payloads: Vec<(f64, f64, f64)>,
    /// Sample time, horizon \[s\], integrator, record every k-th sample.
    pub sample_time_s: f64,
    /// Horizon \[s\].
    pub horizon_s: f64,
    /// Integrator.
    pub integrator: Integrator,
    /// Record every k-th sample.
    pub record_every: usize,
    /// The simulated arm's modes per flexible link, when it has more (or fewer) than the
    /// design's (a truth plant; `None`: the design's).
    pub truth_modes: Option<usize>,
}

/// What the controller reads of the simulated arm's state (DESIGN.md §15): θ and θ̇ as they
/// are, each link's deflection and deflection rate as the design arm's modes see them, i.e. the
/// physical deflection w_i(ξ) of the simulated arm projected onto the design arm's modes in the
/// design's mass inner product. On the design arm itself that is the identity.
///
/// Reading the simulated arm's modal coordinates as if they were the design's instead (the
/// modes of a link change with the payload it carries) is a wrong measurement, not a model
/// error: on De Luca & Siciliano's arm designed at 0.1 kg, the slow law alone on the
/// rigid-body coordinate then has closed-loop eigenvalues at Re λ = +1.7 rad/s for a 0.101 kg
/// payload and +82 rad/s at 0.15 kg, against +0.0005 and +0.035 with the projection (measured
/// on the undamped linearised loop, `chain_linear_closed_loop_measured`).
#[derive(Debug, Clone, PartialEq)]
pub struct ChainMeasurement {
    n: usize,
    /// Coordinates of the design arm and of the simulated arm.
    nc_design: usize,
    nc_plant: usize,
    /// Block-diagonal over the links: simulated-arm modal coordinates → design-arm ones
    /// (ΣN_design × ΣN_plant).
    map: DMatrix<f64>,
    buf: Vec<f64>,
}

impl ChainMeasurement {
    /// The reading of `plant`'s state by a controller designed on `design`: the same links,
    /// another payload or other mode counts (a truth plant with more modes per link).
    pub fn new(design: &ChainModel, plant: &ChainModel) -> Result<Self, CompositeError> {
        let n = design.n_links();
        check_len("links of the simulated arm", plant.n_links(), n)?;
        let (nc_design, nc_plant) = (design.n_coords(), plant.n_coords());
        let mut map = DMatrix::zeros(nc_design - n, nc_plant - n);
        for i in 0..n {
            match (design.link_model(i), plant.link_model(i)) {
                (Some(d), Some(p)) => {
                    let (od, kd) = (design.link_offset(i)? - n, design.link_modes(i)?);
                    let (op, kp) = (plant.link_offset(i)? - n, plant.link_modes(i)?);
                    let mut e = vec![0.0; kp];
                    for j in 0..kp {
                        e.fill(0.0);
                        e[j] = 1.0;
                        let y = d.project_deflection(p, &e)?;
                        for (r, v) in y.iter().take(kd).enumerate() {
                            map[(od + r, op + j)] = *v;
                        }
                    }
                }
                (None, None) => {}
                _ => {
                    return Err(CompositeError::InvalidParameter {
                        name: "links (rigid or flexible)",
                        value: i as f64,
                        expected: "the same rigid and flexible links in the simulated arm as in the design",
                    });
                }
            }
        }
        Ok(Self { n, nc_design, nc_plant, map, buf: vec![0.0; 2 * nc_design] })
    }

    /// The measured state (the design arm's size) of the simulated state `x` into `out`.
    pub fn read_into(&self, x: &[f64], out: &mut [f64]) {
        let (n, nd, np) = (self.n, self.nc_design, self.nc_plant);
        out[..n].copy_from_slice(&x[..n]);
        out[nd..nd + n].copy_from_slice(&x[np..np + n]);
        for (from, to) in [(n, n), (np + n, nd + n)] {
            for r in 0..nd - n {
                out[to + r] = (0..np - n).map(|j| self.map[(r, j)] * x[from + j]).sum();
            }
        }
    }

    /// The measured state of the simulated state `x` (allocation-free).
    pub fn read(&mut self, x: &[f64]) -> &[f64] {
        let mut buf = std::mem::take(&mut self.buf);
        self.read_into(x, &mut buf);
        self.buf = buf;
        &self.buf
    }

    /// The same map on the whole state, [q, q̇] of the simulated arm → of the design arm
    /// (2n_c,design × 2n_c,plant).
    pub fn state_map(&self) -> DMatrix<f64> {
        let (n, nd, np) = (self.n, self.nc_design, self.nc_plant);
        let mut m = DMatrix::zeros(2 * nd, 2 * np);
        for i in 0..n {
            m[(i, i)] = 1.0;
            m[(nd + i, np + i)] = 1.0;
        }
        for (od, op) in [(n, n), (nd + n, np + n)] {
            m.view_mut((od, op), (nd - n, np - n)).copy_from(&self.map);
        }
        m
    }
}

/// `config` with every flexible link at `modes` modes (`None`: as it is); a link that already
/// has that many (given or by default) is left as written, so that a truth with the design's
/// own counts is the design's configuration itself.
pub fn with_link_modes(config: &ChainConfig, modes: Option<usize>) -> ChainConfig {
    let mut c = config.clone();
    if let Some(m) = modes {
        for l in c.links.iter_mut().filter(|l| !l.rigid && l.modes() != m) {
            l.n_modes = Some(m);
        }
    }
    c
}

/// A controller that reads the simulated arm through a [`ChainMeasurement`].
struct Measured<'a> {
    ctrl: &'a mut ChainController,
    reading: Option<&'a mut ChainMeasurement>,
}

impl Controller for Measured<'_> {
    fn control(&mut self, t: f64, x: &[f64], u: &mut [f64]) {
        match &mut self.reading {
            None => self.ctrl.control(t, x, u),
            Some(m) => self.ctrl.control(t, m.read(x), u),
        }
    }
}

/// Runs the composite law (or any gain + fast law) on the n-link arm from rest at θ = 0,
/// switching setpoints and payloads on schedule (the deflection of every link is projected
/// onto the new payload's modes at a payload change, in the new mass inner product, so that
/// w_i(ξ) and ẇ_i(ξ) are continuous), and measures it.
///
/// The controller uses only `config`, the design arm: its decomposition and fast law are built
/// on it, re-linearised on it at each new setpoint, and kept across payload changes (the
/// simulated arm follows the schedule; the controller reads its state as the measurement).
pub fn chain_run(config: &ChainConfig, control: &ChainControl) -> Result<(ChainMetrics, ChainTrajectory), CompositeError> {
    // The controller's arm: `config` as given (its payload is the design's). The simulated arm
    // follows the payload schedule; the controller is never rebuilt on it (DESIGN.md §15).
    let design = ChainModel::new(config)?;
    let mut cfg = with_link_modes(config, control.truth_modes);
    let mut model = ChainModel::new(&cfg)?;
    let n = model.n_links();
    let nc = model.n_coords();
    check_schedules(control, n)?;
    let first = &control.setpoints[0].1;
    let mut ctrl = ChainController::new(&design, &control.gain, control.fast, first, None)?;
    ctrl.start_log(control.record_every);
    // Segment boundaries: every setpoint or payload time.
    let mut events: Vec<f64> =
        control.setpoints.iter().map(|s| s.0).chain(control.payloads.iter().map(|p| p.0)).filter(|t| *t > 0.0).collect();
    events.push(control.horizon_s);
    events.sort_by(f64::total_cmp);
    events.dedup();
    let mut x = vec![0.0; 2 * nc];
    let mut t0 = 0.0;
    let mut traj = ChainTrajectory::empty(n, nc - n);
    // None while the simulated arm is the design arm.
    // (A truth with the design's own mode counts is the design arm: no reading, exactly.)
    let mut reading: Option<ChainMeasurement> = if cfg != *config { Some(ChainMeasurement::new(&design, &model)?) } else { None };
    for &t1 in &events {
        if t1 <= t0 {
            continue;
        }
        let sp = crate::schedule::in_force(&control.setpoints, |s| s.0, t0).map_or(first, |s| &s.1).clone();
        ctrl.set_setpoint(&design, &sp)?;
        let opts = SimOptions {
            sample_time_s: control.sample_time_s,
            horizon_s: t1 - t0,
            integrator: control.integrator,
            record_every: control.record_every,
            start_time_s: t0,
            ..Default::default()
        };
        let seg = simulate(&model, &mut Measured { ctrl: &mut ctrl, reading: reading.as_mut() }, &x, &opts);
        if let Some(e) = ctrl.take_failure() {
            return Err(e);
        }
        let seg = seg?;
        let log = ctrl.take_log();
        ctrl.start_log(control.record_every);
        // The segment's last sample is the next segment's first: record it once.
        traj.record_segment(&model, &seg, &log, &sp, cfg.tip.payload_kg, ctrl.last_split(), t1 < control.horizon_s)?;
        x = seg.final_state().to_vec();
        t0 = t1;
        // Payload change at t1?
        if let Some(p) = control.payloads.iter().find(|p| (p.0 - t1).abs() < 1e-12) {
            let mut next_cfg = cfg.clone();
            next_cfg.tip.payload_kg = p.1;
            next_cfg.tip.payload_inertia_kg_m2 = p.2;
            let next = ChainModel::new(&next_cfg)?;
            x = project_chain_state(&model, &next, &x)?;
            model = next;
            cfg = next_cfg;
            // The controller keeps its design arm, gain and fast-law state: it is not told; it
            // reads the new arm's deflections in its design arm's modes.
            reading = Some(ChainMeasurement::new(&design, &model)?);
        }
    }
    let metrics = chain_metrics(&traj, control)?;
    Ok((metrics, traj))
}

/// The schedules of a [`chain_run`]: at least one setpoint, each with one angle per joint, finite,
/// at increasing times in [0, horizon); payload changes at increasing times inside (0, horizon)
/// (the arm at t = 0 is the configuration itself: a change at t ≤ 0 would be dropped, one at or
/// after the horizon would simulate past it).
fn check_schedules(control: &ChainControl, n: usize) -> Result<(), CompositeError> {
    let bad = |name: &'static str, value: f64, expected: &'static str| Err(CompositeError::InvalidParameter { name, value, expected });
    if !(control.horizon_s.is_finite() && control.horizon_s > 0.0) {
        return bad("horizon_s", control.horizon_s, "a finite horizon > 0");
    }
    if control.setpoints.is_empty() {
        return bad("setpoint", 0.0, "at least one setpoint");
    }
    let mut last = f64::NEG_INFINITY;
    for (t, sp) in &control.setpoints {
        if sp.len() != n {
            return bad("setpoint (length)", sp.len() as f64, "one angle per joint");
        }
        if let Some(v) = sp.iter().find(|v| !v.is_finite()) {
            return bad("setpoint", *v, "finite angles");
        }
        if !(*t >= 0.0 && *t > last && *t < control.horizon_s) {
            return bad("setpoint time_s", *t, "increasing times in [0, horizon_s)");
        }
        last = *t;
    }
    let mut last = 0.0;
    for p in &control.payloads {
        if !(p.0 > last && p.0 < control.horizon_s) {
            return bad("payload time_s", p.0, "increasing times in (0, horizon_s): the arm at t = 0 is the configuration's");
        }
        if !(p.1.is_finite() && p.1 >= 0.0 && p.2.is_finite() && p.2 >= 0.0) {
            return bad("payload", if p.1.is_finite() && p.1 >= 0.0 { p.2 } else { p.1 }, "a finite payload and inertia >= 0");
        }
        last = p.0;
    }
    Ok(())
}

/// Projects every link's deflection and deflection rate onto the modes of `to`.
fn project_chain_state(from: &ChainModel, to: &ChainModel, x: &[f64]) -> Result<Vec<f64>, CompositeError> {
    let (n, nc) = (from.n_links(), from.n_coords());
    let mut y = x.to_vec();
    let xs = flex_model::ArmState::new(x, n, nc - n)?;
    let ys = flex_model::ArmStateMut::new(&mut y, n, nc - n)?;
    for i in 0..n {
        if let (Some(a), Some(b)) = (from.link_model(i), to.link_model(i)) {
            // The link's modes within q: link_offset counts from the state's start (θ first).
            let (o, nm) = (from.link_offset(i)? - n, from.link_modes(i)?);
            ys.q[o..o + nm].copy_from_slice(&b.project_deflection(a, &xs.q[o..o + nm])?);
            ys.q_dot[o..o + nm].copy_from_slice(&b.project_deflection(a, &xs.q_dot[o..o + nm])?);
        }
    }
    Ok(y)
}

fn chain_metrics(traj: &ChainTrajectory, control: &ChainControl) -> Result<ChainMetrics, CompositeError> {
    let n = traj.theta.len();
    let t = &traj.times;
    if t.is_empty() {
        return Err(CompositeError::InvalidParameter { name: "horizon_s", value: control.horizon_s, expected: "a run with samples" });
    }
    let (t_last_change, last_sp) = control.setpoints.last().map(|s| (s.0, s.1.clone())).unwrap_or_default();
    let previous_sp = if control.setpoints.len() >= 2 { control.setpoints[control.setpoints.len() - 2].1.clone() } else { vec![0.0; n] };
    let from = t.partition_point(|&tk| tk < t_last_change);
    let mut m = ChainMetrics {
        settling_time_s: vec![],
        overshoot_percent: vec![],
        steady_state_error_rad: vec![],
        peak_tip_deflection_m: vec![],
        peak_vibration_m: vec![],
        vibration_decay_time_s: vec![],
        deflection_decay_time_s: vec![],
        peak_torque_n_m: vec![],
        torque_total_variation: vec![],
    };
    for i in 0..n {
        let step = last_sp[i] - previous_sp[i];
        // The one-link definitions of settling and overshoot (crate::metrics), on the samples
        // from the last setpoint change.
        let (settling, overshoot) = crate::metrics::step_response(&t[from..], &traj.theta[i][from..], t_last_change, last_sp[i], step);
        let end_err = (traj.theta[i][t.len() - 1] - last_sp[i]).abs();
        m.settling_time_s.push(settling);
        m.overshoot_percent.push(overshoot);
        m.steady_state_error_rad.push(end_err);
        let decay = |series: &[f64]| {
            let peak = series.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let last =
                t.iter().zip(series).filter(|(_, w)| w.abs() >= 0.01 * peak && peak > 0.0).map(|(tk, _)| *tk).fold(t_last_change, f64::max);
            (peak, last - t_last_change)
        };
        let (peak, d) = decay(&traj.tip[i]);
        m.peak_tip_deflection_m.push(peak);
        m.deflection_decay_time_s.push(d);
        let (peak_f, df) = decay(&traj.tip_fast[i]);
        m.peak_vibration_m.push(peak_f);
        m.vibration_decay_time_s.push(df);
        m.peak_torque_n_m.push(traj.torque[i].iter().fold(0.0f64, |a, v| a.max(v.abs())));
        m.torque_total_variation.push(traj.torque[i].windows(2).map(|w| (w[1] - w[0]).abs()).sum());
    }
    Ok(m)
}

/// The closed loop of the arm linearised at the controller's setpoint (δ = 0, at rest) under
/// τ = −Kx^s + τ^f with the fast law in its linear regime (inside the boundary layer: τ^f =
/// −(k/Φ)(GB)⁻¹S for the reaching laws, −K_fx^f for the LQ law; 0 for none, super-twisting or
/// sgn, which have no linear regime): ẋ = A_cl x on x = [q, q̇] (continuous time, the ZOH
/// ignored). Its eigenvalues show which modes the design damps.
pub fn chain_linear_closed_loop(model: &ChainModel, controller: &ChainController) -> Result<DMatrix<f64>, CompositeError> {
    chain_linear_closed_loop_measured(model, controller, None)
}

/// [`chain_linear_closed_loop`] of a simulated arm `model` that the controller reads through
/// `reading` ([`ChainMeasurement`]; `None`: its state as it is): ẋ = (A + BLM)x.
pub fn chain_linear_closed_loop_measured(
    model: &ChainModel,
    controller: &ChainController,
    reading: Option<&ChainMeasurement>,
) -> Result<DMatrix<f64>, CompositeError> {
    let dec = controller.decomposition();
    // The controller's part in the design arm's coordinates (those of its decomposition), the
    // plant's in its own; `reading` maps the one onto the other.
    let (n, nm) = (dec.n_links(), dec.n_modes());
    let nc = n + nm;
    let ns = 2 * nc;
    // τ^s = −K S_s x with S_s = [[I, C, 0, 0], [0, 0, I, C]].
    let c = dec.rigid_coupling();
    let mut ss = DMatrix::zeros(2 * n, ns);
    for i in 0..n {
        ss[(i, i)] = 1.0;
        ss[(n + i, nc + i)] = 1.0;
        for j in 0..nm {
            ss[(i, n + j)] = c[(i, j)];
            ss[(n + i, nc + n + j)] = c[(i, j)];
        }
    }
    let k = DMatrix::from_row_slice(n, 2 * n, &controller.gain);
    let ls = -(&k * &ss);
    // x^f = F x − [Q_s τ^s; 0].
    let eps = dec.epsilon();
    let mut f = DMatrix::zeros(2 * nm, ns);
    for j in 0..nm {
        f[(j, n + j)] = 1.0 / eps;
        f[(nm + j, nc + n + j)] = eps.sqrt();
    }
    let mut qs = DMatrix::zeros(2 * nm, n);
    qs.view_mut((0, 0), (nm, n)).copy_from(dec.quasi_steady_map());
    let xf = &f - &qs * &ls;
    let lf = match &controller.fast {
        FastImpl::None | FastImpl::SuperTwisting { .. } => DMatrix::zeros(n, ns),
        FastImpl::Reaching(law) => match law.switching() {
            Switching::Saturation { width } | Switching::Tanh { width } => {
                let gain = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(n, law.gain().iter().map(|g| g / width)));
                -(law.decoupling() * gain * law.surface().G() * &xf)
            }
            Switching::Sign => DMatrix::zeros(n, ns),
        },
        FastImpl::Lq(kf) => -(kf * &xf),
    };
    // From here on, the simulated arm's coordinates.
    let plant_nc = model.n_coords();
    let plant_ns = 2 * plant_nc;
    let map = reading.map(ChainMeasurement::state_map);
    let (rows, cols) = map.as_ref().map_or((ns, ns), |m| (m.nrows(), m.ncols()));
    if rows != ns || cols != plant_ns {
        return Err(CompositeError::InvalidParameter {
            name: "reading (simulated arm's coordinates)",
            value: cols as f64,
            expected: "a ChainMeasurement from this arm onto the controller's design arm (needed when their modes differ)",
        });
    }
    let l = match map {
        Some(m) => (ls + lf) * m,
        None => ls + lf,
    };
    let (nc, ns) = (plant_nc, plant_ns);
    let m = model.mass_matrix(&{
        let mut q = vec![0.0; nc];
        q[..n].copy_from_slice(dec.theta());
        q
    })?;
    let minv = m.cholesky().ok_or(CompositeError::InvalidParameter { name: "M", value: 0.0, expected: "positive definite" })?.inverse();
    let mut a = DMatrix::zeros(ns, ns);
    a.view_mut((0, nc), (nc, nc)).fill_with_identity();
    a.view_mut((nc, 0), (nc, nc)).copy_from(&(-(&minv * model.stiffness_matrix())));
    a.view_mut((nc, nc), (nc, nc)).copy_from(&(-(&minv * model.damping_matrix())));
    let mut b = DMatrix::zeros(ns, n);
    b.view_mut((nc, 0), (nc, n)).copy_from(&minv.view((0, 0), (nc, n)));
    Ok(a + b * l)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-made two-joint record every 0.01 s over [0, 6] s with a setpoint change at 2 s:
    /// joint 1 steps to 1 rad as 1 − e^{−3(t−2)} (no overshoot after the change; held at 1.2 rad,
    /// beyond the coming target, before it), joint 2 steps 0.5 → −0.5 rad with a 0.05 rad dip
    /// past the target at 3 s.
    fn record() -> (ChainTrajectory, ChainControl) {
        let times: Vec<f64> = (0..=600).map(|k| k as f64 * 0.01).collect();
        let s = |t: f64| (t - 2.0).max(0.0);
        let theta1: Vec<f64> = times.iter().map(|&t| if t < 2.0 { 1.2 } else { 1.0 - (-3.0 * s(t)).exp() }).collect();
        let theta2: Vec<f64> = times
            .iter()
            .map(|&t| if t < 2.0 { 0.5 } else { -0.5 + (-6.0 * s(t)).exp() - 0.05 * (-((t - 3.0) / 0.05).powi(2)).exp() })
            .collect();
        // Tip deflections: a peak of 0.05 m at 1 s (before the change), 0.01 m at 3.5 s, 1e-3 m
        // (2 % of the peak) up to 4 s and 4e-4 m (0.8 %) after; the fast parts half of it.
        let tip = |k: usize, scale: f64| {
            let t = times[k];
            scale
                * if (t - 1.0).abs() < 1e-9 {
                    0.05
                } else if (t - 3.5).abs() < 1e-9 {
                    -0.01
                } else if t > 4.0 {
                    4e-4
                } else {
                    1e-3
                }
        };
        let n = times.len();
        let torque1: Vec<f64> = (0..n).map(|k| if k % 2 == 0 { 1.0 } else { -1.0 }).collect();
        let torque2: Vec<f64> = (0..n).map(|k| 0.5 * k as f64 / (n - 1) as f64 - 2.0).collect();
        let traj = ChainTrajectory {
            theta: vec![theta1, theta2],
            theta_d: vec![vec![0.0; n], vec![0.0; n]],
            q: vec![],
            tip: vec![(0..n).map(|k| tip(k, 1.0)).collect(), (0..n).map(|k| tip(k, 2.0)).collect()],
            tip_fast: vec![(0..n).map(|k| tip(k, 0.5)).collect(), vec![0.0; n]],
            torque: vec![torque1, torque2],
            torque_slow: vec![vec![0.0; n]; 2],
            torque_fast: vec![vec![0.0; n]; 2],
            sliding: vec![vec![0.0; n]; 2],
            payload_kg: vec![0.0; n],
            times,
        };
        let control = ChainControl {
            gain: vec![0.0; 8],
            fast: ChainFastLaw::None,
            setpoints: vec![(0.0, vec![0.0, 0.5]), (2.0, vec![1.0, -0.5])],
            payloads: vec![],
            sample_time_s: 0.01,
            horizon_s: 6.0,
            integrator: Integrator::Rk4 { substeps: 1 },
            record_every: 1,
            truth_modes: None,
        };
        (traj, control)
    }

    #[test]
    fn the_chain_metrics_time_each_joint_from_the_last_setpoint_change() {
        let (traj, control) = record();
        let m = chain_metrics(&traj, &control).unwrap();
        // Joint 1: |1 − θ| = e^{−3s} ≤ 0.02 from s = ln(50)/3 = 1.304 s, to the next 0.01 s sample.
        let s1 = (50f64).ln() / 3.0;
        assert!(m.settling_time_s[0] >= s1 && m.settling_time_s[0] <= s1 + 0.0101, "{:?}", m.settling_time_s);
        assert_eq!(m.overshoot_percent[0], 0.0);
        assert!((m.steady_state_error_rad[0] - (-12.0f64).exp()).abs() < 1e-15, "{:?}", m.steady_state_error_rad);
        // Joint 2 (a step of −1 rad): the 0.05 rad dip below −0.5 at 3 s is the overshoot (5 %,
        // less the e^{−6} tail still above), and it is outside the 2 % band until the dip has
        // passed (3 s + 0.05·√ln(2.5/… ) ≈ 3.07 s).
        assert!((m.overshoot_percent[1] - 100.0 * (0.05 - (-6.0f64).exp())).abs() < 1e-9, "{:?}", m.overshoot_percent);
        assert!(m.settling_time_s[1] > 1.0 && m.settling_time_s[1] < 1.1, "{:?}", m.settling_time_s);
        // Tips: the peak is over the whole run (0.05 m at 1 s for link 1, 0.1 m for link 2); the
        // decay time counts from the change, to the last sample at or above 1 % of the peak
        // (4 s − 2 s: everything after 4 s is 0.8 % of it).
        assert_eq!(m.peak_tip_deflection_m, vec![0.05, 0.1]);
        for d in &m.deflection_decay_time_s {
            assert!((d - 2.0).abs() < 1e-9, "{:?}", m.deflection_decay_time_s);
        }
        assert_eq!(m.peak_vibration_m, vec![0.025, 0.0]);
        assert!((m.vibration_decay_time_s[0] - 2.0).abs() < 1e-9, "{:?}", m.vibration_decay_time_s);
        // A link without vibration has decayed at the change itself.
        assert_eq!(m.vibration_decay_time_s[1], 0.0);
        // Torque: peak |τ| and the total variation Σ|Δτ| (600 jumps of 2 N m; a ramp of 0.5 N m).
        assert_eq!(m.peak_torque_n_m, vec![1.0, 2.0]);
        assert!((m.torque_total_variation[0] - 1200.0).abs() < 1e-9, "{:?}", m.torque_total_variation);
        assert!((m.torque_total_variation[1] - 0.5).abs() < 1e-12, "{:?}", m.torque_total_variation);
    }

    #[test]
    fn a_single_setpoint_steps_from_zero_and_an_empty_record_is_refused() {
        let (mut traj, mut control) = record();
        control.setpoints = vec![(0.0, vec![1.0, -0.5])];
        let m = chain_metrics(&traj, &control).unwrap();
        // From θ = 0 at t = 0, every sample counts: joint 1's 1.2 rad before 2 s is a 20 %
        // overshoot; joint 2's step is −0.5 rad.
        assert!((m.overshoot_percent[0] - 20.0).abs() < 1e-9, "{:?}", m.overshoot_percent);
        assert!((m.overshoot_percent[1] - 100.0 * (0.05 - (-6.0f64).exp()) / 0.5).abs() < 1e-9, "{:?}", m.overshoot_percent);
        // The tip decay now counts from 0: the last sample at or above 1 % is at 4 s.
        assert!((m.deflection_decay_time_s[0] - 4.0).abs() < 1e-9, "{:?}", m.deflection_decay_time_s);
        traj.times.clear();
        assert!(chain_metrics(&traj, &control).is_err());
    }

    #[test]
    fn projecting_onto_the_same_arm_is_the_identity_and_a_new_payload_keeps_the_tip() {
        let cfg = |m: f64| ChainConfig {
            links: vec![flex_model::LinkConfig { rigid: true, ..Default::default() }, Default::default(), Default::default()],
            tip: flex_model::TipConfig { payload_kg: m, payload_inertia_kg_m2: 5e-3 * m },
        };
        let (a, b) = (ChainModel::new(&cfg(0.1)).unwrap(), ChainModel::new(&cfg(0.4)).unwrap());
        let x: Vec<f64> = (0..a.n_states()).map(|i| 1e-3 * (1.0 + i as f64) * if i % 3 == 0 { -1.0 } else { 1.0 }).collect();
        let same = project_chain_state(&a, &a, &x).unwrap();
        for (p, q) in same.iter().zip(&x) {
            // Each link's modes are mass-orthonormal: projecting onto themselves is exact to rounding.
            assert!((p - q).abs() < 1e-12, "{same:?} against {x:?}");
        }
        let y = project_chain_state(&a, &b, &x).unwrap();
        // Joint angles and rates pass through unchanged.
        let nc = a.n_coords();
        for i in 0..3 {
            assert_eq!((y[i], y[nc + i]), (x[i], x[nc + i]));
        }
        // Every flexible link's tip body includes the payload, so its modes change; the tip
        // deflection is kept to the projection's error (two modes fitting the old shape in the
        // new mass inner product): measured 3.6e-5 relative on the middle link (the payload
        // a small part of its tip body) and 1.1 % on the last (the payload at its tip).
        let (wa, wb) = (a.tip_deflections(&x).unwrap(), b.tip_deflections(&y).unwrap());
        for (i, tol) in [(1, 1e-3), (2, 3e-2)] {
            assert!((wa[i] - wb[i]).abs() <= tol * wa[i].abs(), "link {i}: {} against {}", wb[i], wa[i]);
        }
        // The last link carries the payload: its coordinates change.
        assert!(y[nc - 2..nc].iter().zip(&x[nc - 2..nc]).any(|(p, q)| (p - q).abs() > 1e-6), "{y:?}");
    }

    /// DESIGN.md §15: across a payload change (0.1 → 0.15 kg at 0.5 s) the controller keeps its
    /// design arm and reads the new arm through [`ChainMeasurement`]. The run equals a second
    /// construction (the two segments simulated by hand, one controller built once on the
    /// design arm) to rounding. Measured when broken: a controller rebuilt on the true payload
    /// ends joint 1 at 0.3772 rad instead of 0.3797 (2.5e-3 rad off), one that reads the new
    /// modal coordinates as the design's at 0.4187 (3.9e-2 off).
    #[test]
    fn a_payload_change_leaves_the_controller_on_its_design_arm() {
        let cfg = |m: f64| ChainConfig {
            links: vec![Default::default(), Default::default()],
            tip: flex_model::TipConfig { payload_kg: m, payload_inertia_kg_m2: 5e-3 * m },
        };
        let design = ChainModel::new(&cfg(0.1)).unwrap();
        let gain = chain_lqr_gain(&design, &[0.6, 0.4], &[10.0, 10.0, 1.0, 1.0], &[1.0, 1.0]).unwrap();
        // 1e-4 s: the ZOH at 1e-3 s is unstable on this arm (docs/two_link.md).
        let (t1, horizon, dt) = (0.5, 1.0, 1e-4);
        let control = ChainControl {
            gain: gain.clone(),
            fast: ChainFastLaw::DEFAULT,
            setpoints: vec![(0.0, vec![0.6, 0.4])],
            payloads: vec![(t1, 0.15, 7.5e-4)],
            sample_time_s: dt,
            horizon_s: horizon,
            integrator: Integrator::Rk4 { substeps: 1 },
            record_every: 10,
            truth_modes: None,
        };
        let (_, traj) = chain_run(&cfg(0.1), &control).unwrap();
        let mut ctrl = ChainController::new(&design, &gain, ChainFastLaw::DEFAULT, &[0.6, 0.4], None).unwrap();
        let opts = |t0: f64, t1: f64| SimOptions {
            sample_time_s: dt,
            horizon_s: t1 - t0,
            start_time_s: t0,
            integrator: control.integrator,
            ..Default::default()
        };
        let x0 = vec![0.0; design.n_states()];
        let first = simulate(&design, &mut ctrl, &x0, &opts(0.0, t1)).unwrap();
        let truth = ChainModel::new(&cfg(0.15)).unwrap();
        let x1 = project_chain_state(&design, &truth, first.final_state()).unwrap();
        let mut reading = ChainMeasurement::new(&design, &truth).unwrap();
        let mut measured = |t: f64, x: &[f64], u: &mut [f64]| ctrl.control(t, reading.read(x), u);
        let second = simulate(&truth, &mut measured, &x1, &opts(t1, horizon)).unwrap();
        let end = second.final_state();
        let last = traj.times.len() - 1;
        assert!((traj.times[last] - horizon).abs() < 1e-12);
        for i in 0..2 {
            // The same arithmetic in the same order: equal to a few ulps of the ~0.5 rad angles.
            assert!((traj.theta[i][last] - end[i]).abs() < 1e-12, "joint {i}: {} against {}", traj.theta[i][last], end[i]);
        }
        assert_eq!(traj.payload_kg[last], 0.15);
    }
}
