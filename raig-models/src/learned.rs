//! The learned motion model (paper Section IV-D, Fig. 7): a transition histogram of the true
//! rate, trained from ground truth of a separate recording, regularised with a Gaussian kernel
//! around each sample, plus an exact-zero component at state resolution (the zero-velocity peak
//! that coarse bins would smear). Saved to and loaded from JSON; a step (forward, backward or
//! max-product) costs O(window + coarse bins touched squared).

use std::path::Path;

use raig_core::config::require_positive;
use raig_core::grid::RateGridConfig;
use raig_core::{ConfigError, MotionModel, RateGrid, StepContext, WindowSpan};
use serde::{Deserialize, Serialize};

mod config;

pub use config::LearnedMotionConfig;

/// A trained transition model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnedMotion {
    /// The state grid the model was trained for.
    pub grid: RateGridConfig,
    /// Lower edge of the first coarse bin, deg/s.
    pub min_dps: f64,
    /// Width of a coarse bin, deg/s.
    pub bin_dps: f64,
    /// Number of coarse bins per axis.
    pub bins: usize,
    /// Standard deviation of the regularising Gaussian kernel, deg/s.
    pub kernel_sigma_dps: f64,
    /// Row-major `bins x bins` densities: row = bin of x_{t-1}, column = bin of x_t; each row
    /// integrates to 1 (per deg/s).
    pub density: Vec<f64>,
    /// Per bin of x_{t-1}: probability that x_t is exactly 0.
    pub to_zero: Vec<f64>,
    /// From the exact-zero state: probability of staying exactly at 0.
    pub stay_zero: f64,
    /// Transition pairs it was trained on.
    pub samples: usize,
    /// The time between the training frames, s: a transition histogram is a transition over
    /// this period, and a filter running at another period is refused when the model is
    /// built (`None` in files written before raig stored it; such a file is refused too, with
    /// how to mend it).
    #[serde(default)]
    pub sample_period_s: Option<f64>,
    /// Where the training data came from.
    pub trained_from: String,
}

/// Why a model could not be trained or loaded.
#[derive(Debug, thiserror::Error)]
pub enum LearnedMotionError {
    /// Too little training data.
    #[error("training needs at least 100 truth samples, found {0}")]
    TooFewSamples(usize),
    /// A file problem.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// A bad parameter.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A histogram too large to hold.
    #[error("bin_dps")]
    TooLarge(#[from] raig_core::budget::TooLarge),
}

impl LearnedMotion {
    /// Train from a truth-rate series (deg/s, one value per frame, `sample_period_s` apart) on
    /// `grid`, with coarse bins
    /// of `bin_dps` spanning the observed rates and a Gaussian kernel of `kernel_sigma_dps`,
    /// with the exact-zero component (see [`Self::train_with`]).
    pub fn train(
        truth_rate_dps: &[f64],
        sample_period_s: f64,
        grid: RateGrid,
        bin_dps: f64,
        kernel_sigma_dps: f64,
        trained_from: &str,
    ) -> Result<Self, LearnedMotionError> {
        Self::train_with(
            truth_rate_dps,
            sample_period_s,
            grid,
            bin_dps,
            kernel_sigma_dps,
            true,
            trained_from,
        )
    }

