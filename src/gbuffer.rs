//! G-buffers given as OpenEXR files (docs/method.md §7).
//!
//! Channels, all world space: `N.X N.Y N.Z` (surface normal) and `T.X T.Y T.Z` (thread
//! tangent), required; `V.X V.Y V.Z` (unit direction toward the viewer), optional, `(0, 0, 1)`
//! when absent; `A` (coverage, 0 = background), optional: when absent a texel is background
//! exactly when its tangent has zero length; `Z` (depth: the distance from the scene camera's
//! eye to the surface point, in world units), optional. Vectors need not be unit length or
//! orthogonal (the shader orthonormalises, §1). Samples may be half, f32 or u32; row 0 is the
//! top row.
//!
//! `albedo.R albedo.G albedo.B` (the factors of the volume albedo an albedo texture gave the
//! texel, each clamped to [0, 1]), optional: written by `render --save-gbuffer` when the
//! object has an albedo texture, so that a saved textured render renders the same; a texel
//! without them, or with all three 1, takes the fabric's albedo as it is.
//!
//! `B` (background shows the map), optional: written by `render --save-gbuffer`, 1 on the
//! background texels of a render, whose view is the negated camera ray. A file with a `B`
//! channel is a saved render: its background texels with `B` = 1 show the map along `-V`, as
//! in the render it was saved from ([`load_render`]); without it the background is black.
//!
//! Depth only matters in scenes of several objects, where G-buffers are composited by it
//! (the nearest surface wins): a texel without one (no `Z` channel, or a `Z` that is not
//! finite and positive) lies behind every surface that has a depth, and of two surfaces at
//! the same depth (two G-buffers without `Z`, say) the object listed first wins.
//!
//! A texel with a NaN or infinite value in any vector or in `A` is not an error: it becomes
//! background (coverage 0, normal and tangent zero, view `(0, 0, 1)`, so no non-finite value
//! reaches the GPU) and is counted in [`GBuffer::invalid`]. A finite `A` is clamped to [0, 1].

use std::path::Path;

use exr::prelude::FlatSamples;

use crate::error::{Error, Result};
use crate::exrio;
use crate::layouts::GpuGBufferTexel;

/// The view direction of texels in a file without `V.*` channels.
pub const DEFAULT_VIEW: [f32; 3] = [0.0, 0.0, 1.0];

/// Largest accepted G-buffer side, in pixels (a bound on the memory a file can demand).
pub const MAX_SIDE: u32 = 16384;

/// One G-buffer pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GBufferTexel {
    /// Surface normal, world space, not necessarily unit length.
    pub normal: [f32; 3],
    /// Thread tangent, world space, not necessarily unit length or orthogonal to the normal.
    pub tangent: [f32; 3],
    /// Unit direction from the surface point toward the viewer.
    pub view: [f32; 3],
    /// Coverage in [0, 1]; 0 is background.
    pub coverage: f32,
    /// Distance from the eye to the surface point (finite, > 0), or none (composited behind
    /// every surface that has a depth).
    pub depth: Option<f32>,
    /// Factors of the volume albedo, each in [0, 1] (an albedo texture's), or none (1).
    pub albedo: Option<[f32; 3]>,
}

impl GBufferTexel {
    /// A background texel: zero vectors, the default view, coverage 0.
    pub const BACKGROUND: GBufferTexel = GBufferTexel {
        normal: [0.0; 3],
        tangent: [0.0; 3],
        view: DEFAULT_VIEW,
        coverage: 0.0,
        depth: None,
        albedo: None,
    };

    /// A texel as the G-buffer passes wrote it (depth in `view.w`, none when not positive;
    /// a composite's object index in `tangent.w` is dropped).
    pub fn from_gpu(t: &GpuGBufferTexel) -> GBufferTexel {
        let [n, tg, v] = [t.normal_coverage, t.tangent, t.view];
        GBufferTexel {
            normal: [n[0], n[1], n[2]],
            tangent: [tg[0], tg[1], tg[2]],
            view: [v[0], v[1], v[2]],
            coverage: n[3],
            depth: (v[3].is_finite() && v[3] > 0.0).then_some(v[3]),
            albedo: (t.albedo[3] > 0.0).then(|| t.albedo_factor()),
        }
    }

    /// The texel as the GPU passes take it: depth in `view.w` (0 when none).
    pub fn gpu(&self) -> GpuGBufferTexel {
        let [n, t, v] = [self.normal, self.tangent, self.view];
        GpuGBufferTexel {
            normal_coverage: [n[0], n[1], n[2], self.coverage],
            tangent: [t[0], t[1], t[2], 0.0],
            view: [v[0], v[1], v[2], self.depth.unwrap_or(0.0)],
            albedo: self.albedo.map_or([0.0; 4], |a| [a[0], a[1], a[2], 1.0]),
        }
    }
}

