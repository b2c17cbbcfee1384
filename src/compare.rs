//! Image comparison for image tests: the metrics of `sgcloth compare`, of the golden test and
//! of the accuracy sweep ([`crate::accuracy::compare`]), defined once here.
//!
//! Both images are RGBA with A the coverage (EXR renders: linear radiance; PNG: display values
//! in [0, 1], A from the PNG's alpha). The *expected* image decides which pixels count:
//! a pixel is **covered** when its expected A > 0. Pixels with a NaN or infinite component in
//! either image are counted and left out of every metric. Per pixel, with `a` the actual and
//! `b` the expected RGB (vector norms over the three channels):
//!
//! - `rel-rmse`: `sqrt(Σ |a - b|² / Σ |b|²)` over covered pixels;
//! - `mean-rel`: the mean over covered pixels of `|a - b| / max(|b|, floor · mean |b|)`, the
//!   floor (a fraction of the mean, 0.01 by default) keeping near-black pixels from
//!   dominating;
//! - `p99`: that per-pixel relative error at its 99th percentile (the worst 1% exceed it);
//! - `max-rel`: its maximum (the single worst pixel);
//! - `max-abs`: the largest `|a_c - b_c|` over covered pixels and the channels R, G, B;
//! - `flip`: the mean of NVIDIA's FLIP error map (LDR-FLIP, 67 pixels per degree) over all
//!   pixels of the two images in display space (EXR: tone mapped as `render` writes its PNG,
//!   one exposure for both; PNG: as stored).
//!
//! Coverage mismatches (pixels covered in one image and not the other) are counted apart.

use std::path::{Path, PathBuf};

use clap::Args;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::output;

mod diff;
pub use diff::{diff_companions, write_diff};
pub(crate) use diff::{register_font, FONT};

/// Where an image's values live.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Space {
    /// Linear radiance (EXR).
    Linear,
    /// Display values in [0, 1], sRGB-encoded (8-bit PNG).
    Display,
}

/// An image to compare: `width * height` RGBA pixels, row 0 at the top, A the coverage.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// The pixels.
    pub rgba: Vec<[f32; 4]>,
    /// Linear or display values.
    pub space: Space,
}

impl Image {
    /// Loads an EXR (`R G B`, and `A` or full coverage) or an 8-bit PNG (RGB or RGBA, in
    /// display space), by extension.
    pub fn load(path: &Path) -> Result<Image> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase());
        match ext.as_deref() {
            Some("exr") => {
                let (width, height, rgba) = output::read_exr_rgba(path)?;
                Ok(Image {
                    width,
                    height,
                    rgba,
                    space: Space::Linear,
                })
            }
            Some("png") => {
                if let Err(e) = std::fs::metadata(path) {
                    return Err(Error::io(path, e));
                }
                let decoded = image::open(path)
                    .map_err(|e| Error::file(path, format!("not a readable PNG: {e}")))?;
                let rgba8 = decoded.to_rgba8();
                let rgba = rgba8
                    .pixels()
                    .map(|p| p.0.map(|c| c as f32 / 255.0))
                    .collect();
                Ok(Image {
                    width: rgba8.width(),
                    height: rgba8.height(),
                    rgba,
                    space: Space::Display,
                })
            }
            _ => Err(Error::file(
                path,
                "expected an .exr (linear) or .png (display) image",
            )),
        }
    }

    /// The image as 8-bit sRGB RGB for viewing and FLIP: EXRs tone mapped with `exposure`
    /// ([`output::tonemap_pixel`], as `render` writes its PNG), PNGs as stored.
    pub fn display_rgb8(&self, exposure: f32) -> Vec<u8> {
        match self.space {
            Space::Linear => self
                .rgba
                .iter()
                .flat_map(|&p| {
                    let t = output::tonemap_pixel(p, exposure);
                    [t[0], t[1], t[2]]
                })
                .collect(),
            Space::Display => self
                .rgba
                .iter()
                .flat_map(|p| [p[0], p[1], p[2]].map(output::to_u8))
                .collect(),
        }
    }
}

