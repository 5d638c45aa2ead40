//! The matrix sign function by the scaled Newton iteration (Roberts 1980; Byers 1987),
//! Z_{k+1} = (Z_k/c_k + c_kZ_k⁻¹)/2, shared by [`crate::care()`] (the sign of the Hamiltonian)
//! and [`crate::lyap()`] (the sign of A, with Q carried along by the same inverse).
//!
//! One stopping rule for both (see [`newton_sign`]):
//! - converged: the distance of the iterate to the limit S, ‖Z_{k+1} − S‖_F / ‖Z_{k+1}‖_F, is
//!   below [`TOLERANCE_PER_N`]·n. Where S is known in advance ([`Limit::MinusIdentity`]: lyap's
//!   A_k → −I) the distance is measured; otherwise ([`Limit::Unknown`]: care's Hamiltonian) it is
//!   estimated by the relative change ‖Z_{k+1} − Z_k‖_F / ‖Z_{k+1}‖_F, which under quadratic
//!   convergence bounds the distance of Z_k and so costs one confirming iteration (measured: the
//!   lyap benches take 6 iterations with the estimate, 5 with the distance, to the same residual);
//! - stagnated: the change is below [`STAGNATION`] and has not decreased in three successive
//!   iterations. With eigenvalues within δ of the imaginary axis the iterate is accurate to
//!   ~ε/δ only and the change stalls there (measured: 2e-12 at δ = 1e-10 on the near-marginal
//!   family of care's tests). The caller decides what a stagnated iterate is worth: care refines
//!   it (Newton, twofold) and checks the result; lyap checks that Z reached −I;
//! - otherwise the iteration cap [`MAX_ITERATIONS`] is [`SignFailure::Cap`], whatever the last
//!   change (no iterate is accepted as if it had met the rule).
//!
//! Scaling: by the determinant, c_k = |det Z_k|^{1/n}, while the change exceeds
//! [`SCALE_WHILE_CHANGE_ABOVE`], then plain Newton, whose quadratic convergence the scaling
//! would only perturb near the limit.

use crate::kernels;

/// The iteration cap. Determinant-scaled Newton needs ≤ 10 iterations on every CAREX case and
/// on the benches' problems (n ≤ 200); the cap only ends a run that cannot converge.
pub(crate) const MAX_ITERATIONS: usize = 100;
/// Relative change below which the iterate counts as converged, per unit of its order n.
/// Quadratic convergence makes the next change ~ its square, so the rule stops one iteration
/// after the iterate is at round-off (n·ε·‖Z‖ is the rounding of one Newton step).
pub(crate) const TOLERANCE_PER_N: f64 = 1e-14;
/// Relative change below which a change that no longer decreases means stagnation.
pub(crate) const STAGNATION: f64 = 1e-6;
/// Determinant scaling while the relative change is above this; plain Newton below.
const SCALE_WHILE_CHANGE_ABOVE: f64 = 1e-2;

/// What the caller knows of the limit S of the iteration (the stopping rule's distance).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Limit {
    /// Nothing: the distance is estimated by the last change.
    Unknown,
    /// S = −I (the sign of a Hurwitz matrix): the distance is measured.
    MinusIdentity,
}

/// How a sign iteration that returned a matrix ended.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SignRun {
    /// Iterations taken.
    pub(crate) iterations: usize,
    /// The convergence rule was met (false: stagnated).
    pub(crate) converged: bool,
    /// ‖Z − S‖_F of the returned iterate where S is known ([`Limit::MinusIdentity`]), else NaN.
    pub(crate) distance_f: f64,
}

/// Why a sign iteration returned no matrix.
#[derive(Debug, Clone, Copy)]
pub(crate) enum SignFailure {
    /// Z_k was singular to the pivot floor (an eigenvalue on, or numerically on, the imaginary
    /// axis), or an iterate was not finite; at iteration `iterations`, the last change `change`.
    Singular { iterations: usize, change: f64 },
    /// The cap was reached; `change` is the last relative change, `tolerance` the rule's.
    Cap { change: f64, tolerance: f64 },
}