    /// [`Self::train`], choosing whether transitions to an exactly zero rate get their own
    /// component at state resolution (`exact_zero`, raig's model) or go into the histogram like
    /// every other sample (`false`: only the kernel-regularised histogram, the model as the
    /// paper describes it; `to_zero` and `stay_zero` then hold the histogram's own density at
    /// the zero state, so that state is like its neighbours).
    pub fn train_with(
        truth_rate_dps: &[f64],
        sample_period_s: f64,
        grid: RateGrid,
        bin_dps: f64,
        kernel_sigma_dps: f64,
        exact_zero: bool,
        trained_from: &str,
    ) -> Result<Self, LearnedMotionError> {
        require_positive("bin_dps", bin_dps, "deg/s")?;
        require_positive("kernel_sigma_dps", kernel_sigma_dps, "deg/s")?;
        require_positive("sample_period_s", sample_period_s, "s")?;
        if truth_rate_dps.len() < 100 {
            return Err(LearnedMotionError::TooFewSamples(truth_rate_dps.len()));
        }
        let lo = truth_rate_dps.iter().cloned().fold(f64::INFINITY, f64::min);
        let hi = truth_rate_dps
            .iter()
            .cloned()
            .fold(f64::NEG_INFINITY, f64::max);
        // A margin of three kernel widths and one bin on each side.
        let margin = 3.0 * kernel_sigma_dps + bin_dps;
        // Bin edges on multiples of the bin (raig's model: zero has its own component), or,
        // without it, offset by half a bin so that zero sits at the centre of its bin: on an
        // edge, the still platform's samples would all fall on one side and skew the prior.
        let offset = if exact_zero { 0.0 } else { 0.5 };
        let min_dps = (((lo - margin) / bin_dps).floor() - offset) * bin_dps;
        let bins_f = (((hi + margin) - min_dps) / bin_dps).ceil();
        // Caps before work: two bins x bins tables of f64 (the counts and the probabilities).
        raig_core::budget::check(
            format!(
                "a transition histogram of {bins_f} x {bins_f} bins ({bin_dps} deg/s over {:.1} deg/s)",
                (hi + margin) - min_dps
            ),
            bins_f * bins_f * 16.0,
            raig_core::budget::Resource::Memory,
            false,
            "choose a coarser bin (raig train-motion --bin, learn.bin_dps)",
        )?;
        let bins = bins_f as usize;
        let bin_of = |x: f64| (((x - min_dps) / bin_dps).floor().max(0.0) as usize).min(bins - 1);
        let mut counts = vec![0.0; bins * bins];
        let mut to_zero_count = vec![0.0; bins];
        let mut from_count = vec![0.0; bins];
        let (mut zero_zero, mut zero_from) = (0.0f64, 0.0f64);
        for w in truth_rate_dps.windows(2) {
            let (a, b) = (w[0], w[1]);
            let row = bin_of(a);
            from_count[row] += 1.0;
            if exact_zero && b == 0.0 {
                to_zero_count[row] += 1.0;
            } else {
                counts[row * bins + bin_of(b)] += 1.0;
            }
            if exact_zero && a == 0.0 {
                zero_from += 1.0;
                if b == 0.0 {
                    zero_zero += 1.0;
                }
            }
        }
        // Gaussian-kernel regularisation, separable over both axes, then a floor so no
        // transition has probability exactly 0, then row normalisation.
        let radius = (3.0 * kernel_sigma_dps / bin_dps).ceil() as isize;
        let kernel: Vec<f64> = (-radius..=radius)
            .map(|d| (-0.5 * (d as f64 * bin_dps / kernel_sigma_dps).powi(2)).exp())
            .collect();
        let smoothed = kernel_smooth(
            &kernel_smooth(&counts, bins, &kernel, false),
            bins,
            &kernel,
            true,
        );
        let mut density = vec![0.0; bins * bins];
        let mut to_zero = vec![0.0; bins];
        let floor = 1e-9;
        for r in 0..bins {
            let row = &smoothed[r * bins..(r + 1) * bins];
            let total: f64 = row.iter().sum::<f64>() + floor * bins as f64;
            let p_zero: f64 = if from_count[r] > 0.0 {
                to_zero_count[r] / from_count[r]
            } else {
                0.0
            };
            to_zero[r] = p_zero.min(1.0 - 1e-9);
            for c in 0..bins {
                density[r * bins + c] = (row[c] + floor) / total / bin_dps;
            }
        }
        let mut stay_zero = if zero_from > 0.0 {
            (zero_zero / zero_from).min(1.0 - 1e-9)
        } else {
            0.0
        };
        // Without the exact-zero component the zero state is one fine state of its coarse bin:
        // it gets the histogram's density there, like its neighbours (no peak).
        if !exact_zero && (min_dps..min_dps + bins as f64 * bin_dps).contains(&0.0) {
            let z = bin_of(0.0);
            let step = grid.step_dps();
            for (r, p) in to_zero.iter_mut().enumerate() {
                *p = density[r * bins + z] * step;
            }
            stay_zero = density[z * bins + z] * step;
        }
        Ok(Self {
            grid: grid.into(),
            min_dps,
            bin_dps,
            bins,
            kernel_sigma_dps,
            density,
            to_zero,
            stay_zero,
            samples: truth_rate_dps.len() - 1,
            sample_period_s: Some(sample_period_s),
            trained_from: trained_from.to_string(),
        })
    }

