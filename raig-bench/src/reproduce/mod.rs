//! The paper's results, figure by figure, from the experiment files in `experiments/paper/`:
//! the static analyses (Figs. 2, 4, 5, 6) from `static.toml`, the learned motion model (Fig. 7)
//! and the heading-error comparisons (Figs. 8, 9) from `fig8.toml` and `fig9.toml`, and the
//! sensitivity sweep of `sensitivity.toml` (the servo's stop and holding jitter); one
//! `REPORT.md` sets every claim of the paper beside raig's value and says whether it holds.

mod static_analyses;

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use crate::experiment::report::{claim_cells, markdown_table, write_error};
use crate::experiment::{ClaimResult, Experiment, ExperimentError, ExperimentOutput, TuneCache};

pub use static_analyses::{Fig5, STATIC_QUANTITIES, StaticFile, fig5, load_static, static_figures};

/// One figure's section of the report.
#[derive(Clone, Debug, Serialize)]
pub struct FigureSection {
    /// `Fig. 5` and so on.
    pub figure: String,
    /// What it shows.
    pub caption: String,
    /// PNG files, relative to the report.
    pub images: Vec<String>,
    /// Claims checked.
    pub claims: Vec<ClaimResult>,
    /// Extra Markdown (tables).
    pub body: String,
}

/// Run everything and write `out_dir/REPORT.md`; returns whether every claim holds.
pub fn reproduce(
    experiments: &Path,
    out_dir: &Path,
    quick: bool,
) -> Result<Vec<FigureSection>, ExperimentError> {
    let started = Instant::now();
    let static_file = experiments.join("static.toml");
    let mut sections = static_figures(&static_file, quick, &out_dir.join("static"))?;
    let outputs = servo_figures(experiments, out_dir, quick, false)?;
    // Fig. 7 is the learned model of the Fig. 8 experiment.
    if let Some((_, out8)) = outputs.first() {
        let learned: Vec<String> = out8
            .figures
            .iter()
            .filter(|f| f.as_str() != "fig8.png")
            .map(|f| format!("fig8/{f}"))
            .collect();
        sections.push(FigureSection {
            figure: "Fig. 7".into(),
            caption: "The learned motion model, log P(x_t | x_t-1), trained on the truth of a separate simulated servo recording.".into(),
            images: learned,
            claims: Vec::new(),
            body: String::new(),
        });
    }
    sections.extend(outputs.into_iter().map(|(section, _)| section));
    // The headline gain's sensitivity to the servo's stop and holding jitter (no claims).
    let sensitivity = experiments.join("sensitivity.toml");
    if sensitivity.is_file() {
        let dir = out_dir.join("sensitivity");
        let experiment = Experiment::load(&sensitivity, quick, &dir)?;
        eprintln!("Sensitivity: {} ...", experiment.file.title);
        let output = experiment.run_sweep()?;
        sections.push(FigureSection {
            figure: "Sensitivity".into(),
            caption: "What the paper does not say about its servo, swept: the 10-minute reductions of Fig. 8 as the stop at each end and the holding jitter change (`experiments/paper/sensitivity.toml`; the preset's servo draws stops of 1 to 6 s and holds perfectly still).".into(),
            images: Vec::new(),
            claims: Vec::new(),
            body: output.report_section("###", "sensitivity/"),
        });
    }
    let wall_s = started.elapsed().as_secs_f64();
    write_report(out_dir, &sections, quick, wall_s)?;
    Ok(sections)
}

