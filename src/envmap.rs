//! Lat-long environment maps (docs/method.md §7): conventions, loading and sanitising.
//!
//! Texel `(i, j)`, column `i`, row `j` from the top: `u = (i + 0.5) / W`, `v = (j + 0.5) / H`,
//! `phi = 2 pi u`, `theta = pi v` (polar angle from +Y),
//! `d = (sin theta cos phi, cos theta, sin theta sin phi)`.
//!
//! [`load`] reads OpenEXR (any compression the `exr` crate decodes, DWA included; half, f32
//! or u32 channels) and Radiance `.hdr`, recognised by their content. The map must be
//! `W = 2H`, at least 2x1 and at most [`MAX_WIDTH`] x [`MAX_HEIGHT`]. Sanitising is deliberate
//! and reported in [`SanitizeReport`]:
//! - a texel with a negative finite channel (lossy DWA leaves small negatives) has those
//!   channels set to 0;
//! - a texel with a NaN or infinite channel is an error under [`NonFinitePolicy::Error`] (the
//!   default) or, under [`NonFinitePolicy::Replace`], is replaced as a whole by the mean of its
//!   finite 3x3 neighbours (after their negatives were clamped; columns wrap around in `phi`,
//!   rows stop at the poles), 0 if it has none.

use std::f64::consts::PI;
use std::fs::File;
use std::io::{BufReader, ErrorKind, Read};
use std::path::{Path, PathBuf};

use image::ImageDecoder;

use crate::error::{Error, Result};
use crate::exrio;

/// Largest accepted map width (columns).
pub const MAX_WIDTH: u32 = 16384;
/// Largest accepted map height (rows); `MAX_WIDTH = 2 MAX_HEIGHT`.
pub const MAX_HEIGHT: u32 = 8192;

/// Rec. 709 / sRGB luminance weights of linear R, G, B.
pub const LUMINANCE_709: [f64; 3] = [0.2126, 0.7152, 0.0722];

/// What to do with NaN and infinite texels when loading a map.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum NonFinitePolicy {
    /// Refuse the map, naming the count and the first offending texel.
    #[default]
    Error,
    /// Replace each such texel by the mean of its finite 3x3 neighbours (0 if none).
    Replace,
}

/// What sanitising found in a map's texels (counted per texel, not per channel).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SanitizeReport {
    /// Texels with a NaN channel (replaced; only non-zero under [`NonFinitePolicy::Replace`]).
    pub nan: usize,
    /// Texels with an infinite channel and no NaN one (replaced, as `nan`).
    pub inf: usize,
    /// Finite texels with a negative channel; those channels were set to 0.
    pub negative: usize,
    /// Most negative value seen (0 if none).
    pub most_negative: f32,
}

impl SanitizeReport {
    /// Whether sanitising changed nothing.
    pub fn is_clean(&self) -> bool {
        self.nan == 0 && self.inf == 0 && self.negative == 0
    }

    /// One line for the CLI saying what was changed, or `None` when nothing was.
    pub fn summary(&self) -> Option<String> {
        if self.is_clean() {
            return None;
        }
        let mut parts = Vec::new();
        if self.negative > 0 {
            parts.push(format!(
                "clamped {} with negative values to 0 (most negative {:e})",
                texels(self.negative),
                self.most_negative
            ));
        }
        if self.nan + self.inf > 0 {
            parts.push(format!(
                "replaced {} ({} NaN, {} Inf) by the mean of their finite neighbours (0 \
                 where none is finite)",
                texels(self.nan + self.inf).replace("texel", "non-finite texel"),
                self.nan,
                self.inf
            ));
        }
        Some(format!("sanitised: {}", parts.join("; ")))
    }
}

/// `1 texel`, `n texels`.
fn texels(n: usize) -> String {
    if n == 1 {
        "1 texel".into()
    } else {
        format!("{n} texels")
    }
}

/// A linear-radiance lat-long map, `width = 2 height`, rows from the top (+Y).
#[derive(Clone, Debug)]
pub struct EnvMap {
    /// Columns `W`.
    pub width: u32,
    /// Rows `H`.
    pub height: u32,
    /// Row-major RGB radiance, finite and >= 0.
    pub texels: Vec<[f32; 3]>,
    /// The file it came from (for messages); empty for generated maps.
    pub source: PathBuf,
    /// What sanitising changed.
    pub report: SanitizeReport,
}

impl EnvMap {
    /// Direction of the centre of texel `(i, j)`.
    pub fn direction(width: u32, height: u32, i: u32, j: u32) -> [f64; 3] {
        let phi = 2.0 * PI * (i as f64 + 0.5) / width as f64;
        let theta = PI * (j as f64 + 0.5) / height as f64;
        [
            theta.sin() * phi.cos(),
            theta.cos(),
            theta.sin() * phi.sin(),
        ]
    }

    /// Solid angle of a texel in row `j`: `(2 pi / W)(pi / H) sin(theta)`.
    pub fn solid_angle(width: u32, height: u32, j: u32) -> f64 {
        let theta = PI * (j as f64 + 0.5) / height as f64;
        (2.0 * PI / width as f64) * (PI / height as f64) * theta.sin()
    }

    /// The true solid angle of a texel in row `j`, `(2 pi / W)(cos theta_0 - cos theta_1)`
    /// over its rows' edges `theta_0 = pi j / H`, `theta_1 = pi (j + 1) / H`, computed as
    /// `(2 pi / W) 2 sin(theta) sin(pi / 2H)` (no cancellation). The midpoint
    /// [`EnvMap::solid_angle`] over this is the constant `(pi / 2H) / sin(pi / 2H)`.
    pub fn exact_solid_angle(width: u32, height: u32, j: u32) -> f64 {
        let theta = PI * (j as f64 + 0.5) / height as f64;
        (2.0 * PI / width as f64) * 2.0 * theta.sin() * (0.5 * PI / height as f64).sin()
    }