/// A metric, by its command-line name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub enum Metric {
    /// Relative RMSE.
    #[serde(rename = "rel-rmse")]
    RelRmse,
    /// Mean per-pixel relative error (with the floor).
    #[serde(rename = "mean-rel")]
    MeanRel,
    /// 99th percentile of the per-pixel relative error.
    #[serde(rename = "p99")]
    P99,
    /// Largest per-pixel relative error.
    #[serde(rename = "max-rel")]
    MaxRel,
    /// Largest absolute channel difference.
    #[serde(rename = "max-abs")]
    MaxAbs,
    /// Mean FLIP error in display space.
    #[serde(rename = "flip")]
    Flip,
}

impl Metric {
    /// Every metric, in report order.
    pub const ALL: [Metric; 6] = [
        Metric::RelRmse,
        Metric::MeanRel,
        Metric::P99,
        Metric::MaxRel,
        Metric::MaxAbs,
        Metric::Flip,
    ];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            Metric::RelRmse => "rel-rmse",
            Metric::MeanRel => "mean-rel",
            Metric::P99 => "p99",
            Metric::MaxRel => "max-rel",
            Metric::MaxAbs => "max-abs",
            Metric::Flip => "flip",
        }
    }

    /// The metric of a command-line name.
    pub fn parse(name: &str) -> Result<Metric> {
        Metric::ALL
            .into_iter()
            .find(|m| m.name() == name)
            .ok_or_else(|| {
                let names: Vec<&str> = Metric::ALL.iter().map(|m| m.name()).collect();
                Error::param(
                    "metric",
                    name,
                    format!("expected one of {}", names.join(", ")),
                )
            })
    }
}

/// How to compare.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// Floor of the per-pixel relative error's denominator, as a fraction of the mean
    /// expected pixel norm (the accuracy sweep's 0.01 by default).
    pub floor: f64,
    /// Exposure of the tone mapping of EXR inputs for FLIP and the diff images; `None`: the
    /// expected image's automatic exposure ([`output::auto_exposure`]), used for both.
    pub exposure: Option<f32>,
    /// Compute FLIP (it costs more than every other metric together).
    pub flip: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            floor: 0.01,
            exposure: None,
            flip: true,
        }
    }
}

/// The per-pixel statistics of one comparison (no FLIP): the one definition the sweep, the
/// golden test and `sgcloth compare` share.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Stats {
    /// Covered pixels with finite values in both images (what the metrics are over).
    pub covered: usize,
    /// Covered pixels with a NaN or infinite component in either image (left out).
    pub covered_nonfinite: usize,
    /// Relative RMSE.
    pub rel_rmse: f64,
    /// Mean per-pixel relative error.
    pub mean_rel: f64,
    /// 99th percentile of the per-pixel relative error.
    pub p99: f64,
    /// Largest per-pixel relative error.
    pub max_rel: f64,
    /// Largest absolute channel difference.
    pub max_abs: f64,
}

