//! PNG plots of an accuracy sweep ([`crate::accuracy`]): error against time with the Pareto
//! front and the Monte Carlo baseline, and error against each knob.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::accuracy::{pareto_front, Point, Sweep};
use crate::compare::{register_font, FONT};
use crate::error::{Error, Result};
use crate::passes::monte_carlo::Sampling;

const SIZE: (u32, u32) = (1200, 900);
/// The colours of the Monte Carlo strategies, in the order of [`Sampling::ALL`].
const STRATEGY_COLORS: [RGBColor; 3] = [RED, MAGENTA, RGBColor(230, 120, 0)];

/// Draws `line` in `color`, with `label` and a stroke of the colour in the legend.
fn legend_line<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    line: &[(f64, f64)],
    color: RGBColor,
    label: String,
    path: &Path,
) -> Result<()>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    chart
        .draw_series(LineSeries::new(line.iter().copied(), color.stroke_width(2)))
        .map_err(|e| plot_error(path, e))?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x - 10, y), (x + 10, y)], color));
    Ok(())
}

/// Draws the legend of `chart` in its upper right corner.
fn draw_legend<'a, DB, CT>(chart: &mut ChartContext<'a, DB, CT>, path: &Path) -> Result<()>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .label_font((FONT, 14))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| plot_error(path, e))
}

fn plot_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::file(path, format!("cannot draw the plot: {e}"))
}

/// A relative error as a percentage with as many digits as its size needs.
fn percent(v: &f64) -> String {
    let p = 100.0 * v;
    if p >= 10.0 {
        format!("{p:.0}%")
    } else if p >= 1.0 {
        format!("{p:.1}%")
    } else if p >= 0.1 {
        format!("{p:.2}%")
    } else {
        format!("{p:.1e}%")
    }
}

/// Milliseconds with as many digits as their size needs.
fn millis(v: &f64) -> String {
    if *v >= 10.0 {
        format!("{v:.0}")
    } else if *v >= 1.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// Encodes RGB8 pixels of [`SIZE`] as PNG and writes them atomically.
fn save_png(path: &Path, pixels: Vec<u8>) -> Result<()> {
    let image = image::RgbImage::from_raw(SIZE.0, SIZE.1, pixels)
        .ok_or_else(|| plot_error(path, "pixel buffer of the wrong size"))?;
    let mut png = Vec::new();
    image
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| plot_error(path, e))?;
    crate::output::write_atomically(path, &png)
}

/// The (map, preset) cases of a sweep, in order.
fn cases(sweep: &Sweep) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = Vec::new();
    for p in &sweep.points {
        let c = (p.map.clone(), p.preset.clone());
        if !out.contains(&c) {
            out.push(c);
        }
    }
    out
}

/// A grid of panels, one per case.
fn panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    n: usize,
) -> Vec<DrawingArea<DB, plotters::coord::Shift>> {
    let cols = if n > 1 { 2 } else { 1 };
    let rows = n.div_ceil(cols).max(1);
    root.split_evenly((rows, cols))
}

/// Bounds of positive values in log space, padded.
fn log_range(v: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for x in v.filter(|x| *x > 0.0 && x.is_finite()) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !lo.is_finite() {
        return 1e-3..1.0;
    }
    if hi <= lo {
        hi = lo * 10.0;
    }
    lo / 1.5..hi * 1.5
}

/// A plot of one panel per case (map, preset) of `sweep`, written to `path`: `panel(area,
/// map, preset, points)` draws each with the case's points.
fn case_panels(
    sweep: &Sweep,
    path: &Path,
    mut panel: impl FnMut(&DrawingArea<BitMapBackend<'_>, Shift>, &str, &str, Vec<&Point>) -> Result<()>,
) -> Result<()> {
    register_font();
    let mut pixels = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut pixels, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
        let cases = cases(sweep);
        for (area, (map, preset)) in panels(&root, cases.len()).iter().zip(&cases) {
            let pts: Vec<&Point> = sweep
                .points
                .iter()
                .filter(|p| &p.map == map && &p.preset == preset)
                .collect();
            panel(area, map, preset, pts)?;
        }
        root.present().map_err(|e| plot_error(path, e))?;
    }
    save_png(path, pixels)
}

