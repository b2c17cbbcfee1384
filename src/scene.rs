//! Scene files: a TOML description of the environment, camera, objects (shape, mesh or
//! G-buffer, each with a fabric and an effect set) and quality settings.
//!
//! `assets/scenes/example.toml` documents the format. Every section and key is optional
//! except at least one `[[object]]`; unknown keys, wrong types and bad values are
//! [`Error::BadFileAt`] errors whose message reads `file.toml:LINE: key: what is wrong`, with
//! the key as a path (`object[1].fabric.eta`, objects counted from 0).

use std::path::{Path, PathBuf};

use glam::Vec3;
use serde::Deserialize;
use toml::Spanned;

use crate::config::{
    validate_image_size, Camera, Effects, FitConfig, LambdaPhiMode, Pieces, ShadeConfig, Shape,
    TableConfig, EFFECT_NAMES,
};
use crate::envmap::EnvMap;
use crate::error::{Error, Result};
use crate::fabric::file::FabricValue;
use crate::fabric::{self, Fabric, Scattering};
use crate::texture::TextureSpec;

use crate::toml_source::keys::start_of;
use crate::toml_source::Source as Ctx;

mod animation;

pub use animation::AnimationSpec;

/// A loaded scene, every default filled in and every path resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    /// The environment map and how it is transformed.
    pub environment: EnvironmentSpec,
    /// The camera.
    pub camera: CameraSpec,
    /// The objects, at least one.
    pub objects: Vec<ObjectSpec>,
    /// Quality settings.
    pub quality: QualitySpec,
    /// `[animation]`: a sequence of frames, if the file makes one.
    pub animation: Option<AnimationSpec>,
}

/// `[environment]`.
#[derive(Clone, Debug, PartialEq)]
pub struct EnvironmentSpec {
    /// The map, resolved against the scene file's directory; `None`: the bundled default.
    pub path: Option<PathBuf>,
    /// Rotation about +Y, degrees, right-handed (counter-clockwise seen from above): a feature
    /// at azimuth `phi` moves to `phi - rotation`. Finite.
    pub rotation_deg: f64,
    /// Factor on the map's radiance, finite and >= 0.
    pub intensity: f64,
}

/// `[camera]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraSpec {
    /// Eye position.
    pub position: Vec3,
    /// Point looked at (differs from `position`).
    pub target: Vec3,
    /// Vertical field of view, degrees, in (0, 180).
    pub fov_deg: f32,
    /// Image width, 1..=[`crate::config::MAX_IMAGE_SIDE`].
    pub width: u32,
    /// Image height, 1..=[`crate::config::MAX_IMAGE_SIDE`].
    pub height: u32,
    /// Whether the file places the camera (gives its position or target); a camera not
    /// placed frames a mesh or several objects ([`Camera::framing`]).
    pub placed: bool,
    /// Whether the file gives the field of view (which then holds over a mesh file's
    /// camera, placed or not).
    pub fov_given: bool,
    /// Whether the file gives the image size (else a mesh file's camera aspect ratio may
    /// shape the default).
    pub sized: bool,
}

/// Where an object's G-buffer comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum ObjectSource {
    /// A built-in shape (`shape = "sphere"` or `"drape"`).
    Shape(Shape),
    /// An OBJ mesh (`mesh = "..."`), resolved against the scene file's directory.
    Mesh(PathBuf),
    /// A G-buffer EXR (`gbuffer = "..."`), resolved against the scene file's directory.
    GBuffer(PathBuf),
}

/// One `[[object]]`.
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectSpec {
    /// Its geometry.
    pub source: ObjectSource,
    /// Its fabric (default: linen-plain).
    pub fabric: Fabric,
    /// Its effects (default: all).
    pub effects: Effects,
    /// A mesh's materials mapped to fabrics by name (`materials = { Silk = "satin-charmeuse" }`):
    /// the mesh's triangles of each named material take that fabric, the others `fabric`.
    pub materials: Vec<(String, Fabric)>,
    /// Its textures (`[object.texture]`: `albedo`, `rotation`, `scale`), paths resolved
    /// against the scene file's directory; a shape's or a mesh's only.
    pub texture: TextureSpec,
}

/// `[quality]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QualitySpec {
    /// Lobe count, 1..=[`crate::sg::MAX_LOBES`].
    pub lobes: usize,
    /// Quadrature intervals, 1..=[`crate::config::MAX_INTERVALS`].
    pub intervals: u32,
    /// Table size (`table_size = [lambda samples, u samples]`); range as the default.
    pub table: TableConfig,
    /// Azimuthal sharpness mode (`lambda_phi = "interpolated"`, `"node"` or `"frozen"`).
    pub lambda_phi: LambdaPhiMode,
    /// The quadrature's pieces (`pieces = "quadratic"` or `"linear"`).
    pub pieces: Pieces,
}

impl Default for EnvironmentSpec {
    fn default() -> Self {
        EnvironmentSpec {
            path: None,
            rotation_deg: 0.0,
            intensity: 1.0,
        }
    }
}

