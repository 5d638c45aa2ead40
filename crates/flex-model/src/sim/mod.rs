//! Sampled-data simulation of any plant under any controller (DESIGN.md §7, §10).
//!
//! The controller is evaluated at each sample t_k = k·T and its output held (zero-order hold)
//! over [t_k, t_k + T); the plant is integrated between samples by fixed-step RK4 or adaptive
//! Dormand-Prince 5(4). This is the realistic pattern for discontinuous (sgn) sliding laws,
//! which no adaptive solver can integrate as a continuous right-hand side.
//!
//! Optional *integral states* ∫g(x, u)dt are carried as extra states of the same integration
//! (used for the exact RADP data of DESIGN.md §5).

mod dopri;
mod rk4;

use crate::error::{ModelError, positive};
use crate::model::check_len;
use serde::{Deserialize, Serialize};

pub use dopri::DopriStats;

/// A continuous-time plant ẋ = f(t, x, u). Implementors must not allocate in `derivative`.
pub trait Plant {
    /// Dimension of x.
    fn n_states(&self) -> usize;
    /// Dimension of u.
    fn n_inputs(&self) -> usize;
    /// Writes f(t, x, u) into `dx`. Slices have the lengths given by `n_states`/`n_inputs`.
    fn derivative(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]);
}

/// A sampled-data controller: called once per sample, output held until the next sample.
pub trait Controller {
    /// Writes the control u(t_k) for the measured state `x` into `u`.
    fn control(&mut self, t: f64, x: &[f64], u: &mut [f64]);
    /// Told, after [`Controller::control`], the input actually applied over the sample it began
    /// when something between the controller and the plant changed it (an actuator's delay,
    /// rate limit or saturation): a controller that learns from its inputs must learn from
    /// these. The default ignores it; wrappers pass it on to the controller they wrap.
    fn applied(&mut self, _u: &[f64]) {}
}

impl<F: FnMut(f64, &[f64], &mut [f64])> Controller for F {
    fn control(&mut self, t: f64, x: &[f64], u: &mut [f64]) {
        self(t, x, u)
    }
}

/// Integrands g(t, x, u) whose time integrals are carried as extra states.
pub trait Integrand {
    /// Number of integrals.
    fn n_integrals(&self) -> usize;
    /// Writes g(t, x, u) into `out`.
    fn eval(&self, t: f64, x: &[f64], u: &[f64], out: &mut [f64]);
}

/// How the plant is integrated between samples (default: RK4, one step per sample).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Integrator {
    /// Classical 4th-order Runge-Kutta with `substeps` equal steps per sample.
    Rk4 {
        /// Steps per sample (≥ 1).
        substeps: usize,
    },
    /// Adaptive Dormand-Prince 5(4) with error control inside each sample interval.
    DormandPrince {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance.
        atol: f64,
    },
}

impl Integrator {
    /// RK4's steps per sample; `None` for Dormand-Prince.
    pub fn rk4_substeps(&self) -> Option<usize> {
        match *self {
            Integrator::Rk4 { substeps } => Some(substeps),
            Integrator::DormandPrince { .. } => None,
        }
    }
}

impl Default for Integrator {
    fn default() -> Self {
        Self::Rk4 { substeps: 1 }
    }
}

/// RK4's stability limit on the imaginary axis: a mode of frequency ω integrated with step h is
/// stable for ωh ≤ 2√2.
pub const RK4_STABILITY_LIMIT: f64 = 2.0 * std::f64::consts::SQRT_2;

/// The RK4 steps per sample of `sample_time_s` that keep ωh ≤ `omega_h` for a mode of
/// `omega_rad_s` (at least 1; a non-finite or absurd product saturates, and the sample-count
/// limits of the callers refuse it).
pub fn rk4_substeps_for(omega_rad_s: f64, sample_time_s: f64, omega_h: f64) -> usize {
    let n = (omega_rad_s * sample_time_s / omega_h).ceil();
    if n.is_finite() && n >= 1.0 { n.min(1e9) as usize } else { 1 }
}

/// Options of [`simulate`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimOptions {
    /// Sample (and hold) time T \[s\].
    pub sample_time_s: f64,
    /// Horizon \[s\]; the run has round(horizon/T) samples.
    pub horizon_s: f64,
    /// Integrator between samples.
    pub integrator: Integrator,
    /// Record every k-th sample (1 = all). The last sample is always recorded.
    pub record_every: usize,
    /// The run stops with [`ModelError::Diverged`] when any |x_i| exceeds this.
    pub divergence_limit: f64,
    /// Time of the first sample \[s\] (for runs continued in segments).
    pub start_time_s: f64,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            sample_time_s: 1e-4,
            horizon_s: 10.0,
            integrator: Integrator::default(),
            record_every: 1,
            divergence_limit: 1e6,
            start_time_s: 0.0,
        }
    }
}

