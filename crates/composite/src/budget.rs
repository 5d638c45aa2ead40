//! What a run will cost before it starts: its sample count, its recorded samples and an upper
//! estimate of its memory, so that the front ends refuse a run or sweep that would exhaust the
//! machine (issue 27) with a message that says what to change.
//!
//! The estimate counts the buffers whose size grows with the run, per sample of the simulation
//! and per recorded sample, with the copies the pipeline makes of them:
//! - the chattering metrics of the full-rate torque: streamed into their low-frequency bins
//!   ([`smc::chattering::Streaming`], 16 bytes a bin below the first mode, independent of the
//!   horizon) or, when there are more than [`smc::chattering::MAX_STREAMED_BINS`] such bins
//!   (a cutoff far above the run's frequency resolution), kept with their FFT:
//!   [`smc::chattering::Streaming::bytes`];
//! - every recorded sample: the state, the inputs and ~14 derived series (θ_d, tip, vibration,
//!   τ^s, τ^f, s, payload, gains, …), each held up to 3 times (the simulator's trajectory, the
//!   run's result and the output's columns): 3 × 8 × (n_states + 14) bytes;
//! - the learning phase likewise (its samples recorded at the controller's rate);
//! - 64 MiB for the program, its tables and the allocator's slack.
//!
//! Measured against the maximum resident set (`/usr/bin/time`) of `flexarm run` (release) on
//! the default arm: a 200 s run recording every sample, estimated 1.16 GB, used 0.90 GB (1.3×);
//! recording every 100th, estimated 236 MB, used 82 MB (2.9×); the shipped 20-60 s scenarios
//! use 16-42 MB, where the fixed 64 MiB dominates the estimate. It is meant as a bound, not a
//! forecast.

use serde::Serialize;

/// Bytes of the fixed part of a run (the program, its tables, allocator slack).
const BASE_BYTES: u64 = 64 << 20;
/// Margin on the first free frequency that sets the chattering measure's bin count: the
/// estimate takes the design arm's assumed-modes value, which a payload, a finite-element or a
/// more-mode truth lowers or moves by a few per cent.
const FIRST_MODE_MARGIN: f64 = 1.1;
/// Series derived per recorded sample, besides the state.
const DERIVED_SERIES: u64 = 14;
/// Copies of each recorded series.
const COPIES: u64 = 3;

/// The memory a library run may take by default \[bytes\] (2 GiB): [`crate::spec::run_scenario`],
/// [`crate::spec::learn_scenario`] and the n-link `run`/`learn` refuse a scenario estimated
/// above it; their `_with_limit` forms take another (the command line's `--max-memory`).
pub const DEFAULT_MAX_MEMORY_BYTES: u64 = 2 << 30;

/// What a run will cost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Resources {
    /// Samples simulated (learning phase and control run).
    pub samples: u64,
    /// Samples recorded.
    pub records: u64,
    /// Upper estimate of the memory \[bytes\].
    pub bytes: u64,
}

impl Resources {
    /// The cost of a run of `horizon_s` (after a learning phase of `learning_s`, 0 for none)
    /// at `sample_time_s`, recording every `record_every`-th sample of a state of `n_states`,
    /// whose chattering metrics count the torque's spectrum below `first_mode_hz` (`None`: a
    /// run without them, the n-link one; not finite: the worst case, every sample kept).
    pub fn of_run(
        horizon_s: f64,
        learning_s: f64,
        sample_time_s: f64,
        record_every: usize,
        n_states: usize,
        first_mode_hz: Option<f64>,
    ) -> Self {
        let count = |t: f64| if t > 0.0 && sample_time_s > 0.0 { (t / sample_time_s).round().min(1e18) as u64 } else { 0 };
        let control = count(horizon_s);
        let learning = count(learning_s);
        let records = control / record_every.max(1) as u64 + 2;
        let chattering = match first_mode_hz {
            None => 0,
            Some(f) => {
                let n = usize::try_from(control).unwrap_or(usize::MAX);
                smc::chattering::Streaming::bytes(n, sample_time_s, f * FIRST_MODE_MARGIN)
            }
        };
        let per_record = COPIES * 8 * (n_states as u64 + DERIVED_SERIES);
        let bytes = BASE_BYTES
            .saturating_add(chattering)
            .saturating_add(records.saturating_mul(per_record))
            .saturating_add(learning.saturating_mul(per_record));
        Self { samples: control.saturating_add(learning), records, bytes }
    }

