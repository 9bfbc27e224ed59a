//! Scoring an estimate against the truth a recording holds, the measures of issue 42:
//!
//! - **orientation** (BROAD's measure): the error quaternion `q_est q_truth^-1` per sample,
//!   its total, heading and inclination angles ([`raig_core::attitude::EarthError`]) as RMSEs
//!   over the samples in motion, and the mean absolute heading error. raig's attitude starts
//!   at the identity (the body frame of the first frame), so the estimate is first aligned to
//!   the truth at the first sample in motion: wholly ([`Align::Full`], a relative orientation)
//!   or about the vertical only ([`Align::Heading`], for an estimate with its own gravity);
//! - **gravity consistency** (any recording with accelerometers and rests): the holds are
//!   found from the data ([`HoldThresholds`]); between consecutive holds `k`, `k+1` the
//!   estimate predicts the gravity direction `a_{k+1} = R(q_{k+1})^T R(q_k) a_k` from the
//!   measured `a_k`, and the error is its angle to the measured `a_{k+1}` (two of the three
//!   degrees of freedom of the rotation through the move, without any truth);
//! - **rest drift** (any recording with rests): the heading's change inside each rest, where
//!   the true heading does not change ([`RestDrift`]);
//! - **heading**: an integrated heading against a truth heading column, both unwrapped.
//!
//! An estimate's rows are joined to the recording's by their times, which must be among the
//! recording's (raig writes times as they were read).

use raig_core::Recording;
use raig_core::attitude::Axis;
use raig_core::attitude::{EarthError, Quaternion, conjugate, multiply, rotate};
use raig_io::{CsvError, NumericTable, STANDARD_GRAVITY_MPS2, SpecificForce};
use serde::Serialize;
use thiserror::Error;

/// Why an estimate cannot be scored.
#[derive(Debug, Error)]
pub enum ScoreError {
    /// An estimate time that the recording does not have.
    #[error(
        "the estimate's row {row} (t = {time_s} s) has no row of the same time in the recording; score an output against the recording it was made from"
    )]
    TimeNotInRecording {
        /// 0-based data row of the estimate.
        row: usize,
        /// Its time, s.
        time_s: f64,
    },
    /// Nothing to score.
    #[error("{0}")]
    Nothing(String),
    /// Columns of one table with different lengths.
    #[error("{what}: {found} values, expected {expected}")]
    Length {
        /// Which input.
        what: &'static str,
        /// Values found.
        found: usize,
        /// Values expected.
        expected: usize,
    },
}

/// How an estimated orientation is aligned to the truth before it is scored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Align {
    /// Wholly, at the first sample in motion: a gyro-only attitude (raig's) has neither
    /// heading nor inclination of its own.
    Full,
    /// About the vertical only: an estimate that knows gravity (a 6D filter) but not north.
    Heading,
    /// Not at all: the estimate is in the truth's earth frame.
    None,
}

/// For each estimate time, the row of the recording with that time (exact match; both in
/// increasing order).
pub fn join_times(estimate_t_s: &[f64], recording_t_s: &[f64]) -> Result<Vec<usize>, ScoreError> {
    let mut rows = Vec::with_capacity(estimate_t_s.len());
    let mut j = 0;
    for (row, &t) in estimate_t_s.iter().enumerate() {
        while j < recording_t_s.len() && recording_t_s[j] < t {
            j += 1;
        }
        if j == recording_t_s.len() || recording_t_s[j] != t {
            return Err(ScoreError::TimeNotInRecording { row, time_s: t });
        }
        rows.push(j);
    }
    Ok(rows)
}

/// BROAD's measure of an orientation estimate, deg.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OrientationScore {
    /// Samples scored (in motion, with a finite truth).
    pub samples: usize,
    /// The alignment used.
    pub align: Align,
    /// The time of the sample the estimate was aligned at, s.
    pub aligned_at_s: f64,
    /// RMSE of the total error angle.
    pub rmse_total_deg: f64,
    /// RMSE of the heading error (about the vertical).
    pub rmse_heading_deg: f64,
    /// RMSE of the inclination error.
    pub rmse_inclination_deg: f64,
    /// Mean absolute heading error.
    pub mean_abs_heading_deg: f64,
}