    /// The texel `(i, j)` whose lat-long cell holds the direction `d` (need not be unit):
    /// columns wrap (`phi = 2 pi` is column 0), rows clamp.
    pub fn texel_of(width: u32, height: u32, d: [f64; 3]) -> (u32, u32) {
        let theta = d[0].hypot(d[2]).atan2(d[1]);
        let mut phi = d[2].atan2(d[0]);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        let i = ((phi / (2.0 * PI) * width as f64) as u32) % width;
        let j = ((theta / PI * height as f64) as u32).min(height - 1);
        (i, j)
    }

    /// Continuous texel coordinates `(u, v)` in [0, 1) x [0, 1] of a unit direction.
    pub fn uv_of(d: [f64; 3]) -> (f64, f64) {
        let theta = d[1].clamp(-1.0, 1.0).acos();
        let mut phi = d[2].atan2(d[0]);
        if phi < 0.0 {
            phi += 2.0 * PI;
        }
        (phi / (2.0 * PI), theta / PI)
    }

    /// A constant map (white furnace and tests).
    pub fn constant(width: u32, height: u32, rgb: [f32; 3]) -> Self {
        EnvMap {
            width,
            height,
            texels: vec![rgb; (width * height) as usize],
            source: PathBuf::new(),
            report: SanitizeReport::default(),
        }
    }

    /// Nearest-neighbour enlargement by the smallest integer factor that makes the width at
    /// least `min_width`: the same piecewise-constant radiance on finer texels (a map's
    /// texels are patches of constant radiance, so a tiny map is fitted and integrated as
    /// such, not as a few point samples). Returns a copy when already wide enough.
    pub fn enlarge(&self, min_width: u32) -> EnvMap {
        if self.width >= min_width {
            return self.clone();
        }
        let f = min_width.div_ceil(self.width);
        let (w, h) = (self.width * f, self.height * f);
        let mut texels = Vec::with_capacity((w * h) as usize);
        for j in 0..h {
            for i in 0..w {
                texels.push(self.texel(i / f, j / f));
            }
        }
        EnvMap {
            width: w,
            height: h,
            texels,
            source: self.source.clone(),
            report: self.report.clone(),
        }
    }

    /// Texel `(i, j)`.
    pub fn texel(&self, i: u32, j: u32) -> [f32; 3] {
        self.texels[(j * self.width + i) as usize]
    }

    /// `sum L_709(texel) * solid_angle(row)` over all texels: the map's luminance integral
    /// over the sphere (in the discrete solid angles of §7), accumulated in f64.
    pub fn luminance_integral(&self) -> f64 {
        let w = self.width as usize;
        let mut total = 0.0;
        for (j, row) in self.texels.chunks_exact(w).enumerate() {
            let row_sum: f64 = row.iter().map(|t| luminance(*t)).sum();
            total += row_sum * Self::solid_angle(self.width, self.height, j as u32);
        }
        total
    }

    /// A smaller copy, halving the height (and so the width) until `width <= max_width` or
    /// the map is 2x1.
    ///
    /// Each step is a box filter weighted by solid angle, so that the radiant energy
    /// `sum L * solid_angle` is kept exactly (up to rounding), per channel:
    /// `L_out(I, J) = sum_ij f_c(i, I) f_r(j, J) L(i, j) Omega(j) / Omega_out(J)`, where
    /// `f_r(j, J)` is the fraction of input row `j` inside output row `J` (and `f_c` likewise
    /// for columns). For even sizes this is the 2x2 box with the two rows weighted by
    /// `sin theta`; an odd height is split fractionally. Because the §7 solid angle is a
    /// midpoint rule, `Omega_out(J)` is not exactly the sum of its input solid angles (the
    /// ratio is `cos(pi / 2H)`), so a constant map does not stay exactly constant: keeping the
    /// energy is the choice made here.
    pub fn downsample(&self, max_width: u32) -> EnvMap {
        let mut map = self.clone();
        while map.width > max_width && map.height > 1 {
            map = map.reduce_to(map.height / 2);
        }
        map
    }

    /// One energy-preserving box-filter step to `new_height` rows (`1 <= new_height < H`).
    fn reduce_to(&self, new_height: u32) -> EnvMap {
        assert!(new_height >= 1 && new_height < self.height);
        let (w, h) = (self.width as usize, self.height as usize);
        let (w2, h2) = (2 * new_height as usize, new_height as usize);
        // In units where an input row is `h2` long and an output row `h` long, all texel
        // boundaries are integers: overlaps are exact. Same for columns with `w2` and `w`.
        let overlaps = |n_in: usize, n_out: usize, k_out: usize| -> Vec<(usize, f64)> {
            let (lo, hi) = (k_out * n_in, (k_out + 1) * n_in);
            (lo / n_out..hi.div_ceil(n_out))
                .filter_map(|k| {
                    let overlap = hi.min((k + 1) * n_out).saturating_sub(lo.max(k * n_out));
                    (overlap > 0).then(|| (k, overlap as f64 / n_out as f64))
                })
                .collect()
        };
        let column_weights: Vec<Vec<(usize, f64)>> = (0..w2).map(|c| overlaps(w, w2, c)).collect();

        let mut texels = Vec::with_capacity(w2 * h2);
        let mut row_energy = vec![[0.0f64; 3]; w];
        for out_j in 0..h2 {
            // Energy of each input column within output row `out_j`.
            row_energy.fill([0.0; 3]);
            for (j, fraction) in overlaps(h, h2, out_j) {
                let weight = fraction * Self::solid_angle(self.width, self.height, j as u32);
                for (e, t) in row_energy.iter_mut().zip(&self.texels[j * w..(j + 1) * w]) {
                    for c in 0..3 {
                        e[c] += weight * t[c] as f64;
                    }
                }
            }
            let omega_out = Self::solid_angle(w2 as u32, h2 as u32, out_j as u32);
            for weights in &column_weights {
                let mut sum = [0.0f64; 3];
                for &(i, fraction) in weights {
                    for c in 0..3 {
                        sum[c] += fraction * row_energy[i][c];
                    }
                }
                texels.push(sum.map(|e| (e / omega_out) as f32));
            }
        }
        EnvMap {
            width: w2 as u32,
            height: h2 as u32,
            texels,
            source: self.source.clone(),
            report: self.report.clone(),
        }
    }