    fn bin(&self, x: f64) -> Option<usize> {
        self.bin_of_key(self.bin_key(x))
    }

    /// Log transition probability from rate `from_dps` to rate `to_dps` on the model's grid
    /// (for plots such as the paper's Fig. 7).
    pub fn log_probability(&self, grid: &RateGrid, from_dps: f64, to_dps: f64) -> f64 {
        let from = grid.nearest_index(from_dps);
        let to = grid.nearest_index(to_dps);
        match (from, to) {
            (Some(f), Some(t)) => self.probability(grid, f, t).ln(),
            _ => f64::NEG_INFINITY,
        }
    }

    #[inline]
    fn probability(&self, grid: &RateGrid, from: usize, to: usize) -> f64 {
        let zero = grid.zero_index();
        let x_to = grid.rate_dps(to);
        let row = self.bin(grid.rate_dps(from));
        let p_zero = if Some(from) == zero {
            self.stay_zero
        } else {
            row.map_or(0.0, |r| self.to_zero[r])
        };
        if Some(to) == zero {
            return p_zero;
        }
        let moving = 1.0 - p_zero;
        match (row, self.bin(x_to)) {
            (Some(r), Some(c)) => moving * self.density[r * self.bins + c] * grid.step_dps(),
            // Outside the trained range: a tiny uniform probability, never exactly 0.
            _ => moving * 1e-12 / grid.len() as f64,
        }
    }

    /// Load from a JSON file, validated.
    pub fn load(path: &Path) -> Result<Self, LearnedMotionError> {
        let file_error = |message: String| LearnedMotionError::File {
            path: path.display().to_string(),
            message,
        };
        let text = std::fs::read_to_string(path).map_err(|e| file_error(e.to_string()))?;
        let model: Self = serde_json::from_str(&text).map_err(|e| file_error(e.to_string()))?;
        if model.density.len() != model.bins * model.bins || model.to_zero.len() != model.bins {
            return Err(file_error(format!(
                "`density` must hold bins^2 = {} values and `to_zero` {} values",
                model.bins * model.bins,
                model.bins
            )));
        }
        RateGrid::try_from(model.grid).map_err(|e| file_error(e.to_string()))?;
        model.check_values().map_err(file_error)?;
        Ok(model)
    }

    /// Refuse a filter period other than the training period, naming both: the histogram is
    /// a transition over one training period, and applying it over another would make the
    /// prior too sticky or too loose with no sign of it. Periods within 0.5% are the same
    /// rate (a recording's median spacing wanders in its last digits).
    pub fn check_period(&self, filter_period_s: f64) -> Result<(), String> {
        let Some(trained) = self.sample_period_s else {
            return Err(format!(
                "the model does not say the sample period it was trained at (written before raig stored it); train it again with raig train-motion, or add \"sample_period_s\": {filter_period_s} to the file if it was trained at the filter's {filter_period_s} s"
            ));
        };
        if (trained - filter_period_s).abs() > 0.005 * trained {
            return Err(format!(
                "the model was trained at a sample period of {trained:.6} s ({:.3} Hz) and the filter runs at {filter_period_s:.6} s ({:.3} Hz); a transition histogram holds for its own period only: train it on a recording at {:.3} Hz, or resample the recording to {:.3} Hz",
                1.0 / trained,
                1.0 / filter_period_s,
                1.0 / filter_period_s,
                1.0 / trained,
            ));
        }
        Ok(())
    }

