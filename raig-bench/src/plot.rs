//! PNG figures with plotters: log-log deviation plots with reference lines and marked points,
//! linear line plots and correlation heatmaps. Text uses the embedded DejaVu Sans font, so
//! figures render the same on machines without system fonts.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// DejaVu Sans (Bitstream Vera licence, see `assets/DejaVuSans-LICENSE.txt`).
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is embedded and known valid; failure would be a build defect.
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
            .map_err(|_| ())
            .expect("embedded DejaVu Sans parses");
    });
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// A solid line.
    Line,
    /// A thin line with circles at the points.
    LineMarkers,
    /// A dashed reference line.
    Dashed,
    /// Only markers.
    Markers,
}

/// One named series of (x, y) points.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label (empty: not in the legend).
    pub label: String,
    /// The points.
    pub points: Vec<(f64, f64)>,
    /// How to draw it.
    pub style: Style,
    /// Palette index (or `None` for grey).
    pub color: Option<usize>,
}

/// A figure with labelled axes and a legend.
#[derive(Clone, Debug)]
pub struct Figure {
    /// Title.
    pub title: String,
    /// X axis label, with unit.
    pub x_label: String,
    /// Y axis label, with unit.
    pub y_label: String,
    /// Log-scaled axes.
    pub log_x: bool,
    /// Log-scaled y axis.
    pub log_y: bool,
    /// The series.
    pub series: Vec<Series>,
    /// Labelled points to mark (x, y, text).
    pub marks: Vec<(f64, f64, String)>,
}

fn color(index: Option<usize>) -> RGBColor {
    match index {
        Some(i) => {
            let p = Palette99::pick(i).to_rgba();
            RGBColor(p.0, p.1, p.2)
        }
        None => RGBColor(150, 150, 150),
    }
}

fn bounds(values: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (1.0, 10.0);
    }
    if log {
        let (a, b) = (lo.log10().floor(), hi.log10().ceil());
        let b = if b <= a { a + 1.0 } else { b };
        (10f64.powf(a), 10f64.powf(b))
    } else {
        let pad = ((hi - lo) * 0.05).max(1e-12);
        (lo - pad, hi + pad)
    }
}

type PlotError = Box<dyn std::error::Error + Send + Sync>;

/// Encode an RGB `pixels` buffer of `size` as a PNG into `path`, through `raig_io::AtomicFile`:
/// the one place a figure is written.
fn save_png(path: &Path, pixels: &[u8], size: (u32, u32)) -> Result<(), PlotError> {
    use image::ImageEncoder;
    let mut file = raig_io::AtomicFile::create(path)?;
    {
        let mut out = std::io::BufWriter::new(&mut file);
        image::codecs::png::PngEncoder::new(&mut out).write_image(
            pixels,
            size.0,
            size.1,
            image::ColorType::Rgb8,
        )?;
        std::io::Write::flush(&mut out)?;
    }
    file.commit()?;
    Ok(())
}

