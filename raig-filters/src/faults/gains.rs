//! Gain estimation: each gyro's scale factor relative to the consensus, learnt while the
//! array moves, and the gain-matched readings an estimate uses while a gyro is out (so that it
//! keeps the whole array's scale factor).

use super::FaultMonitor;

impl FaultMonitor {
    /// Learn each used gyro's gain relative to the consensus from this frame, and when some
    /// gyro is left out, write the readings rescaled to the array's mean gain (see
    /// [`FaultMonitor::readings`]).
    ///
    /// The gain of gyro `i` is the posterior mean of a Bayesian regression through the
    /// origin of its bias-corrected reading `c_i` on the consensus `m`, with the prior
    /// `g_i ~ N(1, scale_factor_tolerance^2)` and residual variance `s_i^2`:
    /// `g_i = (S_cm / s_i^2 + 1 / tol^2) / (S_mm / s_i^2 + 1 / tol^2)` over the frames it was
    /// used in while the consensus was beyond the noise (`|m| > k s_i`). A still platform
    /// teaches nothing, so the gains stay at 1 until the array has moved.
    pub(super) fn match_gains(
        &mut self,
        rates_dps: &[f64],
        biases_dps: &[f64],
        consensus: f64,
        scale: f64,
    ) {
        self.gain_matched = false;
        let tolerance = self.config.scale_factor_tolerance;
        if !self.config.gain_matching || tolerance <= 0.0 || !consensus.is_finite() {
            return;
        }
        let n = rates_dps.len();
        self.gain_scale = scale;
        let k = self.k;
        let mut left_out = false;
        let mut taught = false;
        for ((((z, b), sigma), active), sums) in rates_dps
            .iter()
            .zip(&biases_dps[..n])
            .zip(&self.sigma_dps[..n])
            .zip(&self.active[..n])
            .zip(&mut self.gain_sums[..n])
        {
            let c = z - b;
            let s = sigma * scale;
            if *active && c.is_finite() {
                // Only frames that clearly move teach a gain: on a still platform the
                // consensus is noise that the reading shares, and the regression would
                // learn that, not a gain.
                // (Readings so large that the products overflow teach nothing either.)
                if consensus.abs() > k * s {
                    let (cm, mm) = (sums.0 + c * consensus, sums.1 + consensus * consensus);
                    if cm.is_finite() && mm.is_finite() {
                        *sums = (cm, mm);
                        taught = true;
                    }
                }
            } else {
                left_out = true;
            }
        }
        self.factors_stale |= taught;
        if !left_out || n == 0 {
            return;
        }
        // The gains themselves only on frames that need them (a division per gyro). A gain
        // beyond a factor of two from 1 is a fault, not a scale factor: it neither enters the
        // mean nor is divided by (a tiny positive one made readings of 1e300; the fuzz
        // harness found infinite estimates from them).
        for i in 0..n {
            self.gains[i] = self.gain(i);
        }
        let mean_gain = plausible_mean_gain(&self.gains[..n]);
        for i in 0..n {
            // A reading the rescaling would overflow stays as it is; `faults.gain_min` and
            // `gain_max` report implausible gains.
            let g = self.gains[i];
            let matched = biases_dps[i] + (rates_dps[i] - biases_dps[i]) * (mean_gain / g);
            self.readings[i] = if self.active[i] && plausible_gain(g) && matched.is_finite() {
                matched
            } else {
                rates_dps[i]
            };
        }
        self.gain_matched = true;
    }