    /// `Ok` if the estimate is within `limit` bytes.
    ///
    /// # Errors
    /// [`crate::CompositeError::ResourceLimit`] with the estimate, the limit and what to change.
    pub fn check(&self, limit: u64) -> Result<(), crate::CompositeError> {
        if self.bytes <= limit {
            Ok(())
        } else {
            Err(crate::CompositeError::ResourceLimit { bytes: self.bytes, limit, samples: self.samples, records: self.records })
        }
    }

    /// `jobs` runs at once, each costing at most `self`, plus `extra` bytes.
    pub fn concurrent(self, jobs: usize, extra: u64) -> Self {
        let j = jobs.max(1) as u64;
        Self {
            samples: self.samples,
            records: self.records,
            bytes: self.bytes.saturating_sub(BASE_BYTES).saturating_mul(j).saturating_add(BASE_BYTES).saturating_add(extra),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_estimate_grows_with_the_samples_and_shrinks_with_decimation() {
        // The default arm's 10 s at 1e-4 s: 1e5 samples; its first mode (~4 Hz) streams the
        // chattering measure into a hundred-odd bins, independent of the horizon.
        let r = Resources::of_run(10.0, 10.0, 1e-4, 1, 6, Some(4.0));
        assert_eq!(r.samples, 200_000);
        assert_eq!(r.records, 100_002);
        let chattering = smc::chattering::Streaming::bytes(100_000, 1e-4, 4.0 * FIRST_MODE_MARGIN);
        assert!(chattering < 4096, "{chattering} bytes for the streamed bins");
        assert_eq!(r.bytes, BASE_BYTES + chattering + 100_002 * 3 * 8 * 20 + 100_000 * 3 * 8 * 20);
        let decimated = Resources::of_run(10.0, 10.0, 1e-4, 100, 6, Some(4.0));
        assert_eq!(decimated.records, 1_002);
        assert!(decimated.bytes < r.bytes);
        // A cutoff far above the resolution keeps the samples and their FFT (131 072 padded).
        let kept = Resources::of_run(10.0, 10.0, 1e-4, 100, 6, Some(1e3));
        assert_eq!(kept.bytes - decimated.bytes, 131_072 * 24 - chattering);
        // An unknown first mode is the worst case, a run without the measure costs nothing.
        assert_eq!(Resources::of_run(10.0, 10.0, 1e-4, 100, 6, Some(f64::NAN)).bytes, kept.bytes);
        assert_eq!(Resources::of_run(10.0, 10.0, 1e-4, 100, 6, None).bytes, decimated.bytes - chattering);
        // A 1e5 s horizon at 1e-4 s (issue 27: aborted at 6.4 GB) is estimated above 2 GB
        // even recording every 1000th sample: its ~470 000 bins below 4.4 Hz are too many to
        // stream, so the measure keeps 2^30 × 24 bytes.
        assert!(Resources::of_run(1e5, 10.0, 1e-4, 1000, 6, Some(4.0)).bytes > 24 << 30);
        // 400 s (n_fft 2^22, 1 845 bins below 4.4 Hz) still streams: the memory is the records'.
        let long = Resources::of_run(400.0, 10.0, 1e-4, 1000, 6, Some(4.0));
        assert!(long.bytes < BASE_BYTES + (100_000 + 4_002) * 480 + 16 * 2048, "{}", long.bytes);
        // An empty run costs the fixed 64 MiB and its two end records (3 × 8 × 20 bytes each).
        assert_eq!(Resources::of_run(0.0, 0.0, 1e-4, 1, 6, None).bytes, (64 << 20) + 2 * 480);
        // Absurd inputs saturate instead of overflowing.
        assert_eq!(Resources::of_run(1e300, 0.0, 1e-300, 1, 6, Some(4.0)).bytes, u64::MAX);
        assert_eq!(r.concurrent(2, 0).bytes, 2 * (r.bytes - BASE_BYTES) + BASE_BYTES);
    }
}