fn norm3(p: [f64; 3]) -> f64 {
    (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()
}

fn finite(p: &[f32; 4]) -> bool {
    p.iter().all(|c| c.is_finite())
}

/// Whether a pixel counts in the metrics: covered by the expected image, finite in both.
fn is_counted(a: &[f32; 4], b: &[f32; 4]) -> bool {
    b[3] > 0.0 && finite(a) && finite(b)
}

/// Per-pixel errors of `actual` against `expected` (equal lengths are the caller's check);
/// `floor` as in [`Options::floor`]. No covered pixel gives all zeros.
pub fn stats(actual: &[[f32; 4]], expected: &[[f32; 4]], floor: f64) -> Stats {
    let covered_nonfinite = actual
        .iter()
        .zip(expected)
        .filter(|(a, b)| b[3] > 0.0 && !is_counted(a, b))
        .count();
    let mut rel: Vec<f64> = relative_error_map(actual, expected, floor)
        .into_iter()
        .flatten()
        .collect();
    if rel.is_empty() {
        return Stats {
            covered_nonfinite,
            ..Stats::default()
        };
    }
    let (mut num, mut den, mut max_abs) = (0.0, 0.0, 0.0f64);
    for (a, b) in counted(actual, expected) {
        let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        num += norm3(d).powi(2);
        den += norm3(b).powi(2);
        max_abs = d.iter().fold(max_abs, |m, x| m.max(x.abs()));
    }
    let mean_rel = rel.iter().sum::<f64>() / rel.len() as f64;
    rel.sort_by(f64::total_cmp);
    let at = ((0.99 * (rel.len() - 1) as f64).round() as usize).min(rel.len() - 1);
    Stats {
        covered: rel.len(),
        covered_nonfinite,
        rel_rmse: if den > 0.0 {
            (num / den).sqrt()
        } else if num > 0.0 {
            f64::INFINITY
        } else {
            0.0
        },
        mean_rel,
        p99: rel[at],
        max_rel: rel[rel.len() - 1],
        max_abs,
    }
}

/// The RGB of the pixels every metric counts (covered by `expected`, finite in both), in f64.
fn counted<'a>(
    actual: &'a [[f32; 4]],
    expected: &'a [[f32; 4]],
) -> impl Iterator<Item = ([f64; 3], [f64; 3])> + 'a {
    actual
        .iter()
        .zip(expected)
        .filter(|(a, b)| is_counted(a, b))
        .map(|(a, b)| {
            (
                [0, 1, 2].map(|c| a[c] as f64),
                [0, 1, 2].map(|c| b[c] as f64),
            )
        })
}

/// The per-pixel relative error of every pixel, `|a - b| / max(|b|, floor · mean |b|)` over
/// the counted pixels, `None` where a pixel is not counted (not covered or not finite): the
/// one definition behind `mean-rel`, `p99`, `max-rel` and the diff image.
pub fn relative_error_map(
    actual: &[[f32; 4]],
    expected: &[[f32; 4]],
    floor: f64,
) -> Vec<Option<f64>> {
    let (sum, n) =
        counted(actual, expected).fold((0.0, 0usize), |(s, n), (_, b)| (s + norm3(b), n + 1));
    let floor = (floor * sum / n.max(1) as f64).max(f64::MIN_POSITIVE);
    actual
        .iter()
        .zip(expected)
        .map(|(a, b)| {
            is_counted(a, b).then(|| {
                let d = [0, 1, 2].map(|c| a[c] as f64 - b[c] as f64);
                norm3(d) / norm3([0, 1, 2].map(|c| b[c] as f64)).max(floor)
            })
        })
        .collect()
}

/// Everything `sgcloth compare` reports.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Linear (EXR) or display (PNG) values.
    pub space: Space,
    /// The per-pixel metrics.
    pub stats: Stats,
    /// Mean FLIP error, when computed.
    pub flip: Option<f64>,
    /// Pixels of the actual image with a NaN or infinite component.
    pub nonfinite_actual: usize,
    /// Pixels of the expected image with a NaN or infinite component.
    pub nonfinite_expected: usize,
    /// Pixels covered (A > 0) in one image and not in the other.
    pub coverage_mismatches: usize,
    /// The exposure EXRs were tone mapped with for FLIP and the diff images.
    pub exposure: f32,
}

impl Report {
    /// The value of `metric` (`None`: FLIP was not computed).
    pub fn value(&self, metric: Metric) -> Option<f64> {
        match metric {
            Metric::RelRmse => Some(self.stats.rel_rmse),
            Metric::MeanRel => Some(self.stats.mean_rel),
            Metric::P99 => Some(self.stats.p99),
            Metric::MaxRel => Some(self.stats.max_rel),
            Metric::MaxAbs => Some(self.stats.max_abs),
            Metric::Flip => self.flip,
        }
    }
}

