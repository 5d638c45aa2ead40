//! Typed views of the state vector x = [θ_1..θ_n, q (all modes of all links), θ̇_1..θ̇_n, q̇]:
//! the one layout of every arm of the workspace (n = 1 for the one-link arm, whose state is
//! [θ, q_1..q_N, θ̇, q̇_1..q̇_N]). Code outside flex-model's kernels reads and writes the state
//! through these views instead of index arithmetic on the layout.

use crate::ModelError;

/// A borrowed view of a state: joint angles, modal coordinates and their rates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmState<'a> {
    /// θ_1..θ_n \[rad\].
    pub theta: &'a [f64],
    /// The modal coordinates q of every link, link by link.
    pub q: &'a [f64],
    /// θ̇_1..θ̇_n \[rad/s\].
    pub theta_dot: &'a [f64],
    /// q̇.
    pub q_dot: &'a [f64],
}

/// A mutable view of a state, with the fields of [`ArmState`].
#[derive(Debug, PartialEq)]
pub struct ArmStateMut<'a> {
    /// θ_1..θ_n \[rad\].
    pub theta: &'a mut [f64],
    /// The modal coordinates q.
    pub q: &'a mut [f64],
    /// θ̇_1..θ̇_n \[rad/s\].
    pub theta_dot: &'a mut [f64],
    /// q̇.
    pub q_dot: &'a mut [f64],
}

#[inline]
fn check_len(x_len: usize, joints: usize, modes: usize) -> Result<(), ModelError> {
    let expected = 2 * (joints + modes);
    if x_len == expected { Ok(()) } else { Err(ModelError::ShapeMismatch { name: "x (state)", expected, found: x_len }) }
}

impl<'a> ArmState<'a> {
    /// The view of `x` for `joints` joints and `modes` modal coordinates in all.
    ///
    /// # Errors
    /// [`ModelError::ShapeMismatch`] unless x has 2(joints + modes) entries.
    #[inline]
    pub fn new(x: &'a [f64], joints: usize, modes: usize) -> Result<Self, ModelError> {
        check_len(x.len(), joints, modes)?;
        let (pos, vel) = x.split_at(joints + modes);
        let (theta, q) = pos.split_at(joints);
        let (theta_dot, q_dot) = vel.split_at(joints);
        Ok(Self { theta, q, theta_dot, q_dot })
    }
    /// The view of a one-link state with `modes` modes: [θ, q, θ̇, q̇].
    ///
    /// # Errors
    /// As [`Self::new`].
    #[inline]
    pub fn one_link(x: &'a [f64], modes: usize) -> Result<Self, ModelError> {
        Self::new(x, 1, modes)
    }
    /// The view of a one-link state whose number of modes is read from its length 2(1 + N).
    ///
    /// # Errors
    /// [`ModelError::ShapeMismatch`] if the length is odd or below 2.
    pub fn one_link_of(x: &'a [f64]) -> Result<Self, ModelError> {
        if x.len() < 2 || !x.len().is_multiple_of(2) {
            return Err(ModelError::ShapeMismatch {
                name: "x (one-link state, 2(1 + N) entries)",
                expected: 2 * (1 + x.len() / 2).max(1),
                found: x.len(),
            });
        }
        Self::one_link(x, x.len() / 2 - 1)
    }
    /// θ of the first joint (the one-link arm's hub angle).
    #[inline]
    pub fn hub_angle(&self) -> f64 {
        self.theta[0]
    }
    /// θ̇ of the first joint.
    #[inline]
    pub fn hub_rate(&self) -> f64 {
        self.theta_dot[0]
    }
}

impl<'a> ArmStateMut<'a> {
    /// The mutable view of `x` for `joints` joints and `modes` modal coordinates in all.
    ///
    /// # Errors
    /// [`ModelError::ShapeMismatch`] unless x has 2(joints + modes) entries.
    pub fn new(x: &'a mut [f64], joints: usize, modes: usize) -> Result<Self, ModelError> {
        check_len(x.len(), joints, modes)?;
        let (pos, vel) = x.split_at_mut(joints + modes);
        let (theta, q) = pos.split_at_mut(joints);
        let (theta_dot, q_dot) = vel.split_at_mut(joints);
        Ok(Self { theta, q, theta_dot, q_dot })
    }
    /// The mutable view of a one-link state with `modes` modes.
    ///
    /// # Errors
    /// As [`Self::new`].
    pub fn one_link(x: &'a mut [f64], modes: usize) -> Result<Self, ModelError> {
        Self::new(x, 1, modes)
    }
}

/// The slow state x^s = [θ − θ_d, θ̇ − θ̇_d] of one joint: the tracking error of the rigid
/// motion, the state of the slow subsystem and of the learned gain u = −Kx^s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SlowState {
    /// θ − θ_d \[rad\].
    pub error: f64,
    /// θ̇ − θ̇_d \[rad/s\].
    pub rate_error: f64,
}

impl SlowState {
    /// The tracking error of the first joint of `x` against (θ_d, θ̇_d).
    #[inline]
    pub fn of(x: &ArmState<'_>, theta_d: f64, theta_dot_d: f64) -> Self {
        Self { error: x.hub_angle() - theta_d, rate_error: x.hub_rate() - theta_dot_d }
    }
    /// As the array [θ − θ_d, θ̇ − θ̇_d] that the gains multiply.
    #[inline]
    pub fn to_array(self) -> [f64; 2] {
        [self.error, self.rate_error]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_split_the_layout() {
        // Two joints, three modes in all: [θ1 θ2 | q1 q2 q3 | θ̇1 θ̇2 | q̇1 q̇2 q̇3].
        let x: Vec<f64> = (0..10).map(f64::from).collect();
        let s = ArmState::new(&x, 2, 3).unwrap();
        assert_eq!((s.theta, s.q, s.theta_dot, s.q_dot), (&[0.0, 1.0][..], &[2.0, 3.0, 4.0][..], &[5.0, 6.0][..], &[7.0, 8.0, 9.0][..]));
        let one = ArmState::one_link(&x[..6], 2).unwrap();
        assert_eq!((one.hub_angle(), one.q, one.hub_rate(), one.q_dot), (0.0, &[1.0, 2.0][..], 3.0, &[4.0, 5.0][..]));
        assert_eq!(SlowState::of(&one, 1.0, 0.5).to_array(), [-1.0, 2.5]);
        assert!(matches!(ArmState::new(&x, 2, 2), Err(ModelError::ShapeMismatch { expected: 8, found: 10, .. })));
        assert_eq!(ArmState::one_link_of(&x[..6]).unwrap(), one);
        assert!(ArmState::one_link_of(&x[..5]).is_err() && ArmState::one_link_of(&[]).is_err());
        let mut y = x.clone();
        let m = ArmStateMut::one_link(&mut y[..6], 2).unwrap();
        m.q_dot[1] = -1.0;
        m.theta[0] = 7.0;
        assert_eq!(&y[..6], &[7.0, 1.0, 2.0, 3.0, 4.0, -1.0]);
        assert!(ArmStateMut::new(&mut y, 1, 1).is_err());
    }
}