/// Score the estimated orientations `estimate` (body to the estimate's frame) against `truth`
/// (body to earth, z up; non-finite where tracking was lost), sample by sample, over the
/// samples `moving` marks (all when none), after aligning as `align` says at the first such
/// sample with a finite truth.
pub fn score_orientation(
    estimate: &[Quaternion],
    truth: &[Quaternion],
    moving: Option<&[bool]>,
    align: Align,
    time_s: &[f64],
) -> Result<OrientationScore, ScoreError> {
    for (what, n) in [("truth", truth.len()), ("times", time_s.len())] {
        if n != estimate.len() {
            return Err(ScoreError::Length {
                what,
                found: n,
                expected: estimate.len(),
            });
        }
    }
    let scored = |k: usize| {
        moving.is_none_or(|m| m.get(k).copied().unwrap_or(false))
            && truth[k].iter().all(|v| v.is_finite())
            && estimate[k].iter().all(|v| v.is_finite())
    };
    let Some(k0) = (0..estimate.len()).find(|&k| scored(k)) else {
        return Err(ScoreError::Nothing(
            "no sample in motion with a finite truth and estimate".into(),
        ));
    };
    // `offset` takes the estimate's frame to the earth frame.
    let offset = match align {
        Align::None => [1.0, 0.0, 0.0, 0.0],
        Align::Full => multiply(truth[k0], conjugate(estimate[k0])),
        Align::Heading => {
            let [w, _, _, z] = multiply(truth[k0], conjugate(estimate[k0]));
            let norm = w.hypot(z);
            if norm > 0.0 {
                [w / norm, 0.0, 0.0, z / norm]
            } else {
                [1.0, 0.0, 0.0, 0.0]
            }
        }
    };
    let (mut total, mut heading, mut inclination, mut abs_heading) = (0.0, 0.0, 0.0, 0.0);
    let mut samples = 0usize;
    for k in (k0..estimate.len()).filter(|&k| scored(k)) {
        let e = EarthError::of(truth[k], multiply(offset, estimate[k]));
        total += e.total_deg * e.total_deg;
        heading += e.heading_deg * e.heading_deg;
        inclination += e.inclination_deg * e.inclination_deg;
        abs_heading += e.heading_deg;
        samples += 1;
    }
    let n = samples as f64;
    Ok(OrientationScore {
        samples,
        align,
        aligned_at_s: time_s[k0],
        rmse_total_deg: (total / n).sqrt(),
        rmse_heading_deg: (heading / n).sqrt(),
        rmse_inclination_deg: (inclination / n).sqrt(),
        mean_abs_heading_deg: abs_heading / n,
    })
}

/// What counts as a hold (a rest) in [`find_holds`]: 1-s blocks in which every axis of the
/// mean gyro spreads (its standard deviation over the block) less than `gyro_spread_dps` and
/// every axis of the mean accelerometer less than `accel_spread_g`; a hold is a run of such
/// blocks at least `min_blocks` long. The defaults are the MIMU4444 data README's numbers.
/// (On its rests the mean gyro's standard deviation is about 0.09 deg/s and the mean
/// accelerometer's 0.002 g, their max - min about 0.4 deg/s and 0.009 g; a 1-s block that
/// holds part of a move has standard deviations of tens of deg/s and tenths of g.)
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct HoldThresholds {
    /// The block length, s.
    pub block_s: f64,
    /// Largest spread of the mean gyro in a still block, deg/s.
    pub gyro_spread_dps: f64,
    /// Largest spread of the mean accelerometer in a still block, g.
    pub accel_spread_g: f64,
    /// Fewest still blocks a hold has.
    pub min_blocks: usize,
}

impl Default for HoldThresholds {
    fn default() -> Self {
        Self {
            block_s: 1.0,
            gyro_spread_dps: 0.3,
            accel_spread_g: 0.01,
            min_blocks: 2,
        }
    }
}

/// A hold: its first and last sample (inclusive) and its mean accelerometer direction (unit).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Hold {
    /// First sample.
    pub first: usize,
    /// Last sample.
    pub last: usize,
    /// Its start and end, s.
    pub start_s: f64,
    /// Its end, s.
    pub end_s: f64,
    /// The mean accelerometer reading over it, normalised.
    pub gravity: [f64; 3],
}

