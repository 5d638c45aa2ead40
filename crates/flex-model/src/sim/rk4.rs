//! Classical fixed-step RK4: a heap-buffer version for any state size and a stack-array version
//! for the small sizes of the arm (fully unrolled by the compiler).

use super::Plant;

/// One RK4 integrator: advances `x` from `t` over `dt` in `substeps` equal steps, input held.
pub(super) trait Stepper {
    fn advance<P: Plant + ?Sized>(&mut self, p: &P, t: f64, dt: f64, substeps: usize, x: &mut [f64], u: &[f64]);
}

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
}

impl Stepper for Rk4 {
    fn advance<P: Plant + ?Sized>(&mut self, p: &P, t: f64, dt: f64, substeps: usize, x: &mut [f64], u: &[f64]) {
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
            let h6 = h / 6.0;
            for ((((x, k1), k2), k3), k4) in x.iter_mut().zip(&self.k1).zip(&self.k2).zip(&self.k3).zip(&self.k4) {
                *x += h6 * (k1 + 2.0 * (k2 + k3) + k4);
            }
        }
    }
}

/// RK4 on stack arrays of the compile-time state size `D`.
pub(super) struct Rk4Fixed<const D: usize>;

impl<const D: usize> Stepper for Rk4Fixed<D> {
    #[inline]
    fn advance<P: Plant + ?Sized>(&mut self, p: &P, t: f64, dt: f64, substeps: usize, x: &mut [f64], u: &[f64]) {
        let x: &mut [f64; D] = x.try_into().expect("state size D");
        let h = dt / substeps as f64;
        let (mut k1, mut k2, mut k3, mut k4, mut tmp) = ([0.0; D], [0.0; D], [0.0; D], [0.0; D], [0.0; D]);
        for s in 0..substeps {
            let t0 = t + s as f64 * h;
            p.derivative(t0, x, u, &mut k1);
            for i in 0..D {
                tmp[i] = x[i] + 0.5 * h * k1[i];
            }
            p.derivative(t0 + 0.5 * h, &tmp, u, &mut k2);
            for i in 0..D {
                tmp[i] = x[i] + 0.5 * h * k2[i];
            }
            p.derivative(t0 + 0.5 * h, &tmp, u, &mut k3);
            for i in 0..D {
                tmp[i] = x[i] + h * k3[i];
            }
            p.derivative(t0 + h, &tmp, u, &mut k4);
            let h6 = h / 6.0;
            for i in 0..D {
                x[i] += h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
            }
        }
    }
}

#[inline(always)]
fn axpy(out: &mut [f64], x: &[f64], a: f64, k: &[f64]) {
    for ((o, x), k) in out.iter_mut().zip(x).zip(k) {
        *o = x + a * k;
    }
}