/// The sensor identification, `raig identify` (`cargo xtask identify`): every target the
/// simulator's sensor preset is identified against, from the figures that describe the
/// sensors alone. Figs. 2, 4, 5 and 6 come from `static.toml`; the mean filter's flattening
/// beyond n = 10 at 10 minutes and 1 hour from `fig8.toml` and `fig9.toml` cut to their sensor
/// side ([`Experiment::sensor_side`]: the mean filter uses no motion model). The same
/// analyses, seeds and claims as [`reproduce`], so each value is the report's. Writes
/// `out_dir/IDENTIFY.md` and `out_dir/identify.json`; returns the sections.
pub fn identify(
    experiments: &Path,
    out_dir: &Path,
    quick: bool,
) -> Result<Vec<FigureSection>, ExperimentError> {
    let started = Instant::now();
    let mut sections = static_figures(
        &experiments.join("static.toml"),
        quick,
        &out_dir.join("static"),
    )?;
    let servo = servo_figures(experiments, out_dir, quick, true)?;
    sections.extend(servo.into_iter().map(|(section, _)| section));
    let wall_s = started.elapsed().as_secs_f64();
    let rows = claim_rows(sections.iter());
    let all: Vec<&ClaimResult> = sections.iter().flat_map(|s| s.claims.iter()).collect();
    let mut md = format!(
        "# raig's sensor identification{}\n\nThe simulator's sensor preset against every figure of the paper that describes the sensors alone (the mean filter uses no motion model). {}; wall time {wall_s:.0} s on {} threads.\n\n",
        if quick { " (--quick)" } else { "" },
        verdict_counts(all.iter().copied()),
        rayon::current_num_threads()
    );
    md.push_str(&markdown_table(
        &["figure", "target", "paper", "raig", "verdict"],
        &rows,
    ));
    md.push_str("\n## The preset's sensor parameters and their sources\n\n");
    let params: Vec<Vec<String>> = raig_sim::preset_sources()
        .into_iter()
        .map(|p| vec![format!("`{}`", p.key), p.value, p.source.to_string()])
        .collect();
    md.push_str(&markdown_table(&["key", "value", "source"], &params));
    let path = out_dir.join("IDENTIFY.md");
    raig_io::write_atomic(&path, md.as_bytes()).map_err(|e| write_error(&path, e))?;
    let targets: Vec<serde_json::Value> = sections
        .iter()
        .flat_map(|s| {
            s.claims
                .iter()
                .map(|c| serde_json::json!({ "figure": s.figure, "target": c }))
        })
        .collect();
    let path = out_dir.join("identify.json");
    let json = serde_json::to_string_pretty(&targets).map_err(|e| write_error(&path, e))?;
    raig_io::write_atomic(&path, json.as_bytes()).map_err(|e| write_error(&path, e))?;
    Ok(sections)
}

/// Figs. 8 and 9: load `fig8.toml` and `fig9.toml` (cut to their sensor side when
/// `sensor_side`), run each into `out_dir/fig8` and `out_dir/fig9`, and make its section.
fn servo_figures(
    experiments: &Path,
    out_dir: &Path,
    quick: bool,
    sensor_side: bool,
) -> Result<Vec<(FigureSection, ExperimentOutput)>, ExperimentError> {
    let mut out = Vec::new();
    // Both files tune the same filter on the same recording: it runs once.
    let tuning = TuneCache::default();
    for (name, figure) in [("fig8", "Fig. 8"), ("fig9", "Fig. 9")] {
        let path = experiments.join(format!("{name}.toml"));
        let mut experiment = Experiment::load(&path, quick, &out_dir.join(name))?;
        experiment.share_tuning(&tuning);
        if sensor_side {
            experiment = experiment.sensor_side()?;
        }
        eprintln!(
            "{figure}: {}{} ...",
            experiment.file.title,
            if sensor_side {
                " (the mean filter alone)"
            } else {
                ""
            }
        );
        let output = experiment.run()?;
        let section = FigureSection {
            figure: figure.into(),
            caption: output.title.clone(),
            images: Vec::new(),
            claims: output.claims.clone(),
            body: experiment.report_section(&output, "###", &format!("{name}/")),
        };
        out.push((section, output));
    }
    Ok(out)
}

/// The claims table's rows (figure, claim, paper, raig, verdict) of `sections`, in order: the
/// report's and the identification's.
fn claim_rows<'a>(sections: impl Iterator<Item = &'a FigureSection>) -> Vec<Vec<String>> {
    sections
        .flat_map(|s| s.claims.iter().map(|c| claim_cells(&[&s.figure], c)))
        .collect()
}

/// The markers around the report's claims table (and the README's copy of it).
pub const CLAIMS_BEGIN: &str = "<!-- reproduce:claims -->";
/// See [`CLAIMS_BEGIN`].
pub const CLAIMS_END: &str = "<!-- /reproduce:claims -->";

/// The claims block of a report, markers included (`None` without both markers in order).
pub fn claims_block(report: &str) -> Option<&str> {
    let start = report.find(CLAIMS_BEGIN)?;
    let end = report[start..].find(CLAIMS_END)? + start + CLAIMS_END.len();
    Some(&report[start..end])
}

/// `document` with its claims block (markers included) replaced by `block`: how the README's
/// table is regenerated from the report. An error names the missing marker.
pub fn replace_claims_block(document: &str, block: &str) -> Result<String, String> {
    let start = document
        .find(CLAIMS_BEGIN)
        .ok_or_else(|| format!("no `{CLAIMS_BEGIN}` line"))?;
    let end = document[start..]
        .find(CLAIMS_END)
        .ok_or_else(|| format!("no `{CLAIMS_END}` after `{CLAIMS_BEGIN}`"))?
        + start
        + CLAIMS_END.len();
    Ok(format!("{}{block}{}", &document[..start], &document[end..]))
}