/// The holds of a recording from its times, mean gyro (deg/s) and mean accelerometer (g),
/// per sample (see [`HoldThresholds`]).
pub fn find_holds(
    time_s: &[f64],
    gyro_dps: &[[f64; 3]],
    accel_g: &[[f64; 3]],
    thresholds: &HoldThresholds,
) -> Vec<Hold> {
    let n = time_s.len().min(gyro_dps.len()).min(accel_g.len());
    let Some(&t0) = time_s.first() else {
        return Vec::new();
    };
    // The largest per-axis standard deviation over a block's samples.
    let spread = |rows: &[[f64; 3]]| {
        let n = rows.len() as f64;
        let mut worst = 0.0f64;
        for axis in 0..3 {
            let mean = rows.iter().map(|r| r[axis]).sum::<f64>() / n;
            let var = rows.iter().map(|r| (r[axis] - mean).powi(2)).sum::<f64>() / n;
            worst = worst.max(var.sqrt());
        }
        worst
    };
    // Blocks: (first, last) sample indices, still or not.
    let mut blocks: Vec<(usize, usize, bool)> = Vec::new();
    let mut start = 0;
    while start < n {
        let index = ((time_s[start] - t0) / thresholds.block_s).floor();
        let mut end = start;
        while end + 1 < n && ((time_s[end + 1] - t0) / thresholds.block_s).floor() == index {
            end += 1;
        }
        let still = end > start
            && spread(&gyro_dps[start..=end]) < thresholds.gyro_spread_dps
            && spread(&accel_g[start..=end]) < thresholds.accel_spread_g;
        blocks.push((start, end, still));
        start = end + 1;
    }
    let mut holds = Vec::new();
    let mut b = 0;
    while b < blocks.len() {
        if !blocks[b].2 {
            b += 1;
            continue;
        }
        let mut e = b;
        while e + 1 < blocks.len() && blocks[e + 1].2 {
            e += 1;
        }
        if e - b + 1 >= thresholds.min_blocks {
            let (first, last) = (blocks[b].0, blocks[e].1);
            let mut sum = [0.0; 3];
            for a in &accel_g[first..=last] {
                for axis in 0..3 {
                    sum[axis] += a[axis];
                }
            }
            holds.push(Hold {
                first,
                last,
                start_s: time_s[first],
                end_s: time_s[last],
                gravity: unit(sum),
            });
        }
        b = e + 1;
    }
    holds
}

fn unit(v: [f64; 3]) -> [f64; 3] {
    let norm = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    v.map(|x| x / norm)
}

/// The angle between two vectors, deg (atan2 of the cross and dot products: exact for small
/// angles, where acos of the dot product loses half the digits).
fn angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    let cross = [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ];
    let sine = (cross[0] * cross[0] + cross[1] * cross[1] + cross[2] * cross[2]).sqrt();
    let cosine = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    sine.atan2(cosine).to_degrees()
}

/// One move between two holds and the gravity-consistency error across it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MoveScore {
    /// The end of the hold before, s.
    pub from_s: f64,
    /// The start of the hold after, s.
    pub to_s: f64,
    /// The angle between the predicted and the measured gravity direction after it, deg.
    pub error_deg: f64,
    /// A gyro reached its full scale during the move: the gyros did not measure the rotation,
    /// so the move is reported but not in the mean.
    pub saturated: bool,
}

/// Which samples have a gyro at its full scale: `largest_abs_dps[k]` is the largest absolute
/// reading of any gyro at sample `k`; a reading within the fault monitor's default
/// `saturation_margin` (1%) of `full_scale_dps` counts, as it does for the filters.
pub fn saturated_samples(largest_abs_dps: &[f64], full_scale_dps: f64) -> Vec<bool> {
    let limit = raig_filters::FaultConfig::default().saturation_limit_dps(full_scale_dps);
    largest_abs_dps.iter().map(|&r| r >= limit).collect()
}

/// The gravity-consistency measure over a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GravityScore {
    /// The thresholds the holds were found with.
    pub thresholds: HoldThresholds,
    /// Holds found within the estimate.
    pub holds: usize,
    /// Each move between consecutive holds.
    pub moves: Vec<MoveScore>,
    /// Moves with a saturated gyro (in `moves`, not in the mean).
    pub saturated_moves: usize,
    /// The mean error per move without a saturated gyro, deg.
    pub mean_error_deg: f64,
}