impl Figure {
    /// Render to a PNG of `width` x `height` pixels.
    pub fn save_png(&self, path: &Path, width: u32, height: u32) -> Result<(), PlotError> {
        register_font();
        let all = || self.series.iter().flat_map(|s| s.points.iter().copied());
        let (x0, x1) = bounds(all().map(|p| p.0), self.log_x);
        let (y0, y1) = bounds(all().map(|p| p.1), self.log_y);
        // Drawn into memory, then encoded into `path` through `raig_io::AtomicFile` (a symlink
        // at `path` is replaced, never written through).
        let size = (width, height);
        let mut pixels = vec![0u8; 3 * size.0 as usize * size.1 as usize];
        {
            let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
            root.fill(&WHITE)?;
            let mut builder = ChartBuilder::on(&root);
            builder
                .caption(&self.title, ("sans-serif", 22))
                .margin(14)
                .x_label_area_size(48)
                .y_label_area_size(78);
            macro_rules! draw {
                ($chart:expr) => {{
                    let mut chart = $chart;
                    chart
                        .configure_mesh()
                        .x_desc(&self.x_label)
                        .y_desc(&self.y_label)
                        .label_style(("sans-serif", 14))
                        .axis_desc_style(("sans-serif", 16))
                        .x_label_formatter(&|v| format_tick(*v))
                        .y_label_formatter(&|v| format_tick(*v))
                        .draw()?;
                    for s in &self.series {
                        let c = color(s.color);
                        let pts: Vec<(f64, f64)> = s
                            .points
                            .iter()
                            .copied()
                            .filter(|p| p.0.is_finite() && p.1.is_finite())
                            .collect();
                        let anno = match s.style {
                            Style::Line => {
                                chart.draw_series(LineSeries::new(pts, c.stroke_width(2)))?
                            }
                            Style::LineMarkers => {
                                chart
                                    .draw_series(LineSeries::new(pts.clone(), c.stroke_width(1)))?;
                                chart.draw_series(
                                    pts.iter().map(|p| Circle::new(*p, 3, c.filled())),
                                )?
                            }
                            Style::Markers => chart
                                .draw_series(pts.iter().map(|p| Circle::new(*p, 3, c.filled())))?,
                            Style::Dashed => chart.draw_series(DashedLineSeries::new(
                                pts,
                                8,
                                5,
                                c.stroke_width(1),
                            ))?,
                        };
                        if !s.label.is_empty() {
                            anno.label(s.label.clone()).legend(move |(x, y)| {
                                PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                            });
                        }
                    }
                    for (x, y, text) in &self.marks {
                        chart.draw_series(std::iter::once(Cross::new(
                            (*x, *y),
                            7,
                            BLACK.stroke_width(2),
                        )))?;
                        // Labels in the right half of the plot are written to the left of the mark.
                        let right_half = if self.log_x {
                            x.ln() > (x0.ln() + x1.ln()) / 2.0
                        } else {
                            *x > (x0 + x1) / 2.0
                        };
                        let anchor = if right_half { HPos::Right } else { HPos::Left };
                        let style = ("sans-serif", 14)
                            .into_font()
                            .into_text_style(&root)
                            .pos(Pos::new(anchor, VPos::Bottom));
                        chart.draw_series(std::iter::once(Text::new(
                            text.clone(),
                            (*x, *y),
                            style,
                        )))?;
                    }
                    if self.series.iter().any(|s| !s.label.is_empty()) {
                        chart
                            .configure_series_labels()
                            .background_style(WHITE.mix(0.85))
                            .border_style(BLACK)
                            .label_font(("sans-serif", 13))
                            .position(SeriesLabelPosition::UpperRight)
                            .draw()?;
                    }
                }};
            }
            match (self.log_x, self.log_y) {
                (true, true) => {
                    draw!(builder.build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())?)
                }
                (true, false) => draw!(builder.build_cartesian_2d((x0..x1).log_scale(), y0..y1)?),
                (false, true) => draw!(builder.build_cartesian_2d(x0..x1, (y0..y1).log_scale())?),
                (false, false) => draw!(builder.build_cartesian_2d(x0..x1, y0..y1)?),
            }
            root.present()?;
        }
        save_png(path, &pixels, size)?;
        Ok(())
    }
}

fn format_tick(v: f64) -> String {
    let a = v.abs();
    if a < 1e-12 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.0e}")
    } else if a >= 100.0 {
        format!("{v:.0}")
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// A square heatmap of `values` (row-major, `names.len()` squared) on a blue-white-red scale
/// from `-limit` to `+limit`.
pub fn heatmap(
    path: &Path,
    title: &str,
    names: &[String],
    values: &[f64],
    limit: f64,
) -> Result<(), PlotError> {
    register_font();
    let n = names.len();
    // Drawn into memory, then encoded into `path` through `raig_io::AtomicFile` (a symlink
    // at `path` is replaced, never written through).
    let size = (760, 700);
    let mut pixels = vec![0u8; 3 * size.0 as usize * size.1 as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        root.fill(&WHITE)?;
        let (main, bar) = root.split_horizontally(640);
        let mut chart = ChartBuilder::on(&main)
            .caption(title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0..n, 0..n)?;
        let step = n.div_ceil(12).max(1);
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("gyro")
            .y_desc("gyro")
            .x_labels(n.min(12))
            .y_labels(n.min(12))
            .label_style(("sans-serif", 12))
            .x_label_formatter(&|i| {
                if i % step == 0 {
                    format!("{}", i + 1)
                } else {
                    String::new()
                }
            })
            .y_label_formatter(&|i| {
                if i % step == 0 {
                    format!("{}", i + 1)
                } else {
                    String::new()
                }
            })
            .draw()?;
        let shade = |v: f64| -> RGBColor {
            let t = (v / limit).clamp(-1.0, 1.0);
            if t >= 0.0 {
                let k = (255.0 * (1.0 - t)) as u8;
                RGBColor(255, k, k)
            } else {
                let k = (255.0 * (1.0 + t)) as u8;
                RGBColor(k, k, 255)
            }
        };
        chart.draw_series((0..n * n).map(|k| {
            let (i, j) = (k / n, k % n);
            Rectangle::new([(j, n - 1 - i), (j + 1, n - i)], shade(values[k]).filled())
        }))?;
        // Colour bar.
        let mut bar_chart = ChartBuilder::on(&bar)
            .margin_top(40)
            .margin_bottom(50)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..1.0, -limit..limit)?;
        bar_chart
            .configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .label_style(("sans-serif", 12))
            .y_label_formatter(&|v| format!("{v:.2}"))
            .draw()?;
        let steps = 100;
        bar_chart.draw_series((0..steps).map(|s| {
            let a = -limit + 2.0 * limit * s as f64 / steps as f64;
            let b = -limit + 2.0 * limit * (s + 1) as f64 / steps as f64;
            Rectangle::new([(0.0, a), (1.0, b)], shade((a + b) / 2.0).filled())
        }))?;
        root.present()?;
    }
    save_png(path, &pixels, size)?;
    Ok(())
}

