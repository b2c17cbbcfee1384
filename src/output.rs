//! Writing results: files appear only when complete (docs/method.md §7, rendered images).
//!
//! A render is an EXR with `R G B` linear radiance and `A` coverage (f32, ZIP), and a PNG
//! beside it for viewing: `exposure * RGB`, tone mapped with Narkowicz's fit of the ACES
//! filmic curve, encoded with the sRGB OETF, 8 bits per channel, opaque (coverage stays in
//! the EXR's `A`; a viewing image shows the background the render drew).

use std::io::Write;
use std::path::{Path, PathBuf};

use exr::prelude::FlatSamples;
use image::ImageEncoder;

use crate::error::{Error, Result};
use crate::exrio;

/// Writes `bytes` to a temporary file beside `path`, then renames it into place, so a failure
/// never leaves a partial output file.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = stage(path, bytes)?;
    if let Err(e) = std::fs::rename(&tmp, path) {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(())
}

/// A temporary path in the same directory as `path` (same filesystem, so rename is atomic),
/// unique per call within the process (threads writing one target do not share it).
pub fn temp_beside(path: &Path) -> std::path::PathBuf {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.{}-{n}.partial", std::process::id()))
}

/// Writes and syncs `bytes` to [`temp_beside`]`(path)` and returns that temporary path; on
/// failure removes it and returns an error naming `path`.
fn stage(path: &Path, bytes: &[u8]) -> Result<PathBuf> {
    let tmp = temp_beside(path);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    Ok(tmp)
}

/// Checks that `rgba` holds `width * height` pixels.
fn check_pixels(width: u32, height: u32, rgba: &[[f32; 4]]) -> Result<()> {
    let expected = width as usize * height as usize;
    if rgba.len() != expected || expected == 0 {
        return Err(Error::param(
            "rgba",
            format!("{} pixels", rgba.len()),
            format!("expected {width}x{height} = {expected} (and at least 1) pixels"),
        ));
    }
    Ok(())
}

/// Checks that an exposure multiplier is finite and positive.
fn check_exposure(exposure: f32) -> Result<()> {
    if !(exposure.is_finite() && exposure > 0.0) {
        return Err(Error::param("exposure", exposure, "must be finite and > 0"));
    }
    Ok(())
}

/// The bytes of an f32 `R G B A` EXR file.
fn encode_exr_rgba(path: &Path, width: u32, height: u32, rgba: &[[f32; 4]]) -> Result<Vec<u8>> {
    check_pixels(width, height, rgba)?;
    let channel = |c: usize| FlatSamples::F32(rgba.iter().map(|p| p[c]).collect());
    exrio::encode(
        path,
        width as usize,
        height as usize,
        vec![
            ("R", channel(0)),
            ("G", channel(1)),
            ("B", channel(2)),
            ("A", channel(3)),
        ],
    )
}

/// Writes `width x height` pixels (row-major, row 0 at the top) as an EXR with f32 channels
/// `R G B A`, linear, atomically.
pub fn write_exr_rgba(path: &Path, width: u32, height: u32, rgba: &[[f32; 4]]) -> Result<()> {
    let bytes = encode_exr_rgba(path, width, height, rgba)?;
    write_atomically(path, &bytes)
}

/// Narkowicz's fit of the ACES filmic tone curve, `x (2.51 x + 0.03) / (x (2.43 x + 0.59) +
/// 0.14)` clamped to [0, 1] (K. Narkowicz, "ACES Filmic Tone Mapping Curve", 2016). The fit
/// already includes ACES's 0.6 exposure. NaN and negative inputs give 0, `+inf` gives 1.
pub fn aces_narkowicz(x: f32) -> f32 {
    if x.is_nan() {
        return 0.0;
    }
    // Above 1e6 the curve is 1 to f32 precision; the bound keeps `x * x` finite.
    let x = x.clamp(0.0, 1e6);
    ((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14)).clamp(0.0, 1.0)
}