/// Score the estimated orientations `estimate[k]` (of the recording's sample `rows[k]`)
/// across the `holds`: each hold's orientation is the estimate at its middle sample, and
/// each move's error compares the measured gravity after it with the one the estimate
/// predicts from the gravity before it. Only holds whose middle sample the estimate covers
/// count. `saturated` marks the recording's samples with a gyro at full scale (see
/// [`saturated_samples`]; empty: none known): a move that has one is reported, not averaged.
pub fn score_gravity(
    holds: &[Hold],
    rows: &[usize],
    estimate: &[Quaternion],
    thresholds: HoldThresholds,
    saturated: &[bool],
) -> Result<GravityScore, ScoreError> {
    // (hold, orientation at its middle sample)
    let mut covered: Vec<(&Hold, Quaternion)> = Vec::new();
    for hold in holds {
        let middle = (hold.first + hold.last) / 2;
        if let Ok(k) = rows.binary_search(&middle) {
            covered.push((hold, estimate[k]));
        }
    }
    if covered.len() < 2 {
        return Err(ScoreError::Nothing(format!(
            "{} hold(s) within the estimate ({} in the recording); the gravity measure needs two",
            covered.len(),
            holds.len()
        )));
    }
    let moves: Vec<MoveScore> = covered
        .windows(2)
        .map(|w| {
            let ((before, q0), (after, q1)) = (w[0], w[1]);
            let earth = rotate(q0, before.gravity);
            let predicted = rotate(conjugate(q1), earth);
            let between = (before.last + 1).min(saturated.len())..after.first.min(saturated.len());
            MoveScore {
                from_s: before.end_s,
                to_s: after.start_s,
                error_deg: angle_deg(predicted, after.gravity),
                saturated: saturated[between].iter().any(|&s| s),
            }
        })
        .collect();
    let scored: Vec<f64> = moves
        .iter()
        .filter(|m| !m.saturated)
        .map(|m| m.error_deg)
        .collect();
    if scored.is_empty() {
        return Err(ScoreError::Nothing(format!(
            "every one of the {} moves has a gyro at full scale",
            moves.len()
        )));
    }
    let mean_error_deg = scored.iter().sum::<f64>() / scored.len() as f64;
    Ok(GravityScore {
        thresholds,
        holds: covered.len(),
        saturated_moves: moves.len() - scored.len(),
        moves,
        mean_error_deg,
    })
}

/// Where a recording's gravity reference is read from: its accelerometer and gyro columns
/// (each a pattern with `{axis}` for x, y and z; a glob averages several IMUs, as
/// `imu*_a{axis}` on the MIMU4444 board), their scales, the rest thresholds and the gyros'
/// full scale. `raig score --measure gravity` and `raig tune`'s gravity objective read the
/// rests through it, so the two find the same holds.
#[derive(Clone, Debug, PartialEq)]
pub struct GravityColumns {
    /// The accelerometer columns, `{axis}` for x, y and z.
    pub accel: String,
    /// Factor from the accelerometer's units to g.
    pub accel_scale: f64,
    /// The gyro columns (to find the rests), `{axis}` as for `accel`.
    pub gyro: String,
    /// Factor from the gyro's units to deg/s.
    pub gyro_scale: f64,
    /// What counts as a rest.
    pub thresholds: HoldThresholds,
    /// The gyros' full scale, deg/s: moves with a reading at it are reported, not averaged
    /// ([`saturated_samples`]); `None`, every move counts.
    pub full_scale_dps: Option<f64>,
}

impl GravityColumns {
    fn patterns(pattern: &str) -> [String; 3] {
        ["x", "y", "z"].map(|a| pattern.replace("{axis}", a))
    }

    /// Whether the column `name` is one this reference reads (to keep only those when a
    /// table is read).
    pub fn wants(&self, name: &str) -> bool {
        Self::patterns(&self.accel)
            .iter()
            .chain(Self::patterns(&self.gyro).iter())
            .any(|p| raig_io::pattern_matches(p, name))
    }

