//! The command line's options (clap): `render`, `fit`, `bench` and `compare`. The binary
//! (`src/main.rs`) parses them and reports; [`crate::request`] turns `render`'s into a
//! [`crate::request::RenderRequest`], and the benchmarks and the comparison take theirs
//! in [`crate::bench`] and [`crate::compare`].

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};

pub use crate::compare::CompareArgs;
use crate::config::FitConfig;
use crate::error::{Error, Result};
use crate::fabric::TangentRule;
use crate::passes::monte_carlo::Sampling;

/// `WxH` (`512x512`) as two positive integers; `what` names the option in the message.
pub fn parse_size(s: &str, what: &str) -> Result<(u32, u32)> {
    let parse = || -> Option<(u32, u32)> {
        let (w, h) = s.split_once(['x', 'X'])?;
        Some((w.trim().parse().ok()?, h.trim().parse().ok()?))
    };
    match parse() {
        Some((w, h)) if w > 0 && h > 0 => Ok((w, h)),
        _ => Err(Error::usage(format!(
            "invalid {what} {s:?}: expected WxH with positive integers, e.g. 512x512"
        ))),
    }
}

/// The command line: one subcommand.
#[derive(Parser)]
#[command(
    name = "sgcloth",
    version,
    about = "Renders woven cloth under environment lighting with spherical Gaussians on Vulkan compute",
    long_about = "Renders woven cloth (Sadeghi microcylinder model: surface reflection, volume \
                  scattering, Fresnel) under an environment map fitted with spherical Gaussians, \
                  integrated per lobe almost in closed form, on Vulkan compute shaders.\n\n\
                  Environment variables: SGCLOTH_VALIDATION=1|0 turns the Khronos validation \
                  layer on or off (on by default in debug builds), SGCLOTH_VALIDATION_VERBOSE \
                  prints its informational messages too; SGCLOTH_CACHE_DIR (else \
                  $XDG_CACHE_HOME/sgcloth, else ~/.cache/sgcloth) holds the fitted lobes' cache."
)]
pub struct Cli {
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Subcommand)]
pub enum Command {
    /// Render an image (EXR with R G B A, and a tone-mapped PNG beside it).
    Render(Box<RenderArgs>),
    /// Fit spherical Gaussian lobes to an environment map and save them as JSON.
    Fit(FitArgs),
    /// Benchmarks (GPU timestamp queries; device and driver printed).
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Compare an image with an expected one, for image tests: prints each metric; exits 0
    /// when every metric is within its --max, 1 when one exceeds it (or a pixel is NaN or
    /// infinite, or coverage differs), 2 on bad input.
    Compare(CompareArgs),
}

/// The benchmarks of `sgcloth bench`.
#[derive(Subcommand)]
pub enum BenchCommand {
    /// Render the default scene (bundled map, linen-plain, sphere, 10 lobes) repeatedly and
    /// report min/median/p95 GPU time per pass and per frame, and host wall time.
    Frame(BenchFrameArgs),
    /// GPU time of the shade pass for each effect combination on the default scene, of the
    /// table for the powers each needs, and the time each cache saves.
    Effects(BenchEffectsArgs),
    /// Error against the brute-force reference and GPU time for every knob of the SG method
    /// (lobes, intervals, table size, lambda_phi mode, fit options), beside Monte Carlo with
    /// importance sampling; writes CSV, JSON and PNG plots (the Pareto front).
    Accuracy(BenchAccuracyArgs),
    /// GPU time of the SG fit at each lobe count (min/median/p95 after warm-up).
    Fit(BenchFitArgs),
}

/// `sgcloth bench fit`.
#[derive(Args)]
pub struct BenchFitArgs {
    /// The environment map.
    #[command(flatten)]
    pub env: EnvArgs,
    /// Lobe counts, comma-separated [default: 1,4,10,32,64].
    #[arg(long, value_name = "N,N,...", value_delimiter = ',', default_values_t = [1usize, 4, 10, 32, 64], hide_default_value = true, allow_hyphen_values = true)]
    pub lobes: Vec<usize>,
    /// Timed runs per lobe count.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 10,
        allow_negative_numbers = true
    )]
    pub frames: usize,
    /// Untimed runs first (lavapipe compiles each pipeline at its first dispatch).
    #[arg(
        long,
        value_name = "N",
        default_value_t = 1,
        allow_negative_numbers = true
    )]
    pub warmup: usize,
}

