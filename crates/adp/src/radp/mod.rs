//! Data-driven off-policy RADP (Jiang & Jiang, Automatica 48 (2012) 2699-2704; the paper's
//! section 3.1 Steps 1-5 with the corrections of DESIGN.md §5 and §9).
//!
//! From data collected under u = −K_0x + e on intervals t_0 < … < t_l, each Kleinman step
//! solves, with no knowledge of A or B,
//!
//! Θ_k [P̂_k; vec K_{k+1}] = Ξ_k,  Θ_k = [δ_xx, −2I_xx(I_n⊗K_kᵀR) − 2I_xu(I_n⊗R)],
//! Ξ_k = −I_xx vec(Q + K_kᵀRK_k),
//!
//! where x̄ = [x_1², x_1x_2, …, x_n²], P̂ = [p11, 2p12, …, pnn] (so xᵀPx = x̄ᵀP̂; the paper's
//! eq. (27) lacks the 2), δ_xx rows x̄(t_{j+1}) − x̄(t_j), I_xx rows ∫x⊗x, I_xu rows ∫x⊗u with u
//! the *total* applied input; Kronecker order x⊗u, vec column-major, K m×n.
//!
//! ## Numerics
//! The data matrix D = [δ_xx, Ī_xx, I_xu] (Ī_xx: the n(n+1)/2 distinct columns of I_xx) is
//! factored once, D = Q_D R_D, by Householder QR. Since Θ_k = D T_k and Ξ_k = D c_k for small
//! matrices T_k, c_k built from K_k, R, Q, and ‖D z‖ = ‖R_D z‖ for every z, each iteration solves
//! the small equivalent problem min ‖R_D T_k y − R_D c_k‖ by column-pivoted QR after column
//! equilibration: an orthogonal reduction of the same least-squares problem, never the normal
//! equations (28), whose squaring of cond(Θ) (≈ 5e13 on Jiang's engine example) destroys them.

mod data;
pub mod discrete;
mod explore;
pub mod filter;
mod solve;

pub use data::{RadpData, integrand_len, sym_index, write_integrand};
pub use discrete::{DiscreteData, DiscreteResult, discrete_policy_iteration};
pub use explore::{SinesTracker, SplitMix64, SumOfSines};
pub use filter::{DataFilter, FilterState};
pub use solve::{MONOTONE_SLACK, RadpOptions, RadpResult, radp};

/// Number of distinct quadratic monomials n(n+1)/2.
pub fn n_quadratic(n: usize) -> usize {
    n * (n + 1) / 2
}