    /// The reference of the recording `table` (its `t_s` and the columns [`Self::wants`]):
    /// its holds and which samples have a gyro at full scale.
    pub fn reference(&self, table: &NumericTable) -> Result<GravityReference, CsvError> {
        let time_s = table.require("t_s", "time")?.to_vec();
        let n = table.rows();
        let mean = |pattern: &str, role: &str, scale: f64| {
            let mut out = vec![[0.0; 3]; n];
            for (axis, p) in Self::patterns(pattern).iter().enumerate() {
                let columns = table.matching(p, role)?;
                for (k, row) in out.iter_mut().enumerate() {
                    let sum: f64 = columns.iter().map(|c| c[k]).sum();
                    row[axis] = scale * sum / columns.len() as f64;
                }
            }
            Ok::<_, CsvError>(out)
        };
        let gyro_dps = mean(&self.gyro, "gyro", self.gyro_scale)?;
        let saturated = match self.full_scale_dps {
            None => Vec::new(),
            Some(full_scale_dps) => {
                let mut largest = vec![0.0f64; n];
                for p in Self::patterns(&self.gyro) {
                    for column in table.matching(&p, "gyro")? {
                        for (l, v) in largest.iter_mut().zip(column) {
                            *l = l.max((v * self.gyro_scale).abs());
                        }
                    }
                }
                saturated_samples(&largest, full_scale_dps)
            }
        };
        let accel_g = mean(&self.accel, "accelerometer", self.accel_scale)?;
        Ok(GravityReference::from_samples(
            time_s,
            &gyro_dps,
            &accel_g,
            self.thresholds,
            saturated,
        ))
    }
}

/// A recording's rests and saturated samples ([`GravityColumns::reference`]): what an
/// estimate of it is scored against by [`GravityReference::score`].
#[derive(Clone, Debug, PartialEq)]
pub struct GravityReference {
    /// The recording's times, s.
    pub time_s: Vec<f64>,
    /// Its holds.
    pub holds: Vec<Hold>,
    /// Its samples with a gyro at full scale (empty: none known).
    pub saturated: Vec<bool>,
    /// The thresholds the holds were found with.
    pub thresholds: HoldThresholds,
}

impl GravityReference {
    /// The reference of a recording given as samples: its times (s), mean gyro (deg/s) and
    /// mean accelerometer (g) per sample, the rest thresholds and which samples have a gyro at
    /// full scale ([`saturated_samples`]; empty: none known).
    pub fn from_samples(
        time_s: Vec<f64>,
        gyro_dps: &[[f64; 3]],
        accel_g: &[[f64; 3]],
        thresholds: HoldThresholds,
        saturated: Vec<bool>,
    ) -> Self {
        let holds = find_holds(&time_s, gyro_dps, accel_g, &thresholds);
        Self {
            time_s,
            holds,
            saturated,
            thresholds,
        }
    }

    /// The reference of an array recording: the rests from the body-frame mean gyro of its
    /// body axes x, y and z (`axes`, read by [`raig_io::ArrayDescription::read_body_axes`])
    /// and the mean specific force of its accelerometers (`force`, read from the same file),
    /// the samples with any gyro's body-frame reading at `full_scale_dps` saturated.
    pub fn from_array(
        axes: &[(Axis, Recording)],
        force: &SpecificForce,
        thresholds: HoldThresholds,
        full_scale_dps: Option<f64>,
    ) -> Result<Self, ScoreError> {
        let axis = |a: Axis| {
            axes.iter()
                .find(|(b, _)| *b == a)
                .map(|(_, r)| r)
                .ok_or_else(|| {
                    ScoreError::Nothing(format!(
                        "the rests of an array need its body axes x, y and z; axis {a} is not read"
                    ))
                })
        };
        let [x, y, z] = [axis(Axis::X)?, axis(Axis::Y)?, axis(Axis::Z)?];
        let n = force.time_s.len();
        for r in [x, y, z] {
            if r.len() != n {
                return Err(ScoreError::Length {
                    what: "body-axis frames against accelerometer samples",
                    found: r.len(),
                    expected: n,
                });
            }
        }
        let mut gyro_dps = vec![[0.0; 3]; n];
        let mut largest = vec![0.0f64; n];
        for (a, r) in [x, y, z].into_iter().enumerate() {
            for (k, frame) in r.frames().enumerate() {
                let rates = frame.rates_dps;
                gyro_dps[k][a] = rates.iter().sum::<f64>() / rates.len() as f64;
                largest[k] = rates.iter().fold(largest[k], |l, v| l.max(v.abs()));
            }
        }
        let accel_g: Vec<[f64; 3]> = force
            .mean_mps2
            .iter()
            .map(|f| f.map(|v| v / STANDARD_GRAVITY_MPS2))
            .collect();
        let saturated = full_scale_dps.map_or_else(Vec::new, |fs| saturated_samples(&largest, fs));
        Ok(Self::from_samples(
            force.time_s.clone(),
            &gyro_dps,
            &accel_g,
            thresholds,
            saturated,
        ))
    }