/// `sgcloth bench accuracy`.
#[derive(Args)]
pub struct BenchAccuracyArgs {
    /// Environment maps to sweep: files or the bundled maps' names, sunrise and studio
    /// (repeatable; default: every bundled map, assets/envmaps/*.exr).
    #[arg(long = "env", value_name = "PATH|NAME")]
    pub envs: Vec<PathBuf>,
    /// Fabrics to sweep: preset names (the sadeghi-* ones too) or fabric files, PATH.toml
    /// (default: linen-plain and satin-charmeuse).
    #[arg(long = "fabric", value_name = "NAME|PATH.toml")]
    pub fabrics: Vec<String>,
    /// Image sizes of the sphere, comma-separated; each gets its own sweep (in DIR/WxH when
    /// there are several) [default: 256x256,512x512; 32x32 with --quick].
    #[arg(
        long,
        value_name = "WxH,...",
        value_delimiter = ',',
        allow_hyphen_values = true
    )]
    pub size: Vec<String>,
    /// Covered pixels the errors are taken on, a fixed random subset (0: every covered
    /// pixel); the reference integrates the whole map at those pixels only.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 2048,
        allow_negative_numbers = true
    )]
    pub error_pixels: usize,
    /// Monte Carlo estimates per strategy and sample count (errors averaged, time median).
    #[arg(
        long,
        value_name = "N",
        default_value_t = 3,
        allow_negative_numbers = true
    )]
    pub mc_frames: usize,
    /// The race's knob set: the default setting, a few lobe counts, interval counts and
    /// combinations (the paper's 4 linear intervals among them), Monte Carlo up to 1024
    /// samples, no SG reference (faster).
    #[arg(long, conflicts_with = "quick")]
    pub race: bool,
    /// Vary only these SG knobs, comma-separated: lobes, intervals, pieces, table,
    /// lambda_phi, fit_grid, fit_steps, combined, tangent_samples, fresnel, visibility_points
    /// (the default setting and Monte Carlo always run) [default: all of the knob set].
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    pub knobs: Vec<String>,
    /// Box-average the map to at most this width for the reference, SG-reference and Monte
    /// Carlo [default: the full map; 256 with --quick].
    #[arg(long, value_name = "W", allow_negative_numbers = true)]
    pub reference_width: Option<u32>,
    /// Timed frames per point (at least 10).
    #[arg(
        long,
        value_name = "N",
        default_value_t = 10,
        allow_negative_numbers = true
    )]
    pub frames: usize,
    /// Untimed frames before them.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 1,
        allow_negative_numbers = true
    )]
    pub warmup: usize,
    /// A small subset: the first map and preset, a few values per knob (under two minutes).
    #[arg(long)]
    pub quick: bool,
    /// Seed of the Monte Carlo streams.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 1,
        allow_negative_numbers = true
    )]
    pub seed: u32,
    /// Output directory: accuracy.csv, accuracy.json, pareto.png, knob-*.png.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Vulkan device to use (a case-insensitive substring of its name).
    #[arg(long, value_name = "NAME")]
    pub device: Option<String>,
    /// Replace NaN/Inf texels by the mean of their finite neighbours instead of failing.
    #[arg(long)]
    pub fix_nonfinite: bool,
}

/// `sgcloth bench effects`.
#[derive(Args)]
pub struct BenchEffectsArgs {
    /// The environment map.
    #[command(flatten)]
    pub env: EnvArgs,
    /// Image size.
    #[arg(
        long,
        value_name = "WxH",
        default_value = "256x256",
        allow_hyphen_values = true
    )]
    pub size: String,
    /// Timed frames per combination.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 7,
        allow_negative_numbers = true
    )]
    pub frames: usize,
    /// Full-model fabric whose parts are timed (masking, reweighting, curves, second thread).
    #[arg(long, value_name = "NAME", default_value = "sadeghi-satin-charmeuse")]
    pub full_model_fabric: String,
    /// Image size of the full-model timings (the full model costs S times the paper's).
    #[arg(
        long,
        value_name = "WxH",
        default_value = "64x64",
        allow_hyphen_values = true
    )]
    pub full_model_size: String,
    /// Tangent samples per curved thread in the full-model timings.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 8,
        allow_negative_numbers = true
    )]
    pub tangent_samples: u32,
}