/// A limit on one metric: the comparison fails when the metric exceeds `max`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Limit {
    /// The metric.
    pub metric: Metric,
    /// Its largest accepted value.
    pub max: f64,
}

/// What a failure is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(into = "String")]
pub enum Check {
    /// Pixels with a NaN or infinite component (either image).
    NonFinite,
    /// Pixels covered in one image and not the other.
    Coverage,
    /// A metric over its limit.
    Metric(Metric),
}

impl Check {
    /// Its name in reports: a metric's name, `nonfinite` or `coverage`.
    pub fn name(self) -> &'static str {
        match self {
            Check::NonFinite => "nonfinite",
            Check::Coverage => "coverage",
            Check::Metric(m) => m.name(),
        }
    }
}

impl From<Check> for String {
    fn from(c: Check) -> String {
        c.name().to_string()
    }
}

/// Why a comparison failed.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Failure {
    /// What failed.
    pub what: Check,
    /// The measured value (a pixel count for `nonfinite` and `coverage`).
    pub value: f64,
    /// The limit it exceeded.
    pub max: f64,
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.what {
            Check::NonFinite => write!(f, "{} pixels are NaN or infinite", self.value),
            Check::Coverage => write!(
                f,
                "{} pixels are covered in one image and not in the other",
                self.value
            ),
            Check::Metric(m) if self.max > 0.0 => write!(
                f,
                "{} = {:.4e} exceeds its limit {:.4e} by {:.2}x",
                m.name(),
                self.value,
                self.max,
                self.value / self.max
            ),
            Check::Metric(m) => write!(f, "{} = {:.4e} exceeds its limit 0", m.name(), self.value),
        }
    }
}

impl Report {
    /// What fails against `limits`. Non-finite pixels (in either image) and coverage
    /// mismatches always fail: an image test must not pass on a NaN or a changed silhouette.
    pub fn failures(&self, limits: &[Limit]) -> Vec<Failure> {
        let mut out = Vec::new();
        let nonfinite = self.nonfinite_actual + self.nonfinite_expected;
        if nonfinite > 0 {
            out.push(Failure {
                what: Check::NonFinite,
                value: nonfinite as f64,
                max: 0.0,
            });
        }
        if self.coverage_mismatches > 0 {
            out.push(Failure {
                what: Check::Coverage,
                value: self.coverage_mismatches as f64,
                max: 0.0,
            });
        }
        for limit in limits {
            // NaN compares false: a metric that is NaN (or not computed) fails too.
            let value = self.value(limit.metric).unwrap_or(f64::NAN);
            if value.is_nan() || value > limit.max {
                out.push(Failure {
                    what: Check::Metric(limit.metric),
                    value,
                    max: limit.max,
                });
            }
        }
        out
    }
}

/// Checks that two images can be compared: same size, same space.
fn check_comparable(actual: &Image, expected: &Image) -> Result<()> {
    if (actual.width, actual.height) != (expected.width, expected.height) {
        return Err(Error::param(
            "image size",
            format!("{}x{}", actual.width, actual.height),
            format!(
                "the actual image is {}x{} and the expected image {}x{}: sizes differ",
                actual.width, actual.height, expected.width, expected.height
            ),
        ));
    }
    if actual.space != expected.space {
        let kind = |s: Space| match s {
            Space::Linear => "an EXR (linear radiance)",
            Space::Display => "a PNG (display space)",
        };
        return Err(Error::usage(format!(
            "the actual image is {} and the expected image {}: compare an EXR with an EXR or \
             a PNG with a PNG",
            kind(actual.space),
            kind(expected.space)
        )));
    }
    let n = actual.width as usize * actual.height as usize;
    if actual.rgba.len() != n || expected.rgba.len() != n {
        return Err(Error::param(
            "pixels",
            actual.rgba.len(),
            format!("expected {n} pixels in each image"),
        ));
    }
    Ok(())
}