    /// Score the orientations `estimate` at the times `estimate_t_s` (rows of this
    /// recording, joined by time) across its holds ([`score_gravity`]).
    pub fn score(
        &self,
        estimate_t_s: &[f64],
        estimate: &[Quaternion],
    ) -> Result<GravityScore, ScoreError> {
        if estimate.len() != estimate_t_s.len() {
            return Err(ScoreError::Length {
                what: "estimate quaternions",
                found: estimate.len(),
                expected: estimate_t_s.len(),
            });
        }
        let rows = join_times(estimate_t_s, &self.time_s)?;
        score_gravity(
            &self.holds,
            &rows,
            estimate,
            self.thresholds,
            &self.saturated,
        )
    }
}

/// The heading drift through a recording's rests: inside a rest the true heading does not
/// change, so whatever the estimate's heading does there is error (a truth-free measure, as
/// the gravity one, of a heading output of one axis or of the attitude's yaw).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RestDrift {
    /// The thresholds the rests were found with.
    pub thresholds: HoldThresholds,
    /// The rests the estimate covers, first to last sample.
    pub rests: usize,
    /// Per rest, its start and end (s) and the heading's change across it, deg.
    pub per_rest: Vec<[f64; 3]>,
    /// The changes summed, deg (signed: what the heading gained through the rests).
    pub drift_deg: f64,
    /// Their absolute values summed, deg.
    pub abs_drift_deg: f64,
    /// The estimate's last heading, deg.
    pub final_heading_deg: f64,
}

impl GravityReference {
    /// The rests whose first and last samples the estimate at `estimate_t_s` (rows of this
    /// recording) covers, each with its first and last estimate row; an error when none is.
    fn covered_rests(
        &self,
        estimate_t_s: &[f64],
    ) -> Result<Vec<(&Hold, usize, usize)>, ScoreError> {
        let rows = join_times(estimate_t_s, &self.time_s)?;
        let covered: Vec<(&Hold, usize, usize)> = self
            .holds
            .iter()
            .filter_map(|h| {
                let first = rows.binary_search(&h.first).ok()?;
                let last = rows.binary_search(&h.last).ok()?;
                Some((h, first, last))
            })
            .collect();
        if covered.is_empty() {
            return Err(ScoreError::Nothing(format!(
                "no rest lies within the estimate ({} in the recording)",
                self.holds.len()
            )));
        }
        Ok(covered)
    }

    /// The drift of the heading `heading_deg` (at the times `estimate_t_s`, rows of this
    /// recording) through the rests whose first and last samples it covers.
    pub fn rest_drift(
        &self,
        estimate_t_s: &[f64],
        heading_deg: &[f64],
    ) -> Result<RestDrift, ScoreError> {
        if heading_deg.len() != estimate_t_s.len() {
            return Err(ScoreError::Length {
                what: "estimate heading",
                found: heading_deg.len(),
                expected: estimate_t_s.len(),
            });
        }
        let per_rest: Vec<[f64; 3]> = self
            .covered_rests(estimate_t_s)?
            .into_iter()
            .map(|(h, first, last)| [h.start_s, h.end_s, heading_deg[last] - heading_deg[first]])
            .collect();
        Ok(RestDrift {
            thresholds: self.thresholds,
            rests: per_rest.len(),
            drift_deg: per_rest.iter().map(|r| r[2]).sum(),
            abs_drift_deg: per_rest.iter().map(|r| r[2].abs()).sum(),
            final_heading_deg: heading_deg.last().copied().unwrap_or(0.0),
            per_rest,
        })
    }
}

