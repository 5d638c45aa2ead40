//! The composite controller τ = τ^s + τ^f.

use crate::{CompositeError, FuzzyPd};
use adp::radp::{SinesTracker, SumOfSines};
use flex_model::sim::Controller;
use nalgebra::DVector;
use serde::{Deserialize, Serialize};
use smc::{PaperLaw, ReachingLaw, SlidingSurface, SuperTwisting, Switching};
use sp_decompose::Decomposition;

/// The slow control law on x^s = [θ − θ_d, θ̇ − θ̇_d].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum SlowLaw {
    /// τ^s = −K x^s.
    Gain([f64; 2]),
    /// The fuzzy PD law.
    Fuzzy(FuzzyPd),
}

/// Which fast law, as plain data.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum FastLaw {
    /// No fast control.
    None,
    /// The paper's literal law (32) with its parameters and the given switching.
    PaperLiteral(Switching),
    /// The corrected default: −(GB)⁻¹k sat(s/Φ) with the paper's G, k = η + G·F, and Φ from
    /// a reaching bandwidth \[Hz\] (DESIGN.md §6).
    Reaching {
        /// Reaching bandwidth inside the boundary layer \[Hz\].
        bandwidth_hz: f64,
    },
    /// The reaching law with tanh(s/Φ) instead of sat(s/Φ) (same Φ).
    ReachingTanh {
        /// Reaching bandwidth \[Hz\].
        bandwidth_hz: f64,
    },
    /// The reaching law with the discontinuous sgn(s) (no boundary layer): −(GB)⁻¹k sgn(s) on the
    /// paper's G. It chatters at the sample rate; every result depends on the sample time.
    ReachingSign,
    /// Super-twisting on the paper's G (Levant): τ^f = (GB)⁻¹[−k1|s|^½ sgn(s) + v], v̇ = −k2 sgn(s),
    /// gains in the fast time ξ = t/√ε, integrated at the sample time.
    SuperTwisting {
        /// k1.
        k1: f64,
        /// k2.
        k2: f64,
    },
    /// The reaching law on an LQ-designed sliding surface s = K_f x^f (K_f from the CARE of
    /// (A^f, B^f) with Q_f = I, R_f = 1), which weights positions too, so that the sliding
    /// motion is Hurwitz; gain k = η + G·F of the paper's values, Φ from the bandwidth.
    LqSurface {
        /// Reaching bandwidth \[Hz\].
        bandwidth_hz: f64,
    },
    /// Linear-quadratic fast feedback τ^f = −K_f x^f, K_f from the CARE of (A^f, B^f) with
    /// Q_f = I, R_f = `r` (the fast part of Kuo & Lin's scheme).
    Lq {
        /// R_f.
        r: f64,
    },
}

impl FastLaw {
    /// The shipped default: the reaching law on the paper's G with sat(s/Φ) and a 1 Hz reaching
    /// bandwidth. Chosen by measured results in the composite loop (`fast_laws.md` of
    /// `cargo xtask figures`): over payloads 0, 0.2, 0.5 kg its worst vibration decay time (to 1 %
    /// of the peak) was 2.20 s with the lowest torque total variation (2.28-2.40 N m), against
    /// 2.64 s at 2 Hz and 7.07 s at the 5 Hz that DESIGN.md §6 suggests (too stiff a boundary
    /// layer brakes the hub and lets the heavier-payload mode ring); an LQ-designed (Hurwitz)
    /// surface reached 2.14 s and linear LQ fast feedback 2.17 s, both with 7-11 % more torque
    /// variation. tanh(s/Φ) equals sat(s/Φ) here because |s| stays inside the layer.
    pub const DEFAULT: FastLaw = FastLaw::Reaching { bandwidth_hz: 1.0 };
}

/// A controller kind, as plain data (scenarios, figures, benches).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ControllerKind {
    /// Slow law plus fast law.
    Composite {
        /// τ^s.
        slow: SlowLaw,
        /// τ^f.
        fast: FastLaw,
    },
}

#[derive(Debug, Clone)]
enum FastImpl {
    None,
    Paper(PaperLaw),
    Reaching(ReachingLaw),
    SuperTwisting { law: SuperTwisting, last_t: Option<f64> },
    Lq(Vec<f64>),
}