/// "H of N claims hold, F fail, I inconclusive": the count line of the report and the CLI.
pub fn verdict_counts<'a>(claims: impl Iterator<Item = &'a ClaimResult>) -> String {
    let (mut n, mut held, mut failed) = (0, 0, 0);
    for c in claims {
        n += 1;
        match c.verdict {
            crate::experiment::Verdict::Holds => held += 1,
            crate::experiment::Verdict::Fails => failed += 1,
            crate::experiment::Verdict::Inconclusive => {}
        }
    }
    format!(
        "{held} of {n} claims hold, {failed} fail, {} inconclusive",
        n - held - failed
    )
}

fn write_report(
    out_dir: &Path,
    sections: &[FigureSection],
    quick: bool,
    wall_s: f64,
) -> Result<(), ExperimentError> {
    let order = [
        "Fig. 2",
        "Fig. 4",
        "Fig. 5",
        "Fig. 6",
        "Fig. 7",
        "Fig. 8",
        "Fig. 9",
        "Sensitivity",
    ];
    let mut sorted: Vec<&FigureSection> = sections.iter().collect();
    sorted.sort_by_key(|s| order.iter().position(|o| *o == s.figure).unwrap_or(99));
    let all: Vec<&ClaimResult> = sorted.iter().flat_map(|s| s.claims.iter()).collect();
    let mut md = format!(
        "# raig reproduces the RAIG paper{}\n\nraig {} on the built-in simulator of the 72-gyro testbed. A claim on runs is judged on its 95% interval over paired runs (`raig_bench::experiment::stats`): it holds when the interval lies inside what the paper says, fails when it lies outside, and is inconclusive otherwise, with about how many runs would decide it.\n\n## Claims\n\n",
        if quick { " (--quick)" } else { "" },
        env!("CARGO_PKG_VERSION"),
    );
    let rows = claim_rows(sorted.iter().copied());
    // Between the markers: what `cargo xtask reproduce --update-readme` copies into the README.
    md.push_str(&format!(
        "{CLAIMS_BEGIN}\n{}{}; wall time {:.0} s on {} threads:\n\n",
        if quick { "`--quick`: " } else { "" },
        verdict_counts(all.iter().copied()),
        wall_s,
        rayon::current_num_threads()
    ));
    md.push_str(&markdown_table(
        &["figure", "claim", "paper", "raig", "verdict"],
        &rows,
    ));
    md.push_str(CLAIMS_END);
    md.push('\n');
    for s in &sorted {
        md.push_str(&format!("\n## {}\n\n{}\n\n", s.figure, s.caption));
        for img in &s.images {
            md.push_str(&format!("![{}]({img})\n\n", s.figure));
        }
        if !s.body.is_empty() {
            md.push_str(&s.body);
            md.push('\n');
        }
    }
    md.push_str("\nEach experiment's folder holds its `results.csv` (one row per case), `summary.csv`, `summary.json` and `REPORT.md` with the config used.\n");
    let path = out_dir.join("REPORT.md");
    raig_io::write_atomic(&path, md.as_bytes()).map_err(|e| write_error(&path, e))
}

/// The paper's experiment folder: the one given, `experiments/paper` in the working directory,
/// or the repository's (where this binary was built from), in that order.
pub fn experiments_dir(given: Option<&Path>) -> Result<PathBuf, String> {
    if let Some(dir) = given {
        return Ok(dir.to_path_buf());
    }
    let here = PathBuf::from("experiments/paper");
    if here.join("static.toml").is_file() {
        return Ok(here);
    }
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments/paper");
    if built.join("static.toml").is_file() {
        return Ok(built);
    }
    Err(format!(
        "cannot find the paper's experiment files (experiments/paper/static.toml) here or in {}: run from the repository root or pass --experiments DIR",
        built.display()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_claims_block_moves_from_the_report_to_the_readme() {
        let report =
            format!("# R\n\n{CLAIMS_BEGIN}\n| a |\n|---|\n| 1 |\n{CLAIMS_END}\n\n## Fig. 2\n");
        let block = claims_block(&report).unwrap();
        assert!(block.starts_with(CLAIMS_BEGIN) && block.ends_with(CLAIMS_END));
        let readme = format!("intro\n{CLAIMS_BEGIN}\nold table\n{CLAIMS_END}\nafter\n");
        let updated = replace_claims_block(&readme, block).unwrap();
        assert_eq!(
            updated,
            format!("intro\n{CLAIMS_BEGIN}\n| a |\n|---|\n| 1 |\n{CLAIMS_END}\nafter\n")
        );
        // Idempotent, and a document without the markers is refused with their name.
        assert_eq!(replace_claims_block(&updated, block).unwrap(), updated);
        let err = replace_claims_block("no markers", block).unwrap_err();
        assert!(err.contains(CLAIMS_BEGIN), "{err}");
    }

    /// The README carries the block `cargo xtask reproduce --update-readme` rewrites.
    #[test]
    fn the_readme_has_the_claims_block() {
        let readme = include_str!("../../../README.md");
        assert!(claims_block(readme).is_some());
    }
}
