//! Virtual-gyro scaling (the paper's Fig. 6): angle random walk and bias stability of the mean
//! of n randomly chosen gyros, for each n, against the 1/sqrt(n) law.

use rand::SeedableRng;
use rand::rngs::Xoshiro256PlusPlus;
use rayon::prelude::*;
use serde::Serialize;

use super::deviation::AllanError;

/// One row of the scaling table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScalingRow {
    /// Gyros averaged.
    pub n: usize,
    /// Subsets averaged: random ones, every gyro once for n = 1, one when n is every gyro.
    pub draws: usize,
    /// Mean over draws of the OADEV at tau = 1 s, deg/sqrt(h).
    pub arw_deg_per_sqrt_h: f64,
    /// Mean over draws of the OADEV minimum, deg/h.
    pub bias_stability_deg_per_h: f64,
    /// The n = 1 value divided by sqrt(n), deg/sqrt(h).
    pub arw_ideal_deg_per_sqrt_h: f64,
    /// The n = 1 value divided by sqrt(n), deg/h.
    pub bias_stability_ideal_deg_per_h: f64,
    /// Sample standard deviation of the ARW over the draws (0 for one draw), deg/sqrt(h).
    pub arw_sd_deg_per_sqrt_h: f64,
    /// Sample standard deviation of the bias stability over the draws (0 for one), deg/h.
    pub bias_stability_sd_deg_per_h: f64,
    /// Mean over draws of the equivalent degrees of freedom of the minimum's deviation (its
    /// chi-squared spread: relative standard error about `1 / sqrt(2 edf)`).
    pub bias_stability_edf: f64,
}

impl ScalingRow {
    /// The table's columns, in the order of [`ScalingRow::values`] (`raig scaling`'s CSV).
    pub const COLUMNS: [&'static str; 9] = [
        "n",
        "draws",
        "arw_deg_per_sqrt_h",
        "arw_ideal_deg_per_sqrt_h",
        "bias_stability_deg_per_h",
        "bias_stability_ideal_deg_per_h",
        "arw_sd_deg_per_sqrt_h",
        "bias_stability_sd_deg_per_h",
        "bias_stability_edf",
    ];

    /// The row's values, in the order of [`ScalingRow::COLUMNS`].
    pub fn values(&self) -> [f64; 9] {
        [
            self.n as f64,
            self.draws as f64,
            self.arw_deg_per_sqrt_h,
            self.arw_ideal_deg_per_sqrt_h,
            self.bias_stability_deg_per_h,
            self.bias_stability_ideal_deg_per_h,
            self.arw_sd_deg_per_sqrt_h,
            self.bias_stability_sd_deg_per_h,
            self.bias_stability_edf,
        ]
    }
}

