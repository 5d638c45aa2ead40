//! Classical fixed-step RK4 with preallocated stages.

use super::Plant;

pub(super) struct Rk4 {
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    tmp: Vec<f64>,
}

impl Rk4 {
    pub(super) fn new(n: usize) -> Self {
        Self { k1: vec![0.0; n], k2: vec![0.0; n], k3: vec![0.0; n], k4: vec![0.0; n], tmp: vec![0.0; n] }
    }

    /// Advances `x` from `t` over `dt` in `substeps` equal RK4 steps with the input held.
    pub(super) fn advance<P: Plant + ?Sized>(&mut self, p: &P, t: f64, dt: f64, substeps: usize, x: &mut [f64], u: &[f64]) {
        let h = dt / substeps as f64;
        for s in 0..substeps {
            let t0 = t + s as f64 * h;
            p.derivative(t0, x, u, &mut self.k1);
            axpy(&mut self.tmp, x, 0.5 * h, &self.k1);
            p.derivative(t0 + 0.5 * h, &self.tmp, u, &mut self.k2);
            axpy(&mut self.tmp, x, 0.5 * h, &self.k2);
            p.derivative(t0 + 0.5 * h, &self.tmp, u, &mut self.k3);
            axpy(&mut self.tmp, x, h, &self.k3);
            p.derivative(t0 + h, &self.tmp, u, &mut self.k4);
            for i in 0..x.len() {
                x[i] += h / 6.0 * (self.k1[i] + 2.0 * (self.k2[i] + self.k3[i]) + self.k4[i]);
            }
        }
    }
}

fn axpy(out: &mut [f64], x: &[f64], a: f64, k: &[f64]) {
    for ((o, x), k) in out.iter_mut().zip(x).zip(k) {
        *o = x + a * k;
    }
}