/// A G-buffer image, row-major, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct GBuffer {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// `width * height` texels.
    pub texels: Vec<GBufferTexel>,
    /// Texels that held a NaN or infinite value and were made background.
    pub invalid: usize,
}

/// The required channels, in `[normal, tangent]` order.
const REQUIRED: [&str; 6] = ["N.X", "N.Y", "N.Z", "T.X", "T.Y", "T.Z"];
/// The optional view channels.
const VIEW: [&str; 3] = ["V.X", "V.Y", "V.Z"];
/// The optional coverage channel.
const COVERAGE: &str = "A";
/// The optional depth channel.
const DEPTH: &str = "Z";
/// The optional albedo-factor channels.
const ALBEDO: [&str; 3] = ["albedo.R", "albedo.G", "albedo.B"];
/// The optional channel of a saved render's background (1: the map along `-V`).
const BACKGROUND_MAP: &str = "B";

/// Loads a G-buffer from an OpenEXR file (see the module docs for the channels and what
/// happens to non-finite values). Uses the first layer that has all the required channels.
pub fn load(path: &Path) -> Result<GBuffer> {
    load_render(path).map(|(g, _)| g)
}

/// [`load`], and whether the file is a saved render (it has a `B` channel): then its
/// background texels without `B` = 1 get a zero view (the shade pass shows the map only
/// along a texel's view).
pub fn load_render(path: &Path) -> Result<(GBuffer, bool)> {
    let max = MAX_SIDE as usize;
    let layers = exrio::read_layers(path, Some((max, max)))?;
    let Some(layer) = layers
        .iter()
        .find(|l| REQUIRED.iter().all(|n| l.channel(n).is_some()))
    else {
        let present =
            |l: &exrio::ExrLayer| REQUIRED.iter().filter(|n| l.channel(n).is_some()).count();
        let best = layers.iter().max_by_key(|l| present(l));
        let missing: Vec<&str> = REQUIRED
            .iter()
            .copied()
            .filter(|n| best.is_none_or(|l| l.channel(n).is_none()))
            .collect();
        let found = best.map(|l| l.channel_list()).unwrap_or_default();
        return Err(Error::file(
            path,
            format!(
                "G-buffer is missing channels {} (found: {found})",
                missing.join(" ")
            ),
        ));
    };

    let get = |name: &str| layer.channel(name);
    let required: Vec<&[f32]> = REQUIRED.iter().filter_map(|n| get(n)).collect();
    let view: Option<Vec<&[f32]>> = VIEW.iter().map(|n| get(n)).collect();
    let coverage = get(COVERAGE);
    let depth = get(DEPTH);
    let background_map = get(BACKGROUND_MAP);
    let albedo: Option<Vec<&[f32]>> = ALBEDO.iter().map(|n| get(n)).collect();

    let n = layer.width * layer.height;
    let mut texels = Vec::with_capacity(n);
    let mut invalid = 0;
    for k in 0..n {
        let normal = [required[0][k], required[1][k], required[2][k]];
        let tangent = [required[3][k], required[4][k], required[5][k]];
        let view = view
            .as_ref()
            .map_or(DEFAULT_VIEW, |v| [v[0][k], v[1][k], v[2][k]]);
        let a = coverage.map(|a| a[k]);
        let factors = albedo.as_ref().map(|c| [c[0][k], c[1][k], c[2][k]]);
        let finite = normal
            .iter()
            .chain(&tangent)
            .chain(&view)
            .chain(a.as_ref())
            .chain(factors.iter().flatten())
            .all(|c| c.is_finite());
        if !finite {
            invalid += 1;
            texels.push(GBufferTexel::BACKGROUND);
            continue;
        }
        let coverage = match a {
            Some(a) => a.clamp(0.0, 1.0),
            None => {
                // Squared in f32: a tangent so short that its square underflows is zero too.
                let length2: f32 = tangent.iter().map(|c| c * c).sum();
                if length2 > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
        };
        let depth = depth.map(|z| z[k]).filter(|z| z.is_finite() && *z > 0.0);
        let view = match background_map {
            Some(b) if coverage == 0.0 && (b[k].is_nan() || b[k] <= 0.5) => [0.0; 3],
            _ => view,
        };
        texels.push(GBufferTexel {
            normal,
            tangent,
            view,
            coverage,
            depth,
            // Factors of 1 are no factors (what `save` writes for a texel without them).
            albedo: factors
                .map(|f| f.map(|c| c.clamp(0.0, 1.0)))
                .filter(|f| *f != [1.0; 3]),
        });
    }
    // Sizes were bounded by `read_layers`, so they fit in u32.
    let g = GBuffer {
        width: layer.width as u32,
        height: layer.height as u32,
        texels,
        invalid,
    };
    Ok((g, background_map.is_some()))
}

impl GBuffer {
    /// The texels as the GPU passes take them ([`GBufferTexel::gpu`]).
    pub fn gpu_texels(&self) -> Vec<GpuGBufferTexel> {
        self.texels.iter().map(GBufferTexel::gpu).collect()
    }

    /// Writes the G-buffer as f32 channels `N.* T.* V.* A` (ZIP), `Z` when any texel
    /// has a depth (0 where one has none) and `albedo.*` when any has albedo factors (1
    /// where one has none), atomically.
    ///
    /// Panics if `texels.len() != width * height` (a broken invariant).
    pub fn save(&self, path: &Path) -> Result<()> {
        self.save_render(path, false)
    }

    /// [`GBuffer::save`]; with `background_map`, a saved render's: a `B` channel, 1 on the
    /// background texels with a view (coverage 0), so that [`load_render`] shows the map
    /// there again.
    pub fn save_render(&self, path: &Path, background_map: bool) -> Result<()> {
        assert_eq!(
            self.texels.len(),
            self.width as usize * self.height as usize,
            "G-buffer texel count"
        );
        let channel = |f: &dyn Fn(&GBufferTexel) -> f32| {
            FlatSamples::F32(self.texels.iter().map(f).collect())
        };
        let mut channels = vec![
            ("N.X", channel(&|t| t.normal[0])),
            ("N.Y", channel(&|t| t.normal[1])),
            ("N.Z", channel(&|t| t.normal[2])),
            ("T.X", channel(&|t| t.tangent[0])),
            ("T.Y", channel(&|t| t.tangent[1])),
            ("T.Z", channel(&|t| t.tangent[2])),
            ("V.X", channel(&|t| t.view[0])),
            ("V.Y", channel(&|t| t.view[1])),
            ("V.Z", channel(&|t| t.view[2])),
            (COVERAGE, channel(&|t| t.coverage)),
        ];
        if self.texels.iter().any(|t| t.depth.is_some()) {
            channels.push((DEPTH, channel(&|t| t.depth.unwrap_or(0.0))));
        }
        if self.texels.iter().any(|t| t.albedo.is_some()) {
            for (c, name) in ALBEDO.iter().enumerate() {
                channels.push((name, channel(&|t| t.albedo.map_or(1.0, |a| a[c]))));
            }
        }
        if background_map {
            let shows = |t: &GBufferTexel| t.coverage == 0.0 && t.view != [0.0; 3];
            channels.push((BACKGROUND_MAP, channel(&|t| f32::from(u8::from(shows(t))))));
        }
        let bytes = exrio::encode(path, self.width as usize, self.height as usize, channels)?;
        crate::output::write_atomically(path, &bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::TempDir;
    use exr::prelude::f16;

    fn sample_gbuffer() -> GBuffer {
        let (width, height) = (5u32, 3u32);
        let texels = (0..width * height)
            .map(|k| {
                let x = k as f32;
                GBufferTexel {
                    normal: [x, 1.0, -x],
                    tangent: [1.0, x * 0.5, 0.25],
                    view: [0.0, 0.6, 0.8],
                    coverage: (k % 2) as f32 * 0.5,
                    depth: None,
                    albedo: (k % 3 == 0).then_some([0.25, x / 15.0, 1.0]),
                }
            })
            .collect();
        GBuffer {
            width,
            height,
            texels,
            invalid: 0,
        }
    }

    fn write(path: &Path, width: usize, height: usize, channels: Vec<(&str, FlatSamples)>) {
        std::fs::write(path, exrio::encode(path, width, height, channels).unwrap()).unwrap();
    }

    #[test]
    fn save_load_round_trip() {
        let dir = TempDir::new("gbuffer_round_trip");
        let path = dir.join("g.exr");
        let g = sample_gbuffer();
        g.save(&path).unwrap();
        assert_eq!(load(&path).unwrap(), g);
        assert_eq!(dir.entries(), vec!["g.exr".to_string()]);
    }

    #[test]
    fn depth_round_trips_and_bad_depths_are_none() {
        let dir = TempDir::new("gbuffer_depth");
        let path = dir.join("z.exr");
        let mut g = sample_gbuffer();
        g.texels[0].depth = Some(2.5);
        g.texels[3].depth = Some(1e-3);
        g.save(&path).unwrap();
        let loaded = load(&path).unwrap();
        assert_eq!(loaded, g);
        assert_eq!(loaded.gpu_texels()[0].view[3], 2.5);
        assert_eq!(loaded.gpu_texels()[1].view[3], 0.0);
        // Z that is not finite and positive is no depth (and the texel stays valid).
        let zeros = |n: usize| FlatSamples::F32(vec![0.0; n]);
        let ones = |n: usize| FlatSamples::F32(vec![1.0; n]);
        write(
            &path,
            4,
            1,
            vec![
                ("N.X", zeros(4)),
                ("N.Y", zeros(4)),
                ("N.Z", ones(4)),
                ("T.X", ones(4)),
                ("T.Y", zeros(4)),
                ("T.Z", zeros(4)),
                (
                    "Z",
                    FlatSamples::F32(vec![3.0, -1.0, f32::NAN, f32::INFINITY]),
                ),
            ],
        );
        let loaded = load(&path).unwrap();
        let depths: Vec<Option<f32>> = loaded.texels.iter().map(|t| t.depth).collect();
        assert_eq!(depths, vec![Some(3.0), None, None, None]);
        assert_eq!(loaded.invalid, 0);
    }

    #[test]
    fn half_channels_without_view_or_coverage_use_the_defaults() {
        let dir = TempDir::new("gbuffer_defaults");
        let path = dir.join("half.exr");
        let half = |v: [f32; 4]| FlatSamples::F16(v.iter().map(|&x| f16::from_f32(x)).collect());
        // Texel 1 has a zero tangent (background); texel 3 a tiny but non-zero one (foreground).
        write(
            &path,
            2,
            2,
            vec![
                ("N.X", half([0.0; 4])),
                ("N.Y", half([1.0; 4])),
                ("N.Z", half([0.0; 4])),
                ("T.X", half([1.0, 0.0, 0.5, 1e-7])),
                ("T.Y", half([0.0; 4])),
                ("T.Z", half([0.0, 0.0, 0.5, 0.0])),
            ],
        );
        let g = load(&path).unwrap();
        assert_eq!((g.width, g.height, g.invalid), (2, 2, 0));
        let coverage: Vec<f32> = g.texels.iter().map(|t| t.coverage).collect();
        assert_eq!(coverage, vec![1.0, 0.0, 1.0, 1.0]);
        assert!(g.texels.iter().all(|t| t.view == DEFAULT_VIEW));
        assert_eq!(g.texels[2].tangent, [0.5, 0.0, 0.5]);
    }

    #[test]
    fn missing_channels_are_named() {
        let dir = TempDir::new("gbuffer_missing");
        let path = dir.join("normals_only.exr");
        let zeros = || FlatSamples::F32(vec![0.0; 4]);
        write(
            &path,
            2,
            2,
            vec![
                ("N.X", zeros()),
                ("N.Y", zeros()),
                ("N.Z", zeros()),
                ("T.X", zeros()),
            ],
        );
        let e = load(&path).unwrap_err().to_string();
        assert!(
            e.contains("normals_only.exr") && e.contains("T.Y T.Z"),
            "{e}"
        );
        assert!(!e.contains("N.X N.Y"), "{e}");
    }

    #[test]
    fn non_finite_texels_become_background_and_are_counted() {
        let dir = TempDir::new("gbuffer_non_finite");
        let path = dir.join("nan.exr");
        let mut g = sample_gbuffer();
        g.texels[1].normal[2] = f32::NAN;
        g.texels[4].view[0] = f32::INFINITY;
        g.texels[7].coverage = f32::NAN;
        g.save(&path).unwrap();
        let loaded = load(&path).unwrap();
        assert_eq!(loaded.invalid, 3);
        for k in [1, 4, 7] {
            assert_eq!(loaded.texels[k], GBufferTexel::BACKGROUND);
        }
        assert_eq!(loaded.texels[3], g.texels[3]);
    }

    #[test]
    fn coverage_is_clamped_and_truncated_files_are_errors() {
        let dir = TempDir::new("gbuffer_clamp_truncated");
        let path = dir.join("g.exr");
        let mut g = sample_gbuffer();
        g.texels[0].coverage = 2.0;
        g.texels[1].coverage = -1.0;
        g.save(&path).unwrap();
        let loaded = load(&path).unwrap();
        assert_eq!(
            [loaded.texels[0].coverage, loaded.texels[1].coverage],
            [1.0, 0.0]
        );

        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let e = load(&path).unwrap_err().to_string();
        assert!(e.contains("g.exr"), "{e}");
        let e = load(&dir.join("absent.exr")).unwrap_err().to_string();
        assert!(e.contains("absent.exr"), "{e}");
        // An empty file says so, as an empty map does.
        std::fs::write(&path, b"").unwrap();
        let e = load(&path).unwrap_err().to_string();
        assert!(e.contains("g.exr: empty file"), "{e}");
    }
}