/// A dark-blue -> teal -> yellow ramp for `t` in [0, 1].
fn dark_to_yellow(t: f64) -> RGBColor {
    let r = (255.0 * t.powf(1.5)) as u8;
    let g = (40.0 + 200.0 * t) as u8;
    let b = (90.0 + 60.0 * (1.0 - t)) as u8;
    RGBColor(r, g, b)
}

/// A heatmap of a row-major `bins x bins` matrix of log-probabilities over rate bins (rows:
/// x_{t-1}, columns: x_t), as in the paper's Fig. 7. Colours run from dark (low) to yellow.
pub fn log_probability_map(
    path: &Path,
    title: &str,
    min_dps: f64,
    bin_dps: f64,
    bins: usize,
    log_p: &[f64],
) -> Result<(), PlotError> {
    register_font();
    // Drawn into memory, then encoded into `path` through `raig_io::AtomicFile` (a symlink
    // at `path` is replaced, never written through).
    let size = (820, 760);
    let mut pixels = vec![0u8; 3 * size.0 as usize * size.1 as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        root.fill(&WHITE)?;
        let max_dps = min_dps + bin_dps * bins as f64;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(min_dps..max_dps, min_dps..max_dps)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("previous rate x(t-1) (deg/s)")
            .y_desc("rate x(t) (deg/s)")
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .draw()?;
        let finite = log_p.iter().copied().filter(|v| v.is_finite());
        let hi = finite.clone().fold(f64::NEG_INFINITY, f64::max);
        let lo = (hi - 25.0).max(finite.fold(f64::INFINITY, f64::min));
        let shade = |v: f64| -> RGBColor {
            let t = if v.is_finite() {
                ((v - lo) / (hi - lo)).clamp(0.0, 1.0)
            } else {
                0.0
            };
            dark_to_yellow(t)
        };
        chart.draw_series((0..bins * bins).map(|k| {
            let (row, col) = (k / bins, k % bins);
            let x0 = min_dps + row as f64 * bin_dps;
            let y0 = min_dps + col as f64 * bin_dps;
            Rectangle::new(
                [(x0, y0), (x0 + bin_dps, y0 + bin_dps)],
                shade(log_p[k]).filled(),
            )
        }))?;
        root.present()?;
    }
    save_png(path, &pixels, size)?;
    Ok(())
}

