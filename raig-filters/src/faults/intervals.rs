//! Fault intervals: why a gyro was left out, when, and until when (listed up to a cap,
//! counted beyond), and the diagnostics a run reports of them.

use raig_core::FilterDiagnostics;
use serde::{Deserialize, Serialize};

use super::{FaultMonitor, Open};

/// Why a gyro was left out.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FaultKind {
    /// No variance over the calibration, or a reading frozen while the others moved.
    Stuck,
    /// A residual beyond the test (a wild reading or a bias jump).
    Residual,
}

impl FaultKind {
    /// The name used in diagnostics.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Stuck => "stuck",
            Self::Residual => "residual",
        }
    }
}

/// One interval during which a gyro was excluded.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaultInterval {
    /// Index of the gyro (its column among the selected gyros).
    pub gyro: usize,
    /// Why it was excluded (the first test it failed).
    pub kind: FaultKind,
    /// Time since the filter's reset when the fault was detected, s.
    pub start_s: f64,
    /// When it was readmitted, s; `None`: still excluded at the end of the run.
    pub end_s: Option<f64>,
}

/// At most this many intervals are listed; later ones are counted in the diagnostics.
pub const MAX_LISTED_INTERVALS: usize = 4096;

/// Record a new fault interval of `gyro` starting at `time_s` (listed while fewer than
/// [`MAX_LISTED_INTERVALS`] are, else counted in `unlisted`), and its open state.
pub(super) fn open_interval(
    intervals: &mut Vec<FaultInterval>,
    unlisted: &mut u64,
    gyro: usize,
    kind: FaultKind,
    time_s: f64,
) -> Open {
    let interval = intervals.len();
    if interval < MAX_LISTED_INTERVALS {
        intervals.push(FaultInterval {
            gyro,
            kind,
            start_s: time_s,
            end_s: None,
        });
    } else {
        *unlisted += 1;
    }
    Open {
        kind,
        interval,
        clean_s: 0.0,
    }
}

impl FaultMonitor {
    /// Every fault interval since `reset` (at most [`MAX_LISTED_INTERVALS`]).
    pub fn intervals(&self) -> &[FaultInterval] {
        &self.intervals
    }

    /// [`FaultMonitor::add_diagnostics`] when detection is on; nothing when it is off (what
    /// the mean, OLC, zero-rate-gated and Kalman filters report; the RAIG filter has always
    /// listed its saturation counts with detection off too, and calls `add_diagnostics`).
    pub fn add_diagnostics_when_detecting(&self, d: &mut FilterDiagnostics) {
        if self.config.enabled {
            self.add_diagnostics(d);
        }
    }

    /// Add the monitor's counts to a filter's diagnostics: `faults.intervals`,
    /// `faults.unlisted_intervals`, `faults.frames_all_rejected` (frames whose residual test rejected every gyro, which then
    /// all entered), `faults.gain_min` and `faults.gain_max` (the gyros' estimated gains
    /// relative to the consensus, with gain matching on), and per faulty gyro
    /// `faults.gyro<i>.excluded_fraction`, `.saturated_fraction`, `.first_start_s`,
    /// `.last_end_s` (absent while still excluded).
    pub fn add_diagnostics(&self, d: &mut FilterDiagnostics) {
        let frames = self.frames.max(1) as f64;
        d.insert("faults.intervals".into(), self.intervals.len() as f64);
        d.insert("faults.unlisted_intervals".into(), self.unlisted as f64);
        d.insert(
            "faults.frames_all_rejected".into(),
            self.frames_without_active as f64,
        );
        if let Some(f) = self.full_scale_dps {
            d.insert("faults.full_scale_dps".into(), f);
        }
        if self.config.enabled && self.full_scale_dps.is_some() {
            d.insert(
                "faults.saturation_margin".into(),
                self.config.saturation_margin,
            );
        }
        if self.config.enabled && self.config.gain_matching && !self.gains.is_empty() {
            let (lo, hi) = (0..self.gains.len())
                .map(|i| self.gain(i))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), g| {
                    (lo.min(g), hi.max(g))
                });
            d.insert("faults.gain_min".into(), lo);
            d.insert("faults.gain_max".into(), hi);
        }
        for i in 0..self.excluded_frames.len() {
            if self.excluded_frames[i] > 0 {
                d.insert(
                    format!("faults.gyro{i}.excluded_fraction"),
                    self.excluded_frames[i] as f64 / frames,
                );
            }
            if self.saturated_frames[i] > 0 {
                d.insert(
                    format!("faults.gyro{i}.saturated_fraction"),
                    self.saturated_frames[i] as f64 / frames,
                );
            }
        }
        for interval in &self.intervals {
            let key = format!("faults.gyro{}.first_start_s", interval.gyro);
            d.entry(key).or_insert(interval.start_s);
        }
        for interval in self.intervals.iter().rev() {
            if let Some(end) = interval.end_s {
                let key = format!("faults.gyro{}.last_end_s", interval.gyro);
                d.entry(key).or_insert(end);
            }
        }
    }
}