impl SimOptions {
    /// The control samples a run with these options takes (round(horizon / sample time)), for
    /// what must be sized before it starts (a streamed measure, a memory budget).
    ///
    /// # Errors
    /// The options' own: a sample time, horizon or divergence limit not finite and > 0, a
    /// start time not finite, `record_every` or RK4 substeps of 0, Dormand–Prince tolerances
    /// not > 0, or a horizon of fewer than one or more than 1e10 sample times.
    pub fn n_samples(&self) -> Result<usize, ModelError> {
        self.validate()
    }

    fn validate(&self) -> Result<usize, ModelError> {
        positive("sample_time_s", self.sample_time_s)?;
        positive("horizon_s", self.horizon_s)?;
        positive("divergence_limit", self.divergence_limit)?;
        if !self.start_time_s.is_finite() {
            return Err(ModelError::InvalidParameter { name: "start_time_s", value: self.start_time_s, expected: "a finite time" });
        }
        if self.record_every == 0 {
            return Err(ModelError::InvalidParameter { name: "record_every", value: 0.0, expected: "an integer >= 1" });
        }
        match self.integrator {
            Integrator::Rk4 { substeps: 0 } => {
                return Err(ModelError::InvalidParameter { name: "substeps", value: 0.0, expected: "an integer >= 1" });
            }
            Integrator::DormandPrince { rtol, atol } => {
                positive("rtol", rtol)?;
                positive("atol", atol)?;
            }
            _ => {}
        }
        let n = (self.horizon_s / self.sample_time_s).round();
        if !(1.0..=1e10).contains(&n) {
            return Err(ModelError::InvalidParameter {
                name: "horizon_s",
                value: self.horizon_s,
                expected: "between one and 1e10 sample times",
            });
        }
        Ok(n as usize)
    }
}

/// The most records a run reserves before its first sample (see [`simulate_with_integrals`]).
const MAX_RESERVED_RECORDS: usize = 1 << 16;

/// A simulated trajectory, recorded at sample times.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    /// Sample times \[s\].
    pub times: Vec<f64>,
    /// States, row-major: `states[k * n_states + i]`.
    pub states: Vec<f64>,
    /// Inputs held from each recorded time, row-major (the last row repeats the final input).
    pub inputs: Vec<f64>,
    /// Integral states at each recorded time, row-major (empty without integrands).
    pub integrals: Vec<f64>,
    /// Dimension of x.
    pub n_states: usize,
    /// Dimension of u.
    pub n_inputs: usize,
    /// Number of integrals.
    pub n_integrals: usize,
}

impl Trajectory {
    /// Number of recorded samples.
    pub fn len(&self) -> usize {
        self.times.len()
    }
    /// True if nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }
    /// State at recorded sample `k`.
    pub fn state(&self, k: usize) -> &[f64] {
        &self.states[k * self.n_states..(k + 1) * self.n_states]
    }
    /// Input at recorded sample `k`.
    pub fn input(&self, k: usize) -> &[f64] {
        &self.inputs[k * self.n_inputs..(k + 1) * self.n_inputs]
    }
    /// Integrals at recorded sample `k`.
    pub fn integral(&self, k: usize) -> &[f64] {
        &self.integrals[k * self.n_integrals..(k + 1) * self.n_integrals]
    }
    /// Time series of state component `i`.
    pub fn state_series(&self, i: usize) -> Vec<f64> {
        (0..self.len()).map(|k| self.state(k)[i]).collect()
    }
    /// Time series of input component `j`.
    pub fn input_series(&self, j: usize) -> Vec<f64> {
        (0..self.len()).map(|k| self.input(k)[j]).collect()
    }
    /// The final state.
    pub fn final_state(&self) -> &[f64] {
        self.state(self.len() - 1)
    }
}

/// The plant with its integrands appended as extra states.
struct Augmented<'a, P: ?Sized> {
    plant: &'a P,
    integrand: Option<&'a dyn Integrand>,
    nx: usize,
}

impl<P: Plant + ?Sized> Plant for Augmented<'_, P> {
    fn n_states(&self) -> usize {
        self.nx + self.integrand.map_or(0, |g| g.n_integrals())
    }
    fn n_inputs(&self) -> usize {
        self.plant.n_inputs()
    }
    #[inline]
    fn derivative(&self, t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
        let (xs, _) = x.split_at(self.nx);
        let (dxs, dint) = dx.split_at_mut(self.nx);
        self.plant.derivative(t, xs, u, dxs);
        if let Some(g) = self.integrand {
            g.eval(t, xs, u, dint);
        }
    }
}

/// Simulates `plant` from `x0` under `controller` (see the module docs).
pub fn simulate<P: Plant + ?Sized, C: Controller + ?Sized>(
    plant: &P,
    controller: &mut C,
    x0: &[f64],
    options: &SimOptions,
) -> Result<Trajectory, ModelError> {
    simulate_with_integrals(plant, controller, None, x0, options)
}