impl Default for CameraSpec {
    /// `Camera::default_for(Shape::Sphere)` at 512 x 512.
    fn default() -> Self {
        let c = Camera::default_for(Shape::Sphere);
        CameraSpec {
            position: c.eye,
            target: c.target,
            fov_deg: c.fov_y_deg,
            width: 512,
            height: 512,
            placed: false,
            fov_given: false,
            sized: false,
        }
    }
}

impl Default for QualitySpec {
    /// The defaults of [`FitConfig`], [`ShadeConfig`] and [`TableConfig`].
    fn default() -> Self {
        let shade = ShadeConfig::default();
        QualitySpec {
            lobes: FitConfig::default().lobes,
            intervals: shade.intervals,
            table: TableConfig::default(),
            lambda_phi: shade.lambda_phi,
            pieces: shade.pieces,
        }
    }
}

impl CameraSpec {
    /// The camera of the G-buffer pass.
    pub fn camera(&self) -> Camera {
        Camera {
            eye: self.position,
            target: self.target,
            fov_y_deg: self.fov_deg,
        }
    }
}

impl QualitySpec {
    /// The default fit settings with this lobe count.
    pub fn fit_config(&self) -> FitConfig {
        FitConfig {
            lobes: self.lobes,
            ..FitConfig::default()
        }
    }

    /// Shade settings for an object with `effects`.
    pub fn shade_config(&self, effects: Effects) -> ShadeConfig {
        ShadeConfig {
            intervals: self.intervals,
            pieces: self.pieces,
            lambda_phi: self.lambda_phi,
            effects,
            ..ShadeConfig::default()
        }
    }
}

impl Scene {
    /// Rotates `env` about +Y by [`EnvironmentSpec::rotation_deg`] and multiplies it by
    /// [`EnvironmentSpec::intensity`].
    ///
    /// See [`EnvMap::rotate_and_scale`].
    pub fn apply_rotation_intensity(&self, env: &mut EnvMap) {
        env.rotate_and_scale(self.environment.rotation_deg, self.environment.intensity);
    }
}

/// Reads and parses a scene file.
pub fn load(path: &Path) -> Result<Scene> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse(&text, path)
}

/// Parses a scene; `path` names the file in messages and is the base of relative paths.
pub fn parse(text: &str, path: &Path) -> Result<Scene> {
    let ctx = Ctx { text, path };
    let raw: RawScene = toml::from_str(text).map_err(|e| ctx.toml_error(&e))?;
    ctx.build(raw)
}