/// One evaluation of the composite law: its parts and the sliding variable.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Split {
    /// τ^s (exploration included) \[N m\].
    pub slow: f64,
    /// τ^f \[N m\].
    pub fast: f64,
    /// The sliding variable s = G x^f of the fast law's surface; for the LQ fast law the
    /// linear combination K_f x^f it feeds back; 0 without fast law.
    pub s: f64,
}

/// The composite controller as a [`Controller`] of the full-order arm.
#[derive(Debug, Clone)]
pub struct CompositeController {
    dec: Decomposition,
    slow: SlowLaw,
    fast: FastImpl,
    setpoint_rad: f64,
    exploration: Option<SinesTracker>,
    ebuf: [f64; 1],
    xf: DVector<f64>,
    last: Split,
    failure: Option<CompositeError>,
}

impl CompositeController {
    /// Builds the controller for an arm's decomposition.
    pub fn new(
        dec: Decomposition,
        slow: SlowLaw,
        fast: FastLaw,
        setpoint_rad: f64,
        exploration: Option<SumOfSines>,
    ) -> Result<Self, CompositeError> {
        if !setpoint_rad.is_finite() {
            return Err(CompositeError::InvalidParameter { name: "setpoint_rad", value: setpoint_rad, expected: "a finite angle" });
        }
        if let SlowLaw::Gain(k) = slow
            && let Some(v) = k.iter().find(|v| !v.is_finite())
        {
            return Err(CompositeError::InvalidParameter { name: "slow gain", value: *v, expected: "finite entries" });
        }
        if let SlowLaw::Fuzzy(f) = slow {
            f.validate()?;
        }
        let fast = build_fast(&dec, fast)?;
        let xf = DVector::zeros(2 * dec.n_modes());
        let exploration = exploration_tracker(exploration, 1, "1 (one actuator)")?;
        Ok(Self { dec, slow, fast, setpoint_rad, exploration, ebuf: [0.0], xf, last: Split::default(), failure: None })
    }

    /// Replaces the slow law (e.g. after re-learning).
    ///
    /// # Errors
    /// As [`Self::new`] for the slow law (non-finite gain, invalid fuzzy ranges); the law in
    /// force is kept then.
    pub fn set_slow(&mut self, slow: SlowLaw) -> Result<(), CompositeError> {
        match slow {
            SlowLaw::Gain(k) => {
                if let Some(v) = k.iter().find(|v| !v.is_finite()) {
                    return Err(CompositeError::InvalidParameter { name: "slow gain", value: *v, expected: "finite entries" });
                }
            }
            SlowLaw::Fuzzy(f) => f.validate()?,
        }
        self.slow = slow;
        Ok(())
    }

    /// Changes the setpoint θ_d.
    ///
    /// # Errors
    /// [`CompositeError::InvalidParameter`] if it is not finite (the setpoint in force is kept).
    pub fn set_setpoint(&mut self, setpoint_rad: f64) -> Result<(), CompositeError> {
        if !setpoint_rad.is_finite() {
            return Err(CompositeError::InvalidParameter { name: "setpoint_rad", value: setpoint_rad, expected: "a finite angle" });
        }
        self.setpoint_rad = setpoint_rad;
        Ok(())
    }

    /// The decomposition used.
    pub fn decomposition(&self) -> &Decomposition {
        &self.dec
    }

    /// The slow law in force.
    pub fn slow(&self) -> SlowLaw {
        self.slow
    }

    /// The boundary-layer width Φ of the fast law's switching (in the units of s): Φ for sat and
    /// tanh, 0 for sgn (no layer), `None` for laws without one (super-twisting, LQ, none, the
    /// paper's law).
    pub fn boundary_layer_width(&self) -> Option<f64> {
        match &self.fast {
            FastImpl::Reaching(l) => match l.switching() {
                smc::Switching::Saturation { width } | smc::Switching::Tanh { width } => Some(width),
                smc::Switching::Sign => Some(0.0),
            },
            _ => None,
        }
    }

    /// The parts of the last control computed by [`Controller::control`] or [`Self::split`].
    pub fn last_split(&self) -> Split {
        self.last
    }