/// The sRGB opto-electronic transfer function (IEC 61966-2-1) on [0, 1].
pub fn srgb_oetf(x: f32) -> f32 {
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// A value in [0, 1] (NaN as 0) to 8 bits, rounded.
pub(crate) fn to_u8(x: f32) -> u8 {
    let x = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
    (x * 255.0).round() as u8
}

/// One pixel for viewing: `srgb_oetf(aces_narkowicz(exposure * c))` for R, G, B (NaN as 0);
/// alpha is opaque (coverage lives in the EXR). RGB is not divided by alpha.
pub fn tonemap_pixel(rgba: [f32; 4], exposure: f32) -> [u8; 4] {
    let colour = |c: f32| {
        let c = if c.is_nan() { 0.0 } else { c };
        to_u8(srgb_oetf(aces_narkowicz(exposure * c)))
    };
    [colour(rgba[0]), colour(rgba[1]), colour(rgba[2]), 255]
}

/// The bytes of a tone-mapped 8-bit RGBA PNG file.
fn encode_png(
    path: &Path,
    width: u32,
    height: u32,
    rgba: &[[f32; 4]],
    exposure: f32,
) -> Result<Vec<u8>> {
    check_pixels(width, height, rgba)?;
    check_exposure(exposure)?;
    let pixels: Vec<u8> = rgba
        .iter()
        .flat_map(|&p| tonemap_pixel(p, exposure))
        .collect();
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new(&mut bytes)
        .write_image(&pixels, width, height, image::ExtendedColorType::Rgba8)
        .map_err(|e| Error::file(path, format!("could not encode PNG: {e}")))?;
    Ok(bytes)
}

/// Writes a tone-mapped 8-bit sRGB RGBA PNG of linear `rgba` (see [`tonemap_pixel`]),
/// atomically. `exposure` must be finite and positive.
pub fn write_png_tonemapped(
    path: &Path,
    width: u32,
    height: u32,
    rgba: &[[f32; 4]],
    exposure: f32,
) -> Result<()> {
    let bytes = encode_png(path, width, height, rgba, exposure)?;
    write_atomically(path, &bytes)
}

/// Fails with `name`, the path and `message` unless `path` ends in `.ext` (any case).
pub(crate) fn check_extension(path: &Path, ext: &str, name: &str, message: &str) -> Result<()> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case(ext))
    {
        return Ok(());
    }
    Err(Error::param(name, path.display(), message))
}

/// Writes several files all or nothing: every file is encoded by the caller and staged in a
/// temporary file beside its path first, then all are renamed into place. On error no partial
/// or temporary file is left, and files renamed before the failure are removed again, so no
/// file appears without the others (a file they replaced is then gone too: a failed rename
/// within one directory is rare, and keeping backups would double every write). The error
/// names the path that failed.
pub fn write_files_atomically(files: &[(&Path, &[u8])]) -> Result<()> {
    let mut staged: Vec<PathBuf> = Vec::with_capacity(files.len());
    for (path, bytes) in files {
        match stage(path, bytes) {
            Ok(tmp) => staged.push(tmp),
            Err(e) => {
                for tmp in &staged {
                    let _ = std::fs::remove_file(tmp);
                }
                return Err(e);
            }
        }
    }
    for (k, ((path, _), tmp)) in files.iter().zip(&staged).enumerate() {
        if let Err(e) = std::fs::rename(tmp, path) {
            for tmp in &staged[k..] {
                let _ = std::fs::remove_file(tmp);
            }
            for (done, _) in &files[..k] {
                let _ = std::fs::remove_file(done);
            }
            return Err(Error::io(*path, e));
        }
    }
    Ok(())
}

/// The bytes of an 8-bit RGB PNG of `pixels` (`width * height * 3` bytes, row 0 at the top).
pub fn encode_png_rgb8(path: &Path, width: u32, height: u32, pixels: &[u8]) -> Result<Vec<u8>> {
    if pixels.len() != width as usize * height as usize * 3 || pixels.is_empty() {
        return Err(Error::param(
            "pixels",
            pixels.len(),
            format!("expected {width}x{height}x3 bytes"),
        ));
    }
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new(&mut bytes)
        .write_image(pixels, width, height, image::ExtendedColorType::Rgb8)
        .map_err(|e| Error::file(path, format!("could not encode PNG: {e}")))?;
    Ok(bytes)
}

/// The exposure that `--exposure auto` picks: the median luminance of the covered pixels with
/// finite, positive luminance maps to 0.5 (before the tone curve); 1 when there are none.
pub fn auto_exposure(rgba: &[[f32; 4]]) -> f32 {
    let mut lum: Vec<f32> = rgba
        .iter()
        .filter(|p| p[3] > 0.0)
        .map(|p| 0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2])
        .filter(|l| l.is_finite() && *l > 0.0)
        .collect();
    if lum.is_empty() {
        return 1.0;
    }
    lum.sort_by(f32::total_cmp);
    let exposure = 0.5 / lum[lum.len() / 2];
    if exposure.is_finite() {
        exposure
    } else {
        1.0
    }
}