/// Error (relative RMSE against the reference) against GPU frame time: every SG setting,
/// the SG Pareto front, and each Monte Carlo strategy at each sample count; one panel per
/// case.
pub fn pareto(sweep: &Sweep, path: &Path) -> Result<()> {
    case_panels(sweep, path, |area, map, preset, pts| {
        let sg: Vec<&Point> = pts.iter().copied().filter(|p| p.method == "sg").collect();
        let mc: Vec<&Point> = pts
            .iter()
            .copied()
            .filter(|p| p.method == "monte-carlo")
            .collect();
        let xr = log_range(
            pts.iter()
                .flat_map(|p| [p.timing.frame_ms, p.timing.cached_frame_ms()]),
        );
        let yr = log_range(pts.iter().map(|p| p.error.relative_rmse));
        let mut chart = ChartBuilder::on(area)
            .caption(format!("{map} / {preset}"), (FONT, 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(xr.log_scale(), yr.log_scale())
            .map_err(|e| plot_error(path, e))?;
        chart
            .configure_mesh()
            .x_desc("GPU frame time (ms)")
            .y_desc("relative RMSE vs reference")
            .x_label_formatter(&millis)
            .y_label_formatter(&percent)
            .label_style((FONT, 14))
            .draw()
            .map_err(|e| plot_error(path, e))?;
        chart
            .draw_series(sg.iter().map(|p| {
                Circle::new(
                    (p.timing.frame_ms, p.error.relative_rmse),
                    4,
                    BLUE.mix(0.6).filled(),
                )
            }))
            .map_err(|e| plot_error(path, e))?
            .label("SG settings")
            .legend(|(x, y)| Circle::new((x, y), 4, BLUE.filled()));
        chart
            .draw_series(sg.iter().map(|p| {
                Circle::new(
                    (p.timing.cached_frame_ms(), p.error.relative_rmse),
                    4,
                    GREEN.mix(0.8).stroke_width(1),
                )
            }))
            .map_err(|e| plot_error(path, e))?
            .label("SG settings, fit and table cached")
            .legend(|(x, y)| Circle::new((x, y), 4, GREEN.stroke_width(1)));
        let front: Vec<(f64, f64)> = pareto_front(&sg)
            .into_iter()
            .map(|i| (sg[i].timing.frame_ms, sg[i].error.relative_rmse))
            .collect();
        chart
            .draw_series(LineSeries::new(front, BLUE.stroke_width(2)))
            .map_err(|e| plot_error(path, e))?
            .label("SG Pareto front")
            .legend(|(x, y)| PathElement::new(vec![(x - 10, y), (x + 10, y)], BLUE));
        if let Some(chosen) = sg.iter().find(|p| p.knob == "default") {
            chart
                .draw_series(std::iter::once(Cross::new(
                    (chosen.timing.frame_ms, chosen.error.relative_rmse),
                    8,
                    BLACK.stroke_width(2),
                )))
                .map_err(|e| plot_error(path, e))?
                .label("default setting (J 10, K 2 quadratic, 128x64)")
                .legend(|(x, y)| Cross::new((x, y), 6, BLACK));
        }
        for (sampling, color) in Sampling::ALL.into_iter().zip(STRATEGY_COLORS) {
            let mut mc_line: Vec<(f64, f64)> = mc
                .iter()
                .filter(|p| p.sampling == Some(sampling))
                .map(|p| (p.timing.frame_ms, p.error.relative_rmse))
                .collect();
            if mc_line.is_empty() {
                continue;
            }
            mc_line.sort_by(|a, b| a.0.total_cmp(&b.0));
            let label = format!("Monte Carlo ({sampling}), N = 1..");
            legend_line(&mut chart, &mc_line, color, label, path)?;
            chart
                .draw_series(
                    mc_line
                        .iter()
                        .map(|&(x, y)| TriangleMarker::new((x, y), 5, color.filled())),
                )
                .map_err(|e| plot_error(path, e))?;
        }
        draw_legend(&mut chart, path)?;
        Ok(())
    })
}

/// Error against one knob's values (SG: total, fit and integration error; Monte Carlo: the
/// error of each strategy), one panel per case.
pub fn knob(sweep: &Sweep, knob: &str, path: &Path) -> Result<()> {
    case_panels(sweep, path, |area, map, preset, mut pts| {
        pts.retain(|p| p.knob == knob);
        if pts.is_empty() {
            return Ok(());
        }
        let mut labels: Vec<String> = Vec::new();
        for p in &pts {
            if !labels.contains(&p.value) {
                labels.push(p.value.clone());
            }
        }
        let at = |p: &Point| labels.iter().position(|v| v == &p.value).unwrap_or(0);
        // Monte Carlo points: one series per strategy over the sample counts.
        let strategies: Vec<(String, RGBColor, Vec<Option<f64>>)> = Sampling::ALL
            .into_iter()
            .zip(STRATEGY_COLORS)
            .filter_map(|(sampling, color)| {
                let mut values = vec![None; labels.len()];
                for p in pts.iter().filter(|p| p.sampling == Some(sampling)) {
                    values[at(p)] = Some(p.error.relative_rmse);
                }
                values.iter().any(Option::is_some).then(|| {
                    (
                        format!("Monte Carlo ({sampling}) vs reference"),
                        color,
                        values,
                    )
                })
            })
            .collect();
        let mut series: Vec<(String, RGBColor, Vec<Option<f64>>)> = vec![
            (
                "total (SG vs reference)".into(),
                BLACK,
                sg_series(&pts, &labels, |p| Some(p.error)),
            ),
            (
                "fit (SG-reference vs reference)".into(),
                BLUE,
                sg_series(&pts, &labels, |p| p.fit_error),
            ),
            (
                "integration (SG vs SG-reference)".into(),
                RED,
                sg_series(&pts, &labels, |p| p.integration_error),
            ),
        ];
        series.extend(strategies);
        let yr = log_range(series.iter().flat_map(|s| s.2.iter().flatten().copied()));
        let n = labels.len();
        let mut chart = ChartBuilder::on(area)
            .caption(format!("{map} / {preset}: {knob}"), (FONT, 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), yr.log_scale())
            .map_err(|e| plot_error(path, e))?;
        let formatter = |x: &f64| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < labels.len() {
                labels[i as usize].clone()
            } else {
                String::new()
            }
        };
        chart
            .configure_mesh()
            .x_desc(knob)
            .y_desc("relative RMSE")
            .y_label_formatter(&percent)
            .x_labels(n.max(2) * 4)
            .x_label_formatter(&formatter)
            .label_style((FONT, 14))
            .draw()
            .map_err(|e| plot_error(path, e))?;
        for (name, color, values) in &series {
            let line: Vec<(f64, f64)> = values
                .iter()
                .enumerate()
                .filter_map(|(i, v)| v.filter(|v| *v > 0.0).map(|v| (i as f64, v)))
                .collect();
            if line.is_empty() {
                continue;
            }
            let c = *color;
            legend_line(&mut chart, &line, c, name.clone(), path)?;
            chart
                .draw_series(line.iter().map(|&p| Circle::new(p, 4, c.filled())))
                .map_err(|e| plot_error(path, e))?;
        }
        draw_legend(&mut chart, path)?;
        Ok(())
    })
}

/// One error of the SG points per value label (None where a value has no SG point).
fn sg_series(
    pts: &[&Point],
    labels: &[String],
    error: impl Fn(&Point) -> Option<crate::accuracy::ErrorStats>,
) -> Vec<Option<f64>> {
    let mut values = vec![None; labels.len()];
    for p in pts.iter().filter(|p| p.sampling.is_none()) {
        if let Some(i) = labels.iter().position(|v| v == &p.value) {
            values[i] = error(p).map(|e| e.relative_rmse);
        }
    }
    values
}

/// Writes `pareto.png` and one `knob-<name>.png` per knob of the sweep into `dir`;
/// returns the files written.
pub fn all(sweep: &Sweep, dir: &Path) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    let p = dir.join("pareto.png");
    pareto(sweep, &p)?;
    written.push(p);
    let mut knobs: Vec<String> = Vec::new();
    for p in &sweep.points {
        if p.knob != "default" && !knobs.contains(&p.knob) {
            knobs.push(p.knob.clone());
        }
    }
    for k in knobs {
        let p = dir.join(format!("knob-{k}.png"));
        knob(sweep, &k, &p)?;
        written.push(p);
    }
    Ok(written)
}
