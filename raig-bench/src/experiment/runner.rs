//! Running an experiment: learn the `[[learn]]` models, tune the `[[tune]]` filters on their
//! own data, make the data, check that every filter builds and every run fits, then run the
//! (n, run) cases (all filters of a case on the same segment, gyros and calibration) in
//! parallel with a progress bar. A shard runs a deterministic slice of the cases and writes its
//! rows for `raig experiment merge`.

use std::io::Write;
use std::sync::Mutex;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use raig_core::Recording;
use raig_core::config::{BuildContext, FilterConfig};
use raig_models::LearnedMotion;
use rayon::prelude::*;

use super::error::{ExperimentError, write_error};
use super::load::{Experiment, TunedFiles};
use super::output::{ExperimentOutput, create_output_dir, tune_report_name};
use super::results::{RESULT_COLUMNS, ResultRow};
use super::shard::{Shard, ShardManifest};
use crate::plot::learned_motion_map;
use crate::protocol::{CaseFrames, ProtocolError, check_fits, run_case_group};
use crate::tune::{Tuning, progress_bar};

/// What the runs need, made before the first: the figures and files of the `[[learn]]` and
/// `[[tune]]` steps, the data, and the tuned configs.
struct Prepared {
    figures: Vec<String>,
    files: Vec<String>,
    recording: Recording,
    tuned: TunedConfigs,
    /// The exact heading per frame when the logged truth is a servo's feedback (simulated
    /// data only): each row's `exact_truth_error_deg` diagnostic.
    exact_heading_deg: Option<Vec<f64>>,
}

/// The diagnostic of a run measured against the servo's feedback: its error against the exact
/// heading change instead, deg (`diag_exact_truth_error_deg` in `results.csv`).
pub const EXACT_ERROR: &str = "exact_truth_error_deg";

/// The tuned filter configs, in `[[tune]]` order.
type TunedConfigs = Vec<Box<dyn FilterConfig>>;

impl Experiment {
    /// Learn the `[[learn]]` models into the output folder (with a PNG each, Fig. 7); returns
    /// the figures and every file written.
    fn learn(&self) -> Result<(Vec<String>, Vec<String>), ExperimentError> {
        let mut figures = Vec::new();
        let mut learned = Vec::new();
        for (i, l) in self.file.learn.iter().enumerate() {
            eprintln!("{}: learning {} ...", self.file.name, l.output);
            let rec = l
                .data
                .load(&self.base_dir())
                .map_err(|m| self.error(format!("learn[{i}].{m}")))?;
            let truth = rec.truth_rate_dps().ok_or_else(|| {
                self.error(format!(
                    "learn[{i}].data: the training data has no truth rate"
                ))
            })?;
            let period_s = rec.sample_period_s().ok_or_else(|| {
                self.error(format!(
                    "learn[{i}].data: fewer than two frames, no sample period"
                ))
            })?;
            let model = LearnedMotion::train_with(
                truth,
                period_s,
                raig_core::RateGrid::default(),
                l.bin_dps,
                l.kernel_dps,
                l.exact_zero,
                &format!("{} learn[{i}]", self.file.name),
            )
            .map_err(|e| self.error(format!("learn[{i}]: {e}")))?;
            let out = self.out_dir.join(&l.output);
            let json = model.to_json().map_err(|e| write_error(&out, e))?;
            raig_io::write_atomic(&out, json.as_bytes()).map_err(|e| write_error(&out, e))?;
            learned.push(l.output.clone());
            let png = format!(
                "{}.png",
                l.output.trim_end_matches(".json").trim_end_matches(".toml")
            );
            let png_path = self.out_dir.join(&png);
            learned_motion_map(&png_path, &model).map_err(|e| write_error(&png_path, e))?;
            learned.push(png.clone());
            figures.push(png);
        }
        Ok((figures, learned))
    }

