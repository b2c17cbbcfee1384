//! Fabric textures (docs/method.md §7): an object's volume-albedo map and thread-rotation
//! map, read from PNG or OpenEXR, checked, and reduced to a mipmap chain for the G-buffer
//! passes, which sample them over the surface's UVs.
//!
//! - **Albedo** scales the volume albedo of every thread of the object's fabric, per
//!   channel, texel by texel: an sRGB PNG (8 or 16 bits, grey or colour; alpha ignored) is
//!   decoded to linear, an EXR's `R G B` (or `Y`) are taken as they are. Each value must lie
//!   in `[0, 1]`, so that a textured fabric is never brighter than its untextured one.
//! - **Rotation** turns the warp about the normal, counter-clockwise seen from the side the
//!   normal points to, by an angle per texel: an EXR's `R` (or `Y`) channel in degrees (any
//!   finite value), a PNG's first channel `v` in `[0, 1]` as `360 v` degrees (linear, not
//!   sRGB). The angle is stored as its `(cos, sin)`, so that filtering does not average
//!   359° and 1° into 180°; the passes take the direction of the filtered vector.
//!
//! The chain halves each side (rounding down, at least 1) to 1 x 1, each level the box
//! average of the level above (an odd side's last row or column is averaged into the pair
//! before it, so every texel counts).

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::exrio;

/// Largest accepted texture side, in texels (a 8192 x 8192 texture takes 1.4 GiB of device
/// memory with its mipmaps, at 16 bytes per texel).
pub const MAX_TEXTURE_SIDE: u32 = 8192;

/// What a texture holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TextureKind {
    /// Linear RGB factors of the volume albedo, in `[0, 1]`.
    Albedo,
    /// The warp's rotation about the normal, as `(cos, sin)`.
    Rotation,
}

impl TextureKind {
    fn noun(self) -> &'static str {
        match self {
            TextureKind::Albedo => "an albedo texture",
            TextureKind::Rotation => "a rotation texture",
        }
    }
}

/// One level of a mipmap chain: RGBA32F texels, row-major, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct MipLevel {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// `width * height` texels.
    pub texels: Vec<[f32; 4]>,
}

/// A loaded texture and its mipmap chain (level 0 the file's resolution).
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    /// The file it came from.
    pub path: PathBuf,
    /// What it holds.
    pub kind: TextureKind,
    /// The levels, largest first, down to 1 x 1.
    pub levels: Vec<MipLevel>,
}

/// An object's textures and the scale of its UVs (texture coordinates are the UVs times
/// `scale`, repeating).
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceTextures {
    /// The volume-albedo factors, if any.
    pub albedo: Option<Texture>,
    /// The warp's rotation, if any.
    pub rotation: Option<Texture>,
    /// Repetitions of the textures per unit of u and v (finite, > 0).
    pub scale: [f32; 2],
}

impl SurfaceTextures {
    /// Loads the textures at the given paths (either may be absent) with `scale`; an error
    /// names the file or the value.
    pub fn load(albedo: Option<&Path>, rotation: Option<&Path>, scale: [f32; 2]) -> Result<Self> {
        validate_scale(scale)?;
        Ok(SurfaceTextures {
            albedo: albedo
                .map(|p| Texture::load(p, TextureKind::Albedo))
                .transpose()?,
            rotation: rotation
                .map(|p| Texture::load(p, TextureKind::Rotation))
                .transpose()?,
            scale,
        })
    }

    /// Whether any texture is given.
    pub fn any(&self) -> bool {
        self.albedo.is_some() || self.rotation.is_some()
    }
}

/// An object's textures as a scene file or the command line names them.
#[derive(Clone, Debug, PartialEq)]
pub struct TextureSpec {
    /// The albedo texture's file.
    pub albedo: Option<PathBuf>,
    /// The rotation texture's file.
    pub rotation: Option<PathBuf>,
    /// Repetitions per unit of u and v.
    pub scale: [f32; 2],
}

impl Default for TextureSpec {
    /// No texture, scale 1.
    fn default() -> Self {
        TextureSpec {
            albedo: None,
            rotation: None,
            scale: [1.0; 2],
        }
    }
}

impl TextureSpec {
    /// Whether it names any texture.
    pub fn any(&self) -> bool {
        self.albedo.is_some() || self.rotation.is_some()
    }