/// [`simulate`], carrying the integrals of `integrand` (from zero at t = 0) as extra states.
pub fn simulate_with_integrals<P: Plant + ?Sized, C: Controller + ?Sized>(
    plant: &P,
    controller: &mut C,
    integrand: Option<&dyn Integrand>,
    x0: &[f64],
    options: &SimOptions,
) -> Result<Trajectory, ModelError> {
    let n_samples = options.validate()?;
    let nx = plant.n_states();
    let nu = plant.n_inputs();
    check_len("x0", x0.len(), nx)?;
    if let Some(i) = x0.iter().position(|v| !v.is_finite()) {
        return Err(ModelError::InvalidParameter { name: "x0", value: x0[i], expected: "finite initial state entries" });
    }
    let aug = Augmented { plant, integrand, nx };
    let ni = aug.n_states() - nx;
    let mut z = x0.to_vec();
    z.resize(nx + ni, 0.0);
    let mut u = vec![0.0; nu];
    // Reserved up to 2^16 records: a long run grows its buffers as it records (amortised
    // doubling) instead of allocating for its whole horizon before the first sample, which
    // for a run that diverges early (or an absurd horizon) would be memory never used.
    let capacity = (n_samples / options.record_every + 2).min(MAX_RESERVED_RECORDS);
    let mut traj = Trajectory {
        times: Vec::with_capacity(capacity),
        states: Vec::with_capacity(capacity * nx),
        inputs: Vec::with_capacity(capacity * nu),
        integrals: Vec::with_capacity(capacity * ni),
        n_states: nx,
        n_inputs: nu,
        n_integrals: ni,
    };
    // Without integrands the plant is integrated as it is: its state slices then have the
    // compile-time lengths of the stack-array RK4, which lets the compiler inline and specialise
    // the plant's kernel (for the arm: its fixed-size N-mode dynamics) into the stepper.
    let run = Run { z: &mut z, u: &mut u, traj: &mut traj, options, n_samples };
    match integrand {
        None => integrate(plant, controller, run)?,
        Some(_) => integrate(&aug, controller, run)?,
    }
    Ok(traj)
}

/// The state of one run that the sample loop works on.
struct Run<'a> {
    z: &'a mut [f64],
    u: &'a mut [f64],
    traj: &'a mut Trajectory,
    options: &'a SimOptions,
    n_samples: usize,
}

/// Picks the stepper and runs the sample loop.
fn integrate<P: Plant + ?Sized, C: Controller + ?Sized>(plant: &P, controller: &mut C, run: Run<'_>) -> Result<(), ModelError> {
    // Stack-array RK4 for the small state sizes of the arm (N = 1..4 modes, with and without the
    // 5 RADP integrals); heap buffers otherwise.
    match (run.options.integrator, run.z.len()) {
        (Integrator::Rk4 { .. }, 4) => sample_loop(plant, controller, &mut rk4::Rk4Fixed::<4>, run),
        (Integrator::Rk4 { .. }, 6) => sample_loop(plant, controller, &mut rk4::Rk4Fixed::<6>, run),
        (Integrator::Rk4 { .. }, 8) => sample_loop(plant, controller, &mut rk4::Rk4Fixed::<8>, run),
        (Integrator::Rk4 { .. }, 11) => sample_loop(plant, controller, &mut rk4::Rk4Fixed::<11>, run),
        (Integrator::Rk4 { .. }, nz) => sample_loop(plant, controller, &mut rk4::Rk4::new(nz), run),
        (Integrator::DormandPrince { .. }, nz) => {
            let dt = run.options.sample_time_s;
            sample_loop(plant, controller, &mut dopri::Dopri::new(nz, dt), run)
        }
    }
}