    /// Every gyro's reading of the last check rescaled to the array's mean gain,
    /// `z_i * mean(g) / g_i` with each gain `g_i` from the regression on the consensus
    /// ([`FaultMonitor::gain`]), into `out` (the caller's scratch); the readings as they are
    /// while no gain is known (before the array has moved) and when detection or gain matching
    /// is off. For a filter whose biases follow its own estimate (the RAIG filter's implicit
    /// bias model): fed these on every frame, its biases hold each gyro's offset only, not its
    /// scale-factor disagreement with the estimate, so a gyro that leaves or rejoins the
    /// estimate does not change the array's gain. (The other filters, whose biases are fixed
    /// or learnt at rest, rescale only the frames that leave a gyro out:
    /// [`FaultMonitor::readings`].) A gain that is not positive, or a rescaled reading that
    /// would overflow, leaves the reading as it is.
    pub fn whole_array_readings(&mut self, rates_dps: &[f64], out: &mut Vec<f64>) {
        out.clear();
        let n = rates_dps.len();
        let tolerance = self.config.scale_factor_tolerance;
        if !self.config.enabled || !self.config.gain_matching || tolerance <= 0.0 {
            out.extend_from_slice(rates_dps);
            return;
        }
        if self.factors_stale && self.match_factors.len() >= n {
            // Recomputed after every frame that taught the gains (a still platform teaches
            // none), in passes over whole arrays without branches, which vectorise: three
            // divisions per gyro. A gain beyond a factor of two from 1 is a fault, not a scale
            // factor (the residual tests exclude such a gyro): it neither enters the mean nor
            // is divided by.
            let prior = 1.0 / (tolerance * tolerance);
            let scale = self.gain_scale;
            if scale.to_bits() != self.precisions_scale.to_bits() || self.precisions.len() != n {
                // The residuals' precisions change only with the number of usable gyros.
                self.precisions.clear();
                self.precisions
                    .extend(self.sigma_dps[..n].iter().map(|s| precision_of(s * scale)));
                self.precisions_scale = scale;
            }
            for ((g, &(cm, mm)), precision) in self.gains[..n]
                .iter_mut()
                .zip(&self.gain_sums[..n])
                .zip(&self.precisions[..n])
            {
                *g = gain_from_sums(cm, mm, *precision, prior);
            }
            let mean_gain = plausible_mean_gain(&self.gains[..n]);
            for (f, g) in self.match_factors[..n].iter_mut().zip(&self.gains[..n]) {
                let ratio = mean_gain / g;
                *f = if plausible_gain(*g) { ratio } else { 1.0 };
            }
            self.factors_stale = false;
        }
        out.extend(
            rates_dps
                .iter()
                .zip(&self.match_factors[..n])
                .map(|(z, f)| {
                    let matched = z * f;
                    if matched.abs() < f64::INFINITY {
                        matched
                    } else {
                        *z
                    }
                }),
        );
    }

    /// The readings the last check's estimate should use: when it left a gyro out and gain
    /// matching is on, the used gyros' bias-corrected readings rescaled to the array's mean
    /// gain (so the estimate keeps the scale factor of the whole array), else `rates_dps`
    /// itself. Bias updates use the raw readings.
    pub fn readings<'a>(&'a self, rates_dps: &'a [f64]) -> &'a [f64] {
        if self.gain_matched {
            &self.readings[..rates_dps.len()]
        } else {
            rates_dps
        }
    }

    /// Gyro `i`'s gain relative to the consensus, as the gain matching uses it (1 until the
    /// array has moved; see [`FaultMonitor::readings`] for the estimate).
    pub fn gain(&self, i: usize) -> f64 {
        let tolerance = self.config.scale_factor_tolerance;
        let Some(&(cm, mm)) = self.gain_sums.get(i) else {
            return 1.0;
        };
        if tolerance <= 0.0 {
            return 1.0;
        }
        let prior = 1.0 / (tolerance * tolerance);
        gain_from_sums(
            cm,
            mm,
            precision_of(self.sigma_dps[i] * self.gain_scale),
            prior,
        )
    }
}

/// A gain's posterior mean from its regression sums `(cm, mm)`, the residuals' precision
/// ([`precision_of`]) and the prior's (see [`FaultMonitor::gain`]); 1 where a noise level
/// so small that its precision overflows leaves no usable estimate.
#[inline(always)]
pub(super) fn gain_from_sums(cm: f64, mm: f64, precision: f64, prior: f64) -> f64 {
    let gain = (cm * precision + prior) / (mm * precision + prior);
    // `is_finite` as a comparison (NaN compares false), which vectorises.
    if gain.abs() < f64::INFINITY {
        gain
    } else {
        1.0
    }
}

/// The precision `1 / s^2` of a residual standard deviation `s`.
#[inline(always)]
pub(super) fn precision_of(s: f64) -> f64 {
    1.0 / (s * s)
}

/// The gains the whole-array matching divides by: within a factor of two of 1 (a MEMS gyro's
/// scale factor is within a few percent; beyond that the reading is a fault).
pub(super) const MATCHED_GAIN_MIN: f64 = 0.5;
pub(super) const MATCHED_GAIN_MAX: f64 = 2.0;

/// Whether a gain is a scale factor the matching may divide by ([`MATCHED_GAIN_MIN`] to
/// [`MATCHED_GAIN_MAX`]; NaN is not).
#[inline(always)]
pub(super) fn plausible_gain(g: f64) -> bool {
    (MATCHED_GAIN_MIN..=MATCHED_GAIN_MAX).contains(&g)
}

/// The mean of the plausible gains ([`plausible_gain`]), the gain every matched reading is
/// rescaled to; 1 when none is. (One pass without branches, which vectorises.)
#[inline(always)]
pub(super) fn plausible_mean_gain(gains: &[f64]) -> f64 {
    let (mut all, mut counted) = (0.0, 0usize);
    for &g in gains {
        let ok = plausible_gain(g);
        all += if ok { g } else { 0.0 };
        counted += usize::from(ok);
    }
    if counted > 0 {
        all / counted as f64
    } else {
        1.0
    }
}
