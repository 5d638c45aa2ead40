//! "The value in force at t" of a schedule: one rule for the setpoints, payload switches, gains
//! and reference gains of every run.

/// Times within this of an entry's time count as at or after it: event times are sums of
/// sample steps and equal to the entries' times only up to rounding.
pub(crate) const TIME_TOLERANCE_S: f64 = 1e-12;

/// The entry in force at `t`: the last entry (in list order) whose time, read by `time_of`, is at
/// most t (within [`TIME_TOLERANCE_S`]); None before the first.
pub(crate) fn in_force<E>(entries: &[E], time_of: impl Fn(&E) -> f64, t: f64) -> Option<&E> {
    entries.iter().rev().find(|e| time_of(e) <= t + TIME_TOLERANCE_S)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn last_entry_at_or_before_t() {
        let s = [(0.0, 'a'), (1.0, 'b'), (2.5, 'c')];
        let at = |t: f64| in_force(&s, |e| e.0, t).map(|e| e.1);
        assert_eq!(
            [at(-1.0), at(0.0), at(0.99), at(1.0), at(1.0 - 1e-13), at(2.4), at(1e9)],
            [None, Some('a'), Some('a'), Some('b'), Some('b'), Some('b'), Some('c')]
        );
        assert_eq!(at(1.0 - 1e-11), Some('a'));
        assert_eq!(in_force(&[] as &[(f64, char)], |e| e.0, 1.0), None);
    }
}