    /// Tune the `[[tune]]` filters on their data, writing each tuned config and its report
    /// (`<name>.report.json`) into the output folder; returns the tuned configs (in `[[tune]]`
    /// order) and the files written.
    fn tune(&self) -> Result<(TunedConfigs, Vec<String>), ExperimentError> {
        let mut configs = Vec::new();
        let mut files = Vec::new();
        for (i, (t, spec)) in self.file.tune.iter().zip(&self.tune_specs).enumerate() {
            let key = format!("tune[{i}]");
            let cache_key = serde_json::to_string(&(spec, &t.data, self.base_dir()))
                .map_err(|e| self.error(format!("{key}: {e}")))?;
            let tuned = match self.tune_cache.get(&cache_key) {
                Some(cached) => {
                    eprintln!(
                        "{}: tuning {} ... the same step ran before: its files reused",
                        self.file.name, t.output
                    );
                    cached
                }
                None => {
                    eprintln!("{}: tuning {} ...", self.file.name, t.output);
                    let fresh = self.run_tuning(&key, t, spec)?;
                    self.tune_cache.insert(cache_key, fresh.clone());
                    fresh
                }
            };
            self.write_file(&t.output, tuned.config_toml.as_bytes())?;
            let report_name = tune_report_name(&t.output);
            self.write_file(&report_name, tuned.report_json.as_bytes())?;
            // The run uses the config as written (a TOML float reads back bit for bit).
            let config: Box<dyn FilterConfig> =
                raig_core::config::from_toml_str(&tuned.config_toml, &t.output)
                    .map_err(|e| self.error(format!("{key}: the tuned config: {e}")))?;
            files.push(t.output.clone());
            files.push(report_name);
            configs.push(config);
        }
        Ok((configs, files))
    }

    /// Run one `[[tune]]` step on its data: the tuned config's TOML and its report's JSON.
    fn run_tuning(
        &self,
        key: &str,
        t: &super::schema::TuneEntry,
        spec: &crate::tune::TuneSpec,
    ) -> Result<TunedFiles, ExperimentError> {
        let rec = t
            .data
            .load(&self.base_dir())
            .map_err(|m| self.error(format!("{key}.{m}")))?;
        let tuning = Tuning::new(&rec, spec, &format!("{key}.spec"), None)
            .map_err(|e| self.error(format!("{key}: {e}")))?
            .with_progress(progress_bar(spec, &format!("{} tune", self.file.name)));
        let (report, tuned) = tuning
            .run()
            .map_err(|e| self.error(format!("{key}: {e}")))?;
        for warning in report.parameters.iter().filter_map(|p| p.bound_warning()) {
            eprintln!("{}: warning: {key}: {warning}", self.file.name);
        }
        // An experiment runs its tuned line whatever it scores (a line, never a claim), but
        // says loudly when tuning made it worse held out.
        if let Some(worse) = report.held_out_worse() {
            eprintln!("{}: WARNING: {key}: {worse}", self.file.name);
        }
        let config_toml = toml::to_string(&tuned)
            .map_err(|e| self.error(format!("{key}: the tuned config: {e}")))?;
        let report_json = serde_json::to_string_pretty(&report)
            .map_err(|e| self.error(format!("{key}: the report: {e}")))?;
        Ok(TunedFiles {
            config_toml,
            report_json,
        })
    }