    /// The textures it names, loaded (none when it names none).
    pub fn load(&self) -> Result<Option<std::sync::Arc<SurfaceTextures>>> {
        if !self.any() {
            return Ok(None);
        }
        let t =
            SurfaceTextures::load(self.albedo.as_deref(), self.rotation.as_deref(), self.scale)?;
        Ok(Some(std::sync::Arc::new(t)))
    }
}

/// Refuses a texture scale that is not finite and positive on both axes.
pub fn validate_scale(scale: [f32; 2]) -> Result<()> {
    if scale.iter().all(|s| s.is_finite() && *s > 0.0) {
        return Ok(());
    }
    Err(Error::param(
        "texture scale",
        format!("{},{}", scale[0], scale[1]),
        "must be finite and positive on both axes (repetitions per unit of u and v)",
    ))
}

impl Texture {
    /// Reads `path` (PNG or OpenEXR, told by its content) as a texture of `kind`, checks
    /// every value and builds the mipmap chain.
    pub fn load(path: &Path, kind: TextureKind) -> Result<Self> {
        let head = read_head(path)?;
        let (width, height, values) = if head.starts_with(&exrio::MAGIC) {
            read_exr(path, kind)?
        } else if head.starts_with(b"\x89PNG") {
            read_png(path, kind)?
        } else {
            return Err(Error::file(
                path,
                format!(
                    "{} must be a PNG or OpenEXR file (content not recognised)",
                    kind.noun()
                ),
            ));
        };
        let texels = checked_texels(path, kind, width, &values)?;
        Ok(Texture {
            path: path.to_path_buf(),
            kind,
            levels: mip_chain(MipLevel {
                width,
                height,
                texels,
            }),
        })
    }

    /// A texture of one texel (for tests and for textures made in code).
    pub fn constant(kind: TextureKind, value: [f32; 4]) -> Self {
        Texture::from_texels(kind, 1, 1, vec![value])
    }

    /// A texture of `kind` from level-0 texels as the passes read them (albedo `(r, g, b,
    /// 1)`, rotation `(cos, sin, 0, 1)`), with its chain built.
    pub fn from_texels(kind: TextureKind, width: u32, height: u32, texels: Vec<[f32; 4]>) -> Self {
        Texture {
            path: PathBuf::new(),
            kind,
            levels: mip_chain(MipLevel {
                width,
                height,
                texels,
            }),
        }
    }
}

/// The first bytes of `path` (a missing or empty file is an error naming it).
fn read_head(path: &Path) -> Result<Vec<u8>> {
    use std::io::Read;
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut head = Vec::with_capacity(8);
    file.take(8)
        .read_to_end(&mut head)
        .map_err(|e| Error::io(path, e))?;
    if head.is_empty() {
        return Err(Error::file(path, "empty file"));
    }
    Ok(head)
}

/// Refuses a size of 0 or above [`MAX_TEXTURE_SIDE`].
fn check_size(path: &Path, width: u32, height: u32) -> Result<()> {
    if width == 0 || height == 0 || width > MAX_TEXTURE_SIDE || height > MAX_TEXTURE_SIDE {
        return Err(Error::file(
            path,
            format!("texture is {width}x{height}; sides must be 1..={MAX_TEXTURE_SIDE} texels"),
        ));
    }
    Ok(())
}

/// The values of an EXR texture: RGB for albedo (`Y` as grey), the angle (`R` or `Y`) for
/// rotation, per texel.
fn read_exr(path: &Path, kind: TextureKind) -> Result<(u32, u32, Vec<[f32; 3]>)> {
    let max = MAX_TEXTURE_SIDE as usize;
    let layers = exrio::read_layers(path, Some((max, max)))?;
    let Some((layer, [r, g, b])) = crate::envmap::find_colour(&layers) else {
        let found: Vec<String> = layers.iter().map(|l| l.channel_list()).collect();
        return Err(Error::file(
            path,
            format!(
                "{} needs R, G, B (or Y) channels; channels found: {}",
                kind.noun(),
                found.join("; ")
            ),
        ));
    };
    let (width, height) = (layer.width as u32, layer.height as u32);
    check_size(path, width, height)?;
    let values = (0..r.len()).map(|k| [r[k], g[k], b[k]]).collect();
    Ok((width, height, values))
}