/// `bench frame --mode`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FrameModeArg {
    /// Every pass each frame (table, fit, G-buffer, shade).
    Full,
    /// Only the shade pass after the first frame (a fabric edit).
    Shade,
    /// A turntable of the map: each frame turns it by 360 / (warmup + frames) degrees (the lobes,
    /// fitted once, and the background turned; the shade pass only).
    Turntable,
    /// A camera orbit: each frame orbits the camera by 360 / (warmup + frames) degrees about its target
    /// (the G-buffer again, and the shade pass).
    Orbit,
}

/// `sgcloth bench frame`.
#[derive(Args)]
pub struct BenchFrameArgs {
    /// The environment map.
    #[command(flatten)]
    pub env: EnvArgs,
    /// Image size [default: 512x512, or the scene camera's size].
    #[arg(long, value_name = "WxH", allow_hyphen_values = true)]
    pub size: Option<String>,
    /// Time this scene file as `render --scene` renders it (its map unless --env, objects,
    /// camera, quality; --fabric replaces every object's fabric) instead of the sphere.
    #[arg(long, value_name = "PATH")]
    pub scene: Option<PathBuf>,
    /// Lobes to fit (1..=64) [default: 10, or the scene's].
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub lobes: Option<usize>,
    /// Timed frames.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 20,
        allow_negative_numbers = true
    )]
    pub frames: usize,
    /// Untimed frames first (lavapipe compiles each pipeline at its first dispatch).
    #[arg(
        long,
        value_name = "N",
        default_value_t = 2,
        allow_negative_numbers = true
    )]
    pub warmup: usize,
    /// Which passes each frame runs.
    #[arg(long, value_enum, default_value = "full")]
    pub mode: FrameModeArg,
    /// Fabrics to time, one after another: preset names or fabric files, PATH.toml
    /// (repeatable) [default: linen-plain, or the scene's]. The shade pass's cost per
    /// pixel-lobe of each is also given against the first's.
    #[arg(long = "fabric", value_name = "NAME|PATH.toml")]
    pub fabrics: Vec<String>,
    /// The SG frame's tangent spacing for full-model fabrics (as `render --tangent-spacing`).
    #[arg(long, value_name = "F|all", value_parser = parse_tangent_spacing, allow_hyphen_values = true)]
    pub tangent_spacing: Option<TangentRule>,
    /// Points per lobe of the full model's visibility rule (as `render --visibility-points`,
    /// 1..=256) [default: 64].
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub visibility_points: Option<u32>,
}

/// `render --shape`.
#[derive(Clone, Copy, ValueEnum)]
pub enum ShapeArg {
    /// Unit sphere, threads along the meridians.
    Sphere,
    /// A hanging cloth with folds, threads along the warp.
    Drape,
}

/// `render --method`: how equation (1) is integrated.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// The SG method: lobes integrated against the model almost in closed form (fast).
    Sg,
    /// Ground truth: equation (1) by brute force over every texel of the map, on the GPU.
    Reference,
    /// The fitted SG sum integrated by the same brute force: its difference from
    /// `reference` is the fit's error, its difference from `sg` the closed form's.
    SgReference,
    /// Baseline: equation (1) by Monte Carlo, --samples directions per pixel drawn by
    /// --sampling (converges to `reference`).
    MonteCarlo,
}

/// `render --sampling`.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum SamplingArg {
    /// Importance sampling of the map (texels in proportion to max(rgb) x solid angle).
    Map,
    /// Importance sampling of the cloth model (a mixture over its three parts).
    Bsdf,
    /// Both, alternating, combined by multiple importance sampling (power heuristic).
    Mis,
}

impl From<SamplingArg> for Sampling {
    fn from(s: SamplingArg) -> Self {
        match s {
            SamplingArg::Map => Sampling::Map,
            SamplingArg::Bsdf => Sampling::Bsdf,
            SamplingArg::Mis => Sampling::Mis,
        }
    }
}