    /// Writes the map as an f32 R, G, B OpenEXR file (ZIP), atomically.
    pub fn save_exr(&self, path: &Path) -> Result<()> {
        let channel =
            |c: usize| exr::prelude::FlatSamples::F32(self.texels.iter().map(|t| t[c]).collect());
        let bytes = exrio::encode(
            path,
            self.width as usize,
            self.height as usize,
            vec![("R", channel(0)), ("G", channel(1)), ("B", channel(2))],
        )?;
        crate::output::write_atomically(path, &bytes)
    }
}

/// Rec. 709 luminance of a linear RGB texel.
pub fn luminance(t: [f32; 3]) -> f64 {
    LUMINANCE_709[0] * t[0] as f64 + LUMINANCE_709[1] * t[1] as f64 + LUMINANCE_709[2] * t[2] as f64
}

/// The file formats [`load`] reads, told apart by their first bytes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Format {
    Exr,
    /// Radiance RGBE; `strict` when it has the standard `#?RADIANCE` signature.
    Hdr {
        strict: bool,
    },
}

/// Recognises the file's format from its first bytes.
fn sniff(path: &Path) -> Result<Format> {
    let mut file = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut head = Vec::with_capacity(10);
    (&mut file)
        .take(10)
        .read_to_end(&mut head)
        .map_err(|e| Error::io(path, e))?;
    if head.is_empty() {
        return Err(Error::file(path, "empty file"));
    }
    if head.starts_with(&exrio::MAGIC) {
        Ok(Format::Exr)
    } else if head.starts_with(b"#?") {
        Ok(Format::Hdr {
            strict: head.starts_with(b"#?RADIANCE"),
        })
    } else {
        let extension = path
            .extension()
            .map(|e| format!(".{}", e.to_string_lossy()))
            .unwrap_or_else(|| "no extension".to_string());
        Err(Error::file(
            path,
            format!(
                "not an OpenEXR or Radiance HDR file (content not recognised, {extension}); \
                 environment maps must be .exr or .hdr"
            ),
        ))
    }
}

/// Checks the §7 shape: `W = 2H`, `H >= 1`, at most `MAX_WIDTH x MAX_HEIGHT`.
fn check_size(path: &Path, width: u32, height: u32) -> Result<()> {
    if width > MAX_WIDTH || height > MAX_HEIGHT {
        return Err(Error::file(
            path,
            format!(
                "environment map is {width}x{height}, above the maximum {MAX_WIDTH}x{MAX_HEIGHT}"
            ),
        ));
    }
    if height == 0 || width != 2 * height {
        return Err(Error::file(
            path,
            format!(
                "environment map is {width}x{height}; a lat-long map needs width = 2 x height \
                 (at least 2x1)"
            ),
        ));
    }
    Ok(())
}

/// Loads a lat-long environment map from an OpenEXR or Radiance `.hdr` file and sanitises it
/// (see the module docs); `report` on the result says what was changed.
pub fn load(path: &Path, policy: NonFinitePolicy) -> Result<EnvMap> {
    let (width, height, texels) = match sniff(path)? {
        Format::Exr => read_exr(path)?,
        Format::Hdr { strict } => read_hdr(path, strict)?,
    };
    let (texels, report) = sanitize(path, width, texels, policy)?;
    Ok(EnvMap {
        width,
        height,
        texels,
        source: path.to_path_buf(),
        report,
    })
}

/// Finds the colour channels: `R G B` before `<prefix>.R G B`, before `Y`, before
/// `<prefix>.Y` (luminance is expanded to grey), each searched over all layers in order.
pub(crate) fn find_colour(layers: &[exrio::ExrLayer]) -> Option<(&exrio::ExrLayer, [&[f32]; 3])> {
    for rgb in [true, false] {
        for plain in [true, false] {
            for layer in layers {
                for (name, samples) in &layer.channels {
                    let Some(prefix) = name.strip_suffix(if rgb { "R" } else { "Y" }) else {
                        continue;
                    };
                    if plain != prefix.is_empty() || !(prefix.is_empty() || prefix.ends_with('.')) {
                        continue;
                    }
                    if !rgb {
                        return Some((layer, [samples, samples, samples]));
                    }
                    let g = layer.channel(&format!("{prefix}G"));
                    let b = layer.channel(&format!("{prefix}B"));
                    if let (Some(g), Some(b)) = (g, b) {
                        return Some((layer, [samples, g, b]));
                    }
                }
            }
        }
    }
    None
}

/// Reads the colour layer of an EXR map.
fn read_exr(path: &Path) -> Result<(u32, u32, Vec<[f32; 3]>)> {
    let layers = exrio::read_layers(path, Some((MAX_WIDTH as usize, MAX_HEIGHT as usize)))?;
    let Some((layer, [r, g, b])) = find_colour(&layers) else {
        let found: Vec<String> = layers
            .iter()
            .map(|l| match &l.name {
                Some(n) => format!("layer {n}: {}", l.channel_list()),
                None => l.channel_list(),
            })
            .collect();
        return Err(Error::file(
            path,
            format!(
                "no R, G, B (or Y) channels; channels found: {}",
                found.join("; ")
            ),
        ));
    };
    // Sizes were bounded by `read_layers`, so they fit in u32.
    let (width, height) = (layer.width as u32, layer.height as u32);
    check_size(path, width, height)?;
    let texels = r
        .iter()
        .zip(g)
        .zip(b)
        .map(|((&r, &g), &b)| [r, g, b])
        .collect();
    Ok((width, height, texels))
}