/// The tone-mapping exposure of a comparison: `options.exposure`, else the expected image's
/// automatic exposure (EXR) or 1 (PNG, unused).
fn exposure(expected: &Image, options: &Options) -> f32 {
    match (expected.space, options.exposure) {
        (_, Some(e)) => e,
        (Space::Linear, None) => output::auto_exposure(&expected.rgba),
        (Space::Display, None) => 1.0,
    }
}

/// Compares `actual` with `expected`. Fails (bad input) when sizes or kinds differ or the
/// options are out of range.
pub fn compare(actual: &Image, expected: &Image, options: &Options) -> Result<Report> {
    check_comparable(actual, expected)?;
    if !(options.floor.is_finite() && options.floor >= 0.0) {
        return Err(Error::param(
            "floor",
            options.floor,
            "must be finite and >= 0",
        ));
    }
    if let Some(e) = options.exposure {
        if !(e.is_finite() && e > 0.0) {
            return Err(Error::param("exposure", e, "must be finite and > 0"));
        }
    }
    let exposure = exposure(expected, options);
    let flip = options.flip.then(|| {
        let (w, h) = (actual.width, actual.height);
        let reference = nv_flip::FlipImageRgb8::with_data(w, h, &expected.display_rgb8(exposure));
        let test = nv_flip::FlipImageRgb8::with_data(w, h, &actual.display_rgb8(exposure));
        let map = nv_flip::flip(reference, test, nv_flip::DEFAULT_PIXELS_PER_DEGREE);
        let values = map.to_vec();
        values.iter().map(|&v| v as f64).sum::<f64>() / values.len().max(1) as f64
    });
    let covered = |p: &[f32; 4]| p[3] > 0.0;
    Ok(Report {
        width: actual.width,
        height: actual.height,
        space: actual.space,
        stats: stats(&actual.rgba, &expected.rgba, options.floor),
        flip,
        nonfinite_actual: actual.rgba.iter().filter(|p| !finite(p)).count(),
        nonfinite_expected: expected.rgba.iter().filter(|p| !finite(p)).count(),
        coverage_mismatches: actual
            .rgba
            .iter()
            .zip(&expected.rgba)
            .filter(|(a, b)| covered(a) != covered(b))
            .count(),
        exposure,
    })
}

/// What `sgcloth compare` printed: the report (standard output) and the failures (standard
/// error, one line each); it passes when there are none.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The text or JSON report.
    pub report: String,
    /// What exceeded its limit.
    pub failures: Vec<Failure>,
}

/// `sgcloth compare`.
#[derive(Args)]
pub struct CompareArgs {
    /// The image under test: .exr (linear; A is coverage) or .png (display space).
    pub actual: PathBuf,
    /// The expected image: same size and kind. Its coverage (A > 0) decides which pixels
    /// count.
    pub expected: PathBuf,
    /// A metric to report (repeatable; default: all): rel-rmse, mean-rel, p99, max-rel,
    /// max-abs, flip. Definitions: docs/ci.md.
    #[arg(long = "metric", value_name = "NAME")]
    pub metrics: Vec<String>,
    /// The limit of the metric at the same position: the first --max goes with the first
    /// --metric, and so on (repeatable; a metric without one is only reported).
    #[arg(long = "max", value_name = "VALUE", allow_hyphen_values = true)]
    pub maxes: Vec<f64>,
    /// Floor of the per-pixel relative error's denominator, as a fraction of the mean
    /// expected pixel (as in bench accuracy).
    #[arg(
        long,
        value_name = "F",
        default_value_t = 0.01,
        allow_hyphen_values = true
    )]
    pub floor: f64,
    /// Exposure of the tone mapping of EXRs for FLIP and the diff images, or `auto` (from
    /// the expected image, as `render` picks it; one exposure for both). PNGs are used as
    /// stored.
    #[arg(
        long,
        value_name = "F|auto",
        default_value = "auto",
        allow_hyphen_values = true
    )]
    pub exposure: String,
    /// Write a heat map of the per-pixel relative error (PNG with a colour bar) here, and
    /// the two images in display space beside it (DIFF-actual.png, DIFF-expected.png).
    #[arg(long, value_name = "DIFF.png")]
    pub diff: Option<PathBuf>,
    /// Print the report as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `sgcloth compare`: checks the metric names and limits (each `--max` goes with the