/// The PNG's exposure (the EXR is never scaled).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Exposure {
    /// A fixed multiplier, finite and > 0.
    Fixed(f32),
    /// [`auto_exposure`] of each image.
    Auto,
}

impl Exposure {
    /// Parses `--exposure`: a positive number or `auto`.
    pub fn parse(arg: &str) -> Result<Exposure> {
        if arg == "auto" {
            return Ok(Exposure::Auto);
        }
        match arg.parse::<f32>() {
            Ok(e) if e.is_finite() && e > 0.0 => Ok(Exposure::Fixed(e)),
            _ => Err(Error::usage(format!(
                "invalid --exposure {arg:?}: expected a positive number or auto"
            ))),
        }
    }

    /// The multiplier for `rgba`.
    pub fn for_image(self, rgba: &[[f32; 4]]) -> f32 {
        match self {
            Exposure::Fixed(e) => e,
            Exposure::Auto => auto_exposure(rgba),
        }
    }
}

/// Writes a render: the EXR at `exr_path` (which must end in `.exr`) and the tone-mapped PNG
/// beside it (same stem, `.png`); returns the PNG's path.
///
/// Both files are encoded first and written all or nothing ([`write_files_atomically`]): on
/// error neither a partial file nor a temporary one is left behind, and an EXR is not left
/// without its PNG. The error names the path that failed.
pub fn write_render(
    exr_path: &Path,
    width: u32,
    height: u32,
    rgba: &[[f32; 4]],
    exposure: f32,
) -> Result<PathBuf> {
    check_extension(
        exr_path,
        "exr",
        "output path",
        "must end in .exr (the PNG is written beside it)",
    )?;
    let png_path = exr_path.with_extension("png");
    let exr_bytes = encode_exr_rgba(exr_path, width, height, rgba)?;
    let png_bytes = encode_png(&png_path, width, height, rgba, exposure)?;
    write_files_atomically(&[(exr_path, &exr_bytes), (&png_path, &png_bytes)])?;
    Ok(png_path)
}

/// Reads an EXR's `R G B` and `A` (1 when absent) from the first layer that has `R G B`, as
/// `(width, height, pixels)`, row 0 at the top. For tests and golden comparisons.
pub fn read_exr_rgba(path: &Path) -> Result<(u32, u32, Vec<[f32; 4]>)> {
    let layers = exrio::read_layers(path, None)?;
    let found =
        layers
            .iter()
            .find_map(|l| match (l.channel("R"), l.channel("G"), l.channel("B")) {
                (Some(r), Some(g), Some(b)) => Some((l, [r, g, b])),
                _ => None,
            });
    let Some((layer, [r, g, b])) = found else {
        let found: Vec<String> = layers.iter().map(|l| l.channel_list()).collect();
        return Err(Error::file(
            path,
            format!("no R, G, B channels; channels found: {}", found.join("; ")),
        ));
    };
    let a = layer.channel("A");
    let pixels = (0..r.len())
        .map(|k| [r[k], g[k], b[k], a.map_or(1.0, |a| a[k])])
        .collect();
    // exr sizes are i32-bounded, so they fit in u32.
    Ok((layer.width as u32, layer.height as u32, pixels))
}

