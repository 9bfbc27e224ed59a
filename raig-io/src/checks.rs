//! The checks every reader makes on what it reads (CSV in memory, CSV streamed frame by frame,
//! `.npy`), in one place: readings beyond any gyro's range ([`Implausible`]) and jumps in time
//! ([`TimeGap`], found all at once by [`find_gaps`] or as frames arrive by [`GapTally`]). Both
//! are reported and kept in the data as they are, never dropped or filled.

/// No gyro measures beyond this rate, deg/s: a reading past it is a unit or scale mistake, and
/// the reader warns with its line (raig-core's constant, also the filters' bound).
pub use raig_core::PLAUSIBLE_RATE_DPS;

/// Implausible readings listed (the rest are counted).
pub const LISTED_IMPLAUSIBLE: usize = 5;

/// A time step larger than this many nominal periods is reported as a gap.
pub const GAP_FACTOR: f64 = 1.5;

/// Gaps a stream lists (the rest are counted).
pub const LISTED_GAPS: usize = 5;

/// Readings beyond [`PLAUSIBLE_RATE_DPS`] (after scaling): the first [`LISTED_IMPLAUSIBLE`] as
/// (line, column name, value in deg/s) and how many in all.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Implausible {
    /// The first few, in file order.
    pub listed: Vec<(u64, String, f64)>,
    /// How many in all.
    pub count: usize,
}

impl Implausible {
    /// Check one reading of column `name()` on `line` (the name is made only when listed).
    #[inline(always)]
    pub fn check(&mut self, line: u64, name: impl FnOnce() -> String, rate_dps: f64) {
        if rate_dps.abs() > PLAUSIBLE_RATE_DPS {
            self.count += 1;
            if self.listed.len() < LISTED_IMPLAUSIBLE {
                self.listed.push((line, name(), rate_dps));
            }
        }
    }

    /// Add what `later` (the tally of the rows after this one's) found, emptying it.
    pub fn absorb(&mut self, later: &mut Implausible) {
        self.count += later.count;
        for item in later.listed.drain(..) {
            if self.listed.len() < LISTED_IMPLAUSIBLE {
                self.listed.push(item);
            }
        }
        later.count = 0;
    }

    /// Empty, keeping the list's capacity.
    pub fn clear(&mut self) {
        self.listed.clear();
        self.count = 0;
    }
}

/// A jump in time larger than [`GAP_FACTOR`] nominal periods.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct TimeGap {
    /// File line of the first row after the gap (the header is line 1; for `.npy`, the row
    /// counted from 1).
    pub line: u64,
    /// Time of the row before the gap, s.
    pub from_s: f64,
    /// Time of the row after it, s.
    pub to_s: f64,
    /// The nominal period (median spacing), s.
    pub nominal_period_s: f64,
}

impl std::fmt::Display for TimeGap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "line {}: time jumps from {} s to {} s ({:.1} nominal periods of {} s)",
            self.line,
            self.from_s,
            self.to_s,
            (self.to_s - self.from_s) / self.nominal_period_s,
            self.nominal_period_s
        )
    }
}

/// The gaps of `time_s` at `nominal_period_s` (none without one), each at `line_of(row)` of
/// the row after it.
pub fn find_gaps(
    time_s: &[f64],
    nominal_period_s: Option<f64>,
    line_of: impl Fn(usize) -> u64,
) -> Vec<TimeGap> {
    let Some(nominal_period_s) = nominal_period_s else {
        return Vec::new();
    };
    let limit = GAP_FACTOR * nominal_period_s;
    let mut gaps = Vec::new();
    // Chunks of steps tested at once without a branch (it vectorises; a gap is rare), each
    // chunk with a gap then step by step.
    const CHUNK: usize = 64;
    let steps = time_s.len().saturating_sub(1);
    for from in (0..steps).step_by(CHUNK) {
        let to = (from + CHUNK).min(steps);
        let (before, after) = (&time_s[from..to], &time_s[from + 1..to + 1]);
        let any = before
            .iter()
            .zip(after)
            .fold(false, |any, (a, b)| any | (b - a > limit));
        if !any {
            continue;
        }
        for k in from..to {
            let (a, b) = (time_s[k], time_s[k + 1]);
            if b - a > limit {
                gaps.push(TimeGap {
                    line: line_of(k + 1),
                    from_s: a,
                    to_s: b,
                    nominal_period_s,
                });
            }
        }
    }
    gaps
}

/// Gaps as a stream finds them, frame by frame: the first [`LISTED_GAPS`] and the count, at a
/// nominal period known before the frames come (a stream's calibration segment's).
#[derive(Clone, Debug)]
pub struct GapTally {
    nominal_period_s: f64,
    previous_s: Option<f64>,
    listed: Vec<TimeGap>,
    count: usize,
}

impl GapTally {
    /// No frames yet, at `nominal_period_s`.
    pub fn new(nominal_period_s: f64) -> Self {
        GapTally {
            nominal_period_s,
            previous_s: None,
            listed: Vec::new(),
            count: 0,
        }
    }

    /// The next frame's time, on `line`.
    pub fn check(&mut self, line: u64, time_s: f64) {
        if let Some(p) = self.previous_s
            && time_s - p > GAP_FACTOR * self.nominal_period_s
        {
            self.count += 1;
            if self.listed.len() < LISTED_GAPS {
                self.listed.push(TimeGap {
                    line,
                    from_s: p,
                    to_s: time_s,
                    nominal_period_s: self.nominal_period_s,
                });
            }
        }
        self.previous_s = Some(time_s);
    }

    /// The first gaps and how many in all.
    pub fn found(self) -> (Vec<TimeGap>, usize) {
        (self.listed, self.count)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stream_finds_the_gaps_the_whole_read_finds() {
        let mut time: Vec<f64> = (0..300).map(|k| k as f64 * 0.01).collect();
        for (k, t) in time.iter_mut().enumerate() {
            // Jumps after rows 50, 120 (and every row after 200: more than the list holds).
            *t += 0.05 * ((k > 50) as u8 as f64 + (k > 120) as u8 as f64);
            if k > 200 {
                *t += 0.03 * (k - 200) as f64;
            }
        }
        let whole = find_gaps(&time, Some(0.01), |row| row as u64 + 2);
        let mut tally = GapTally::new(0.01);
        for (k, &t) in time.iter().enumerate() {
            tally.check(k as u64 + 2, t);
        }
        let (listed, count) = tally.found();
        assert_eq!(count, whole.len());
        assert_eq!(count, 2 + 99);
        assert_eq!(listed, whole[..LISTED_GAPS]);
        assert_eq!(whole[0].line, 53);
        assert!(find_gaps(&time, None, |r| r as u64).is_empty());
    }

    #[test]
    fn implausible_readings_are_listed_then_counted() {
        let mut a = Implausible::default();
        let mut b = Implausible::default();
        for line in 0..4 {
            a.check(line, || "g0".into(), 1e9);
            a.check(
                line,
                || unreachable!("a plausible reading names nothing"),
                100.0,
            );
            b.check(10 + line, || "g1".into(), -1e9);
        }
        a.absorb(&mut b);
        assert_eq!(a.count, 8);
        assert_eq!(a.listed.len(), LISTED_IMPLAUSIBLE);
        assert_eq!(a.listed[4], (10, "g1".to_string(), -1e9));
        assert_eq!((b.count, b.listed.len()), (0, 0));
    }
}