/// The values of a PNG texture: linear RGB for albedo (sRGB decoded), the first channel in
/// `[0, 1]` times 360 degrees for rotation.
fn read_png(path: &Path, kind: TextureKind) -> Result<(u32, u32, Vec<[f32; 3]>)> {
    let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = image::ImageReader::new(std::io::BufReader::new(file));
    reader.set_format(image::ImageFormat::Png);
    let decoder = reader
        .into_decoder()
        .map_err(|e| Error::file(path, format!("corrupt or invalid PNG file: {e}")))?;
    let (width, height) = image::ImageDecoder::dimensions(&decoder);
    check_size(path, width, height)?;
    let image = image::DynamicImage::from_decoder(decoder)
        .map_err(|e| Error::file(path, format!("corrupt or invalid PNG file: {e}")))?;
    let rgb = image.to_rgb32f();
    let values = rgb
        .pixels()
        .map(|p| match kind {
            TextureKind::Albedo => p.0.map(srgb_to_linear),
            TextureKind::Rotation => [p.0[0] * 360.0, 0.0, 0.0],
        })
        .collect();
    Ok((width, height, values))
}

/// The sRGB transfer function's inverse (IEC 61966-2-1).
pub fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The level-0 texels of `values`, refusing a value the kind does not allow and naming
/// its texel (column, row) and channel.
fn checked_texels(
    path: &Path,
    kind: TextureKind,
    width: u32,
    values: &[[f32; 3]],
) -> Result<Vec<[f32; 4]>> {
    let at = |k: usize| {
        format!(
            "(column {}, row {})",
            k % width as usize,
            k / width as usize
        )
    };
    let mut texels = Vec::with_capacity(values.len());
    for (k, v) in values.iter().enumerate() {
        match kind {
            TextureKind::Albedo => {
                if let Some(c) = v.iter().position(|c| !(0.0..=1.0).contains(c)) {
                    return Err(Error::file(
                        path,
                        format!(
                            "albedo texel {} has channel {} = {}: albedo factors must lie in \
                             [0, 1]",
                            at(k),
                            ["R", "G", "B"][c],
                            v[c]
                        ),
                    ));
                }
                texels.push([v[0], v[1], v[2], 1.0]);
            }
            TextureKind::Rotation => {
                if !v[0].is_finite() {
                    return Err(Error::file(
                        path,
                        format!(
                            "rotation texel {} is {}: angles must be finite (degrees)",
                            at(k),
                            v[0]
                        ),
                    ));
                }
                let a = f64::from(v[0]).to_radians();
                texels.push([a.cos() as f32, a.sin() as f32, 0.0, 1.0]);
            }
        }
    }
    Ok(texels)
}

/// The mipmap chain of `base`: each level the box average of the one above, down to 1 x 1.
pub fn mip_chain(base: MipLevel) -> Vec<MipLevel> {
    let mut levels = vec![base];
    loop {
        let top = &levels[levels.len() - 1];
        if top.width == 1 && top.height == 1 {
            return levels;
        }
        let next = halve(top);
        levels.push(next);
    }
}