    /// Every value a probability model can hold: finite non-negative densities whose rows
    /// integrate to 1 (to 1e-6), probabilities in [0, 1], a
    /// positive bin and kernel. The message names the key and the first bad entry.
    fn check_values(&self) -> Result<(), String> {
        if !(self.bin_dps.is_finite() && self.bin_dps > 0.0) {
            return Err(format!(
                "`bin_dps`: expected a positive width in deg/s, found {}",
                self.bin_dps
            ));
        }
        if !(self.kernel_sigma_dps.is_finite() && self.kernel_sigma_dps > 0.0) {
            return Err(format!(
                "`kernel_sigma_dps`: expected a positive width in deg/s, found {}",
                self.kernel_sigma_dps
            ));
        }
        if let Some(p) = self.sample_period_s
            && !(p.is_finite() && p > 0.0)
        {
            return Err(format!(
                "`sample_period_s`: expected a positive period in s, found {p}"
            ));
        }
        if !self.min_dps.is_finite() {
            return Err(format!(
                "`min_dps`: expected a finite rate, found {}",
                self.min_dps
            ));
        }
        if !(0.0..=1.0).contains(&self.stay_zero) {
            return Err(format!(
                "`stay_zero`: expected a probability in [0, 1], found {}",
                self.stay_zero
            ));
        }
        if let Some((i, p)) = self
            .to_zero
            .iter()
            .enumerate()
            .find(|(_, p)| !(0.0..=1.0).contains(*p))
        {
            return Err(format!(
                "`to_zero[{i}]`: expected a probability in [0, 1], found {p}"
            ));
        }
        if let Some((i, d)) = self
            .density
            .iter()
            .enumerate()
            .find(|(_, d)| !(d.is_finite() && **d >= 0.0))
        {
            return Err(format!(
                "`density[{i}]` (row {}, column {}): expected a finite non-negative density per deg/s, found {d}",
                i / self.bins.max(1),
                i % self.bins.max(1)
            ));
        }
        for row in 0..self.bins {
            let total: f64 = self.density[row * self.bins..(row + 1) * self.bins]
                .iter()
                .sum::<f64>()
                * self.bin_dps;
            if (total - 1.0).abs() > 1e-6 {
                return Err(format!(
                    "`density` row {row}: integrates to {total} over its bins; each row is a density over x_t and must integrate to 1"
                ));
            }
        }
        Ok(())
    }

    /// The model as JSON (what [`LearnedMotion::load`] reads). raig writes it with
    /// `raig_io::write_atomic`, so that a symlink or device at the target is never written
    /// through (this crate does no output of its own).
    pub fn to_json(&self) -> Result<String, LearnedMotionError> {
        serde_json::to_string(self).map_err(|e| LearnedMotionError::File {
            path: "<json>".into(),
            message: e.to_string(),
        })
    }
}

impl MotionModel for LearnedMotion {
    fn scratch_len(&self, max_window_len: usize) -> usize {
        // One mass per coarse bin a window can touch.
        max_window_len + 2
    }

