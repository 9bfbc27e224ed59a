//! Heading (yaw) from a rate series and the paper's metric: the magnitude of the yaw error
//! accumulated over an integration period.

/// How a logged rate value relates to the motion between frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RateSampling {
    /// Each value is the instantaneous rate at its time stamp; heading uses the trapezoid
    /// rule, exact for rates linear between frames.
    #[default]
    Instantaneous,
    /// Each value is the mean rate over the interval ending at its time stamp (an integrating
    /// logger such as the paper's microcontroller); heading sums `rate_k * (t_k - t_{k-1})`,
    /// exact for such data.
    IntervalMean,
}

/// Streaming heading integration, deg, starting at 0 at the first frame.
#[derive(Clone, Debug, PartialEq)]
pub struct HeadingIntegrator {
    sampling: RateSampling,
    heading_deg: f64,
    previous: Option<(f64, f64)>,
}

impl HeadingIntegrator {
    /// A new integrator at heading 0.
    pub fn new(sampling: RateSampling) -> Self {
        Self {
            sampling,
            heading_deg: 0.0,
            previous: None,
        }
    }

    /// Add the frame at `time_s` with rate `rate_dps`; returns the heading at `time_s`, deg.
    pub fn push(&mut self, time_s: f64, rate_dps: f64) -> f64 {
        if let Some((t_prev, rate_prev)) = self.previous {
            let dt = time_s - t_prev;
            self.heading_deg += match self.sampling {
                RateSampling::Instantaneous => 0.5 * (rate_prev + rate_dps) * dt,
                RateSampling::IntervalMean => rate_dps * dt,
            };
        }
        self.previous = Some((time_s, rate_dps));
        self.heading_deg
    }

    /// The heading so far, deg.
    pub fn heading_deg(&self) -> f64 {
        self.heading_deg
    }
}

/// Headings (deg, 0 at the first frame) of a rate series (deg/s) at the given times (s).
pub fn integrate_heading(time_s: &[f64], rates_dps: &[f64], sampling: RateSampling) -> Vec<f64> {
    assert_eq!(time_s.len(), rates_dps.len(), "one rate per time stamp");
    let mut integrator = HeadingIntegrator::new(sampling);
    time_s
        .iter()
        .zip(rates_dps)
        .map(|(&t, &r)| integrator.push(t, r))
        .collect()
}

/// The magnitude of accumulated yaw error, deg: `|(h_est(end) - h_est(start)) -
/// (h_true(end) - h_true(start))|`, the change of heading over one integration period
/// compared with the truth's. Headings are unwrapped (no modulo 360).
pub fn heading_error_deg(
    estimated_start_deg: f64,
    estimated_end_deg: f64,
    truth_start_deg: f64,
    truth_end_deg: f64,
) -> f64 {
    signed_heading_error_deg(
        estimated_end_deg - estimated_start_deg,
        truth_end_deg - truth_start_deg,
    )
    .abs()
}

/// The paper's metric signed, deg: the estimate's heading change over a period minus the
/// truth's over the same frames (positive when the estimate turned further). Its magnitude is
/// [`heading_error_deg`]; every score of raig (the protocol, tuning, `raig filter` against
/// truth) is computed here.
pub fn signed_heading_error_deg(estimated_change_deg: f64, truth_change_deg: f64) -> f64 {
    estimated_change_deg - truth_change_deg
}

/// The change of an unwrapped heading series from frame `first` to frame `last` (inclusive
/// indices), deg.
///
/// # Panics
/// When `first` or `last` is not an index of `heading_deg` (a caller's logic error: callers
/// pass frame ranges they have checked against the recording).
pub fn heading_change_deg(heading_deg: &[f64], first: usize, last: usize) -> f64 {
    heading_deg[last] - heading_deg[first]
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use proptest::prelude::*;

    #[test]
    fn constant_rate_is_exact() {
        let time: Vec<f64> = (0..=1000).map(|k| k as f64 * 0.01).collect();
        let rates = vec![2.5; time.len()];
        for sampling in [RateSampling::Instantaneous, RateSampling::IntervalMean] {
            let heading = integrate_heading(&time, &rates, sampling);
            for (t, h) in time.iter().zip(&heading) {
                assert_relative_eq!(*h, 2.5 * t, max_relative = 1e-12, epsilon = 1e-12);
            }
        }
    }

    /// A piecewise-linear rate with breakpoints on frame times: the trapezoid rule is exact.
    #[test]
    fn piecewise_linear_rate_is_exact_with_trapezoid() {
        // Rate: ramps 0 -> 10 deg/s over 1 s, holds 2 s, ramps down to -5 deg/s over 3 s.
        let rate = |t: f64| {
            if t <= 1.0 {
                10.0 * t
            } else if t <= 3.0 {
                10.0
            } else {
                10.0 - 5.0 * (t - 3.0)
            }
        };
        let heading_exact = |t: f64| {
            if t <= 1.0 {
                5.0 * t * t
            } else if t <= 3.0 {
                5.0 + 10.0 * (t - 1.0)
            } else {
                let u = t - 3.0;
                25.0 + 10.0 * u - 2.5 * u * u
            }
        };
        let time: Vec<f64> = (0..=600).map(|k| k as f64 / 100.0).collect();
        let rates: Vec<f64> = time.iter().map(|&t| rate(t)).collect();
        let heading = integrate_heading(&time, &rates, RateSampling::Instantaneous);
        for (t, h) in time.iter().zip(&heading) {
            assert_relative_eq!(*h, heading_exact(*t), epsilon = 1e-10);
        }
        assert_relative_eq!(heading[600], 25.0 + 30.0 - 22.5, epsilon = 1e-10);
    }

    /// Interval means of a piecewise-linear rate, summed, give the exact heading.
    #[test]
    fn interval_means_are_exact() {
        let heading_exact = |t: f64| 0.5 * 4.0 * t * t - 3.0 * t; // rate 4t - 3
        let time: Vec<f64> = (0..=500).map(|k| k as f64 * 0.02).collect();
        let means: Vec<f64> = std::iter::once(0.0)
            .chain(
                time.windows(2)
                    .map(|w| (heading_exact(w[1]) - heading_exact(w[0])) / (w[1] - w[0])),
            )
            .collect();
        let heading = integrate_heading(&time, &means, RateSampling::IntervalMean);
        for (t, h) in time.iter().zip(&heading) {
            assert_relative_eq!(*h, heading_exact(*t), epsilon = 1e-10);
        }
    }

    #[test]
    fn heading_error_is_the_change_difference() {
        assert_eq!(heading_error_deg(10.0, 15.0, 100.0, 103.0), 2.0);
        assert_eq!(heading_error_deg(0.0, -1.0, 0.0, 1.0), 2.0);
    }

    proptest! {
        /// Integration is linear: the heading of a sum is the sum of headings.
        #[test]
        fn integration_is_linear(a in proptest::collection::vec(-100.0f64..100.0, 2..50), k in -3.0f64..3.0) {
            let time: Vec<f64> = (0..a.len()).map(|i| i as f64 * 0.1).collect();
            let b: Vec<f64> = a.iter().map(|x| k * x + 1.0).collect();
            let ha = integrate_heading(&time, &a, RateSampling::Instantaneous);
            let hb = integrate_heading(&time, &b, RateSampling::Instantaneous);
            for i in 0..a.len() {
                let expect = k * ha[i] + time[i];
                prop_assert!((hb[i] - expect).abs() < 1e-9 * (1.0 + expect.abs()));
            }
        }
    }
}