/// `--metric` at its position; no metric: all, only reported), loads both images, compares
/// them, writes the diff images when asked for (never over an input), and reports as text or
/// JSON.
pub fn run(args: &CompareArgs) -> Result<Outcome> {
    let mut metrics = args
        .metrics
        .iter()
        .map(|m| Metric::parse(m))
        .collect::<Result<Vec<_>>>()?;
    for (k, m) in metrics.iter().enumerate() {
        if metrics[..k].contains(m) {
            return Err(Error::usage(format!(
                "--metric {} is given twice",
                m.name()
            )));
        }
    }
    if args.maxes.len() > metrics.len() {
        return Err(Error::usage(format!(
            "{} --max values for {} --metric names: each --max goes with the --metric at its \
             position",
            args.maxes.len(),
            metrics.len()
        )));
    }
    let mut limits = Vec::new();
    for (&metric, &max) in metrics.iter().zip(&args.maxes) {
        if !(max.is_finite() && max >= 0.0) {
            return Err(Error::usage(format!(
                "invalid --max {max} for {}: must be finite and >= 0",
                metric.name()
            )));
        }
        limits.push(Limit { metric, max });
    }
    if metrics.is_empty() {
        metrics = Metric::ALL.to_vec();
    }
    let exposure = match output::Exposure::parse(&args.exposure)? {
        output::Exposure::Auto => None,
        output::Exposure::Fixed(e) => Some(e),
    };
    let options = Options {
        floor: args.floor,
        exposure,
        flip: metrics.contains(&Metric::Flip),
    };
    let companions = args.diff.as_deref().map(diff_companions);
    if let (Some(diff), Some((a, e))) = (&args.diff, &companions) {
        for out in [diff, a, e] {
            for input in [&args.actual, &args.expected] {
                if output::same_file(out, input) {
                    return Err(Error::usage(format!(
                        "--diff {} would overwrite the input {}",
                        diff.display(),
                        input.display()
                    )));
                }
            }
        }
    }
    let actual = Image::load(&args.actual)?;
    let expected = Image::load(&args.expected)?;
    let report = compare(&actual, &expected, &options)?;
    let failures = report.failures(&limits);
    if let Some(diff) = &args.diff {
        write_diff(diff, &actual, &expected, &report, args.floor)?;
    }
    let text = if args.json {
        let values: serde_json::Map<String, serde_json::Value> = metrics
            .iter()
            .map(|m| (m.name().to_string(), report.value(*m).into()))
            .collect();
        let json = serde_json::json!({
            "actual": args.actual.display().to_string(),
            "expected": args.expected.display().to_string(),
            "metrics": values,
            "report": report,
            "limits": limits,
            "failures": failures,
            "pass": failures.is_empty(),
        });
        serde_json::to_string_pretty(&json)
            .map_err(|e| Error::usage(format!("cannot serialise the report: {e}")))?
    } else {
        use std::fmt::Write as _;
        let mut t = String::new();
        let _ = write!(
            t,
            "{} against {}: {}x{}, {:?}, {} covered pixels",
            args.actual.display(),
            args.expected.display(),
            report.width,
            report.height,
            report.space,
            report.stats.covered
        );
        for m in &metrics {
            let value = report.value(*m).unwrap_or(f64::NAN);
            let verdict = match limits.iter().find(|l| l.metric == *m) {
                Some(l) if value <= l.max => format!("(max {:.4e}) ok", l.max),
                Some(l) => format!("(max {:.4e}) FAIL", l.max),
                None => String::new(),
            };
            let _ = write!(t, "\n  {:<9} {value:>12.4e}  {verdict}", m.name());
        }
        let _ = write!(
            t,
            "\n  non-finite pixels: {} actual, {} expected; coverage mismatches: {}",
            report.nonfinite_actual, report.nonfinite_expected, report.coverage_mismatches
        );
        if let (Some(diff), Some((a, e))) = (&args.diff, &companions) {
            let _ = write!(
                t,
                "\nwrote {}, {}, {}",
                diff.display(),
                a.display(),
                e.display()
            );
        }
        t
    };
    Ok(Outcome {
        report: text,
        failures,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(rgba: Vec<[f32; 4]>, width: u32) -> Image {
        let height = rgba.len() as u32 / width;
        Image {
            width,
            height,
            rgba,
            space: Space::Linear,
        }
    }

    #[test]
    fn identical_images_have_zero_error() {
        let a: Vec<[f32; 4]> = (0..64).map(|i| [i as f32, 1.0, 2.0, 1.0]).collect();
        let r = compare(&image(a.clone(), 8), &image(a, 8), &Options::default()).unwrap();
        for m in Metric::ALL {
            assert_eq!(r.value(m), Some(0.0), "{}", m.name());
        }
        assert_eq!(r.stats.covered, 64);
        assert_eq!((r.nonfinite_actual, r.coverage_mismatches), (0, 0));
    }

    #[test]
    fn a_constant_offset_has_known_errors() {
        // Expected (1, 2, 2) everywhere (norm 3); actual adds 0.1 to every channel:
        // |a - b| = 0.1 sqrt(3), so every relative error is 0.1 sqrt(3) / 3.
        let b = vec![[1.0f32, 2.0, 2.0, 1.0]; 100];
        let a = vec![[1.1f32, 2.1, 2.1, 1.0]; 100];
        let s = stats(&a, &b, 0.01);
        let want = 0.1 * 3f64.sqrt() / 3.0;
        for (name, v) in [
            ("rel-rmse", s.rel_rmse),
            ("mean-rel", s.mean_rel),
            ("p99", s.p99),
            ("max-rel", s.max_rel),
        ] {
            assert!((v - want).abs() < 1e-6, "{name}: {v} vs {want}");
        }
        assert!((s.max_abs - 0.1).abs() < 1e-6, "max-abs {}", s.max_abs);
    }

    #[test]
    fn a_single_bad_pixel_shows_in_max_but_not_in_p99() {
        // 1000 pixels of (1, 0, 0); one is 3: its relative error is 2, every other 0. The worst
        // 1% (the 990th of 1000 sorted) is 0; the mean is 2 / 1000; rel-rmse is
        // sqrt(4 / 1000).
        let b = vec![[1.0f32, 0.0, 0.0, 1.0]; 1000];
        let mut a = b.clone();
        a[417] = [3.0, 0.0, 0.0, 1.0];
        let s = stats(&a, &b, 0.01);
        assert_eq!(s.p99, 0.0);
        assert!((s.max_rel - 2.0).abs() < 1e-12, "{}", s.max_rel);
        assert!((s.max_abs - 2.0).abs() < 1e-12, "{}", s.max_abs);
        assert!((s.mean_rel - 0.002).abs() < 1e-12, "{}", s.mean_rel);
        assert!(
            (s.rel_rmse - (4.0f64 / 1000.0).sqrt()).abs() < 1e-12,
            "{}",
            s.rel_rmse
        );
    }

    #[test]
    fn the_floor_bounds_the_relative_error_of_dark_pixels() {
        // Mean expected norm (1 + 0) / 2 = 0.5; floor 0.01 -> 0.005. A black expected pixel off
        // by 0.01 has relative error 0.01 / 0.005 = 2.
        let b = vec![[1.0f32, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]];
        let a = vec![[1.0f32, 0.0, 0.0, 1.0], [0.01, 0.0, 0.0, 1.0]];
        let s = stats(&a, &b, 0.01);
        assert!((s.max_rel - 2.0).abs() < 1e-6, "{}", s.max_rel);
    }

    #[test]
    fn nan_pixels_are_counted_and_left_out() {
        let b = vec![[1.0f32, 1.0, 1.0, 1.0]; 16];
        let mut a = b.clone();
        a[3] = [f32::NAN, 1.0, 1.0, 1.0];
        a[5] = [1.0, f32::INFINITY, 1.0, 1.0];
        let r = compare(&image(a, 4), &image(b, 4), &Options::default()).unwrap();
        assert_eq!(r.nonfinite_actual, 2);
        assert_eq!(r.nonfinite_expected, 0);
        assert_eq!(r.stats.covered, 14);
        assert_eq!(r.stats.rel_rmse, 0.0);
        assert!(r.flip.is_some_and(f64::is_finite));
    }

    #[test]
    fn the_sweep_reports_a_nan_pixel_as_nan() {
        let b = vec![[1.0f32, 1.0, 1.0, 1.0]; 4];
        let mut a = b.clone();
        a[2][1] = f32::NAN;
        assert_eq!(stats(&a, &b, 0.01).covered_nonfinite, 1);
        let e = crate::accuracy::compare(&a, &b);
        assert!(e.relative_rmse.is_nan() && e.mean_relative.is_nan() && e.worst_1pct.is_nan());
    }

    #[test]
    fn only_pixels_the_expected_image_covers_count() {
        // The uncovered pixel differs wildly and does not count; it is a coverage mismatch.
        let b = vec![[1.0f32, 1.0, 1.0, 1.0], [0.0, 0.0, 0.0, 0.0]];
        let a = vec![[1.0f32, 1.0, 1.0, 1.0], [9.0, 9.0, 9.0, 1.0]];
        let r = compare(&image(a, 2), &image(b, 2), &Options::default()).unwrap();
        assert_eq!(r.stats.covered, 1);
        assert_eq!(r.stats.max_abs, 0.0);
        assert_eq!(r.coverage_mismatches, 1);
    }

    #[test]
    fn flip_sees_a_visible_change_and_not_an_identical_image() {
        let b: Vec<[f32; 4]> = (0..32 * 32)
            .map(|i| {
                let v = ((i % 32) as f32 / 31.0) * 0.8 + 0.1;
                [v, v, v, 1.0]
            })
            .collect();
        let mut a = b.clone();
        for p in a.iter_mut().skip(200).take(300) {
            *p = [1.0, 0.0, 0.0, 1.0];
        }
        let png = |rgba: Vec<[f32; 4]>| Image {
            width: 32,
            height: 32,
            rgba,
            space: Space::Display,
        };
        let same = compare(&png(b.clone()), &png(b.clone()), &Options::default()).unwrap();
        let changed = compare(&png(a), &png(b), &Options::default()).unwrap();
        assert_eq!(same.flip, Some(0.0));
        let f = changed.flip.unwrap();
        assert!(f > 0.05 && f < 1.0, "{f}");
    }

    #[test]
    fn sizes_and_kinds_must_match() {
        let a = image(vec![[0.0; 4]; 8], 4);
        let b = image(vec![[0.0; 4]; 8], 2);
        let e = compare(&a, &b, &Options::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("4x2") && e.contains("2x4"), "{e}");
        let mut c = a.clone();
        c.space = Space::Display;
        let e = compare(&a, &c, &Options::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("EXR") && e.contains("PNG"), "{e}");
        assert!(
            e.contains("actual image is an EXR") && !e.contains("Linear"),
            "{e}"
        );
    }

    #[test]
    fn metric_names_round_trip() {
        for m in Metric::ALL {
            assert_eq!(Metric::parse(m.name()).unwrap(), m);
        }
        let e = Metric::parse("psnr").unwrap_err().to_string();
        assert!(e.contains("psnr") && e.contains("rel-rmse"), "{e}");
    }
}