    /// The prior's mass is first gathered per coarse bin of x_{t-1} (a window of 128 states
    /// touches one to three bins), and the prediction is computed once per coarse bin of x_t
    /// (every fine state of a bin has the same density), so a step costs O(window + bins of
    /// x_{t-1} x bins of x_t touched), at most O(window^2).
    fn propagate(
        &self,
        grid: &RateGrid,
        _ctx: &StepContext<'_>,
        from: WindowSpan,
        prior: &[f64],
        to: WindowSpan,
        out: &mut [f64],
        scratch: &mut [f64],
    ) {
        let zero = grid.zero_index();
        let first = self.bin(grid.rate_dps(from.start));
        let last = self.bin(grid.rate_dps(from.end() - 1));
        let (r0, r1) = match (first, last) {
            (Some(a), Some(b)) if b - a < scratch.len() => (a, b),
            _ => {
                // Outside the trained range (or a window wider than the bins): the direct sum.
                out.fill(0.0);
                for (k, p) in prior.iter().enumerate() {
                    for (j, o) in out.iter_mut().enumerate() {
                        *o += p * self.probability(grid, from.start + k, to.start + j);
                    }
                }
                return;
            }
        };
        let mass = &mut scratch[..=r1 - r0];
        mass.fill(0.0);
        let mut still = 0.0;
        // The coarse bin is constant over runs of hundreds of fine states: gather run by run
        // (in state order, so each bin's sum is the one a state-by-state loop makes).
        let mut k = 0;
        while k < prior.len() {
            let (key, end) = self.bin_run(grid, from.start, k, prior.len());
            let mut sum = 0.0;
            for (i, p) in prior[k..end].iter().enumerate() {
                if Some(from.start + k + i) == zero {
                    still += p;
                } else {
                    sum += p;
                }
            }
            if let Some(r) = self.bin_of_key(key) {
                mass[r - r0] += sum;
            }
            k = end;
        }
        let step = grid.step_dps();
        let zero_row = self.bin(0.0);
        // The mass that stops (enters the zero state) from the moving bins.
        let to_zero_mass: f64 = mass
            .iter()
            .enumerate()
            .map(|(i, m)| m * self.to_zero[r0 + i])
            .sum();
        // The mass leaving each coarse bin for a moving rate, and the still state's.
        for (i, m) in mass.iter_mut().enumerate() {
            *m *= 1.0 - self.to_zero[r0 + i];
        }
        let still_moving = still * (1.0 - self.stay_zero);
        // Every fine state of one coarse bin has the same prediction: computed once per run.
        let mut j = 0;
        while j < out.len() {
            let (key, end) = self.bin_run(grid, to.start, j, out.len());
            let value = match self.bin_of_key(key) {
                Some(c) => {
                    let mut v = 0.0;
                    for (i, m) in mass.iter().enumerate() {
                        v += m * self.density[(r0 + i) * self.bins + c];
                    }
                    if let Some(zr) = zero_row {
                        v += still_moving * self.density[zr * self.bins + c];
                    }
                    v * step
                }
                None => {
                    let moving: f64 = mass.iter().sum::<f64>() + still_moving;
                    moving * 1e-12 / grid.len() as f64
                }
            };
            out[j..end].fill(value);
            if let Some(z) = zero.filter(|z| (to.start + j..to.start + end).contains(z)) {
                out[z - to.start] = still * self.stay_zero + to_zero_mass;
            }
            j = end;
        }
    }

    fn smoothing_scratch_len(&self, max_window_len: usize) -> usize {
        // Three values per coarse-bin run of a window (at most one run per state).
        3 * max_window_len + 3
    }

    /// The transpose of `propagate`, run by run of coarse bins: the weights are summed per bin
    /// of x_t, and every fine state of one bin of x_{t-1} gets the same value.
    fn propagate_back(
        &self,
        grid: &RateGrid,
        _ctx: &StepContext<'_>,
        from: WindowSpan,
        to: WindowSpan,
        weights: &[f64],
        out: &mut [f64],
        scratch: &mut [f64],
    ) {
        let zero = grid.zero_index();
        let fast = self.within_bins(grid, from) && scratch.len() >= 2 * to.len;
        if !fast {
            for (k, o) in out.iter_mut().enumerate() {
                *o = weights
                    .iter()
                    .enumerate()
                    .map(|(j, w)| w * self.probability(grid, from.start + k, to.start + j))
                    .sum();
            }
            return;
        }
        // The weight of each coarse bin of x_t (moving states), of the states beyond the bins,
        // and of the zero state.
        let (mut runs, mut w_out, mut w_zero) = (0usize, 0.0, 0.0);
        let mut j = 0;
        while j < to.len {
            let (key, end) = self.bin_run(grid, to.start, j, to.len);
            let mut sum = 0.0;
            for (i, w) in weights[j..end].iter().enumerate() {
                if Some(to.start + j + i) == zero {
                    w_zero = *w;
                } else {
                    sum += w;
                }
            }
            match self.bin_of_key(key) {
                Some(c) => {
                    scratch[2 * runs] = c as f64;
                    scratch[2 * runs + 1] = sum;
                    runs += 1;
                }
                None => w_out += sum,
            }
            j = end;
        }
        let tiny = 1e-12 / grid.len() as f64;
        let step = grid.step_dps();
        let bins = &scratch[..2 * runs];
        let moving_from = |r: usize| -> f64 {
            let mut v = 0.0;
            for pair in bins.chunks_exact(2) {
                v += self.density[r * self.bins + pair[0] as usize] * pair[1];
            }
            v * step + w_out * tiny
        };
        let mut k = 0;
        while k < from.len {
            let (key, end) = self.bin_run(grid, from.start, k, from.len);
            if let Some(r) = self.bin_of_key(key) {
                let tz = self.to_zero[r];
                out[k..end].fill((1.0 - tz) * moving_from(r) + tz * w_zero);
            }
            if let Some(z) = zero.filter(|z| (from.start + k..from.start + end).contains(z)) {
                let moving = match self.bin(0.0) {
                    Some(zr) => moving_from(zr),
                    None => w_out * tiny,
                };
                out[z - from.start] = (1.0 - self.stay_zero) * moving + self.stay_zero * w_zero;
            }
            k = end;
        }
    }