/// `render --lambda-phi`.
#[derive(Clone, Copy, ValueEnum)]
pub enum LambdaPhiArg {
    /// lambda_phi at every quadrature node, the azimuthal table read at three points per
    /// part and interpolated (the default; docs/method.md §3.4).
    Interpolated,
    /// lambda_phi at every quadrature node, every node reading the table (the paper's).
    Node,
    /// lambda_phi frozen per lobe as lambda cos^2(theta_xi) (Xu et al. 2011).
    Frozen,
}

/// `render --pieces`.
#[derive(Clone, Copy, ValueEnum)]
pub enum PiecesArg {
    /// The parabola through each pair of intervals (the default; docs/method.md §3.5).
    Quadratic,
    /// Linear between consecutive nodes (the paper's).
    Linear,
}

/// The environment map and device options shared by the subcommands.
#[derive(Args)]
pub struct EnvArgs {
    /// Environment map, lat-long EXR or Radiance .hdr (width = 2 x height, +Y up), or a
    /// bundled map's name: sunrise (the default, assets/envmaps/sunrise.exr) or studio.
    #[arg(long, value_name = "PATH|NAME")]
    pub env: Option<PathBuf>,
    /// Replace NaN/Inf texels by the mean of their finite neighbours instead of failing.
    #[arg(long)]
    pub fix_nonfinite: bool,
    /// Vulkan device to use: a case-insensitive substring of its name (default: the first
    /// Vulkan 1.2+ compute device, discrete GPUs first).
    #[arg(long, value_name = "NAME")]
    pub device: Option<String>,
}

/// The fit options of `render` and `fit`.
#[derive(Args)]
pub struct FitOptions {
    /// Adam steps of the lobe optimisation.
    #[arg(long, default_value_t = FitConfig::default().steps, value_name = "N", allow_negative_numbers = true)]
    pub fit_steps: u32,
    /// Largest width of the grid the map is averaged into for fitting (height is half).
    #[arg(long, default_value_t = FitConfig::default().grid_width, value_name = "W", allow_negative_numbers = true)]
    pub fit_grid: u32,
    /// Take the map's compact bright sources (texels brighter than RATIO times its mean
    /// luminance, up to 8 sources) out as spot lights, shaded by a quadrature of the model,
    /// and fit the lobes to the rest (docs/method.md §5.1); `on` for a ratio of 100, `off` for every
    /// lobe fitted to the whole map (the paper's) [default: render: on when an object's
    /// fabric has masking (the full model), else off; fit: off].
    #[arg(long, value_name = "RATIO|on|off", value_parser = parse_sources, allow_hyphen_values = true)]
    pub sources: Option<SourcesArg>,
    /// Weight of the fit's hemispheres' term: the relative error of the irradiance over
    /// normals spread on the sphere added to the L2 loss (docs/method.md §5), 0 for the L2
    /// loss alone [default: render: 0.1 when an object's fabric has masking (the full
    /// model), else 0; fit: 0].
    #[arg(long, value_name = "W", allow_negative_numbers = true)]
    pub fit_hemisphere: Option<f32>,
}

/// The value of `--sources`: the rule, or `None` for `off`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SourcesArg(pub Option<crate::sources::SourceRule>);

/// `--sources`: `off`, `on` (the default ratio) or a ratio > 1.
fn parse_sources(value: &str) -> std::result::Result<SourcesArg, String> {
    use crate::sources::SourceRule;
    match value {
        "off" => return Ok(SourcesArg(None)),
        "on" => return Ok(SourcesArg(Some(SourceRule::default()))),
        _ => {}
    }
    match value.parse::<f64>() {
        Ok(ratio) if ratio.is_finite() && ratio > 1.0 => Ok(SourcesArg(Some(SourceRule {
            ratio,
            ..SourceRule::default()
        }))),
        _ => Err("expected `on`, `off` or a ratio > 1 over the map's mean luminance".into()),
    }
}