    /// (τ^s, τ^f) at state x = [θ, q, θ̇, q̇] and time t.
    ///
    /// # Errors
    /// [`CompositeError::Decompose`] if x does not have the decomposition's 2 + 2N entries or
    /// is not finite, or if the fast state cannot be formed (see [`Self::evaluate`]).
    pub fn split(&mut self, t: f64, x: &[f64]) -> Result<(f64, f64), CompositeError> {
        let sp = self.evaluate(t, x)?;
        Ok((sp.slow, sp.fast))
    }

    /// τ^s, τ^f and s at state x = [θ, q, θ̇, q̇] and time t (also kept as [`Self::last_split`]).
    ///
    /// # Errors
    /// [`CompositeError::Decompose`] if x does not have the decomposition's 2 + 2N entries, is
    /// not finite, or the quasi-steady fast state cannot be formed; [`CompositeError::InvalidParameter`]
    /// if t is not finite. Nothing is kept then ([`Self::last_split`] stays the last good one).
    pub fn evaluate(&mut self, t: f64, x: &[f64]) -> Result<Split, CompositeError> {
        if !t.is_finite() {
            return Err(CompositeError::InvalidParameter { name: "t", value: t, expected: "a finite time" });
        }
        let [e1, e2] = self.dec.slow_state(x, self.setpoint_rad, 0.0)?;
        let mut ts = match self.slow {
            SlowLaw::Gain(k) => -k[0] * e1 - k[1] * e2,
            SlowLaw::Fuzzy(f) => f.control(e1, e2),
        };
        if let Some(e) = &mut self.exploration {
            e.eval(t, &mut self.ebuf)?;
            ts += self.ebuf[0];
        }
        if !ts.is_finite() {
            return Err(CompositeError::InvalidParameter {
                name: "slow torque",
                value: ts,
                expected: "a finite result (the state overflows the law)",
            });
        }
        if matches!(self.fast, FastImpl::None) {
            self.last = Split { slow: ts, fast: 0.0, s: 0.0 };
            return Ok(self.last);
        }
        self.dec.fast_state_into(x, ts, &mut self.xf)?;
        let xf = &self.xf;
        let dot = |k: &[f64]| k.iter().zip(xf.iter()).map(|(k, x)| k * x).sum::<f64>();
        let (tf, s) = match &mut self.fast {
            FastImpl::None => (0.0, 0.0),
            FastImpl::Paper(l) => l.control_and_s(xf)?,
            FastImpl::Reaching(l) => l.control_and_s(xf)?,
            FastImpl::SuperTwisting { law, last_t } => {
                // The integral state advances by the elapsed sample, in fast time ξ = t/√ε.
                let dt = last_t.map_or(0.0, |l| (t - l).max(0.0)) / self.dec.epsilon().sqrt();
                *last_t = Some(t);
                law.control_and_s(xf, dt)?
            }
            FastImpl::Lq(k) => (-dot(k), dot(k)),
        };
        // A finite state can still overflow the laws' products (|x| ~ 1e300): an error, never
        // an infinite or NaN torque.
        if let Some(v) = [ts, tf, s].into_iter().find(|v| !v.is_finite()) {
            return Err(CompositeError::InvalidParameter {
                name: "torque",
                value: v,
                expected: "a finite result (the state overflows the laws)",
            });
        }
        self.last = Split { slow: ts, fast: tf, s };
        Ok(self.last)
    }

    /// The first error met by [`Controller::control`] since the last call, which the
    /// [`Controller`] interface cannot return (it writes a NaN torque then, and the simulator
    /// stops at the non-finite input): the runners of this crate return it in place of the
    /// simulator's divergence report.
    pub fn take_failure(&mut self) -> Option<CompositeError> {
        self.failure.take()
    }
}

impl Controller for CompositeController {
    fn control(&mut self, t: f64, x: &[f64], u: &mut [f64]) {
        let result = match u.len() {
            1 => self.evaluate(t, x).map(|sp| u[0] = sp.slow + sp.fast),
            found => Err(CompositeError::InvalidParameter { name: "u (length)", value: found as f64, expected: "1 (one actuator)" }),
        };
        if let Err(e) = result {
            u.iter_mut().for_each(|v| *v = f64::NAN);
            self.failure.get_or_insert(e);
        }
    }
}