/// A tuning objective over a grid of two parameters ([`crate::tune::Surface`]), one cell per
/// grid point (axes by index, labelled with the values), dark (low objective, better) to
/// yellow (high), the grid's best point circled.
pub fn surface_map(
    path: &Path,
    title: &str,
    surface: &crate::tune::Surface,
) -> Result<(), PlotError> {
    register_font();
    let (nx, ny) = (surface.xs.len(), surface.ys.len());
    // Drawn into memory, then encoded into `path` through `raig_io::AtomicFile` (a symlink
    // at `path` is replaced, never written through).
    let size = (820, 760);
    let mut pixels = vec![0u8; 3 * size.0 as usize * size.1 as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, size).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..nx as f64, 0.0..ny as f64)?;
        let label = |values: &[f64], v: f64| -> String {
            let k = v.floor() as usize;
            if (v - k as f64 - 0.5).abs() < 1e-9 && k < values.len() {
                format_tick(values[k])
            } else {
                String::new()
            }
        };
        let x_positions: Vec<f64> = (0..nx).map(|k| k as f64 + 0.5).collect();
        let y_positions: Vec<f64> = (0..ny).map(|k| k as f64 + 0.5).collect();
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(surface.x_key.as_str())
            .y_desc(surface.y_key.as_str())
            .x_labels(nx * 2 + 1)
            .y_labels(ny * 2 + 1)
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .x_label_formatter(&|v| {
                if x_positions.iter().any(|p| (p - v).abs() < 1e-9) {
                    label(&surface.xs, *v)
                } else {
                    String::new()
                }
            })
            .y_label_formatter(&|v| {
                if y_positions.iter().any(|p| (p - v).abs() < 1e-9) {
                    label(&surface.ys, *v)
                } else {
                    String::new()
                }
            })
            .draw()?;
        let finite: Vec<f64> = surface
            .values
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .collect();
        let lo = finite.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = finite.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let span = (hi - lo).max(1e-300);
        let shade = |v: f64| -> RGBColor {
            // Log of the excess over the best point, so the valley shows as well as the walls.
            let t = if v.is_finite() {
                ((1.0 + (v - lo)).ln() / (1.0 + span).ln()).clamp(0.0, 1.0)
            } else {
                1.0
            };
            dark_to_yellow(t)
        };
        chart.draw_series((0..nx * ny).map(|k| {
            let (j, i) = (k / nx, k % nx);
            Rectangle::new(
                [(i as f64, j as f64), (i as f64 + 1.0, j as f64 + 1.0)],
                shade(surface.values[k]).filled(),
            )
        }))?;
        if let Some((k, _)) = surface
            .values
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
            .min_by(|a, b| a.1.total_cmp(b.1))
        {
            let (j, i) = (k / nx, k % nx);
            chart.draw_series(std::iter::once(Circle::new(
                (i as f64 + 0.5, j as f64 + 0.5),
                10,
                WHITE.stroke_width(3),
            )))?;
        }
        root.present()?;
    }
    save_png(path, &pixels, size)?;
    Ok(())
}

/// The Fig. 6 style plot of a scaling table.
pub fn scaling_figure(rows: &[raig_models::allan::ScalingRow]) -> Figure {
    let pick = |f: fn(&raig_models::allan::ScalingRow) -> f64| {
        rows.iter().map(|r| (r.n as f64, f(r))).collect::<Vec<_>>()
    };
    Figure {
        title: "Virtual gyro: mean of n gyros".into(),
        x_label: "number of gyros n".into(),
        y_label: "ARW (deg/sqrt(h)), bias stability (deg/h)".into(),
        log_x: true,
        log_y: true,
        series: vec![
            Series {
                label: "angle random walk".into(),
                points: pick(|r| r.arw_deg_per_sqrt_h),
                style: Style::LineMarkers,
                color: Some(0),
            },
            Series {
                label: "ARW 1/sqrt(n)".into(),
                points: pick(|r| r.arw_ideal_deg_per_sqrt_h),
                style: Style::Dashed,
                color: Some(0),
            },
            Series {
                label: "bias stability".into(),
                points: pick(|r| r.bias_stability_deg_per_h),
                style: Style::LineMarkers,
                color: Some(1),
            },
            Series {
                label: "bias stability 1/sqrt(n)".into(),
                points: pick(|r| r.bias_stability_ideal_deg_per_h),
                style: Style::Dashed,
                color: Some(1),
            },
        ],
        marks: Vec::new(),
    }
}

/// The learned motion model as the paper's Fig. 7: `log P(x_t | x_t-1)` over its bins.
pub fn learned_motion_map(
    path: &Path,
    model: &raig_models::LearnedMotion,
) -> Result<(), PlotError> {
    let log_p: Vec<f64> = model
        .density
        .iter()
        .map(|d| (d * model.bin_dps).ln())
        .collect();
    log_probability_map(
        path,
        "Learned motion model: log P(x(t) | x(t-1))",
        model.min_dps,
        model.bin_dps,
        model.bins,
        &log_p,
    )
}