/// The tilt of an earth-frame attitude (body to earth, z up: an attitude filter's, `raig
/// filter --attitude`) through a recording's rests: at every sample of a rest the angle
/// between the estimate's up in the body frame and the rest's mean accelerometer direction,
/// deg, so roll and pitch against gravity, whatever the heading.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RestTilt {
    /// The thresholds the rests were found with.
    pub thresholds: HoldThresholds,
    /// The rests the estimate covers, first to last sample.
    pub rests: usize,
    /// Per rest, its start and end (s), and the angle's mean and largest over it, deg.
    pub per_rest: Vec<[f64; 4]>,
    /// The largest angle at any sample of any rest, deg.
    pub worst_deg: f64,
    /// The per-rest means averaged, deg.
    pub mean_deg: f64,
}

impl GravityReference {
    /// The tilt error of the attitudes `estimate` (at the times `estimate_t_s`, rows of this
    /// recording) through the rests whose first and last samples it covers ([`RestTilt`]).
    pub fn rest_tilt(
        &self,
        estimate_t_s: &[f64],
        estimate: &[Quaternion],
    ) -> Result<RestTilt, ScoreError> {
        if estimate.len() != estimate_t_s.len() {
            return Err(ScoreError::Length {
                what: "estimate quaternions",
                found: estimate.len(),
                expected: estimate_t_s.len(),
            });
        }
        let per_rest: Vec<[f64; 4]> = self
            .covered_rests(estimate_t_s)?
            .into_iter()
            .map(|(h, first, last)| {
                let angles = estimate[first..=last]
                    .iter()
                    .map(|&q| angle_deg(rotate(conjugate(q), [0.0, 0.0, 1.0]), h.gravity));
                let (sum, worst) = angles.fold((0.0, 0.0f64), |(s, m), a| (s + a, m.max(a)));
                [h.start_s, h.end_s, sum / (last - first + 1) as f64, worst]
            })
            .collect();
        Ok(RestTilt {
            thresholds: self.thresholds,
            rests: per_rest.len(),
            worst_deg: per_rest.iter().fold(0.0f64, |m, r| m.max(r[3])),
            mean_deg: per_rest.iter().map(|r| r[2]).sum::<f64>() / per_rest.len() as f64,
            per_rest,
        })
    }
}

/// An integrated heading against a truth heading, deg (both unwrapped, each relative to its
/// first scored sample).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct HeadingScore {
    /// Samples scored.
    pub samples: usize,
    /// Mean absolute error.
    pub mean_abs_deg: f64,
    /// RMSE.
    pub rmse_deg: f64,
    /// The error at the last sample.
    pub final_deg: f64,
}

/// Score `estimate_deg` against `truth_deg` (the same samples), both taken relative to their
/// first sample with a finite value in both.
pub fn score_heading(estimate_deg: &[f64], truth_deg: &[f64]) -> Result<HeadingScore, ScoreError> {
    if truth_deg.len() != estimate_deg.len() {
        return Err(ScoreError::Length {
            what: "truth heading",
            found: truth_deg.len(),
            expected: estimate_deg.len(),
        });
    }
    let valid = |k: usize| estimate_deg[k].is_finite() && truth_deg[k].is_finite();
    let Some(k0) = (0..estimate_deg.len()).find(|&k| valid(k)) else {
        return Err(ScoreError::Nothing(
            "no sample with a finite heading in both".into(),
        ));
    };
    let (mut abs, mut square, mut samples, mut last) = (0.0, 0.0, 0usize, 0.0);
    for k in (k0..estimate_deg.len()).filter(|&k| valid(k)) {
        let e = raig_core::heading::signed_heading_error_deg(
            estimate_deg[k] - estimate_deg[k0],
            truth_deg[k] - truth_deg[k0],
        );
        abs += e.abs();
        square += e * e;
        samples += 1;
        last = e;
    }
    let n = samples as f64;
    Ok(HeadingScore {
        samples,
        mean_abs_deg: abs / n,
        rmse_deg: (square / n).sqrt(),
        final_deg: last,
    })
}

#[cfg(test)]
mod tests;