    /// Max-product, run by run: the largest prior of each coarse bin of x_{t-1} (its first
    /// state) competes for every fine state of each bin of x_t.
    fn propagate_max(
        &self,
        grid: &RateGrid,
        _ctx: &StepContext<'_>,
        from: WindowSpan,
        prior: &[f64],
        to: WindowSpan,
        out: &mut [f64],
        argmax: &mut [u32],
        scratch: &mut [f64],
    ) {
        let zero = grid.zero_index();
        let fast = self.within_bins(grid, from) && scratch.len() >= 3 * from.len;
        if !fast {
            for (j, (o, a)) in out.iter_mut().zip(argmax.iter_mut()).enumerate() {
                (*o, *a) = (f64::NEG_INFINITY, 0);
                for (k, p) in prior.iter().enumerate() {
                    let v = p * self.probability(grid, from.start + k, to.start + j);
                    if v > *o {
                        (*o, *a) = (v, k as u32);
                    }
                }
            }
            return;
        }
        // Per coarse bin of x_{t-1}: its row, its largest moving prior and that state.
        let (mut runs, mut still) = (0usize, None::<(f64, usize)>);
        let mut k = 0;
        while k < from.len {
            let (key, end) = self.bin_run(grid, from.start, k, from.len);
            let (mut best, mut at) = (f64::NEG_INFINITY, k);
            for (i, p) in prior[k..end].iter().enumerate() {
                if Some(from.start + k + i) == zero {
                    still = Some((*p, k + i));
                } else if *p > best {
                    (best, at) = (*p, k + i);
                }
            }
            if let Some(r) = self.bin_of_key(key) {
                scratch[3 * runs] = r as f64;
                scratch[3 * runs + 1] = best;
                scratch[3 * runs + 2] = at as f64;
                runs += 1;
            }
            k = end;
        }
        let tiny = 1e-12 / grid.len() as f64;
        let step = grid.step_dps();
        let zero_row = self.bin(0.0);
        let rows = &scratch[..3 * runs];
        // The better of two candidates; equal values go to the smaller predecessor.
        let better = |a: (f64, usize), b: (f64, usize)| {
            if b.0 > a.0 || (b.0 == a.0 && b.1 < a.1) {
                b
            } else {
                a
            }
        };
        // The best predecessor of a moving state in coarse bin `c` (`None`: beyond the bins).
        let best_moving = |c: Option<usize>| -> (f64, usize) {
            let mut top = (f64::NEG_INFINITY, 0usize);
            for row in rows.chunks_exact(3) {
                let (r, m, at) = (row[0] as usize, row[1], row[2] as usize);
                let moving = 1.0 - self.to_zero[r];
                let p = match c {
                    Some(c) => moving * self.density[r * self.bins + c] * step,
                    None => moving * tiny,
                };
                top = better(top, (m * p, at));
            }
            if let Some((p0, at)) = still {
                let moving = 1.0 - self.stay_zero;
                let p = match (c, zero_row) {
                    (Some(c), Some(zr)) => moving * self.density[zr * self.bins + c] * step,
                    (Some(_), None) => 0.0,
                    (None, _) => moving * tiny,
                };
                top = better(top, (p0 * p, at));
            }
            top
        };
        let mut j = 0;
        while j < to.len {
            let (key, end) = self.bin_run(grid, to.start, j, to.len);
            let (v, at) = best_moving(self.bin_of_key(key));
            out[j..end].fill(v);
            argmax[j..end].fill(at as u32);
            if let Some(z) = zero.filter(|z| (to.start + j..to.start + end).contains(z)) {
                let mut top = (f64::NEG_INFINITY, 0usize);
                for row in rows.chunks_exact(3) {
                    let (r, m, at) = (row[0] as usize, row[1], row[2] as usize);
                    top = better(top, (m * self.to_zero[r], at));
                }
                if let Some((p0, at)) = still {
                    top = better(top, (p0 * self.stay_zero, at));
                }
                out[z - to.start] = top.0;
                argmax[z - to.start] = top.1 as u32;
            }
            j = end;
        }
    }
}

impl LearnedMotion {
    /// Whether every state of `span` lies in a trained coarse bin (the bins are monotone in
    /// the rate, so its two ends decide): the run-by-run forms apply.
    fn within_bins(&self, grid: &RateGrid, span: WindowSpan) -> bool {
        self.bin(grid.rate_dps(span.start)).is_some()
            && self.bin(grid.rate_dps(span.end() - 1)).is_some()
    }