/// `sgcloth render`.
#[derive(Args)]
pub struct RenderArgs {
    /// The environment map.
    #[command(flatten)]
    pub env: EnvArgs,
    /// G-buffer EXR (channels N.X N.Y N.Z T.X T.Y T.Z, optional V.X V.Y V.Z, A, Z, B and
    /// albedo.R albedo.G albedo.B, as --save-gbuffer writes them); the image takes its size.
    #[arg(long, value_name = "PATH", conflicts_with_all = ["shape", "size", "mesh"])]
    pub gbuffer: Option<PathBuf>,
    /// Built-in shape (default sphere).
    #[arg(long, value_enum, conflicts_with = "mesh")]
    pub shape: Option<ShapeArg>,
    /// Mesh with UVs: OBJ, or glTF 2.0 (.gltf, .glb: every triangle primitive of the scene
    /// under its node transforms, its TANGENTs when given, its first camera). Thread
    /// tangents from the UVs by MikkTSpace (along increasing u) where the file has none;
    /// rasterised into the G-buffer in compute; seen by the scene's camera, else the file's,
    /// else framed (see --camera-position).
    #[arg(long, value_name = "PATH")]
    pub mesh: Option<PathBuf>,
    /// The camera's eye, over the scene's camera.position. Where neither this, nor
    /// --camera-target, nor the scene places the camera, a mesh or a scene of several
    /// objects is framed: the camera looks at the centre of their bounding box from the
    /// front (+Z, about 10 degrees to the right and 6 above), as far as makes the box's
    /// bounding sphere fit the narrower field of view; a built-in shape alone keeps its
    /// default view.
    #[arg(
        long,
        value_name = "X,Y,Z",
        allow_hyphen_values = true,
        conflicts_with = "gbuffer"
    )]
    pub camera_position: Option<String>,
    /// The point the camera looks at, over the scene's camera.target.
    #[arg(
        long,
        value_name = "X,Y,Z",
        allow_hyphen_values = true,
        conflicts_with = "gbuffer"
    )]
    pub camera_target: Option<String>,
    /// The camera's vertical field of view, degrees in (0, 180), over the scene's camera.fov
    /// [default: 40].
    #[arg(
        long,
        value_name = "DEG",
        allow_hyphen_values = true,
        conflicts_with = "gbuffer"
    )]
    pub fov: Option<f32>,
    /// Image size (shapes, meshes, scenes) [default: the scene camera's size, else 512 high
    /// (or wide) at a glTF camera's aspect ratio, else 512x512].
    #[arg(long, value_name = "WxH", allow_hyphen_values = true)]
    pub size: Option<String>,
    /// Scene file (TOML, see assets/scenes/example.toml): map, camera, objects (each with
    /// its fabric and effects; several are depth-composited), quality. The other options
    /// override its values; with several objects the fabric options and --effects apply to
    /// every object, and --shape, --mesh and --gbuffer are refused.
    #[arg(long, value_name = "PATH")]
    pub scene: Option<PathBuf>,
    /// Fabric: a preset (linen-plain, the default; satin-charmeuse; sadeghi-linen-plain,
    /// sadeghi-silk-crepe, sadeghi-satin-charmeuse, sadeghi-satin-back, sadeghi-silk-shot,
    /// sadeghi-velvet) or a fabric file, PATH.toml (assets/fabrics/README.md). The options
    /// below override single parameters of it (--albedo, --kd, --gamma-s, --gamma-v: of a
    /// one-thread fabric only).
    #[arg(long, value_name = "NAME|PATH.toml")]
    pub fabric: Option<String>,
    /// Refractive index (> 1).
    #[arg(long, value_name = "F", allow_hyphen_values = true)]
    pub eta: Option<f64>,
    /// Volume albedo, each in [0, 1].
    #[arg(long, value_name = "R,G,B", allow_hyphen_values = true)]
    pub albedo: Option<String>,
    /// Isotropic scattering fraction k_d in [0, 1].
    #[arg(long, value_name = "F", allow_hyphen_values = true)]
    pub kd: Option<f64>,
    /// Surface reflection width gamma_s, degrees in [0.01, 90].
    #[arg(long = "gamma-s", value_name = "DEG", allow_hyphen_values = true)]
    pub gamma_s: Option<f64>,
    /// Volume scattering width gamma_v, degrees in [0.01, 90].
    #[arg(long = "gamma-v", value_name = "DEG", allow_hyphen_values = true)]
    pub gamma_v: Option<f64>,
    /// Fresnel term: schlick (the paper's, default) or exact (the dielectric Fresnel of
    /// Sadeghi et al.; the SG method integrates a degree-5 polynomial fitted to it).
    #[arg(long, value_name = "schlick|exact")]
    pub fresnel: Option<String>,
    /// Albedo texture over the object's UVs (a shape's or a mesh's): sRGB PNG or linear
    /// EXR, each value in [0, 1], scaling the fabric's volume albedo per channel (every
    /// thread's), mipmapped; over every object of a scene, and over its object.texture.
    #[arg(long, value_name = "PATH", conflicts_with = "gbuffer")]
    pub albedo_texture: Option<PathBuf>,
    /// Thread-rotation texture over the UVs: the warp turned about the normal by an angle
    /// per texel, counter-clockwise seen from the normal's side (EXR: R or Y in degrees;
    /// PNG: the first channel v as 360 v degrees).
    #[arg(long, value_name = "PATH", conflicts_with = "gbuffer")]
    pub rotation_texture: Option<PathBuf>,
    /// Repetitions of the textures per unit of u and v, S or U,V (> 0) [default: the scene's
    /// object.texture.scale, else 1].
    #[arg(long, value_name = "S|U,V", conflicts_with = "gbuffer")]
    pub texture_scale: Option<String>,
    /// Tangent samples per curved thread of a full-model fabric (1..=128; default: the
    /// fabric file's tangent_samples, else 32); a constant curve takes one.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub tangent_samples: Option<u32>,
    /// Number of SG lobes to fit (1..=64) [default: 10].
    #[arg(
        long,
        value_name = "N",
        conflicts_with = "lobes_file",
        allow_negative_numbers = true
    )]
    pub lobes: Option<usize>,
    /// Use lobes from a JSON file (docs/method.md §7) instead of fitting.
    #[arg(long, value_name = "PATH")]
    pub lobes_file: Option<PathBuf>,
    /// Do not read or write the on-disk cache of fitted lobes (keyed by the map's content and
    /// the fit settings; in $SGCLOTH_CACHE_DIR, $XDG_CACHE_HOME/sgcloth or ~/.cache/sgcloth).
    #[arg(long)]
    pub no_cache: bool,
    /// Frames of the sequence (SG method) [default: the scene's animation.frames, else 1].
    /// Outputs are numbered: out_0000.exr, out_0001.exr, ...; every PNG takes one exposure.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub frames: Option<usize>,
    /// Animate a channel linearly from the first frame to the last, PARAM:FROM:TO (may be
    /// repeated): rotation (the map about +Y, degrees), orbit (the camera about its target,
    /// degrees), fov (degrees), kd, eta, gamma-s, gamma-v (widths in degrees), e.g.
    /// rotation:0:330. Keys and camera position/target: a scene file's `[animation]`. What a
    /// frame does not change is not computed again: the map turns the fitted lobes (fitted
    /// once) and the background; a moving camera generates the G-buffer again.
    #[arg(long, value_name = "PARAM:FROM:TO", allow_hyphen_values = true, action = clap::ArgAction::Append)]
    pub animate: Vec<String>,
    /// Render only the frames A..B of the sequence (both included, counted from 0), exactly
    /// as a run of the whole sequence renders them (for render farms); with --exposure auto
    /// frame 0 is rendered first, unwritten, for the exposure.
    #[arg(long, value_name = "A..B")]
    pub frame_range: Option<String>,
    /// Also write the G-buffer the frame is shaded from, in the format --gbuffer reads
    /// (N, T, V, A, Z, and B: where its background shows the map), so that rendering it with
    /// --gbuffer gives the same image (one fabric for all; a scene of several objects saves
    /// their composite). One frame only.
    #[arg(long, value_name = "PATH.exr")]
    pub save_gbuffer: Option<PathBuf>,
    /// Save the lobes used to this JSON file.
    #[arg(long, value_name = "PATH")]
    pub save_lobes: Option<PathBuf>,
    /// Quadrature intervals in theta_i per part (1..=64) [default: 2]; views within 30
    /// degrees of the thread axis use twice as many, and the volume and isotropic parts'
    /// shared partition two more unless the lobe is much sharper than the volume lobe. With
    /// quadratic pieces the count is rounded up to even, and doubled where a part's range
    /// reaches the pole opposite the view.
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub intervals: Option<u32>,
    /// The quadrature's pieces [default: quadratic; the paper's: linear with 4 intervals].
    #[arg(long, value_enum)]
    pub pieces: Option<PiecesArg>,
    /// Full-model fabrics with masking or reweighting: points per lobe of the SG frame's
    /// visibility rule (1..=256; docs/method.md §6.3) [default: 64].
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub visibility_points: Option<u32>,
    /// Full-model fabrics with curved threads: the SG frame's tangent nodes along a sloped
    /// segment of a curve at most F of the thread's surface widths gamma_s apart, fewer than
    /// its samples where that suffices, or `all` for every sample (docs/method.md §6.3)
    /// [default: 1]. The reference and Monte Carlo take every sample.
    #[arg(long, value_name = "F|all", value_parser = parse_tangent_spacing, allow_hyphen_values = true)]
    pub tangent_spacing: Option<TangentRule>,
    /// Effects to evaluate, comma-separated: surface, volume (its (1 - k_d) Gaussian part),
    /// kd (its isotropic part), fresnel (Schlick; off: F_r = F_t = 1), or all. Unlisted
    /// effects are off; effects the fabric makes zero (albedo 0, k_d 0 or 1) are off anyway
    /// [default: all].
    #[arg(long, value_name = "LIST")]
    pub effects: Option<String>,
    /// Integration method.
    #[arg(long, value_enum, default_value = "sg")]
    pub method: MethodArg,
    /// For --method reference|sg-reference|monte-carlo: box-average the map to at most this
    /// width first (default: the map as loaded, up to 4096 wide).
    #[arg(long, value_name = "W", allow_negative_numbers = true)]
    pub reference_width: Option<u32>,
    /// For --method monte-carlo: directions per pixel (1..=1048576), all strategies together.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 256,
        allow_negative_numbers = true
    )]
    pub samples: u32,
    /// For --method monte-carlo: what the directions sample (mis: even samples from the map,
    /// odd ones from the model).
    #[arg(long, value_enum, default_value = "mis")]
    pub sampling: SamplingArg,
    /// For --method monte-carlo: seed of the random streams.
    #[arg(
        long,
        value_name = "N",
        default_value_t = 1,
        allow_negative_numbers = true
    )]
    pub seed: u32,
    /// How the azimuthal sharpness lambda_phi is evaluated.
    /// [default: interpolated]
    #[arg(long, value_enum)]
    pub lambda_phi: Option<LambdaPhiArg>,
    /// Azimuthal table size: lambda samples x u samples.
    /// [default: 128x64]
    #[arg(long, value_name = "WxH", allow_hyphen_values = true)]
    pub table_size: Option<String>,
    /// Exposure multiplier for the PNG, or `auto` (the median luminance of the covered
    /// pixels maps to 0.5; with --frames, the first frame's, for every frame). The EXR is
    /// never scaled. The exposure used is printed.
    #[arg(
        long,
        value_name = "F|auto",
        default_value = "auto",
        allow_hyphen_values = true
    )]
    pub exposure: String,
    /// The fit's options.
    #[command(flatten)]
    pub fit: FitOptions,
    /// Output EXR path; a tone-mapped PNG is written beside it.
    #[arg(long, value_name = "PATH.exr")]
    pub out: PathBuf,
}