/// Whether the output path `out` names the existing file `input` (through any spelling).
pub fn same_file(out: &Path, input: &Path) -> bool {
    let dir = match out.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(d) => d,
        None => Path::new("."),
    };
    match (
        std::fs::canonicalize(input),
        std::fs::canonicalize(dir),
        out.file_name(),
    ) {
        (Ok(input), Ok(dir), Some(name)) => dir.join(name) == input,
        _ => out == input,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::TempDir;

    fn sample(width: u32, height: u32) -> Vec<[f32; 4]> {
        (0..width * height)
            .map(|k| {
                let x = k as f32 / 4.0;
                [x, 0.5 * x, 2.0, (k % 3) as f32 / 2.0]
            })
            .collect()
    }

    #[test]
    fn exr_rgba_round_trip() {
        let dir = TempDir::new("output_exr_round_trip");
        let path = dir.join("render.exr");
        let rgba = sample(7, 3);
        write_exr_rgba(&path, 7, 3, &rgba).unwrap();
        assert_eq!(read_exr_rgba(&path).unwrap(), (7, 3, rgba));
        assert_eq!(dir.entries(), vec!["render.exr".to_string()]);
    }

    #[test]
    fn wrong_pixel_count_is_an_error() {
        let dir = TempDir::new("output_wrong_count");
        let e = write_exr_rgba(&dir.join("x.exr"), 2, 2, &sample(3, 1)).unwrap_err();
        assert!(e.to_string().contains("2x2"), "{e}");
        assert!(dir.entries().is_empty());
    }

    #[test]
    fn tone_curve_end_points_and_hostile_values() {
        assert_eq!(aces_narkowicz(0.0), 0.0);
        assert_eq!(aces_narkowicz(-3.0), 0.0);
        assert_eq!(aces_narkowicz(f32::NAN), 0.0);
        assert_eq!(aces_narkowicz(f32::INFINITY), 1.0);
        assert_eq!(aces_narkowicz(1e30), 1.0);
        // x = 1: 2.54 / 3.16.
        assert!((aces_narkowicz(1.0) - 2.54 / 3.16).abs() < 1e-6);
        let mut previous = 0.0;
        for k in 1..1000 {
            let y = aces_narkowicz(k as f32 * 0.02);
            assert!(y >= previous, "not monotone at {}", k as f32 * 0.02);
            previous = y;
        }
        assert!((srgb_oetf(1.0) - 1.0).abs() < 1e-6);
        assert_eq!(srgb_oetf(0.0), 0.0);
        // The two pieces meet at the break point.
        let (below, above) = (srgb_oetf(0.003_130_8), srgb_oetf(0.003_130_9));
        assert!((above - below).abs() < 1e-5, "{below} {above}");
        assert_eq!(
            tonemap_pixel([f32::NAN, 0.0, f32::INFINITY, f32::NAN], 1.0),
            [0, 0, 255, 255]
        );
        assert_eq!(tonemap_pixel([0.0, 0.0, 0.0, 1.0], 1.0), [0, 0, 0, 255]);
    }

    #[test]
    fn write_render_writes_the_exr_and_the_png_beside_it() {
        let dir = TempDir::new("output_write_render");
        let exr_path = dir.join("shot.exr");
        let rgba = sample(4, 2);
        let png_path = write_render(&exr_path, 4, 2, &rgba, 1.5).unwrap();
        assert_eq!(png_path, dir.join("shot.png"));
        assert_eq!(
            dir.entries(),
            vec!["shot.exr".to_string(), "shot.png".to_string()]
        );
        assert_eq!(read_exr_rgba(&exr_path).unwrap(), (4, 2, rgba.clone()));
        let png = image::open(&png_path).unwrap().into_rgba8();
        assert_eq!(png.dimensions(), (4, 2));
        for (k, p) in png.pixels().enumerate() {
            assert_eq!(p.0, tonemap_pixel(rgba[k], 1.5), "pixel {k}");
        }
    }

    #[test]
    fn write_render_leaves_nothing_behind_on_error() {
        let dir = TempDir::new("output_write_render_error");
        // The directory does not exist: the error names the EXR, nothing is created.
        let exr_path = dir.join("no_such_dir").join("shot.exr");
        let e = write_render(&exr_path, 4, 2, &sample(4, 2), 1.0).unwrap_err();
        assert!(matches!(e, Error::Io { .. }), "{e:?}");
        assert!(e.to_string().contains("no_such_dir/shot.exr"), "{e}");
        assert!(dir.entries().is_empty(), "{:?}", dir.entries());

        // The PNG cannot be put in place (a directory has its name): the EXR is taken back.
        std::fs::create_dir(dir.join("blocked.png")).unwrap();
        let e = write_render(&dir.join("blocked.exr"), 4, 2, &sample(4, 2), 1.0).unwrap_err();
        assert!(e.to_string().contains("blocked.png"), "{e}");
        assert_eq!(dir.entries(), vec!["blocked.png".to_string()]);

        // Not an .exr path, and a bad exposure: refused before anything is written.
        assert!(write_render(&dir.join("shot.png"), 4, 2, &sample(4, 2), 1.0).is_err());
        assert!(write_render(&dir.join("shot.exr"), 4, 2, &sample(4, 2), f32::NAN).is_err());
        assert_eq!(dir.entries(), vec!["blocked.png".to_string()]);
    }
}