/// The seed of draw `draw` at size `n`: every (n, draw) has its own stream, so results do not
/// depend on the order or threads that compute them.
fn draw_seed(seed: u64, n: usize, draw: usize) -> u64 {
    let mut z = seed
        ^ (n as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (draw as u64).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// ARW (OADEV at 1 s, deg/sqrt(h)), bias stability (OADEV minimum, deg/h) and the minimum's
/// EDF of one series: [`super::paper_figures`] of [`super::paper_curve`].
fn arw_and_stability(rates: &[f64], tau0_s: f64) -> Result<(f64, f64, f64), AllanError> {
    let curve = super::paper_curve(rates, tau0_s)?;
    let too_short = AllanError::TooShort {
        samples: rates.len(),
        deviation: super::Deviation::Oadev,
        needed: (4.0 / tau0_s).ceil() as usize,
        min_terms: 2,
    };
    let figures = super::paper_figures(&curve).ok_or(too_short.clone())?;
    let arw = figures.arw_deg_per_sqrt_h.ok_or(too_short)?;
    let edf = curve.minimum().map_or(f64::NAN, |p| p.edf);
    Ok((arw, figures.bias_stability_deg_per_h, edf))
}

/// Scaling of the mean of `n` gyros for every `n` in `ns` (each at most the number of series),
/// `draws` random subsets per n, seeded by `seed`; n = 1 takes every gyro once and n = all
/// gyros is one draw. Deterministic whatever the thread count.
pub fn virtual_gyro_scaling(
    series_dps: &[Vec<f64>],
    tau0_s: f64,
    ns: &[usize],
    draws: usize,
    seed: u64,
) -> Result<Vec<ScalingRow>, AllanError> {
    let total = series_dps.len();
    let len = series_dps.iter().map(Vec::len).min().unwrap_or(0);
    if total == 0 || len == 0 {
        return Err(AllanError::Empty);
    }
    let cases: Vec<(usize, usize)> = ns
        .iter()
        .filter(|&&n| n >= 1 && n <= total)
        .flat_map(|&n| {
            // n = 1 takes every gyro once (the anchor of the 1/sqrt(n) lines is then the
            // array's own single-gyro mean, not a sample of it); all of them once is one draw.
            let d = match n {
                _ if n == total => 1,
                1 => total,
                _ => draws.max(1),
            };
            (0..d).map(move |draw| (n, draw))
        })
        .collect();
    let values: Vec<(usize, f64, f64, f64)> = cases
        .par_iter()
        .map(|&(n, draw)| {
            let chosen = if n == 1 {
                vec![draw]
            } else {
                let mut rng = Xoshiro256PlusPlus::seed_from_u64(draw_seed(seed, n, draw));
                rand::seq::index::sample(&mut rng, total, n).into_vec()
            };
            let mut mean = vec![0.0; len];
            for &g in &chosen {
                for (m, v) in mean.iter_mut().zip(&series_dps[g][..len]) {
                    *m += v;
                }
            }
            mean.iter_mut().for_each(|m| *m /= n as f64);
            let (arw, bs, edf) = arw_and_stability(&mean, tau0_s)?;
            Ok((n, arw, bs, edf))
        })
        .collect::<Result<_, AllanError>>()?;
    let mut rows: Vec<ScalingRow> = Vec::new();
    for &(n, arw, bs, edf) in &values {
        match rows.last_mut() {
            Some(row) if row.n == n => {
                row.draws += 1;
                row.arw_deg_per_sqrt_h += arw;
                row.bias_stability_deg_per_h += bs;
                row.bias_stability_edf += edf;
            }
            _ => rows.push(ScalingRow {
                n,
                draws: 1,
                arw_deg_per_sqrt_h: arw,
                bias_stability_deg_per_h: bs,
                arw_ideal_deg_per_sqrt_h: 0.0,
                bias_stability_ideal_deg_per_h: 0.0,
                arw_sd_deg_per_sqrt_h: 0.0,
                bias_stability_sd_deg_per_h: 0.0,
                bias_stability_edf: edf,
            }),
        }
    }
    for row in &mut rows {
        let d = row.draws as f64;
        row.arw_deg_per_sqrt_h /= d;
        row.bias_stability_deg_per_h /= d;
        row.bias_stability_edf /= d;
        // The spreads over this n's draws (a second pass: the means are known now).
        let (mut sa, mut sb) = (0.0, 0.0);
        for &(_, arw, bs, _) in values.iter().filter(|v| v.0 == row.n) {
            sa += (arw - row.arw_deg_per_sqrt_h).powi(2);
            sb += (bs - row.bias_stability_deg_per_h).powi(2);
        }
        if row.draws > 1 {
            row.arw_sd_deg_per_sqrt_h = (sa / (d - 1.0)).sqrt();
            row.bias_stability_sd_deg_per_h = (sb / (d - 1.0)).sqrt();
        }
    }
    let (arw1, bs1) = rows
        .iter()
        .find(|r| r.n == 1)
        .map_or((f64::NAN, f64::NAN), |r| {
            (r.arw_deg_per_sqrt_h, r.bias_stability_deg_per_h)
        });
    for row in &mut rows {
        let root = (row.n as f64).sqrt();
        row.arw_ideal_deg_per_sqrt_h = arw1 / root;
        row.bias_stability_ideal_deg_per_h = bs1 / root;
    }
    Ok(rows)
}