/// `sgcloth fit`.
#[derive(Args)]
pub struct FitArgs {
    /// The environment map.
    #[command(flatten)]
    pub env: EnvArgs,
    /// Number of lobes (1..=64).
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub lobes: usize,
    /// The fit's options.
    #[command(flatten)]
    pub fit: FitOptions,
    /// Output JSON path.
    #[arg(long, value_name = "PATH.json")]
    pub out: PathBuf,
    /// Side of the test sphere rendered with the lobes in each preset and compared with the
    /// brute-force reference over the map (0: no check; the reference takes about 10 s per
    /// preset for a 1024x512 map at the default 32).
    #[arg(long, default_value_t = crate::fit_check::DEFAULT_SIZE, value_name = "N", allow_negative_numbers = true)]
    pub check_size: u32,
}

/// `--tangent-spacing`: `all` (every sample) or a positive spacing in surface widths.
fn parse_tangent_spacing(value: &str) -> std::result::Result<TangentRule, String> {
    if value == "all" {
        return Ok(TangentRule::Samples);
    }
    match value.parse::<f64>() {
        Ok(c) if c.is_finite() && c > 0.0 && c <= 1e6 => Ok(TangentRule::Spaced(c)),
        _ => Err("expected `all` or a spacing in surface widths in (0, 1e6]".into()),
    }
}
