//! The diff images of `sgcloth compare --diff`: the per-pixel relative error as a heat map
//! with a labelled colour bar, and the two images in display space beside it; and the font
//! the plots share.

use std::path::Path;

use super::{check_comparable, finite, relative_error_map, Image, Report};
use crate::error::{Error, Result};
use crate::output;

/// The family the bundled DejaVu Sans is registered under.
pub(crate) const FONT: &str = "sans-serif";

/// Registers the bundled DejaVu Sans as [`FONT`] (once per process).
pub(crate) fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The bundled DejaVu Sans is a valid font; a failure would only lose the labels.
        let _ = plotters::style::register_font(
            FONT,
            plotters::style::FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

/// Decades of per-pixel relative error the heat map spans: 1e-4 (black end) to 1 (bright end).
const HEAT_DECADES: (f64, f64) = (-4.0, 0.0);

/// Colour of a per-pixel relative error on the heat map: the magma colour map over
/// log10(error) in [`HEAT_DECADES`] (clamped at both ends).
fn heat_colour(lut: &[u8], error: f64) -> [u8; 3] {
    let (lo, hi) = HEAT_DECADES;
    let t = ((error.max(1e-30).log10() - lo) / (hi - lo)).clamp(0.0, 1.0);
    let n = lut.len() / 3;
    let i = ((t * (n - 1) as f64).round() as usize).min(n - 1);
    [lut[3 * i], lut[3 * i + 1], lut[3 * i + 2]]
}

/// Paths of the diff image's companions: `DIFF-actual.png` and `DIFF-expected.png` beside it.
pub fn diff_companions(diff: &Path) -> (std::path::PathBuf, std::path::PathBuf) {
    let stem = diff
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "diff".into());
    (
        diff.with_file_name(format!("{stem}-actual.png")),
        diff.with_file_name(format!("{stem}-expected.png")),
    )
}

/// Writes, all or nothing, the heat map of the per-pixel relative error at `diff` (a PNG with
/// a labelled colour bar; pixels covered by neither image are dark grey, pixels covered by
/// only one cyan, non-finite ones green) and the two images in display space beside it
/// ([`diff_companions`]).
pub fn write_diff(
    diff: &Path,
    actual: &Image,
    expected: &Image,
    report: &Report,
    floor: f64,
) -> Result<()> {
    check_comparable(actual, expected)?;
    output::check_extension(diff, "png", "diff path", "must end in .png")?;
    let (w, h) = (actual.width as usize, actual.height as usize);
    let errors = relative_error_map(&actual.rgba, &expected.rgba, floor);
    let lut = nv_flip::magma_lut().to_vec();
    // Small images are enlarged by whole pixels, up to 256 high and 1024 wide.
    let scale = (256 / h.max(1)).min(1024 / w.max(1)).max(1);
    let (map_w, map_h) = (w * scale, h * scale);
    let bar_w = 150;
    let (canvas_w, canvas_h) = (map_w + bar_w, map_h.max(256));
    let mut pixels = vec![255u8; canvas_w * canvas_h * 3];
    let mut put = |x: usize, y: usize, c: [u8; 3]| {
        let i = 3 * (y * canvas_w + x);
        pixels[i..i + 3].copy_from_slice(&c);
    };
    for y in 0..map_h {
        for x in 0..map_w {
            let k = (y / scale) * w + x / scale;
            let (a, e) = (&actual.rgba[k], &expected.rgba[k]);
            let c = match errors[k] {
                _ if !finite(a) || !finite(e) => [0, 255, 0],
                _ if (a[3] > 0.0) != (e[3] > 0.0) => [0, 200, 255],
                Some(err) => heat_colour(&lut, err),
                None => [48, 48, 48],
            };
            put(x, y, c);
        }
    }
    // The colour bar: bright (1) at the top, dark (1e-4) at the bottom.
    let (bar_x, bar_top, bar_bottom) = (map_w + 16, 34, canvas_h - 12);
    for y in bar_top..bar_bottom {
        let t = 1.0 - (y - bar_top) as f64 / (bar_bottom - bar_top - 1) as f64;
        let e = 10f64.powf(HEAT_DECADES.0 + t * (HEAT_DECADES.1 - HEAT_DECADES.0));
        for x in bar_x..bar_x + 24 {
            put(x, y, heat_colour(&lut, e));
        }
    }
    {
        use plotters::prelude::*;
        register_font();
        let root = BitMapBackend::with_buffer(&mut pixels, (canvas_w as u32, canvas_h as u32))
            .into_drawing_area();
        let style = (FONT, 13).into_font().color(&BLACK);
        let decades = (HEAT_DECADES.1 - HEAT_DECADES.0) as usize;
        for d in 0..=decades {
            let t = d as f64 / decades as f64;
            let y = bar_bottom as f64 - 1.0 - t * (bar_bottom - bar_top - 1) as f64;
            let label = format!("1e{}", HEAT_DECADES.0 as i32 + d as i32);
            root.draw_text(&label, &style, ((bar_x + 30) as i32, y as i32 - 6))
                .map_err(|e| Error::file(diff, format!("cannot draw the colour bar: {e}")))?;
        }
        root.draw_text("rel. error", &style, ((bar_x - 4) as i32, 8))
            .map_err(|e| Error::file(diff, format!("cannot draw the colour bar: {e}")))?;
        root.present()
            .map_err(|e| Error::file(diff, format!("cannot draw the colour bar: {e}")))?;
    }
    let heat = output::encode_png_rgb8(diff, canvas_w as u32, canvas_h as u32, &pixels)?;
    let (actual_path, expected_path) = diff_companions(diff);
    let a = output::encode_png_rgb8(
        &actual_path,
        actual.width,
        actual.height,
        &actual.display_rgb8(report.exposure),
    )?;
    let e = output::encode_png_rgb8(
        &expected_path,
        expected.width,
        expected.height,
        &expected.display_rgb8(report.exposure),
    )?;
    output::write_files_atomically(&[(diff, &heat), (&actual_path, &a), (&expected_path, &e)])
}