    /// The config each filter runs: its own, or the tuned one its `tuned` names.
    pub(super) fn run_configs<'a>(
        &'a self,
        tuned: &'a [Box<dyn FilterConfig>],
    ) -> Vec<&'a dyn FilterConfig> {
        self.filters
            .iter()
            .zip(&self.tuned_by)
            .map(|((_, config), by)| match by {
                Some(t) => tuned[*t].as_ref(),
                None => config.as_ref(),
            })
            .collect()
    }

    fn protocol_error(&self, source: ProtocolError) -> ExperimentError {
        ExperimentError::Protocol {
            path: self.path.display().to_string(),
            source,
        }
    }

    /// Learn, tune, make the data and check that everything builds and fits.
    fn prepare(&self) -> Result<Prepared, ExperimentError> {
        let out_dir = &self.out_dir;
        create_output_dir(out_dir)?;
        let (figures, mut learned) = self.learn()?;
        let (tuned, tune_files) = self.tune()?;
        learned.extend(tune_files);
        eprintln!("{}: preparing the data ...", self.file.name);
        let recording = self
            .file
            .data
            .load(&self.base_dir())
            .map_err(|m| self.error(m))?;
        let protocol = self.protocol();
        let dt = recording.sample_period_s().unwrap_or(f64::NAN);
        // Everything builds and fits before the first case runs.
        for &n in &self.file.protocol.n {
            check_fits(&recording, &protocol, n).map_err(|e| self.protocol_error(e))?;
            for (label, config) in self.labels().iter().zip(self.run_configs(&tuned)) {
                config
                    .build(&BuildContext::new(n, dt).with_inputs(recording.input_names().to_vec()))
                    .map_err(|e| self.error(format!("filters (`{label}`): at n = {n}: {e}")))?;
            }
        }
        if recording.truth_heading_deg().is_none() {
            return Err(self.error("data: the recording has no truth heading"));
        }
        let exact_heading_deg = self
            .file
            .data
            .servo_sim_config(&self.base_dir())
            .map_err(|m| self.error(m))?
            .and_then(|sim| raig_sim::exact_heading_deg(&sim));
        Ok(Prepared {
            figures,
            files: learned,
            recording,
            tuned,
            exact_heading_deg,
        })
    }

    /// Every (n, run) case, in the order shards slice them.
    pub(super) fn cases(&self) -> Vec<(usize, usize)> {
        let runs = self.file.protocol.runs;
        self.file
            .protocol
            .n
            .iter()
            .flat_map(|&n| (0..runs).map(move |r| (n, r)))
            .collect()
    }

    /// Run `cases` (all filters each) in parallel, appending rows to `results.partial.csv` as
    /// they finish (removed at the end); rows in no particular order.
    fn run_cases(
        &self,
        prepared: &Prepared,
        cases: &[(usize, usize)],
    ) -> Result<Vec<ResultRow>, ExperimentError> {
        let recording = &prepared.recording;
        let protocol = self.protocol();
        let configs = self.run_configs(&prepared.tuned);
        let labels = self.labels();
        let total = cases.len() * configs.len();
        let bar = ProgressBar::new(total as u64);
        bar.set_style(
            ProgressStyle::with_template(&format!(
                "{} {{bar:40}} {{pos}}/{{len}} cases, {{elapsed_precise}} elapsed, eta {{eta_precise}}",
                self.file.name
            ))
            .expect("a valid template"),
        );
        let partial_path = self.out_dir.join("results.partial.csv");
        // The progress file is written as the cases finish: a link or file already there is
        // removed, and the new file is made exclusively (never through a symlink).
        match std::fs::remove_file(&partial_path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(write_error(&partial_path, e));
            }
            _ => {}
        }
        let partial = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&partial_path)
            .map_err(|e| write_error(&partial_path, e))?;
        let partial = Mutex::new(std::io::BufWriter::new(partial));
        {
            let header: Vec<String> = RESULT_COLUMNS.iter().map(|c| c.to_string()).collect();
            let mut w = partial.lock().expect("not poisoned");
            let _ = w.write_all(&raig_io::csv_records_bytes(&[header]));
        }
        let time_s = recording.time_s();
        let frames = CaseFrames::new(recording, &protocol);
        let run_one = |(n, run): (usize, usize)| -> Result<Vec<ResultRow>, ProtocolError> {
            let group = run_case_group(recording, &configs, &protocol, &frames, n, run)?;
            let rows: Vec<ResultRow> = labels
                .iter()
                .zip(&group)
                .map(|(label, r)| {
                    let mut row = ResultRow::new(label, r, time_s[r.start_frame]);
                    if let Some(exact) = &prepared.exact_heading_deg {
                        let change =
                            exact[r.start_frame + frames.period - 1] - exact[r.start_frame];
                        row.diagnostics.insert(
                            EXACT_ERROR.to_string(),
                            (r.heading_change_deg - change).abs(),
                        );
                    }
                    row
                })
                .collect();
            let records: Vec<Vec<String>> = rows.iter().map(ResultRow::fixed_fields).collect();
            let mut w = partial.lock().expect("not poisoned");
            let _ = w.write_all(&raig_io::csv_records_bytes(&records));
            let _ = w.flush();
            drop(w);
            bar.inc(group.len() as u64);
            Ok(rows)
        };
        let results = largest_first(cases, |&(n, _)| n, |&case| run_one(case));
        bar.finish_and_clear();
        let rows = results.map_err(|e| self.protocol_error(e))?;
        let _ = std::fs::remove_file(&partial_path);
        Ok(rows.into_iter().flatten().collect())
    }

    /// Run every case and write the outputs into the output folder.
    pub fn run(&self) -> Result<ExperimentOutput, ExperimentError> {
        Ok(self.run_with_rows()?.0)
    }

    /// [`Self::run`], also returning the result rows (in the files' order).
    pub fn run_with_rows(&self) -> Result<(ExperimentOutput, Vec<ResultRow>), ExperimentError> {
        if self.file.sweep.is_some() {
            return Err(self.error(
                "sweep: a file with a [sweep] runs point by point (`raig experiment` does)",
            ));
        }
        let started = Instant::now();
        let prepared = self.prepare()?;
        let mut rows = self.run_cases(&prepared, &self.cases())?;
        super::results::sort_rows(&mut rows, &self.labels(), &self.file.protocol.n);
        let output = self.finish(
            rows.clone(),
            prepared.figures,
            started.elapsed().as_secs_f64(),
        )?;
        Ok((output, rows))
    }

    /// Run the cases of `shard` only and write its `results.csv` and `shard.json` (and the
    /// learned models) for [`super::merge`]; returns the cases run (filters times (n, run)).
    pub fn run_shard(&self, shard: Shard) -> Result<usize, ExperimentError> {
        if self.file.sweep.is_some() {
            return Err(self.error("sweep: a file with a [sweep] cannot be sharded"));
        }
        let prepared = self.prepare()?;
        let cases: Vec<(usize, usize)> = self
            .cases()
            .into_iter()
            .enumerate()
            .filter(|(i, _)| shard.takes(*i))
            .map(|(_, c)| c)
            .collect();
        let mut rows = self.run_cases(&prepared, &cases)?;
        self.write_results(&mut rows)?;
        let manifest = ShardManifest::new(self, shard, rows.len(), prepared.files);
        self.write_file("shard.json", manifest.to_json().as_bytes())?;
        Ok(rows.len())
    }
}

