//! The paper's results, figure by figure, from the experiment files in `experiments/paper/`:
//! the static analyses (Figs. 2, 4, 5, 6) from `static.toml`, the learned motion model (Fig. 7)
//! and the heading-error comparisons (Figs. 8, 9) from `fig8.toml` and `fig9.toml`; one
//! `REPORT.md` sets every claim of the paper beside raig's value and says whether it holds.

mod static_analyses;

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use crate::experiment::report::{claim_cells, markdown_table, write_error};
use crate::experiment::{ClaimResult, Experiment, ExperimentError, ExperimentOutput};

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
    let mut outputs: Vec<(Experiment, ExperimentOutput, PathBuf)> = Vec::new();
    for (name, figure) in [("fig8", "Fig. 8"), ("fig9", "Fig. 9")] {
        let dir = out_dir.join(name);
        let experiment = Experiment::load(&experiments.join(format!("{name}.toml")), quick, &dir)?;
        eprintln!("{figure}: {} ...", experiment.file.title);
        let output = experiment.run()?;
        outputs.push((experiment, output, dir));
    }
    // Fig. 7 is the learned model of the Fig. 8 experiment.
    if let Some((_, out8, _)) = outputs.first() {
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
    for ((experiment, output, _), figure) in outputs.iter().zip(["Fig. 8", "Fig. 9"]) {
        sections.push(FigureSection {
            figure: figure.into(),
            caption: output.title.clone(),
            images: Vec::new(),
            claims: output.claims.clone(),
            body: experiment.report_section(output, "###", &format!("{}/", output.name)),
        });
    }
    let wall_s = started.elapsed().as_secs_f64();
    write_report(out_dir, &sections, quick, wall_s)?;
    Ok(sections)
}

fn write_report(
    out_dir: &Path,
    sections: &[FigureSection],
    quick: bool,
    wall_s: f64,
) -> Result<(), ExperimentError> {
    let order = [
        "Fig. 2", "Fig. 4", "Fig. 5", "Fig. 6", "Fig. 7", "Fig. 8", "Fig. 9",
    ];
    let mut sorted: Vec<&FigureSection> = sections.iter().collect();
    sorted.sort_by_key(|s| order.iter().position(|o| *o == s.figure).unwrap_or(99));
    let all: Vec<&ClaimResult> = sorted.iter().flat_map(|s| s.claims.iter()).collect();
    let held = all.iter().filter(|c| c.holds).count();
    let mut md = format!(
        "# raig reproduces the RAIG paper{}\n\nraig {} on the built-in simulator of the 72-gyro testbed; {} of {} claims hold; wall time {:.0} s on {} threads.\n\n## Claims\n\n",
        if quick { " (--quick)" } else { "" },
        env!("CARGO_PKG_VERSION"),
        held,
        all.len(),
        wall_s,
        rayon::current_num_threads()
    );
    let rows: Vec<Vec<String>> = sorted
        .iter()
        .flat_map(|s| s.claims.iter().map(|c| claim_cells(&[&s.figure], c)))
        .collect();
    md.push_str(&markdown_table(
        &["figure", "claim", "paper", "raig", "holds"],
        &rows,
    ));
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
    std::fs::write(&path, md).map_err(|e| write_error(&path, e))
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
    let built = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../experiments/paper");
    if built.join("static.toml").is_file() {
        return Ok(built);
    }
    Err(format!(
        "cannot find the paper's experiment files (experiments/paper/static.toml) here or in {}: run from the repository root or pass --experiments DIR",
        built.display()
    ))
}