/// Turns an `image` error from the HDR decoder into the library's, naming the file.
fn hdr_error(path: &Path, e: image::ImageError) -> Error {
    match e {
        image::ImageError::IoError(io) if io.kind() == ErrorKind::UnexpectedEof => Error::file(
            path,
            "truncated or corrupt Radiance HDR file (unexpected end of data)",
        ),
        image::ImageError::IoError(io) => Error::io(path, io),
        other => Error::file(
            path,
            format!("corrupt or invalid Radiance HDR file: {other}"),
        ),
    }
}

/// Reads a Radiance RGBE map (the decoder supports the standard `-Y H +X W` orientation,
/// row 0 at the top).
fn read_hdr(path: &Path, strict: bool) -> Result<(u32, u32, Vec<[f32; 3]>)> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let decoder = image::codecs::hdr::HdrDecoder::with_strictness(BufReader::new(file), strict)
        .map_err(|e| hdr_error(path, e))?;
    let (width, height) = decoder.dimensions();
    check_size(path, width, height)?;
    let mut samples = vec![0.0f32; width as usize * height as usize * 3];
    decoder
        .read_image(bytemuck::cast_slice_mut(&mut samples))
        .map_err(|e| hdr_error(path, e))?;
    let texels = samples
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    Ok((width, height, texels))
}

/// Clamps negatives and handles non-finite texels under `policy` (see the module docs).
fn sanitize(
    path: &Path,
    width: u32,
    mut texels: Vec<[f32; 3]>,
    policy: NonFinitePolicy,
) -> Result<(Vec<[f32; 3]>, SanitizeReport)> {
    let mut report = SanitizeReport::default();
    let mut non_finite = Vec::new();
    for (k, t) in texels.iter_mut().enumerate() {
        if t.iter().any(|c| c.is_nan()) {
            report.nan += 1;
            non_finite.push(k);
        } else if t.iter().any(|c| c.is_infinite()) {
            report.inf += 1;
            non_finite.push(k);
        } else if t.iter().any(|&c| c < 0.0) {
            report.negative += 1;
            for c in t.iter_mut().filter(|c| **c < 0.0) {
                report.most_negative = report.most_negative.min(*c);
                *c = 0.0;
            }
        }
    }
    let Some(&first) = non_finite.first() else {
        return Ok((texels, report));
    };
    match policy {
        NonFinitePolicy::Error => {
            let w = width as usize;
            let [r, g, b] = texels[first];
            Err(Error::file(
                path,
                format!(
                    "{} not finite ({} NaN, {} Inf); the first is texel \
                     (column {}, row {}) = [{r}, {g}, {b}] (the Replace policy, `sgcloth --fix-nonfinite`, \
                     replaces them by the mean of their neighbours)",
                    match non_finite.len() {
                        1 => "1 texel is".to_string(),
                        n => format!("{n} texels are"),
                    },
                    report.nan,
                    report.inf,
                    first % w,
                    first / w,
                ),
            ))
        }
        NonFinitePolicy::Replace if non_finite.len() == texels.len() => Err(Error::file(
            path,
            format!(
                "all {} texels are not finite ({} NaN, {} Inf): there is nothing to replace \
                 them by",
                non_finite.len(),
                report.nan,
                report.inf
            ),
        )),
        NonFinitePolicy::Replace => {
            let replacements: Vec<[f32; 3]> = non_finite
                .iter()
                .map(|&k| finite_neighbour_mean(&texels, width as usize, k))
                .collect();
            for (&k, value) in non_finite.iter().zip(replacements) {
                texels[k] = value;
            }
            Ok((texels, report))
        }
    }
}

/// Mean of the finite texels among the 3x3 neighbours of texel `k` (columns wrap, rows do
/// not; each distinct neighbour counted once, so 2-wide maps are not double-counted); 0 when
/// there is none. Negatives are already clamped, so finite neighbours are non-negative.
fn finite_neighbour_mean(texels: &[[f32; 3]], width: usize, k: usize) -> [f32; 3] {
    let height = texels.len() / width;
    let (i, j) = (k % width, k / width);
    let mut columns = [(i + width - 1) % width, i, (i + 1) % width];
    columns.sort_unstable();
    let mut sum = [0.0f64; 3];
    let mut count = 0usize;
    for row in j.saturating_sub(1)..(j + 2).min(height) {
        for (n, &column) in columns.iter().enumerate() {
            if (n > 0 && columns[n - 1] == column) || (row == j && column == i) {
                continue;
            }
            let t = texels[row * width + column];
            if t.iter().all(|c| c.is_finite()) {
                for c in 0..3 {
                    sum[c] += t[c] as f64;
                }
                count += 1;
            }
        }
    }
    if count == 0 {
        return [0.0; 3];
    }
    sum.map(|s| (s / count as f64) as f32)
}

/// Widest map uploaded for the background: wider maps (up to 16384 x 8192) are box-averaged
/// on the host first, which keeps their energy (128 MiB of RGBA32F at 4096 x 2048).
pub const MAX_UPLOAD_WIDTH: u32 = 4096;