/// `work` on every item, in parallel, largest `size` first: the threads take the next item from
/// one queue, so the run ends on the smallest items instead of one thread finishing a large one
/// alone (an experiment's cases at n = 72 cost many times those at n = 1). The results come
/// back in `items`' order, each item's computed as it would be alone (the same for any thread
/// count). An error stops the queue; of the errors met, the first in `items`' order is
/// returned.
fn largest_first<T: Sync, R: Send, E: Send>(
    items: &[T],
    size: impl Fn(&T) -> usize + Sync,
    work: impl Fn(&T) -> Result<R, E> + Sync,
) -> Result<Vec<R>, E> {
    use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
    let mut order: Vec<usize> = (0..items.len()).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(size(&items[i])));
    let next = AtomicUsize::new(0);
    let failed = AtomicBool::new(false);
    let threads = rayon::current_num_threads().clamp(1, items.len().max(1));
    let done: Vec<Vec<(usize, Result<R, E>)>> = (0..threads)
        .into_par_iter()
        .map(|_| {
            let mut mine = Vec::new();
            while !failed.load(Ordering::Relaxed) {
                let Some(&i) = order.get(next.fetch_add(1, Ordering::Relaxed)) else {
                    break;
                };
                let result = work(&items[i]);
                if result.is_err() {
                    failed.store(true, Ordering::Relaxed);
                }
                mine.push((i, result));
            }
            mine
        })
        .collect();
    let mut slots: Vec<Option<Result<R, E>>> = (0..items.len()).map(|_| None).collect();
    for (i, result) in done.into_iter().flatten() {
        slots[i] = Some(result);
    }
    // In item order: an error, or a gap left by the queue stopping, ends the results (a gap
    // only follows some error).
    let mut out = Vec::with_capacity(items.len());
    let mut first_error = None;
    for slot in slots {
        match slot {
            Some(Ok(r)) if first_error.is_none() => out.push(r),
            Some(Err(e)) if first_error.is_none() => first_error = Some(e),
            _ => {}
        }
    }
    match first_error {
        Some(e) => Err(e),
        None => Ok(out),
    }
}

#[cfg(test)]
mod tests {
    use super::largest_first;

    #[test]
    fn largest_first_returns_results_in_item_order_and_the_first_error() {
        // (index, size) pairs; sizes repeat and are out of order.
        let items: Vec<(usize, usize)> = (0..50).map(|i| (i, (i * 37) % 11)).collect();
        for threads in [1, 2, 4] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let out: Result<Vec<usize>, usize> =
                pool.install(|| largest_first(&items, |&(_, s)| s, |&(i, s)| Ok(i * 100 + s)));
            let expected: Vec<usize> = items.iter().map(|(i, s)| i * 100 + s).collect();
            assert_eq!(out.unwrap(), expected, "{threads} threads");
            // Every item of size 0 fails, with its index; they run last, in item order, so the
            // error returned is the first of them.
            let first_zero = items.iter().find(|(_, s)| *s == 0).unwrap().0;
            let out: Result<Vec<usize>, usize> = pool.install(|| {
                largest_first(
                    &items,
                    |&(_, s)| s,
                    |&(i, s)| if s == 0 { Err(i) } else { Ok(s) },
                )
            });
            assert_eq!(out, Err(first_zero), "{threads} threads");
        }
    }
}