/// The sign of the column-major n × n `z`, in place, by the scaled Newton iteration.
///
/// `pivot_floor` is the smallest accepted ratio min|u_ii| / max|u_ii| of Z_k's LU factor
/// (0 accepts any nonsingular Z_k). `carry(zinv, h, g)` is called at every iteration with
/// Z_k⁻¹ and the step's weights (Z_{k+1} = h·Z_k + g·Z_k⁻¹), before Z is updated, so that a
/// companion (lyap's Q_k) follows the same iteration.
pub(crate) fn newton_sign(
    z: &mut [f64],
    n: usize,
    pivot_floor: f64,
    limit: Limit,
    mut carry: impl FnMut(&[f64], f64, f64),
) -> Result<SignRun, SignFailure> {
    let mut zinv = vec![0.0; n * n];
    let mut work = Vec::new();
    let mut change = f64::INFINITY;
    let (mut best, mut stalled) = (f64::INFINITY, 0);
    let tolerance = TOLERANCE_PER_N * n as f64;
    for iterations in 1..=MAX_ITERATIONS {
        let lu = kernels::inverse_into(z, n, &mut zinv, &mut work);
        if !(lu.umin > lu.umax * pivot_floor) || !lu.log_abs_det.is_finite() {
            return Err(SignFailure::Singular { iterations, change });
        }
        let c = if change > SCALE_WHILE_CHANGE_ABOVE { (lu.log_abs_det / n as f64).exp() } else { 1.0 };
        let (h, g) = (0.5 / c, 0.5 * c);
        carry(&zinv, h, g);
        // Z ← hZ + gZ⁻¹ in place, with ‖Z_new − Z‖_F and ‖Z_new‖_F in the same pass (no
        // temporaries: at n ≥ 50 element-wise matrix expressions cost as much as the LU). The
        // iterates are O(‖Z_0‖), far from overflow in their squares for finite data; a
        // non-finite sum is caught below.
        let (mut diff2, mut next2, mut dist2) = (0.0, 0.0, 0.0);
        for (j, (zcol, icol)) in z.chunks_exact_mut(n).zip(zinv.chunks_exact(n)).enumerate() {
            for (i, (zv, iv)) in zcol.iter_mut().zip(icol).enumerate() {
                let next = *zv * h + iv * g;
                diff2 += (next - *zv) * (next - *zv);
                next2 += next * next;
                if limit == Limit::MinusIdentity {
                    let d = if i == j { next + 1.0 } else { next };
                    dist2 += d * d;
                }
                *zv = next;
            }
        }
        change = (diff2 / next2).sqrt();
        if !change.is_finite() {
            return Err(SignFailure::Singular { iterations, change });
        }
        let distance_f = if limit == Limit::MinusIdentity { dist2.sqrt() } else { f64::NAN };
        let distance = if limit == Limit::MinusIdentity { distance_f / next2.sqrt() } else { change };
        if distance < tolerance {
            return Ok(SignRun { iterations, converged: true, distance_f });
        }
        if change < best {
            (best, stalled) = (change, 0);
        } else {
            stalled += 1;
            if best < STAGNATION && stalled >= 3 {
                return Ok(SignRun { iterations, converged: false, distance_f });
            }
        }
    }
    Err(SignFailure::Cap { change, tolerance })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Z = V diag(λ) V⁻¹ with a known V: sign(Z) = V diag(sign λ) V⁻¹, computed independently.
    #[test]
    fn sign_of_a_diagonalisable_matrix() {
        // V = [[1, 2], [0, 1]], V⁻¹ = [[1, −2], [0, 1]], λ = (−3, 0.5).
        // Z = V diag(λ) V⁻¹ = [[−3, 6 + 1], [0, 0.5]] = [[−3, 7], [0, 0.5]] (row-major).
        let mut z = vec![-3.0, 0.0, 7.0, 0.5]; // column-major
        let run = newton_sign(&mut z, 2, 0.0, Limit::Unknown, |_, _, _| {}).expect("converges");
        assert!(run.converged);
        // sign(Z) = V diag(−1, 1) V⁻¹ = [[−1, 4], [0, 1]].
        let want = [-1.0, 0.0, 4.0, 1.0];
        for (got, want) in z.iter().zip(want) {
            // Converged at relative change < 2e-14 with quadratic convergence: the iterate is
            // at round-off, a few ε of its norm (≈ 4).
            assert!((got - want).abs() < 1e-13, "{got} vs {want}");
        }
        assert!(run.iterations <= 10, "{} iterations", run.iterations);
    }

    #[test]
    fn eigenvalue_on_the_imaginary_axis_is_singular() {
        // Rotation generator [[0, 1], [−1, 0]]: Z_1 = (Z + Z⁻¹)/2 = 0 exactly, then singular.
        let mut z = vec![0.0, -1.0, 1.0, 0.0];
        let e = newton_sign(&mut z, 2, 1e2 * f64::EPSILON, Limit::Unknown, |_, _, _| {}).unwrap_err();
        assert!(matches!(e, SignFailure::Singular { .. }), "{e:?}");
    }

    #[test]
    fn carry_sees_the_inverse_and_the_weights() {
        // Z = diag(−2, −8): c = 4, h = 1/8, g = 2; Z⁻¹ = diag(−1/2, −1/8).
        let mut z = vec![-2.0, 0.0, 0.0, -8.0];
        let mut first = None;
        newton_sign(&mut z, 2, 0.0, Limit::MinusIdentity, |zinv, h, g| {
            first.get_or_insert((zinv.to_vec(), h, g));
        })
        .expect("converges");
        let (zinv, h, g) = first.expect("called");
        assert_eq!((h, g), (0.125, 2.0));
        assert_eq!(zinv, vec![-0.5, 0.0, 0.0, -0.125]);
        // diag(−1.25, −1.25) after one step, −I after the next (rounded products of 1.25 and
        // 0.8 are within an ulp of it).
        for (got, want) in z.iter().zip([-1.0, 0.0, 0.0, -1.0]) {
            assert!((got - want).abs() <= 2.0 * f64::EPSILON, "{got} vs {want}");
        }
    }
}