/// One level down: each side halved (rounding down, at least 1); texel `(i, j)` averages
/// the columns `[2i, 2i + 2)` and rows `[2j, 2j + 2)` of `level`, and the last column (row)
/// of an odd side joins the texels of the last pair.
fn halve(level: &MipLevel) -> MipLevel {
    let (w, h) = (level.width, level.height);
    let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
    let span = |i: u32, n: u32, side: u32| {
        let start = (i * side) / n;
        let end = if i + 1 == n {
            side
        } else {
            ((i + 1) * side) / n
        };
        start..end
    };
    let mut texels = Vec::with_capacity((nw * nh) as usize);
    for j in 0..nh {
        for i in 0..nw {
            let mut sum = [0.0f64; 4];
            let mut count = 0.0;
            for y in span(j, nh, h) {
                for x in span(i, nw, w) {
                    let t = level.texels[(y * w + x) as usize];
                    for c in 0..4 {
                        sum[c] += f64::from(t[c]);
                    }
                    count += 1.0;
                }
            }
            texels.push(sum.map(|s| (s / count) as f32));
        }
    }
    MipLevel {
        width: nw,
        height: nh,
        texels,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::TempDir;

    #[test]
    fn chains_halve_to_one_texel_and_every_texel_counts() {
        let base = MipLevel {
            width: 5,
            height: 3,
            texels: (0..15).map(|k| [k as f32, 1.0, 0.5, 1.0]).collect(),
        };
        let levels = mip_chain(base);
        let sizes: Vec<(u32, u32)> = levels.iter().map(|l| (l.width, l.height)).collect();
        assert_eq!(sizes, vec![(5, 3), (2, 1), (1, 1)]);
        // Columns 0..2 and 2..5 of all rows (the odd last column joins the last pair):
        // means of {0, 1, 5, 6, 10, 11} and of the other nine.
        assert!((levels[1].texels[0][0] - 5.5).abs() < 1e-6);
        assert!((levels[1].texels[1][0] - 8.0).abs() < 1e-6);
        // The 1x1 level averages the level above it.
        assert!((levels[2].texels[0][0] - 6.75).abs() < 1e-6);
        assert!(levels.iter().flat_map(|l| &l.texels).all(|t| t[1] == 1.0));
    }

    #[test]
    fn srgb_decoding_matches_the_standard() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-6);
        assert!((srgb_to_linear(0.5) - 0.214_041).abs() < 1e-5);
    }

    #[test]
    fn png_textures_decode_and_bad_values_are_named() {
        let dir = TempDir::new("texture_png");
        let path = dir.join("a.png");
        let img = image::RgbImage::from_fn(4, 2, |x, _| image::Rgb([(x * 80) as u8, 255, 0]));
        img.save(&path).unwrap();
        let t = Texture::load(&path, TextureKind::Albedo).unwrap();
        assert_eq!((t.levels[0].width, t.levels[0].height), (4, 2));
        assert!((t.levels[0].texels[1][0] - srgb_to_linear(80.0 / 255.0)).abs() < 1e-6);
        assert_eq!(t.levels[0].texels[0][1], 1.0);
        // 255 / 255 = 1 turn of the warp: (cos, sin) of 360 degrees.
        let r = Texture::load(&path, TextureKind::Rotation).unwrap();
        assert!((r.levels[0].texels[0][0] - 1.0).abs() < 1e-6);
        let quarter = 80.0 / 255.0 * 360.0f64;
        assert!((f64::from(r.levels[0].texels[1][1]) - quarter.to_radians().sin()).abs() < 1e-5);

        let bad = dir.join("bad.png");
        std::fs::write(&bad, b"\x89PNG\r\n\x1a\n not a png").unwrap();
        let e = Texture::load(&bad, TextureKind::Albedo)
            .unwrap_err()
            .to_string();
        assert!(e.contains("bad.png") && e.contains("PNG"), "{e}");
        let text = dir.join("t.txt");
        std::fs::write(&text, "hello").unwrap();
        let e = Texture::load(&text, TextureKind::Albedo)
            .unwrap_err()
            .to_string();
        assert!(e.contains("t.txt") && e.contains("PNG or OpenEXR"), "{e}");
        let e = Texture::load(&dir.join("none.png"), TextureKind::Albedo)
            .unwrap_err()
            .to_string();
        assert!(e.contains("none.png"), "{e}");
    }

    #[test]
    fn exr_albedo_outside_the_unit_range_and_non_finite_angles_are_refused() {
        use exr::prelude::FlatSamples;
        let dir = TempDir::new("texture_exr");
        let write = |name: &str, r: Vec<f32>| {
            let path = dir.join(name);
            let n = r.len();
            let channels = vec![
                ("B", FlatSamples::F32(vec![0.5; n])),
                ("G", FlatSamples::F32(vec![0.5; n])),
                ("R", FlatSamples::F32(r)),
            ];
            std::fs::write(&path, exrio::encode(&path, n, 1, channels).unwrap()).unwrap();
            path
        };
        let good = write("good.exr", vec![0.0, 0.25, 1.0]);
        let t = Texture::load(&good, TextureKind::Albedo).unwrap();
        assert_eq!(t.levels[0].texels[1], [0.25, 0.5, 0.5, 1.0]);
        let r = Texture::load(&good, TextureKind::Rotation).unwrap();
        assert!((r.levels[0].texels[2][0] - 1f32.to_radians().cos()).abs() < 1e-7);
        for (name, value) in [("neg.exr", -0.1), ("big.exr", 1.5), ("nan.exr", f32::NAN)] {
            let p = write(name, vec![0.5, value]);
            let e = Texture::load(&p, TextureKind::Albedo)
                .unwrap_err()
                .to_string();
            assert!(
                e.contains(name) && e.contains("(column 1, row 0)") && e.contains("[0, 1]"),
                "{e}"
            );
        }
        let p = write("inf.exr", vec![f32::INFINITY]);
        let e = Texture::load(&p, TextureKind::Rotation)
            .unwrap_err()
            .to_string();
        assert!(e.contains("inf.exr") && e.contains("finite"), "{e}");
        assert!(validate_scale([1.0, 0.0]).is_err());
        assert!(validate_scale([f32::NAN, 1.0]).is_err());
        assert!(validate_scale([2.0, 0.5]).is_ok());
    }
}