impl EnvMap {
    /// Rotates the map about +Y by `rotation_deg` (a feature at azimuth `phi` moves to
    /// `phi - rotation`) and multiplies it by `intensity`.
    ///
    /// The rotation is a cyclic shift of every row in u: output column `i` takes the input at
    /// column `i + rotation / 360 * W` (wrapping), a whole-texel copy when that shift is an
    /// integer and linear interpolation between the two neighbouring columns otherwise.
    pub fn rotate_and_scale(&mut self, rotation_deg: f64, intensity: f64) {
        let w = self.width as usize;
        if w == 0 {
            return;
        }
        let turns = (rotation_deg / 360.0).rem_euclid(1.0);
        let shift = turns * w as f64;
        let whole = shift.round();
        let exact = (shift - whole).abs() <= 1e-9 * w as f64;
        let k = intensity as f32;
        if exact && (whole as usize).is_multiple_of(w) && k == 1.0 {
            return;
        }
        let mut row = vec![[0f32; 3]; w];
        for src in self.texels.chunks_exact_mut(w) {
            if exact {
                let s = whole as usize % w;
                for (i, out) in row.iter_mut().enumerate() {
                    *out = src[(i + s) % w];
                }
            } else {
                let base = shift.floor() as usize % w;
                let f = (shift - shift.floor()) as f32;
                for (i, out) in row.iter_mut().enumerate() {
                    let a = src[(i + base) % w];
                    let b = src[(i + base + 1) % w];
                    *out = std::array::from_fn(|c| a[c] + f * (b[c] - a[c]));
                }
            }
            for (dst, t) in src.iter_mut().zip(&row) {
                *dst = t.map(|c| c * k);
            }
        }
    }

