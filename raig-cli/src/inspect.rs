//! Inspection: log a filter's per-step belief (the window posterior of the RAIG filter), its
//! estimate, the prefilter and the truth to a rerun `.rrd` file. Behind the `rerun` feature;
//! without it, [`RerunLog::create`] says how to get it.

use std::path::Path;

use raig_core::{Frame, PosteriorView, RateEstimate};

/// A `.rrd` file being written (into a `raig_io::AtomicFile`'s temporary file, renamed into
/// place by [`RerunLog::finish`], like every other output).
pub struct RerunLog {
    #[cfg(feature = "rerun")]
    stream: rerun::RecordingStream,
    #[cfg(feature = "rerun")]
    output: raig_io::AtomicFile,
}

impl RerunLog {
    /// Start a recording saved to `path`.
    #[cfg(feature = "rerun")]
    pub fn create(path: &Path) -> Result<Self, String> {
        let failed = |e: &dyn std::fmt::Display| {
            format!("{}: cannot start a rerun recording: {e}", path.display())
        };
        let output = raig_io::AtomicFile::create(path).map_err(|e| failed(&e))?;
        let target = output.temp_path().unwrap_or(path).to_path_buf();
        let stream = rerun::RecordingStreamBuilder::new("raig")
            .save(&target)
            .map_err(|e| failed(&e))?;
        Ok(Self { stream, output })
    }

    /// Without the `rerun` feature: an error saying how to build with it.
    #[cfg(not(feature = "rerun"))]
    pub fn create(path: &Path) -> Result<Self, String> {
        Err(format!(
            "{}: this raig was built without rerun support; rebuild with `cargo build --release -p raig-cli --features rerun`",
            path.display()
        ))
    }

    /// Log one step: `posterior/window` (a bar chart over the window's rates),
    /// `rate/estimate`, `rate/prefilter` and `rate/truth` (scalars), on the `frame` timeline.
    #[cfg(feature = "rerun")]
    pub fn log_step(
        &self,
        index: usize,
        frame: &Frame<'_>,
        estimate: &RateEstimate,
        posterior: Option<PosteriorView<'_>>,
    ) -> Result<(), String> {
        let s = &self.stream;
        let err = |e: rerun::RecordingStreamError| format!("rerun: {e}");
        s.set_time_sequence("frame", index as i64);
        s.log("rate/estimate", &rerun::Scalars::single(estimate.rate_dps))
            .map_err(err)?;
        if let Some(truth) = frame.truth_rate_dps {
            s.log("rate/truth", &rerun::Scalars::single(truth))
                .map_err(err)?;
        }
        if let Some(p) = posterior {
            s.log("rate/prefilter", &rerun::Scalars::single(p.prefilter_dps))
                .map_err(err)?;
            let rates: Vec<f64> = (0..p.probabilities.len())
                .map(|k| p.first_rate_dps + k as f64 * p.resolution_dps)
                .collect();
            let chart =
                rerun::BarChart::new(rerun::datatypes::TensorData::from(p.probabilities.to_vec()))
                    .with_abscissa(rerun::datatypes::TensorData::from(rates));
            s.log("posterior/window", &chart).map_err(err)?;
        }
        Ok(())
    }

    /// Without the `rerun` feature nothing is logged (`create` already failed).
    #[cfg(not(feature = "rerun"))]
    pub fn log_step(
        &self,
        _index: usize,
        _frame: &Frame<'_>,
        _estimate: &RateEstimate,
        _posterior: Option<PosteriorView<'_>>,
    ) -> Result<(), String> {
        Ok(())
    }

    /// Flush everything to the file and put it in place.
    pub fn finish(self) -> Result<(), String> {
        #[cfg(feature = "rerun")]
        {
            self.stream
                .flush_blocking()
                .map_err(|e| format!("rerun: {e}"))?;
            drop(self.stream);
            self.output
                .commit()
                .map_err(|e| format!("rerun: putting the recording in place: {e}"))?;
        }
        Ok(())
    }
}