/// The tracker of an exploration signal for `channels` actuators (validated), or none.
pub(crate) fn exploration_tracker(
    exploration: Option<SumOfSines>,
    channels: usize,
    expected: &'static str,
) -> Result<Option<SinesTracker>, CompositeError> {
    match exploration {
        Some(e) if e.channels() != channels => {
            Err(CompositeError::InvalidParameter { name: "exploration channels", value: e.channels() as f64, expected })
        }
        Some(e) => Ok(Some(SinesTracker::new(e)?)),
        None => Ok(None),
    }
}

fn build_fast(dec: &Decomposition, fast: FastLaw) -> Result<FastImpl, CompositeError> {
    let f = dec.fast();
    let b = DVector::from_column_slice(f.B.as_slice());
    let n2 = f.A.nrows();
    let paper_g = || -> Result<(DVector<f64>, f64, DVector<f64>), CompositeError> {
        let (g, eta, ff) = PaperLaw::paper_parameters();
        if g.len() != n2 {
            // The paper's vectors are for N = 2: weight the velocities as it does, 0.5 on the first.
            let n = n2 / 2;
            let g = DVector::from_fn(n2, |i, _| {
                if i < n {
                    0.0
                } else if i == n {
                    0.5
                } else {
                    1.0
                }
            });
            let ff = DVector::from_fn(n2, |i, _| if i < n { 0.0 } else { 50.0 });
            return Ok((g, eta, ff));
        }
        Ok((g, eta, ff))
    };
    Ok(match fast {
        FastLaw::None => FastImpl::None,
        FastLaw::PaperLiteral(sw) => {
            let (g, eta, ff) = paper_g()?;
            FastImpl::Paper(PaperLaw::new(SlidingSurface::new(g, f.A.clone(), b)?, eta, &ff, sw)?)
        }
        FastLaw::Reaching { bandwidth_hz } | FastLaw::ReachingTanh { bandwidth_hz } | FastLaw::LqSurface { bandwidth_hz } => {
            let (g, eta, ff) = paper_g()?;
            let k = eta + g.dot(&ff);
            let surface_g = if matches!(fast, FastLaw::LqSurface { .. }) {
                let kf = lq_fast_gain(dec, 1.0)?;
                // Scale to the paper's G so that k and Φ keep their meaning (same |GB|).
                let scale = g.dot(&b) / kf.iter().zip(b.iter()).map(|(a, b)| a * b).sum::<f64>();
                DVector::from_iterator(n2, kf.iter().map(|v| v * scale))
            } else {
                g
            };
            // Bandwidth in seconds → fast time ξ = t/√ε.
            let width = ReachingLaw::width_for_bandwidth(k, 2.0 * std::f64::consts::PI * bandwidth_hz * dec.epsilon().sqrt())?;
            let sw = if matches!(fast, FastLaw::ReachingTanh { .. }) { Switching::Tanh { width } } else { Switching::Saturation { width } };
            FastImpl::Reaching(ReachingLaw::new(SlidingSurface::new(surface_g, f.A.clone(), b)?, k, sw)?)
        }
        FastLaw::ReachingSign => {
            let (g, eta, ff) = paper_g()?;
            let k = eta + g.dot(&ff);
            FastImpl::Reaching(ReachingLaw::new(SlidingSurface::new(g, f.A.clone(), b)?, k, Switching::Sign)?)
        }
        FastLaw::SuperTwisting { k1, k2 } => {
            let (g, _, _) = paper_g()?;
            FastImpl::SuperTwisting { law: SuperTwisting::new(SlidingSurface::new(g, f.A.clone(), b)?, k1, k2, 0.0)?, last_t: None }
        }
        FastLaw::Lq { r } => FastImpl::Lq(lq_fast_gain(dec, r)?),
    })
}

/// K_f = R_f⁻¹B^fᵀP of the CARE of the fast subsystem with Q_f = I.
fn lq_fast_gain(dec: &Decomposition, r: f64) -> Result<Vec<f64>, CompositeError> {
    let f = dec.fast();
    let n2 = f.A.nrows();
    let (a, bm) = (crate::state::to_faer(&f.A), crate::state::to_faer(&f.B));
    let q = faer::Mat::<f64>::identity(n2, n2);
    let rm = adp::mat_from_row_major(&[r], 1, 1);
    let sol = adp::care(a.as_ref(), bm.as_ref(), q.as_ref(), rm.as_ref())?;
    Ok((0..n2).map(|j| sol.K[(0, j)]).collect())
}