/// The per-sample loop: control, record, integrate one sample, check divergence.
fn sample_loop<P: Plant + ?Sized, C: Controller + ?Sized, S: Advance>(
    aug: &P,
    controller: &mut C,
    stepper: &mut S,
    run: Run<'_>,
) -> Result<(), ModelError> {
    let Run { z, u, traj, options, n_samples } = run;
    let nx = traj.n_states;
    let dt = options.sample_time_s;
    let mut until_record = 0usize;
    for k in 0..=n_samples {
        let t = options.start_time_s + k as f64 * dt;
        if k < n_samples {
            controller.control(t, &z[..nx], u);
            if u.iter().any(|v| !v.is_finite()) {
                return Err(ModelError::NonFiniteInput { time_s: t, input: u.to_vec() });
            }
        }
        let record = until_record == 0 || k == n_samples;
        until_record = if until_record == 0 { options.record_every - 1 } else { until_record - 1 };
        if record {
            traj.times.push(t);
            traj.states.extend_from_slice(&z[..nx]);
            traj.inputs.extend_from_slice(u);
            traj.integrals.extend_from_slice(&z[nx..]);
        }
        if k == n_samples {
            break;
        }
        stepper.advance_sample(aug, t, dt, options, z, u)?;
        // Fast path: Σx² propagates NaN and inf, and Σx² ≤ limit² implies |x|∞ ≤ limit; only
        // when it fails is the exact |x|∞ test made.
        let sq: f64 = z[..nx].iter().map(|v| v * v).sum();
        if !(sq <= options.divergence_limit * options.divergence_limit) {
            let nan = z[..nx].iter().any(|v| v.is_nan());
            let max_abs = if nan { f64::NAN } else { z[..nx].iter().fold(0.0f64, |m, v| m.max(v.abs())) };
            if nan || max_abs > options.divergence_limit {
                return Err(ModelError::Diverged {
                    time_s: t + dt,
                    max_abs_state: max_abs,
                    limit: options.divergence_limit,
                    state: z[..nx].to_vec(),
                });
            }
        }
    }
    Ok(())
}

/// Advances one sample with the configured integrator.
trait Advance {
    fn advance_sample<P: Plant + ?Sized>(
        &mut self,
        p: &P,
        t: f64,
        dt: f64,
        options: &SimOptions,
        z: &mut [f64],
        u: &[f64],
    ) -> Result<(), ModelError>;
}

impl<S: rk4::Stepper> Advance for S {
    #[inline]
    fn advance_sample<P: Plant + ?Sized>(
        &mut self,
        p: &P,
        t: f64,
        dt: f64,
        options: &SimOptions,
        z: &mut [f64],
        u: &[f64],
    ) -> Result<(), ModelError> {
        let substeps = match options.integrator {
            Integrator::Rk4 { substeps } => substeps,
            Integrator::DormandPrince { .. } => 1,
        };
        self.advance(p, t, dt, substeps, z, u);
        Ok(())
    }
}

impl Advance for dopri::Dopri {
    fn advance_sample<P: Plant + ?Sized>(
        &mut self,
        p: &P,
        t: f64,
        dt: f64,
        options: &SimOptions,
        z: &mut [f64],
        u: &[f64],
    ) -> Result<(), ModelError> {
        match options.integrator {
            Integrator::DormandPrince { rtol, atol } => self.advance(p, t, dt, dopri::Tolerance { rtol, atol }, z, u),
            Integrator::Rk4 { .. } => unreachable!("the Dormand-Prince stepper is only built for DormandPrince"),
        }
    }
}

/// A linear time-invariant plant ẋ = Ax + Bu (matrices row-major), for tests and for the
/// textbook examples of `adp` and `smc`.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearPlant {
    a: Vec<f64>,
    b: Vec<f64>,
    n: usize,
    m: usize,
}

impl LinearPlant {
    /// Builds the plant from row-major A (n×n) and B (n×m).
    pub fn new(a: &[f64], b: &[f64], n: usize, m: usize) -> Result<Self, ModelError> {
        check_len("A", a.len(), n * n)?;
        check_len("B", b.len(), n * m)?;
        if let Some(v) = a.iter().chain(b).find(|v| !v.is_finite()) {
            return Err(ModelError::InvalidParameter { name: "A/B", value: *v, expected: "finite entries" });
        }
        Ok(Self { a: a.to_vec(), b: b.to_vec(), n, m })
    }

    /// Builds the plant from nalgebra matrices (column-major; converted to the row-major storage
    /// of [`Self::new`] here, the one place where the two conventions meet).
    ///
    /// # Errors
    /// [`ModelError::ShapeMismatch`] unless A is square and B has A's rows; as [`Self::new`].
    pub fn from_matrices(a: &nalgebra::DMatrix<f64>, b: &nalgebra::DMatrix<f64>) -> Result<Self, ModelError> {
        let n = a.nrows();
        check_len("A (columns)", a.ncols(), n)?;
        check_len("B (rows)", b.nrows(), n)?;
        Self::new(a.transpose().as_slice(), b.transpose().as_slice(), n, b.ncols())
    }
}

impl Plant for LinearPlant {
    fn n_states(&self) -> usize {
        self.n
    }
    fn n_inputs(&self) -> usize {
        self.m
    }
    fn derivative(&self, _t: f64, x: &[f64], u: &[f64], dx: &mut [f64]) {
        for i in 0..self.n {
            let ai = &self.a[i * self.n..(i + 1) * self.n];
            let bi = &self.b[i * self.m..(i + 1) * self.m];
            dx[i] = ai.iter().zip(x).map(|(a, x)| a * x).sum::<f64>() + bi.iter().zip(u).map(|(b, u)| b * u).sum::<f64>();
        }
    }
}

#[cfg(test)]
mod tests;