// ---------------------------------------------------------------------------------------
// Raw (as written) form.

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScene {
    environment: Option<RawEnvironment>,
    camera: Option<RawCamera>,
    #[serde(default)]
    object: Vec<RawObject>,
    quality: Option<RawQuality>,
    animation: Option<animation::RawAnimation>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEnvironment {
    path: Option<Spanned<String>>,
    rotation: Option<Spanned<f64>>,
    intensity: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCamera {
    position: Option<Spanned<[f64; 3]>>,
    target: Option<Spanned<[f64; 3]>>,
    fov: Option<Spanned<f64>>,
    size: Option<Spanned<[i64; 2]>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawObject {
    shape: Option<Spanned<String>>,
    mesh: Option<Spanned<String>>,
    gbuffer: Option<Spanned<String>>,
    fabric: Option<Spanned<FabricValue>>,
    effects: Option<Spanned<Vec<Spanned<String>>>>,
    materials: Option<Spanned<std::collections::BTreeMap<String, Spanned<FabricValue>>>>,
    texture: Option<Spanned<RawTexture>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTexture {
    albedo: Option<Spanned<String>>,
    rotation: Option<Spanned<String>>,
    scale: Option<Spanned<toml::Value>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawQuality {
    lobes: Option<Spanned<i64>>,
    intervals: Option<Spanned<i64>>,
    table_size: Option<Spanned<[i64; 2]>>,
    lambda_phi: Option<Spanned<String>>,
    pieces: Option<Spanned<String>>,
}

// ---------------------------------------------------------------------------------------
// Validation.

impl Ctx<'_> {
    fn build(&self, raw: RawScene) -> Result<Scene> {
        let environment = match raw.environment {
            Some(e) => self.environment(e)?,
            None => EnvironmentSpec::default(),
        };
        let camera = match raw.camera {
            Some(c) => self.camera(c)?,
            None => CameraSpec::default(),
        };
        if raw.object.is_empty() {
            return Err(self.err(0..0, "object", "a scene needs at least one [[object]]"));
        }
        let objects = raw
            .object
            .into_iter()
            .enumerate()
            .map(|(i, o)| self.object(i, o))
            .collect::<Result<Vec<_>>>()?;
        let quality = match raw.quality {
            Some(q) => self.quality(q)?,
            None => QualitySpec::default(),
        };
        let animation = match raw.animation {
            Some(a) => {
                let start = start_of(self.text, "animation").unwrap_or(0..0);
                Some(animation::build(self, a, start)?)
            }
            None => None,
        };
        Ok(Scene {
            environment,
            camera,
            objects,
            quality,
            animation,
        })
    }

    fn environment(&self, e: RawEnvironment) -> Result<EnvironmentSpec> {
        let mut out = EnvironmentSpec::default();
        if let Some(p) = e.path {
            if p.get_ref().is_empty() {
                return Err(self.err(p.span(), "environment.path", "empty path"));
            }
            out.path = Some(self.resolve(p.get_ref()));
        }
        if let Some(r) = e.rotation {
            if !r.get_ref().is_finite() {
                return Err(self.err(r.span(), "environment.rotation", "must be finite"));
            }
            out.rotation_deg = *r.get_ref();
        }
        if let Some(k) = e.intensity {
            let v = *k.get_ref();
            if !(v.is_finite() && v >= 0.0 && v <= f32::MAX as f64) {
                return Err(self.err(
                    k.span(),
                    "environment.intensity",
                    format!("{v}: must be finite and >= 0"),
                ));
            }
            out.intensity = v;
        }
        Ok(out)
    }

    fn vec3(&self, v: &Spanned<[f64; 3]>, key: &str) -> Result<Vec3> {
        let a = v.get_ref();
        if !a
            .iter()
            .all(|c| c.is_finite() && c.abs() <= f32::MAX as f64)
        {
            return Err(self.err(v.span(), key, format!("{a:?}: must be finite")));
        }
        Ok(Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32))
    }

    fn camera(&self, c: RawCamera) -> Result<CameraSpec> {
        let mut out = CameraSpec::default();
        if let Some(p) = &c.position {
            out.position = self.vec3(p, "camera.position")?;
        }
        if let Some(t) = &c.target {
            out.target = self.vec3(t, "camera.target")?;
        }
        if let Some(f) = &c.fov {
            out.fov_deg = *f.get_ref() as f32;
        }
        out.placed = c.position.is_some() || c.target.is_some();
        out.fov_given = c.fov.is_some();
        out.sized = c.size.is_some();
        if let Err(e) = out.camera().validate() {
            // The fov's own range, else the eye and target: blame the key given last.
            let (key, span, shown) = match (&e, &c.fov, &c.target, &c.position) {
                (Error::BadParameter { name, .. }, Some(f), _, _) if name == "fov" => {
                    ("camera.fov", Some(f.span()), f.get_ref().to_string())
                }
                (_, _, Some(t), _) => ("camera.target", Some(t.span()), String::new()),
                (_, _, None, p) => (
                    "camera.position",
                    p.as_ref().map(|p| p.span()),
                    String::new(),
                ),
            };
            return Err(self.range_err(span.unwrap_or(0..0), key, &shown, e));
        }
        if let Some(s) = c.size {
            let [w, h] = *s.get_ref();
            let side = |v: i64| u32::try_from(v).unwrap_or(0);
            validate_image_size(side(w), side(h))
                .map_err(|e| self.range_err(s.span(), "camera.size", &format!("[{w}, {h}]"), e))?;
            (out.width, out.height) = (side(w), side(h));
        }
        Ok(out)
    }

    fn object(&self, i: usize, o: RawObject) -> Result<ObjectSpec> {
        let key = format!("object[{i}]");
        let given: Vec<(&str, &Spanned<String>)> = [
            ("shape", &o.shape),
            ("mesh", &o.mesh),
            ("gbuffer", &o.gbuffer),
        ]
        .into_iter()
        .filter_map(|(n, v)| v.as_ref().map(|v| (n, v)))
        .collect();
        let source = match given.as_slice() {
            [] => {
                let span = o
                    .fabric
                    .as_ref()
                    .map(|f| f.span())
                    .or(o.effects.as_ref().map(|e| e.span()))
                    .or_else(|| start_of(self.text, &key))
                    .unwrap_or(0..0);
                return Err(self.err(
                    span,
                    &key,
                    "needs exactly one of shape, mesh, gbuffer; none given",
                ));
            }
            [(name, v)] => {
                let s = v.get_ref();
                match *name {
                    "shape" => ObjectSource::Shape(match s.as_str() {
                        "sphere" => Shape::Sphere,
                        "drape" => Shape::Drape,
                        other => {
                            return Err(self.err(
                                v.span(),
                                &format!("{key}.shape"),
                                format!("unknown shape \"{other}\"; known: sphere, drape"),
                            ))
                        }
                    }),
                    _ if s.is_empty() => {
                        return Err(self.err(v.span(), &format!("{key}.{name}"), "empty path"))
                    }
                    "mesh" => ObjectSource::Mesh(self.resolve(s)),
                    _ => ObjectSource::GBuffer(self.resolve(s)),
                }
            }
            [(a, _), (b, v), ..] => {
                return Err(self.err(
                    v.span(),
                    &format!("{key}.{b}"),
                    format!("needs exactly one of shape, mesh, gbuffer; {a} is also given"),
                ))
            }
        };
        let fabric = match o.fabric {
            None => Fabric::from(Scattering::linen_plain()),
            Some(f) => fabric::file::from_value(self, &format!("{key}.fabric"), f)?,
        };
        let effects = match o.effects {
            None => Effects::ALL,
            Some(e) => self.effects(&format!("{key}.effects"), e)?,
        };
        let materials = match o.materials {
            None => Vec::new(),
            Some(m) => {
                if !matches!(source, ObjectSource::Mesh(_)) {
                    return Err(self.err(
                        m.span(),
                        &format!("{key}.materials"),
                        "only a mesh has materials",
                    ));
                }
                m.into_inner()
                    .into_iter()
                    .map(|(name, value)| {
                        let fabric = fabric::file::from_value(
                            self,
                            &format!("{key}.materials.{name}"),
                            value,
                        )?;
                        Ok((name, fabric))
                    })
                    .collect::<Result<Vec<_>>>()?
            }
        };
        let texture = match o.texture {
            None => TextureSpec::default(),
            Some(t) => {
                if matches!(source, ObjectSource::GBuffer(_)) {
                    return Err(self.err(
                        t.span(),
                        &format!("{key}.texture"),
                        "textures follow a shape's or a mesh's UVs; a G-buffer has none",
                    ));
                }
                let span = t.span();
                self.texture(&format!("{key}.texture"), span, t.into_inner())?
            }
        };
        Ok(ObjectSpec {
            source,
            fabric,
            effects,
            materials,
            texture,
        })
    }

    fn texture(
        &self,
        key: &str,
        span: std::ops::Range<usize>,
        t: RawTexture,
    ) -> Result<TextureSpec> {
        let path = |name: &str, v: Option<Spanned<String>>| -> Result<Option<PathBuf>> {
            match v {
                None => Ok(None),
                Some(v) if v.get_ref().is_empty() => {
                    Err(self.err(v.span(), &format!("{key}.{name}"), "empty path"))
                }
                Some(v) => Ok(Some(self.resolve(v.get_ref()))),
            }
        };
        let mut spec = TextureSpec {
            albedo: path("albedo", t.albedo)?,
            rotation: path("rotation", t.rotation)?,
            ..TextureSpec::default()
        };
        if let Some(s) = t.scale {
            let number = |v: &toml::Value| match v {
                toml::Value::Float(f) => Some(*f as f32),
                toml::Value::Integer(i) => Some(*i as f32),
                _ => None,
            };
            let scale = match s.get_ref() {
                toml::Value::Array(a) if a.len() == 2 => {
                    number(&a[0]).zip(number(&a[1])).map(|(u, v)| [u, v])
                }
                v => number(v).map(|x| [x, x]),
            };
            let key = format!("{key}.scale");
            let Some(scale) = scale else {
                return Err(self.err(
                    s.span(),
                    &key,
                    "a number (repetitions per unit of u and v) or [u, v]",
                ));
            };
            crate::texture::validate_scale(scale)
                .map_err(|e| self.range_err(s.span(), &key, &s.get_ref().to_string(), e))?;
            spec.scale = scale;
        }
        if !spec.any() {
            return Err(self.err(span, key, "names no texture: give albedo, rotation or both"));
        }
        Ok(spec)
    }

    fn effects(&self, key: &str, e: Spanned<Vec<Spanned<String>>>) -> Result<Effects> {
        for (i, name) in e.get_ref().iter().enumerate() {
            let n = name.get_ref().as_str();
            if n != "all" && !EFFECT_NAMES.contains(&n) {
                return Err(self.err(
                    name.span(),
                    &format!("{key}[{i}]"),
                    format!(
                        "unknown effect \"{n}\"; known: all, {}",
                        EFFECT_NAMES.join(", ")
                    ),
                ));
            }
        }
        let list: Vec<&str> = e.get_ref().iter().map(|s| s.get_ref().as_str()).collect();
        Effects::parse(&list.join(","))
            .map_err(|_| self.err(e.span(), key, "enable at least one of surface, volume, kd"))
    }

    fn quality(&self, q: RawQuality) -> Result<QualitySpec> {
        let mut out = QualitySpec::default();
        if let Some(l) = q.lobes {
            let v = *l.get_ref();
            out.lobes = usize::try_from(v).unwrap_or(0);
            out.fit_config()
                .validate()
                .map_err(|e| self.range_err(l.span(), "quality.lobes", &v.to_string(), e))?;
        }
        if let Some(n) = q.intervals {
            let v = *n.get_ref();
            out.intervals = u32::try_from(v).unwrap_or(0);
            out.shade_config(Effects::ALL)
                .validate()
                .map_err(|e| self.range_err(n.span(), "quality.intervals", &v.to_string(), e))?;
        }
        if let Some(t) = q.table_size {
            let [a, b] = *t.get_ref();
            out.table.lambda_samples = u32::try_from(a).unwrap_or(0);
            out.table.u_samples = u32::try_from(b).unwrap_or(0);
            out.table.validate().map_err(|e| {
                self.range_err(t.span(), "quality.table_size", &format!("[{a}, {b}]"), e)
            })?;
        }
        if let Some(m) = q.lambda_phi {
            let key = "quality.lambda_phi";
            out.lambda_phi =
                self.named(&m, key, "mode", &LambdaPhiMode::ALL, LambdaPhiMode::name)?;
        }
        if let Some(m) = q.pieces {
            out.pieces = self.named(&m, "quality.pieces", "pieces", &Pieces::ALL, Pieces::name)?;
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SCENES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/scenes");

    fn p() -> &'static Path {
        Path::new("dir/bad.toml")
    }

    /// Parses `text` (which must fail) and checks the message names file, line and key.
    fn fails(text: &str, line: usize, key: &str) -> String {
        let e = parse(text, p()).expect_err(text);
        let s = e.to_string();
        let Error::BadFileAt {
            path,
            line: at,
            key: k,
            ..
        } = &e
        else {
            panic!("want Error::BadFileAt: {s}");
        };
        assert_eq!((path.as_path(), *at, k.as_str()), (p(), line, key), "{s}");
        assert!(
            s.contains(&format!("bad.toml:{line}: ")),
            "want line {line}: {s}"
        );
        assert!(s.contains(&format!(" {key}: ")), "want key {key}: {s}");
        s
    }

    const OBJ: &str = "[[object]]\nshape = \"sphere\"\n";

    #[test]
    fn unparsable_and_repeated_values_name_their_own_key() {
        // A float out of range and a key given twice name that key, not the one before.
        let camera = "[camera]\ntarget = [0.0, 0.0, 0.0]\nsize = [64, 64]\n";
        fails(&format!("{camera}fov = 1e400\n{OBJ}"), 4, "camera.fov");
        fails(
            &format!("{camera}fov = 40.0\nfov = 50.0\n{OBJ}"),
            5,
            "camera.fov",
        );
        fails(
            &format!("[environment]\nrotation = 0.0\nintensity = 1e400\n{OBJ}"),
            3,
            "environment.intensity",
        );
        fails(
            &format!("{OBJ}[object.fabric]\neta = 1e999\n"),
            4,
            "object[0].fabric.eta",
        );
        fails(
            &format!("[camera]\nfov = 40.0\ntarget = [0.0, 0.0, 1e400]\n{OBJ}"),
            3,
            "camera.target[2]",
        );
        // Not TOML at all: said so, with no made-up key.
        let e = parse("%%% garbage\n", p()).unwrap_err().to_string();
        assert!(
            e.contains("bad.toml:1: not a valid TOML file") && !e.contains("top level"),
            "{e}"
        );
    }

    #[test]
    fn example_files_parse() {
        let s = load(&Path::new(SCENES).join("example.toml")).unwrap();
        let env = s.environment.path.clone().unwrap();
        assert!(env.ends_with("scenes/../envmaps/sunrise.exr"), "{env:?}");
        assert!(env.exists());
        assert_eq!(s.objects.len(), 1);
        assert_eq!(s.objects[0].source, ObjectSource::Shape(Shape::Sphere));
        assert_eq!(s.objects[0].fabric, Fabric::from(Scattering::linen_plain()));
        assert_eq!(s.objects[0].effects, Effects::ALL);
        // The example spells out the defaults (and so places the camera).
        assert_eq!(
            s.camera,
            CameraSpec {
                placed: true,
                fov_given: true,
                sized: true,
                ..CameraSpec::default()
            }
        );
        assert_eq!(s.quality, QualitySpec::default());
        assert_eq!(
            (s.environment.rotation_deg, s.environment.intensity),
            (0.0, 1.0)
        );

        let d = load(&Path::new(SCENES).join("drape-satin.toml")).unwrap();
        assert!(d.environment.path.unwrap().exists());
        assert_eq!(d.objects[0].source, ObjectSource::Shape(Shape::Drape));
        assert_eq!(
            d.objects[0].fabric,
            Fabric::from(Scattering::satin_charmeuse())
        );
        assert_eq!((d.camera.width, d.camera.height), (640, 480));
        assert_eq!(d.quality.lobes, 16);

        let t = load(&Path::new(SCENES).join("two-objects.toml")).unwrap();
        assert!(t.environment.path.unwrap().exists());
        assert_eq!(t.objects.len(), 2);
        assert_eq!(t.objects[0].source, ObjectSource::Shape(Shape::Drape));
        assert_eq!(t.objects[1].source, ObjectSource::Shape(Shape::Sphere));
        assert_eq!(t.objects[1].fabric.threads[0].kd, 0.6);
        assert_eq!(
            t.objects[1].effects,
            Effects::parse("surface,volume,kd").unwrap()
        );
    }

    #[test]
    fn defaults() {
        let s = parse(OBJ, p()).unwrap();
        assert_eq!(s.environment, EnvironmentSpec::default());
        assert_eq!(s.environment.path, None);
        let c = Camera::default_for(Shape::Sphere);
        assert_eq!(s.camera.camera(), c);
        assert_eq!((s.camera.width, s.camera.height), (512, 512));
        assert_eq!(s.quality.lobes, FitConfig::default().lobes);
        assert_eq!(s.quality.intervals, ShadeConfig::default().intervals);
        assert_eq!(s.quality.table, TableConfig::default());
        assert_eq!(s.quality.lambda_phi, LambdaPhiMode::Interpolated);
        assert_eq!(s.objects[0].fabric, Fabric::from(Scattering::linen_plain()));
        assert_eq!(s.objects[0].effects, Effects::ALL);
        // Partial sections keep the other defaults.
        let s = parse(
            &format!("[camera]\nfov = 30\n{OBJ}[quality]\nlambda_phi = \"frozen\"\n"),
            p(),
        )
        .unwrap();
        assert_eq!(s.camera.fov_deg, 30.0);
        assert_eq!(s.camera.position, c.eye);
        assert_eq!(s.quality.lambda_phi, LambdaPhiMode::Frozen);
        assert_eq!(s.quality.lobes, 10);
        let s = parse(&format!("{OBJ}[quality]\nlambda_phi = \"node\"\n"), p()).unwrap();
        assert_eq!(s.quality.lambda_phi, LambdaPhiMode::PerNode);
        assert_eq!(s.quality.pieces, Pieces::Quadratic);
        let s = parse(&format!("{OBJ}[quality]\npieces = \"linear\"\n"), p()).unwrap();
        assert_eq!(s.quality.pieces, Pieces::Linear);
        assert_eq!(s.quality.shade_config(Effects::ALL).pieces, Pieces::Linear);
    }

    #[test]
    fn inline_fabric_and_effects() {
        let text = "[[object]]\nmesh = \"m.obj\"\n\
            fabric = { eta = 1.5, albedo = [0.1, 0.2, 0.3], kd = 0.4, gamma_s = 10, gamma_v = 20.0 }\n\
            effects = [\"surface\", \"fresnel\"]\n\
            [[object]]\ngbuffer = \"/abs/g.exr\"\nfabric = { preset = \"satin-charmeuse\", kd = 0.5 }\n";
        let s = parse(text, p()).unwrap();
        assert_eq!(
            s.objects[0].fabric,
            Fabric::from(Scattering::from_degrees(1.5, [0.1, 0.2, 0.3], 0.4, 10.0, 20.0).unwrap())
        );
        assert_eq!(
            s.objects[0].effects,
            Effects::parse("surface,fresnel").unwrap()
        );
        assert_eq!(
            s.objects[1].fabric,
            Fabric::from(Scattering {
                kd: 0.5,
                ..Scattering::satin_charmeuse()
            })
        );
        let q = s.quality.shade_config(s.objects[0].effects);
        assert_eq!(q.effects, s.objects[0].effects);
    }

    #[test]
    fn relative_paths_resolve_against_the_scene_directory() {
        let text = "[environment]\npath = \"maps/a.exr\"\n\
            [[object]]\nmesh = \"../m/cloth.obj\"\n[[object]]\ngbuffer = \"/abs/g.exr\"\n";
        let s = parse(text, Path::new("/scenes/x/s.toml")).unwrap();
        assert_eq!(
            s.environment.path,
            Some(PathBuf::from("/scenes/x/maps/a.exr"))
        );
        assert_eq!(
            s.objects[0].source,
            ObjectSource::Mesh(PathBuf::from("/scenes/x/../m/cloth.obj"))
        );
        assert_eq!(
            s.objects[1].source,
            ObjectSource::GBuffer(PathBuf::from("/abs/g.exr"))
        );
        // A bare file name resolves against the working directory.
        let s = parse(text, Path::new("s.toml")).unwrap();
        assert_eq!(s.environment.path, Some(PathBuf::from("maps/a.exr")));
    }

    #[test]
    fn unknown_keys_and_wrong_types() {
        fails("[camera]\nfov = 40\nzoom = 2\n", 3, "camera.zoom");
        fails(&format!("{OBJ}\n[colour]\nx = 1\n"), 4, "colour");
        fails(&format!("{OBJ}colour = \"red\"\n"), 3, "object[0].colour");
        fails(
            &format!("{OBJ}[[object]]\nshape = \"drape\"\nfabric = {{ eta = 1.5, gloss = 2 }}\n"),
            5,
            "object[1].fabric.gloss",
        );
        fails(
            &format!("[camera]\n\nfov = \"wide\"\n{OBJ}"),
            3,
            "camera.fov",
        );
        fails(
            &format!("[camera]\nsize = [512, 512.5]\n{OBJ}"),
            2,
            "camera.size[1]",
        );
        fails(
            &format!("[camera]\nposition = [1, 2]\n{OBJ}"),
            2,
            "camera.position",
        );
        fails(
            &format!("{OBJ}[quality]\nlobes = 1.5\n"),
            4,
            "quality.lobes",
        );
        fails(
            &format!("{OBJ}effects = [\n  \"surface\",\n  3,\n]\n"),
            5,
            "object[0].effects[1]",
        );
        fails(&format!("{OBJ}fabric = 3\n"), 3, "object[0].fabric");
        fails(
            &format!("[environment]\nintensity = \"bright\"\n{OBJ}"),
            2,
            "environment.intensity",
            // A syntax error: the key is the last one read before it.
        );
        fails(
            "[[object]]\nshape = \"sphere\"\nfabric = { eta = 1.5 ",
            3,
            "object[0].fabric.eta",
        );
    }

    #[test]
    fn bad_values() {
        for fov in ["0", "180", "-5", "nan"] {
            fails(&format!("[camera]\nfov = {fov}\n{OBJ}"), 2, "camera.fov");
        }
        fails(
            &format!("\n[camera]\nsize = [0, 512]\n{OBJ}"),
            3,
            "camera.size",
        );
        fails(
            &format!("[camera]\nsize = [512, 0]\n{OBJ}"),
            2,
            "camera.size",
        );
        fails(
            &format!("[camera]\nposition = [1, 2, 3]\ntarget = [1, 2, 3]\n{OBJ}"),
            3,
            "camera.target",
        );
        for n in ["0", "65", "-1"] {
            fails(
                &format!("{OBJ}[quality]\nlobes = {n}\n"),
                4,
                "quality.lobes",
            );
            fails(
                &format!("{OBJ}[quality]\n\nintervals = {n}\n"),
                5,
                "quality.intervals",
            );
        }
        fails(
            &format!("{OBJ}[quality]\ntable_size = [1, 64]\n"),
            4,
            "quality.table_size",
        );
        fails(
            &format!("{OBJ}[quality]\nlambda_phi = \"fast\"\n"),
            4,
            "quality.lambda_phi",
        );
        fails(
            &format!("{OBJ}[quality]\npieces = \"cubic\"\n"),
            4,
            "quality.pieces",
        );
        fails(
            &format!("{OBJ}fabric = \"velvet\"\n"),
            3,
            "object[0].fabric",
        );
        let s = fails(
            &format!("{OBJ}[[object]]\nshape = \"drape\"\n\nfabric = {{ preset = \"silk\" }}\n"),
            6,
            "object[1].fabric.preset",
        );
        assert!(s.contains("silk"), "{s}");
        fails(
            &format!("{OBJ}effects = [\"surface\", \"glow\"]\n"),
            3,
            "object[0].effects[1]",
        );
        fails(
            &format!("{OBJ}effects = [\"fresnel\"]\n"),
            3,
            "object[0].effects",
        );
        fails(&format!("{OBJ}effects = []\n"), 3, "object[0].effects");
        fails("[[object]]\nshape = \"cube\"\n", 2, "object[0].shape");
        fails(
            "[environment]\nrotation = inf\n[[object]]\nshape = \"sphere\"\n",
            2,
            "environment.rotation",
        );
        fails(
            "[environment]\nintensity = -1\n[[object]]\nshape = \"sphere\"\n",
            2,
            "environment.intensity",
        );
        fails(
            "[environment]\nintensity = nan\n[[object]]\nshape = \"sphere\"\n",
            2,
            "environment.intensity",
        );
    }

    #[test]
    fn invalid_fabric_values_name_the_parameter() {
        let base = "eta = 1.46, albedo = [0.2, 0.8, 1.0], kd = 0.3, gamma_s = 12.0, gamma_v = 24.0";
        let cases = [
            ("eta = 1.46", "eta = 0.9", "eta"),
            (
                "albedo = [0.2, 0.8, 1.0]",
                "albedo = [0.2, 1.8, 1.0]",
                "albedo[1]",
            ),
            ("kd = 0.3", "kd = -0.1", "kd"),
            ("gamma_s = 12.0", "gamma_s = 0.0", "gamma_s"),
            ("gamma_v = 24.0", "gamma_v = 100", "gamma_v"),
        ];
        for (from, to, key) in cases {
            let fabric = base.replace(from, to);
            let text =
                format!("{OBJ}[[object]]\nshape = \"drape\"\n# note\nfabric = {{ {fabric} }}\n");
            fails(&text, 6, &format!("object[1].fabric.{key}"));
        }
        // Multi-line inline content is not TOML 1.0, but a preset override on its own line is.
        fails(
            &format!("{OBJ}fabric = {{ preset = \"linen-plain\", eta = 1 }}\n"),
            3,
            "object[0].fabric.eta",
        );
        // Missing parameters without a preset.
        let s = fails(
            &format!("{OBJ}fabric = {{ eta = 1.5 }}\n"),
            3,
            "object[0].fabric",
        );
        assert!(s.contains("albedo"), "{s}");
    }

    #[test]
    fn fabric_fresnel_mode() {
        let s = parse(
            &format!("{OBJ}fabric = {{ preset = \"satin-charmeuse\", fresnel = \"exact\" }}\n"),
            p(),
        )
        .unwrap();
        assert_eq!(
            s.objects[0].fabric,
            Fabric::from(Scattering {
                fresnel: crate::fabric::FresnelMode::Exact,
                ..Scattering::satin_charmeuse()
            })
        );
        let e = fails(
            &format!("{OBJ}fabric = {{ preset = \"linen-plain\", fresnel = \"fast\" }}\n"),
            3,
            "object[0].fabric.fresnel",
        );
        assert!(
            e.contains("\"fast\"") && e.contains("schlick, exact"),
            "{e}"
        );
    }

    #[test]
    fn objects_need_exactly_one_source() {
        fails("[camera]\nfov = 40\n", 1, "object");
        fails(
            &format!("{OBJ}\n[[object]]\nfabric = \"linen-plain\"\n"),
            5,
            "object[1]",
        );
        fails(&format!("{OBJ}\n[[object]]\n"), 4, "object[1]");
        fails(&format!("{OBJ}mesh = \"a.obj\"\n"), 3, "object[0].mesh");
        fails(
            "[[object]]\ngbuffer = \"g.exr\"\nshape = \"sphere\"\n",
            2,
            "object[0].gbuffer",
        );
        fails("[[object]]\nmesh = \"\"\n", 2, "object[0].mesh");
    }

    #[test]
    fn errors_display_as_file_line_key_message() {
        let e = parse("[camera]\nfov = 40\nzoom = 2\n", p()).unwrap_err();
        let s = e.to_string();
        assert!(s.starts_with("dir/bad.toml:3: camera.zoom: "), "{s}");
        assert_eq!(
            Error::file_at("a.toml", 7, "", "no key").to_string(),
            "a.toml:7: no key"
        );
        assert_eq!(
            Error::file_at("a.toml", 2, "camera.fov", "too wide").to_string(),
            "a.toml:2: camera.fov: too wide"
        );
    }

    #[test]
    fn inline_object_array_and_missing_file() {
        let s = parse(
            "object = [{ shape = \"drape\" }, { mesh = \"m.obj\" }]\n",
            p(),
        )
        .unwrap();
        assert_eq!(s.objects.len(), 2);
        fails(
            "object = [{ shape = \"drape\" },\n  { shape = \"sphere\", foo = 1 }]\n",
            2,
            "object[1].foo",
        );
        let e = load(Path::new("/nonexistent/scene.toml")).unwrap_err();
        assert!(matches!(e, Error::Io { .. }), "{e}");
    }

    fn hot_map(w: u32, h: u32, i: u32, j: u32) -> EnvMap {
        let mut env = EnvMap::constant(w, h, [0.0; 3]);
        env.texels[(j * w + i) as usize] = [1.0, 2.0, 3.0];
        env
    }

    fn scene_with(rotation: f64, intensity: f64) -> Scene {
        let mut s = parse(OBJ, p()).unwrap();
        s.environment.rotation_deg = rotation;
        s.environment.intensity = intensity;
        s
    }

    fn hot_column(env: &EnvMap) -> u32 {
        let i = env.texels.iter().position(|t| t[0] > 0.5).unwrap() as u32;
        i % env.width
    }

    #[test]
    fn rotation_shifts_columns() {
        let (w, h) = (64, 32);
        for (deg, col) in [
            (90.0, 10 + 64 - 16),
            (-90.0, 10 + 16),
            (360.0, 10),
            (450.0, 10 + 48),
        ] {
            let mut env = hot_map(w, h, 10, 5);
            scene_with(deg, 1.0).apply_rotation_intensity(&mut env);
            assert_eq!(hot_column(&env), col % w, "{deg} degrees");
            assert_eq!(env.texel(col % w, 5), [1.0, 2.0, 3.0]);
            assert_eq!(env.texels.iter().filter(|t| t[0] != 0.0).count(), 1);
        }
        // Positive rotation is right-handed about +Y: the hot texel's direction turns from
        // phi to phi - rotation, i.e. (x, z) -> (x cos a + z sin a, -x sin a + z cos a).
        let mut env = hot_map(w, h, 10, 5);
        scene_with(90.0, 1.0).apply_rotation_intensity(&mut env);
        let before = EnvMap::direction(w, h, 10, 5);
        let after = EnvMap::direction(w, h, hot_column(&env), 5);
        assert!((after[0] - before[2]).abs() < 1e-9 && (after[2] + before[0]).abs() < 1e-9);
        // A fractional shift interpolates linearly and keeps the row sums.
        let mut env = hot_map(w, h, 10, 5);
        scene_with(360.0 / 64.0 * 0.25, 1.0).apply_rotation_intensity(&mut env);
        assert!(
            (env.texel(9, 5)[0] - 0.25).abs() < 1e-6,
            "{:?}",
            env.texel(9, 5)
        );
        assert!(
            (env.texel(10, 5)[0] - 0.75).abs() < 1e-6,
            "{:?}",
            env.texel(10, 5)
        );
        let sum: f32 = env.texels.iter().map(|t| t[2]).sum();
        assert!((sum - 3.0).abs() < 1e-5);
    }

    #[test]
    fn intensity_scales() {
        let mut env = hot_map(16, 8, 3, 2);
        env.texels[0] = [0.5, 0.25, 4.0];
        let before = env.clone();
        scene_with(0.0, 2.5).apply_rotation_intensity(&mut env);
        for (a, b) in env.texels.iter().zip(&before.texels) {
            for c in 0..3 {
                assert_eq!(a[c], b[c] * 2.5);
            }
        }
        let mut env = before.clone();
        scene_with(0.0, 1.0).apply_rotation_intensity(&mut env);
        assert_eq!(env.texels, before.texels);
        let mut env = before.clone();
        scene_with(0.0, 0.0).apply_rotation_intensity(&mut env);
        assert!(env.texels.iter().all(|t| *t == [0.0; 3]));
    }
}