    /// The unclamped coarse-bin coordinate of a rate, `floor((x - min) / bin)`: monotone in the
    /// rate, a bin index when in `0..bins` ([`LearnedMotion::bin_of_key`]).
    fn bin_key(&self, x_dps: f64) -> f64 {
        ((x_dps - self.min_dps) / self.bin_dps).floor()
    }

    /// The bin of a coordinate from [`LearnedMotion::bin_key`] (`None`: outside the bins).
    fn bin_of_key(&self, key: f64) -> Option<usize> {
        (key >= 0.0 && (key as usize) < self.bins).then_some(key as usize)
    }

    /// The run of fine states `start + k .. start + end` (`end <= len`) that share state
    /// `start + k`'s coarse bin, and that bin's coordinate. The coordinate is monotone in the
    /// state, so the run ends where a bisection finds the first state with another one.
    fn bin_run(&self, grid: &RateGrid, start: usize, k: usize, len: usize) -> (f64, usize) {
        let key = self.bin_key(grid.rate_dps(start + k));
        if self.bin_key(grid.rate_dps(start + len - 1)) == key {
            return (key, len);
        }
        // bin_key(k) == key, bin_key(hi) != key.
        let (mut lo, mut hi) = (k, len - 1);
        while hi - lo > 1 {
            let mid = lo + (hi - lo) / 2;
            if self.bin_key(grid.rate_dps(start + mid)) == key {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        (key, hi)
    }
}

/// A `bins x bins` table (row-major) convolved with `kernel` (centred, `2 r + 1` weights)
/// along its rows (`along_rows`: down each column) or its columns, zero beyond the edges.
fn kernel_smooth(src: &[f64], bins: usize, kernel: &[f64], along_rows: bool) -> Vec<f64> {
    let radius = (kernel.len() / 2) as isize;
    let mut out = vec![0.0; bins * bins];
    for r in 0..bins {
        for c in 0..bins {
            let mut s = 0.0;
            for (k, w) in kernel.iter().enumerate() {
                let d = k as isize - radius;
                let (rr, cc) = if along_rows {
                    (r as isize + d, c as isize)
                } else {
                    (r as isize, c as isize + d)
                };
                if rr >= 0 && cc >= 0 && (rr as usize) < bins && (cc as usize) < bins {
                    s += w * src[rr as usize * bins + cc as usize];
                }
            }
            out[r * bins + c] = s;
        }
    }
    out
}

#[cfg(test)]
mod tests;
