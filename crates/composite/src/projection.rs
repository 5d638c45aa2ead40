//! The design model's view of a truth plant with other modes (DESIGN.md §13 `[truth]`).
//!
//! A controller designed on an N_d-mode arm running on an N_t-mode truth plant measures θ, θ̇
//! and the deflection field; its modal coordinates are the projections of the truth's field
//! w(x) = Σφ_j^t q_j^t onto the design's modes in the design's mass inner product
//! ([`flex_model::ArmModel::project_deflection`]), and likewise for ẇ. The projection is
//! linear, so its N_d × N_t matrix is computed once, column by column from unit deflections.

use crate::CompositeError;
use flex_model::ArmModel;
use flex_model::sim::Controller;

/// x_truth = [θ, q^t, θ̇, q̇^t] ↦ x_design = [θ, Pq^t, θ̇, Pq̇^t].
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Projection {
    n_from: usize,
    n_to: usize,
    /// P, row-major n_to × n_from.
    p: Vec<f64>,
}

impl Projection {
    /// The projection from `truth`'s modal coordinates onto `design`'s.
    pub(crate) fn new(design: &ArmModel, truth: &ArmModel) -> Result<Self, CompositeError> {
        let (n_to, n_from) = (design.n_modes(), truth.n_modes());
        let mut p = vec![0.0; n_to * n_from];
        let mut e = vec![0.0; n_from];
        for j in 0..n_from {
            e.iter_mut().enumerate().for_each(|(i, v)| *v = if i == j { 1.0 } else { 0.0 });
            let col = design.project_deflection(truth, &e)?;
            for i in 0..n_to {
                p[i * n_from + j] = col[i];
            }
        }
        Ok(Self { n_from, n_to, p })
    }

    /// A projection from its matrix (row-major n_to × n_from).
    pub(crate) fn from_matrix(n_to: usize, n_from: usize, p: Vec<f64>) -> Self {
        debug_assert_eq!(p.len(), n_to * n_from);
        Self { n_from, n_to, p }
    }

    /// Length of a design state.
    pub(crate) fn design_len(&self) -> usize {
        2 * (self.n_to + 1)
    }

    /// Writes the design state of the truth state `x` into `out`.
    pub(crate) fn apply(&self, x: &[f64], out: &mut [f64]) {
        let (nf, nt) = (self.n_from, self.n_to);
        let x = crate::state::one_link(x);
        let out = crate::state::one_link_mut(out);
        out.theta[0] = x.hub_angle();
        out.theta_dot[0] = x.hub_rate();
        for i in 0..nt {
            let row = &self.p[i * nf..(i + 1) * nf];
            out.q[i] = row.iter().zip(x.q).map(|(a, b)| a * b).sum();
            out.q_dot[i] = row.iter().zip(x.q_dot).map(|(a, b)| a * b).sum();
        }
    }
}

/// A controller of the design model run on the truth plant through a [`Projection`], or
/// through an observer of the design state from θ and one deflection sensor.
pub(crate) struct Projected<'a, C: Controller> {
    pub(crate) inner: &'a mut C,
    map: Option<Projection>,
    buf: Vec<f64>,
    observer: Option<crate::observer::Observer>,
}

impl<'a, C: Controller> Projected<'a, C> {
    /// `map`: `None` when the truth and the design have the same modes (the state passes as is).
    pub(crate) fn new(inner: &'a mut C, map: Option<Projection>) -> Self {
        let len = map.as_ref().map_or(0, Projection::design_len);
        Self { inner, map, buf: vec![0.0; len], observer: None }
    }

    /// The observer's estimate fed to the controller at the last sample (`None` without observer).
    pub(crate) fn estimate(&self) -> Option<&[f64]> {
        self.observer.as_ref().map(|_| self.buf.as_slice())
    }

    /// Feeds the controller the observer's estimate instead of the (projected) modal state.
    pub(crate) fn with_observer(mut self, observer: Option<crate::observer::Observer>) -> Self {
        if let Some(o) = &observer {
            self.buf.resize(o.len(), 0.0);
        }
        self.observer = observer;
        self
    }
}

impl<C: Controller> Projected<'_, C> {
    /// Replaces the projection (the truth's modes change with its payload).
    pub(crate) fn set_map(&mut self, map: Option<Projection>) {
        self.buf.resize(map.as_ref().map_or(0, Projection::design_len), 0.0);
        self.map = map;
    }
}

impl<C: Controller> Controller for Projected<'_, C> {
    fn control(&mut self, t: f64, x: &[f64], u: &mut [f64]) {
        if let Some(o) = &mut self.observer {
            o.estimate(x, &mut self.buf);
            self.inner.control(t, &self.buf, u);
            o.set_input(u[0]);
            return;
        }
        match &self.map {
            None => self.inner.control(t, x, u),
            Some(m) => {
                m.apply(x, &mut self.buf);
                self.inner.control(t, &self.buf, u);
            }
        }
    }
    fn applied(&mut self, u: &[f64]) {
        // The observer predicts with the torque the plant received.
        if let Some(o) = &mut self.observer {
            o.set_input(u[0]);
        }
        self.inner.applied(u);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use flex_model::{ArmConfig, ArmParams};

    #[test]
    fn clamped_mass_modes_project_onto_themselves() {
        // The clamped-mass modes of one arm do not depend on how many are kept, and they are
        // orthonormal in the mass inner product: from 6 modes onto 2, P = [I 0]. The quadrature
        // of the projection integrates products of modes to ~1e-13 (the orthonormality tests of
        // flex-model hold at 1e-12), so 1e-10 separates it from any other matrix.
        let arm = |n| ArmModel::new(&ArmParams::new(ArmConfig { n_modes: n, payload_kg: 0.2, ..ArmConfig::default() }).unwrap()).unwrap();
        let (design, truth) = (arm(2), arm(6));
        let p = Projection::new(&design, &truth).unwrap();
        for i in 0..2 {
            for j in 0..6 {
                let expected = if i == j { 1.0 } else { 0.0 };
                assert!((p.p[i * 6 + j] - expected).abs() < 1e-10, "P[{i},{j}] = {}", p.p[i * 6 + j]);
            }
        }
        let x: Vec<f64> = (0..14).map(|k| 0.1 * k as f64 + 0.05).collect();
        let mut out = vec![0.0; 6];
        p.apply(&x, &mut out);
        // θ and θ̇ pass; q and q̇ keep their first two entries.
        let want = [x[0], x[1], x[2], x[7], x[8], x[9]];
        for (a, b) in out.iter().zip(want) {
            assert!((a - b).abs() < 1e-9, "{out:?} vs {want:?}");
        }
    }
}