    /// The map as the renderer uploads it: itself, or its box average when wider than
    /// [`MAX_UPLOAD_WIDTH`].
    pub fn for_upload(&self) -> std::borrow::Cow<'_, EnvMap> {
        if self.width > MAX_UPLOAD_WIDTH {
            std::borrow::Cow::Owned(self.downsample(MAX_UPLOAD_WIDTH))
        } else {
            std::borrow::Cow::Borrowed(self)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::TempDir;
    use exr::prelude::{f16, FlatSamples};
    use rand::{Rng, SeedableRng};

    /// Writes an EXR with the given channels (f32 or half).
    fn write_exr(path: &Path, width: usize, height: usize, channels: Vec<(&str, FlatSamples)>) {
        let bytes = exrio::encode(path, width, height, channels).unwrap();
        std::fs::write(path, bytes).unwrap();
    }

    /// Writes an f32 RGB EXR of `texels`.
    fn write_rgb(path: &Path, width: usize, height: usize, texels: &[[f32; 3]]) {
        let channel = |c: usize| FlatSamples::F32(texels.iter().map(|t| t[c]).collect());
        write_exr(
            path,
            width,
            height,
            vec![("R", channel(0)), ("G", channel(1)), ("B", channel(2))],
        );
    }

    #[test]
    fn exact_solid_angles_sum_to_the_sphere_and_texel_of_inverts_direction() {
        let (w, h) = (12, 6);
        let total: f64 = (0..h)
            .map(|j| w as f64 * EnvMap::exact_solid_angle(w, h, j))
            .sum();
        assert!((total - 4.0 * PI).abs() < 1e-12, "{total}");
        for j in 0..h {
            let a = (2.0 * PI / w as f64)
                * ((PI * j as f64 / h as f64).cos() - (PI * (j + 1) as f64 / h as f64).cos());
            let b = EnvMap::exact_solid_angle(w, h, j);
            assert!((a - b).abs() < 1e-14, "row {j}: {a} vs {b}");
            let ratio = EnvMap::solid_angle(w, h, j) / b;
            let want = (0.5 * PI / h as f64) / (0.5 * PI / h as f64).sin();
            assert!((ratio - want).abs() < 1e-13, "row {j}: {ratio} vs {want}");
            for i in 0..w {
                let d = EnvMap::direction(w, h, i, j);
                assert_eq!(EnvMap::texel_of(w, h, d), (i, j));
                assert_eq!(EnvMap::texel_of(w, h, d.map(|x| 3.0 * x)), (i, j));
            }
        }
        // The seam and the poles.
        assert_eq!(EnvMap::texel_of(w, h, [1.0, 0.0, -1e-300]).0, 0);
        assert_eq!(EnvMap::texel_of(w, h, [0.0, 1.0, 0.0]), (0, 0));
        assert_eq!(EnvMap::texel_of(w, h, [0.0, -1.0, 0.0]).1, h - 1);
    }

    fn random_texels(n: usize, seed: u64) -> Vec<[f32; 3]> {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                [
                    rng.gen_range(0.0..4.0),
                    rng.gen_range(0.0..4.0),
                    rng.gen_range(0.0..4.0),
                ]
            })
            .collect()
    }

    fn message(e: Error) -> String {
        e.to_string()
    }

    #[test]
    fn exr_f32_round_trip() {
        let dir = TempDir::new("envmap_exr_f32_round_trip");
        let path = dir.join("map.exr");
        let map = EnvMap {
            texels: random_texels(16 * 8, 1),
            ..EnvMap::constant(16, 8, [0.0; 3])
        };
        map.save_exr(&path).unwrap();
        let loaded = load(&path, NonFinitePolicy::default()).unwrap();
        assert_eq!((loaded.width, loaded.height), (16, 8));
        assert_eq!(loaded.texels, map.texels);
        assert_eq!(loaded.source, path);
        assert!(loaded.report.is_clean());
        assert_eq!(loaded.report.summary(), None);
    }

    #[test]
    fn exr_half_round_trip() {
        let dir = TempDir::new("envmap_exr_half_round_trip");
        let path = dir.join("half.exr");
        let texels = random_texels(8 * 4, 2);
        let channel =
            |c: usize| FlatSamples::F16(texels.iter().map(|t| f16::from_f32(t[c])).collect());
        write_exr(
            &path,
            8,
            4,
            vec![("R", channel(0)), ("G", channel(1)), ("B", channel(2))],
        );
        let loaded = load(&path, NonFinitePolicy::Error).unwrap();
        for (got, want) in loaded.texels.iter().zip(&texels) {
            for c in 0..3 {
                assert_eq!(got[c], f16::from_f32(want[c]).to_f32());
            }
        }
    }

    #[test]
    fn exr_luminance_only_is_grey_and_prefixed_layers_are_found() {
        let dir = TempDir::new("envmap_exr_luminance_only");
        let y = dir.join("y.exr");
        write_exr(
            &y,
            4,
            2,
            vec![("Y", FlatSamples::F32((0..8).map(|k| k as f32).collect()))],
        );
        let map = load(&y, NonFinitePolicy::Error).unwrap();
        assert_eq!(map.texel(3, 1), [7.0, 7.0, 7.0]);

        let prefixed = dir.join("prefixed.exr");
        let ones = || FlatSamples::F32(vec![1.0; 8]);
        let twos = || FlatSamples::F32(vec![2.0; 8]);
        write_exr(
            &prefixed,
            4,
            2,
            vec![
                ("Z", ones()),
                ("light.R", twos()),
                ("light.G", ones()),
                ("light.B", ones()),
            ],
        );
        let map = load(&prefixed, NonFinitePolicy::Error).unwrap();
        assert_eq!(map.texel(0, 0), [2.0, 1.0, 1.0]);

        let none = dir.join("none.exr");
        write_exr(&none, 4, 2, vec![("Z", ones()), ("R", ones())]);
        let e = message(load(&none, NonFinitePolicy::Error).unwrap_err());
        assert!(
            e.contains("none.exr") && e.contains("R, G, B") && e.contains("Z"),
            "{e}"
        );
    }

    #[test]
    fn hdr_round_trip() {
        let dir = TempDir::new("envmap_hdr_round_trip");
        let path = dir.join("map.hdr");
        let texels = random_texels(8 * 4, 3);
        let pixels: Vec<image::Rgb<f32>> = texels.iter().map(|&t| image::Rgb(t)).collect();
        let file = std::fs::File::create(&path).unwrap();
        image::codecs::hdr::HdrEncoder::new(std::io::BufWriter::new(file))
            .encode(&pixels, 8, 4)
            .unwrap();
        let loaded = load(&path, NonFinitePolicy::Error).unwrap();
        assert_eq!((loaded.width, loaded.height), (8, 4));
        for (k, (got, want)) in loaded.texels.iter().zip(&texels).enumerate() {
            // RGBE: an 8-bit mantissa shared by the three channels.
            let tolerance = want.iter().cloned().fold(0.0f32, f32::max) / 128.0;
            for c in 0..3 {
                assert!(
                    (got[c] - want[c]).abs() <= tolerance,
                    "texel {k} channel {c}: got {}, wrote {}",
                    got[c],
                    want[c]
                );
            }
        }
    }

    #[test]
    fn missing_empty_and_unknown_files_are_errors_naming_the_file() {
        let dir = TempDir::new("envmap_missing_file");
        let missing = dir.join("missing.exr");
        let e = load(&missing, NonFinitePolicy::Error).unwrap_err();
        assert!(matches!(e, Error::Io { .. }), "{e:?}");
        assert!(message(e).contains("missing.exr"));

        let empty = dir.join("empty.hdr");
        std::fs::write(&empty, b"").unwrap();
        let e = message(load(&empty, NonFinitePolicy::Error).unwrap_err());
        assert!(e.contains("empty.hdr") && e.contains("empty file"), "{e}");

        let png = dir.join("map.png");
        image::RgbImage::new(4, 2).save(&png).unwrap();
        let e = message(load(&png, NonFinitePolicy::Error).unwrap_err());
        assert!(e.contains("map.png") && e.contains(".exr or .hdr"), "{e}");
    }

    #[test]
    fn truncated_files_are_errors_naming_the_file() {
        let dir = TempDir::new("envmap_truncated");
        let path = dir.join("cut.exr");
        write_rgb(&path, 64, 32, &random_texels(64 * 32, 4));
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let e = message(load(&path, NonFinitePolicy::Error).unwrap_err());
        assert!(
            e.contains("cut.exr") && e.contains("truncated or corrupt OpenEXR"),
            "{e}"
        );

        let hdr = dir.join("cut.hdr");
        let pixels = vec![image::Rgb([1.0f32, 2.0, 3.0]); 64 * 32];
        let mut encoded = Vec::new();
        image::codecs::hdr::HdrEncoder::new(&mut encoded)
            .encode(&pixels, 64, 32)
            .unwrap();
        std::fs::write(&hdr, &encoded[..encoded.len() / 2]).unwrap();
        let e = message(load(&hdr, NonFinitePolicy::Error).unwrap_err());
        assert!(e.contains("cut.hdr") && e.contains("truncated"), "{e}");
    }

    #[test]
    fn wrong_and_oversized_maps_are_errors_naming_the_size() {
        let dir = TempDir::new("envmap_wrong_size");
        let path = dir.join("three_by_two.exr");
        write_rgb(&path, 3, 2, &[[1.0; 3]; 6]);
        let e = message(load(&path, NonFinitePolicy::Error).unwrap_err());
        assert!(e.contains("three_by_two.exr") && e.contains("3x2"), "{e}");

        let square = dir.join("square.hdr");
        let mut encoded = Vec::new();
        image::codecs::hdr::HdrEncoder::new(&mut encoded)
            .encode(&[image::Rgb([1.0f32; 3]); 4], 2, 2)
            .unwrap();
        std::fs::write(&square, encoded).unwrap();
        let e = message(load(&square, NonFinitePolicy::Error).unwrap_err());
        assert!(e.contains("2x2"), "{e}");

        // Only the width is over the limit, so the file stays small.
        let wide = dir.join("wide.exr");
        write_rgb(&wide, 16386, 1, &vec![[0.0; 3]; 16386]);
        let e = message(load(&wide, NonFinitePolicy::Error).unwrap_err());
        assert!(e.contains("16386x1") && e.contains("16384x8192"), "{e}");

        // The HDR header alone claims the size; it is refused before any pixel is read.
        let huge = dir.join("huge.hdr");
        std::fs::write(
            &huge,
            b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 8193 +X 16386\n",
        )
        .unwrap();
        let e = message(load(&huge, NonFinitePolicy::Error).unwrap_err());
        assert!(e.contains("16386x8193") && e.contains("maximum"), "{e}");
    }

    #[test]
    fn two_by_one_map_loads() {
        let dir = TempDir::new("envmap_two_by_one");
        let path = dir.join("tiny.exr");
        write_rgb(&path, 2, 1, &[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
        let map = load(&path, NonFinitePolicy::Error).unwrap();
        assert_eq!((map.width, map.height), (2, 1));
        assert_eq!(map.texels, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
    }

    #[test]
    fn non_finite_texels_are_an_error_by_default() {
        let dir = TempDir::new("envmap_non_finite_error");
        let path = dir.join("nan.exr");
        let mut texels = vec![[1.0f32; 3]; 8 * 4];
        texels[8 + 3][1] = f32::NAN; // (3, 1)
        texels[2 * 8 + 5][0] = f32::INFINITY; // (5, 2)
        texels[2 * 8 + 6] = [f32::NEG_INFINITY, f32::NAN, 0.0]; // (6, 2): counted as NaN
        write_rgb(&path, 8, 4, &texels);
        let e = message(load(&path, NonFinitePolicy::default()).unwrap_err());
        assert!(e.contains("nan.exr"), "{e}");
        assert!(e.contains("3 texels") && e.contains("2 NaN, 1 Inf"), "{e}");
        assert!(
            e.contains("column 3, row 1") && e.contains("[1, NaN, 1]"),
            "{e}"
        );
    }

    #[test]
    fn a_map_with_no_finite_texel_is_refused_even_with_replace() {
        let dir = TempDir::new("envmap_all_nan");
        let path = dir.join("all-nan.exr");
        let mut texels = vec![[f32::NAN; 3]; 8 * 4];
        texels[5] = [f32::INFINITY, 1.0, 1.0];
        write_rgb(&path, 8, 4, &texels);
        let e = message(load(&path, NonFinitePolicy::Replace).unwrap_err());
        assert!(
            e.contains("all-nan.exr") && e.contains("all 32 texels") && e.contains("nothing"),
            "{e}"
        );
    }

    #[test]
    fn non_finite_texels_are_replaced_by_the_finite_neighbour_mean() {
        let dir = TempDir::new("envmap_non_finite_replace");
        let path = dir.join("hot.exr");
        let (w, h) = (8usize, 4usize);
        let mut texels: Vec<[f32; 3]> = (0..w * h).map(|k| [k as f32, 1.0, 2.0]).collect();
        let at = |i: usize, j: usize| j * w + i;
        texels[at(3, 1)] = [f32::NAN, 0.0, 0.0];
        texels[at(4, 1)] = [0.0, f32::INFINITY, 0.0]; // a neighbour of (3, 1): excluded
        texels[at(2, 2)] = [-1.0, 1.0, 2.0]; // clamped to 0 before it is averaged
                                             // (0, 0): a corner, columns wrap to 7, rows stop at the pole.
        texels[at(0, 0)] = [f32::NAN; 3];
        write_rgb(&path, w, h, &texels);
        let map = load(&path, NonFinitePolicy::Replace).unwrap();
        assert_eq!(
            (map.report.nan, map.report.inf, map.report.negative),
            (2, 1, 1)
        );
        assert!(map
            .texels
            .iter()
            .flatten()
            .all(|c| c.is_finite() && *c >= 0.0));

        let mean_red = |cells: &[(usize, usize)]| {
            let red: Vec<f32> = cells
                .iter()
                .map(|&(i, j)| {
                    if (i, j) == (2, 2) {
                        0.0
                    } else {
                        at(i, j) as f32
                    }
                })
                .collect();
            red.iter().sum::<f32>() / red.len() as f32
        };
        // (3, 1): eight neighbours minus the Inf one at (4, 1).
        let cells = [(2, 0), (3, 0), (4, 0), (2, 1), (2, 2), (3, 2), (4, 2)];
        let got = map.texel(3, 1);
        assert!((got[0] - mean_red(&cells)).abs() < 1e-5, "{got:?}");
        assert_eq!([got[1], got[2]], [1.0, 2.0]);
        // (0, 0): neighbours (7, 0), (1, 0), (7, 1), (0, 1), (1, 1).
        let got = map.texel(0, 0);
        assert!((got[0] - mean_red(&[(7, 0), (1, 0), (7, 1), (0, 1), (1, 1)])).abs() < 1e-5);
        // (4, 1): its neighbour (3, 1) was NaN and is excluded.
        let cells = [(3, 0), (4, 0), (5, 0), (5, 1), (3, 2), (4, 2), (5, 2)];
        let got = map.texel(4, 1);
        assert!((got[0] - mean_red(&cells)).abs() < 1e-5, "{got:?}");

        let summary = map.report.summary().unwrap();
        assert!(
            summary.contains("3 non-finite") && summary.contains("clamped 1 texel with"),
            "{summary}"
        );
    }

    #[test]
    fn replacement_without_finite_neighbours_is_zero() {
        let dir = TempDir::new("envmap_replace_isolated");
        let path = dir.join("nan_rows.exr");
        // The top two rows NaN or Inf, the others finite: row 0 has no finite neighbour.
        let texels: Vec<[f32; 3]> = (0..8 * 4)
            .map(|k| match k / 8 {
                0 => [f32::NAN; 3],
                1 => [f32::INFINITY; 3],
                _ => [2.0; 3],
            })
            .collect();
        write_rgb(&path, 8, 4, &texels);
        let map = load(&path, NonFinitePolicy::Replace).unwrap();
        assert_eq!(map.texels[..8], [[0.0; 3]; 8]);
        assert!(map.texels[8..16].iter().all(|t| *t == [2.0; 3]));
        assert!(map
            .report
            .summary()
            .unwrap()
            .contains("0 where none is finite"));
    }

    #[test]
    fn negative_texels_are_clamped_and_counted() {
        let dir = TempDir::new("envmap_negative");
        let path = dir.join("negative.exr");
        let mut texels = vec![[1.0f32; 3]; 8 * 4];
        texels[0] = [-0.5, -0.25, 1.0];
        texels[9] = [1.0, -0.75, 1.0];
        texels[10] = [-0.0, 0.0, 0.0]; // negative zero is not negative
        write_rgb(&path, 8, 4, &texels);
        let map = load(&path, NonFinitePolicy::Error).unwrap();
        assert_eq!(map.report.negative, 2);
        assert_eq!(map.report.most_negative, -0.75);
        assert_eq!(map.texels[0], [0.0, 0.0, 1.0]);
        assert_eq!(map.texels[9], [1.0, 0.0, 1.0]);
        let summary = map.report.summary().unwrap();
        assert!(
            summary.contains("2 texels") && summary.contains("-7.5e-1"),
            "{summary}"
        );
    }

    #[test]
    fn luminance_integral_of_a_constant_map_matches_the_closed_form() {
        // sum_j sin(pi (j + 0.5) / H) = 1 / sin(pi / 2H), so the §7 solid angles of a map sum
        // to 2 pi^2 / (H sin(pi / 2H)) (-> 4 pi as H grows).
        for height in [1u32, 2, 3, 16, 512] {
            let map = EnvMap::constant(2 * height, height, [1.0; 3]);
            let h = height as f64;
            let closed = 2.0 * PI * PI / (h * (PI / (2.0 * h)).sin());
            let got = map.luminance_integral();
            assert!(
                ((got - closed) / closed).abs() < 1e-12,
                "H = {height}: sum {got}, closed form {closed}"
            );
        }
    }

    #[test]
    fn downsample_preserves_the_luminance_integral() {
        for (height, max_width, want_height) in [
            (32u32, 8u32, 4u32),
            (48, 12, 6),
            (48, 4, 1),
            (6, 2, 1),
            (5, 4, 2),
            (4, 100, 4),
        ] {
            let w = 2 * height;
            let map = EnvMap {
                texels: random_texels((w * height) as usize, height as u64),
                ..EnvMap::constant(w, height, [0.0; 3])
            };
            let small = map.downsample(max_width);
            assert_eq!((small.width, small.height), (2 * want_height, want_height));
            let (before, after) = (map.luminance_integral(), small.luminance_integral());
            assert!(
                ((after - before) / before).abs() < 1e-6,
                "{w}x{height} -> {}x{}: integral {before} before, {after} after",
                small.width,
                small.height
            );
        }
    }

    #[test]
    fn downsample_step_is_the_solid_angle_weighted_two_by_two_box() {
        let map = EnvMap {
            texels: random_texels(8 * 4, 7),
            ..EnvMap::constant(8, 4, [0.0; 3])
        };
        let small = map.downsample(4);
        assert_eq!((small.width, small.height), (4, 2));
        for (big_j, small_j) in [(0u32, 0u32), (2, 1)] {
            let s0 = EnvMap::solid_angle(8, 4, big_j);
            let s1 = EnvMap::solid_angle(8, 4, big_j + 1);
            let out = EnvMap::solid_angle(4, 2, small_j);
            for small_i in 0..4 {
                let i = 2 * small_i;
                let a = |ii: u32, jj: u32| map.texel(ii, jj)[1] as f64;
                let want = (s0 * (a(i, big_j) + a(i + 1, big_j))
                    + s1 * (a(i, big_j + 1) + a(i + 1, big_j + 1)))
                    / out;
                let got = small.texel(small_i, small_j)[1] as f64;
                assert!((got - want).abs() < 1e-5 * want, "got {got}, want {want}");
            }
        }
    }

    #[test]
    fn bundled_maps_load_clean_and_negatives_are_counted() {
        for name in ["studio", "sunrise"] {
            let path = Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("assets/envmaps")
                .join(format!("{name}.exr"));
            let map = load(&path, NonFinitePolicy::Error).unwrap();
            assert_eq!((map.width, map.height), (1024, 512));
            assert!(map.report.summary().is_none(), "{name}: {:?}", map.report);
        }
        // A map with negative texels (a lossy codec's): counted, clamped, reported.
        let mut dirty = EnvMap::constant(8, 4, [1.0; 3]);
        dirty.texels[3] = [-0.5, 1.0, -2e-3];
        dirty.texels[9] = [1.0, -1e-6, 1.0];
        let path =
            std::env::temp_dir().join(format!("sgcloth-negative-{}.exr", std::process::id()));
        dirty.save_exr(&path).unwrap();
        let map = load(&path, NonFinitePolicy::Error).unwrap();
        let _ = std::fs::remove_file(&path);
        assert_eq!(map.report.negative, 2, "{:?}", map.report);
        assert_eq!(map.report.most_negative, -0.5);
        assert!(map
            .texels
            .iter()
            .flatten()
            .all(|c| c.is_finite() && *c >= 0.0));
        assert!(map.report.summary().is_some());
    }
}
