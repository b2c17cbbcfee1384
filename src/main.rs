//! The `sgcloth` command line: `render`, `fit`, `bench` and `compare`.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{bail, Context as _, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};

use sgcloth::bench;
use sgcloth::config::{
    Camera, Effects, FitConfig, LambdaPhiMode, ShadeConfig, Shape, TableConfig, MAX_STEPS,
};
use sgcloth::envmap::{self, EnvMap, NonFinitePolicy};
use sgcloth::fabric::Fabric;
use sgcloth::gpu::{Context, ContextOptions};
use sgcloth::passes::gbuffer::GBufferInput;
use sgcloth::passes::monte_carlo::Sampling;
use sgcloth::passes::reference::ReferenceSource;
use sgcloth::render::{self, LobeSource, ObjectSettings, SceneSettings};
use sgcloth::scene::{self, ObjectSource, Scene};
use sgcloth::sg;

/// The environment map used when `--env` is not given.
const BUNDLED_ENV: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/envmaps/sunrise.exr");

#[derive(Parser)]
#[command(
    name = "sgcloth",
    version,
    about = "Renders woven cloth under environment lighting with spherical Gaussians on Vulkan compute",
    long_about = "Renders woven cloth (Sadeghi microcylinder model: surface reflection, volume \
                  scattering, Fresnel) under an environment map fitted with spherical Gaussians, \
                  integrated per lobe almost in closed form, on Vulkan compute shaders.\n\n\
                  Environment variables: SGCLOTH_VALIDATION=1|0 turns the Khronos validation \
                  layer on or off (on by default in debug builds)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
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

#[derive(Args)]
struct CompareArgs {
    /// The image under test: .exr (linear; A is coverage) or .png (display space).
    actual: PathBuf,
    /// The expected image: same size and kind. Its coverage (A > 0) decides which pixels
    /// count.
    expected: PathBuf,
    /// A metric to report (repeatable; default: all): rel-rmse, mean-rel, p99, max-rel,
    /// max-abs, flip. Definitions: README, "sgcloth in your CI".
    #[arg(long = "metric", value_name = "NAME")]
    metrics: Vec<String>,
    /// The limit of the metric at the same position: the first --max goes with the first
    /// --metric, and so on (repeatable; a metric without one is only reported).
    #[arg(long = "max", value_name = "VALUE", allow_hyphen_values = true)]
    maxes: Vec<f64>,
    /// Floor of the per-pixel relative error's denominator, as a fraction of the mean
    /// expected pixel (as in bench accuracy).
    #[arg(long, value_name = "F", default_value_t = 0.01)]
    floor: f64,
    /// Exposure of the tone mapping of EXRs for FLIP and the diff images, or `auto` (from
    /// the expected image, as `render` picks it; one exposure for both). PNGs are used as
    /// stored.
    #[arg(
        long,
        value_name = "F|auto",
        default_value = "auto",
        allow_hyphen_values = true
    )]
    exposure: String,
    /// Write a heat map of the per-pixel relative error (PNG with a colour bar) here, and
    /// the two images in display space beside it (DIFF-actual.png, DIFF-expected.png).
    #[arg(long, value_name = "DIFF.png")]
    diff: Option<PathBuf>,
    /// Print the report as JSON instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Subcommand)]
enum BenchCommand {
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

#[derive(Args)]
struct BenchFitArgs {
    #[command(flatten)]
    env: EnvArgs,
    /// Lobe counts, comma-separated.
    #[arg(long, value_name = "N,N,...", value_delimiter = ',', default_values_t = [1usize, 4, 10, 32, 64])]
    lobes: Vec<usize>,
    /// Timed runs per lobe count.
    #[arg(long, value_name = "N", default_value_t = 10)]
    frames: usize,
    /// Untimed runs first (lavapipe compiles each pipeline at its first dispatch).
    #[arg(long, value_name = "N", default_value_t = 1)]
    warmup: usize,
}

#[derive(Args)]
struct BenchAccuracyArgs {
    /// Environment maps to sweep (default: every bundled map, assets/envmaps/*.exr).
    #[arg(long = "env", value_name = "PATH")]
    envs: Vec<PathBuf>,
    /// Fabric presets to sweep (default: every preset).
    #[arg(long = "fabric", value_name = "NAME")]
    fabrics: Vec<String>,
    /// Image sizes of the sphere, comma-separated; each gets its own sweep (in DIR/WxH when
    /// there are several) [default: 256x256,512x512; 32x32 with --quick].
    #[arg(long, value_name = "WxH,...", value_delimiter = ',')]
    size: Vec<String>,
    /// Covered pixels the errors are taken on, a fixed random subset (0: every covered
    /// pixel); the reference integrates the whole map at those pixels only.
    #[arg(long, value_name = "N", default_value_t = 2048)]
    error_pixels: usize,
    /// Monte Carlo estimates per strategy and sample count (errors averaged, time median).
    #[arg(long, value_name = "N", default_value_t = 3)]
    mc_frames: usize,
    /// The race's knob set: the paper's setting, a few lobe counts, interval counts and
    /// combinations, Monte Carlo up to 1024 samples, no SG reference (faster).
    #[arg(long, conflicts_with = "quick")]
    race: bool,
    /// Box-average the map to at most this width for the reference, SG-reference and Monte
    /// Carlo [default: the full map; 256 with --quick].
    #[arg(long, value_name = "W")]
    reference_width: Option<u32>,
    /// Timed frames per point (at least 10).
    #[arg(long, value_name = "N", default_value_t = 10)]
    frames: usize,
    /// Untimed frames before them.
    #[arg(long, value_name = "N", default_value_t = 1)]
    warmup: usize,
    /// A small subset: the first map and preset, a few values per knob (under two minutes).
    #[arg(long)]
    quick: bool,
    /// Seed of the Monte Carlo streams.
    #[arg(long, value_name = "N", default_value_t = 1)]
    seed: u32,
    /// Output directory: accuracy.csv, accuracy.json, pareto.png, knob-*.png.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Vulkan device to use (a case-insensitive substring of its name).
    #[arg(long, value_name = "NAME")]
    device: Option<String>,
    /// Replace NaN/Inf texels by the mean of their finite neighbours instead of failing.
    #[arg(long)]
    fix_nonfinite: bool,
}

#[derive(Args)]
struct BenchEffectsArgs {
    #[command(flatten)]
    env: EnvArgs,
    /// Image size.
    #[arg(long, value_name = "WxH", default_value = "256x256")]
    size: String,
    /// Timed frames per combination.
    #[arg(long, value_name = "N", default_value_t = 7)]
    frames: usize,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum FrameModeArg {
    /// Every pass each frame (table, fit, G-buffer, shade).
    Full,
    /// Only the shade pass after the first frame (a fabric edit).
    Shade,
}

#[derive(Args)]
struct BenchFrameArgs {
    #[command(flatten)]
    env: EnvArgs,
    /// Image size.
    #[arg(long, value_name = "WxH", default_value = "512x512")]
    size: String,
    /// Timed frames.
    #[arg(long, value_name = "N", default_value_t = 20)]
    frames: usize,
    /// Untimed frames first (lavapipe compiles each pipeline at its first dispatch).
    #[arg(long, value_name = "N", default_value_t = 2)]
    warmup: usize,
    /// Which passes each frame runs.
    #[arg(long, value_enum, default_value = "full")]
    mode: FrameModeArg,
}

#[derive(Clone, Copy, ValueEnum)]
enum ShapeArg {
    /// Unit sphere, threads along the meridians.
    Sphere,
    /// A hanging cloth with folds, threads along the warp.
    Drape,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum MethodArg {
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

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum SamplingArg {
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

#[derive(Clone, Copy, ValueEnum)]
enum LambdaPhiArg {
    /// lambda_phi evaluated at every quadrature node (more accurate near the thread axis).
    Node,
    /// lambda_phi frozen per lobe as lambda cos^2(theta_xi) (Xu et al. 2011).
    Frozen,
}

#[derive(Args)]
struct EnvArgs {
    /// Environment map, lat-long EXR or Radiance .hdr (width = 2 x height, +Y up).
    /// Default: the bundled assets/envmaps/sunrise.exr.
    #[arg(long, value_name = "PATH")]
    env: Option<PathBuf>,
    /// Replace NaN/Inf texels by the mean of their finite neighbours instead of failing.
    #[arg(long)]
    fix_nonfinite: bool,
    /// Vulkan device to use: a case-insensitive substring of its name (default: the first
    /// Vulkan 1.2+ compute device, discrete GPUs first).
    #[arg(long, value_name = "NAME")]
    device: Option<String>,
}

#[derive(Args)]
struct FitOptions {
    /// Adam steps of the lobe optimisation.
    #[arg(long, default_value_t = FitConfig::default().steps, value_name = "N")]
    fit_steps: u32,
    /// Largest width of the grid the map is averaged into for fitting (height is half).
    #[arg(long, default_value_t = FitConfig::default().grid_width, value_name = "W")]
    fit_grid: u32,
}

#[derive(Args)]
struct RenderArgs {
    #[command(flatten)]
    env: EnvArgs,
    /// G-buffer EXR (channels N.X N.Y N.Z T.X T.Y T.Z, optional V.X V.Y V.Z and A);
    /// the image takes its size.
    #[arg(long, value_name = "PATH", conflicts_with_all = ["shape", "size", "mesh"])]
    gbuffer: Option<PathBuf>,
    /// Built-in shape (default sphere).
    #[arg(long, value_enum, conflicts_with = "mesh")]
    shape: Option<ShapeArg>,
    /// OBJ mesh with UVs (thread tangents from the UVs by MikkTSpace, along increasing u),
    /// ray-cast into the G-buffer in compute; seen by the drape's default camera.
    #[arg(long, value_name = "PATH")]
    mesh: Option<PathBuf>,
    /// Image size for built-in shapes [default: 512x512].
    #[arg(long, value_name = "WxH")]
    size: Option<String>,
    /// Scene file (TOML, see assets/scenes/example.toml): map, camera, objects (each with
    /// its fabric and effects; several are depth-composited), quality. The other options
    /// override its values; with several objects the fabric options and --effects apply to
    /// every object, and --shape, --mesh and --gbuffer are refused.
    #[arg(long, value_name = "PATH")]
    scene: Option<PathBuf>,
    /// Fabric preset: linen-plain or satin-charmeuse (default linen-plain). The options
    /// below override single parameters of it.
    #[arg(long, value_name = "NAME")]
    fabric: Option<String>,
    /// Refractive index (> 1).
    #[arg(long, value_name = "F", allow_hyphen_values = true)]
    eta: Option<f64>,
    /// Volume albedo, each in [0, 1].
    #[arg(long, value_name = "R,G,B", allow_hyphen_values = true)]
    albedo: Option<String>,
    /// Isotropic scattering fraction k_d in [0, 1].
    #[arg(long, value_name = "F", allow_hyphen_values = true)]
    kd: Option<f64>,
    /// Surface reflection width gamma_s, degrees (> 0).
    #[arg(long = "gamma-s", value_name = "DEG", allow_hyphen_values = true)]
    gamma_s: Option<f64>,
    /// Volume scattering width gamma_v, degrees (> 0).
    #[arg(long = "gamma-v", value_name = "DEG", allow_hyphen_values = true)]
    gamma_v: Option<f64>,
    /// Number of SG lobes to fit (1..=64) [default: 10].
    #[arg(long, value_name = "N", conflicts_with = "lobes_file")]
    lobes: Option<usize>,
    /// Use lobes from a JSON file (docs/method.md §7) instead of fitting.
    #[arg(long, value_name = "PATH")]
    lobes_file: Option<PathBuf>,
    /// Do not read or write the on-disk cache of fitted lobes (keyed by the map's content and
    /// the fit settings; in $SGCLOTH_CACHE_DIR, $XDG_CACHE_HOME/sgcloth or ~/.cache/sgcloth).
    #[arg(long)]
    no_cache: bool,
    /// Render this many frames (SG method); after the first, only the shade pass runs.
    /// Outputs are numbered: out_0000.exr, out_0001.exr, ...
    #[arg(long, value_name = "N", default_value_t = 1)]
    frames: usize,
    /// Animate one fabric parameter linearly over the frames: kd|eta|gamma-s|gamma-v:FROM:TO
    /// (widths in degrees), e.g. kd:0:1.
    #[arg(long, value_name = "PARAM:FROM:TO", allow_hyphen_values = true)]
    animate: Option<String>,
    /// Save the lobes used to this JSON file.
    #[arg(long, value_name = "PATH")]
    save_lobes: Option<PathBuf>,
    /// Piecewise-linear quadrature intervals in theta_i (1..=64) [default: 4]; views within
    /// 30 degrees of the thread axis use twice as many.
    #[arg(long, value_name = "N")]
    intervals: Option<u32>,
    /// Effects to evaluate, comma-separated: surface, volume (its (1 - k_d) Gaussian part),
    /// kd (its isotropic part), fresnel (Schlick; off: F_r = F_t = 1), or all. Unlisted
    /// effects are off; effects the fabric makes zero (albedo 0, k_d 0 or 1) are off anyway
    /// [default: all].
    #[arg(long, value_name = "LIST")]
    effects: Option<String>,
    /// Integration method.
    #[arg(long, value_enum, default_value = "sg")]
    method: MethodArg,
    /// For --method reference|sg-reference|monte-carlo: box-average the map to at most this
    /// width first (default: the map as loaded, up to 4096 wide).
    #[arg(long, value_name = "W")]
    reference_width: Option<u32>,
    /// For --method monte-carlo: directions per pixel (1..=1048576), all strategies together.
    #[arg(long, value_name = "N", default_value_t = 256)]
    samples: u32,
    /// For --method monte-carlo: what the directions sample (mis: even samples from the map,
    /// odd ones from the model).
    #[arg(long, value_enum, default_value = "mis")]
    sampling: SamplingArg,
    /// For --method monte-carlo: seed of the random streams.
    #[arg(long, value_name = "N", default_value_t = 1)]
    seed: u32,
    /// How the azimuthal sharpness lambda_phi is evaluated.
    /// [default: node]
    #[arg(long, value_enum)]
    lambda_phi: Option<LambdaPhiArg>,
    /// Azimuthal table size: lambda samples x u samples.
    /// [default: 128x64]
    #[arg(long, value_name = "WxH")]
    table_size: Option<String>,
    /// Exposure multiplier for the PNG, or `auto` (the median luminance of the covered
    /// pixels maps to 0.5). The EXR is never scaled.
    #[arg(
        long,
        value_name = "F|auto",
        default_value = "auto",
        allow_hyphen_values = true
    )]
    exposure: String,
    #[command(flatten)]
    fit: FitOptions,
    /// Output EXR path; a tone-mapped PNG is written beside it.
    #[arg(long, value_name = "PATH.exr")]
    out: PathBuf,
}

#[derive(Args)]
struct FitArgs {
    #[command(flatten)]
    env: EnvArgs,
    /// Number of lobes (1..=64).
    #[arg(long, value_name = "N")]
    lobes: usize,
    #[command(flatten)]
    fit: FitOptions,
    /// Output JSON path.
    #[arg(long, value_name = "PATH.json")]
    out: PathBuf,
    /// Side of the test sphere rendered with the lobes in each preset and compared with the
    /// brute-force reference over the map (0: no check; the reference takes about 10 s per
    /// preset for a 1024x512 map at the default 32).
    #[arg(long, default_value_t = sgcloth::fit_check::DEFAULT_SIZE, value_name = "N")]
    check_size: u32,
}

fn parse_size(s: &str, what: &str) -> Result<(u32, u32)> {
    let parse = || -> Option<(u32, u32)> {
        let (w, h) = s.split_once(['x', 'X'])?;
        Some((w.trim().parse().ok()?, h.trim().parse().ok()?))
    };
    match parse() {
        Some((w, h)) if w > 0 && h > 0 => Ok((w, h)),
        _ => bail!("invalid {what} {s:?}: expected WxH with positive integers, e.g. 512x512"),
    }
}

fn load_env(args: &EnvArgs) -> Result<EnvMap> {
    let path = args
        .env
        .clone()
        .unwrap_or_else(|| PathBuf::from(BUNDLED_ENV));
    let policy = if args.fix_nonfinite {
        NonFinitePolicy::Replace
    } else {
        NonFinitePolicy::Error
    };
    let env = envmap::load(&path, policy)?;
    if let Some(summary) = env.report.summary() {
        eprintln!("{}: {summary}", path.display());
    }
    Ok(env)
}

fn fabric_from(args: &RenderArgs, base: Option<Fabric>) -> Result<Fabric> {
    let mut f = match (&args.fabric, base) {
        (Some(name), _) => Fabric::preset(name)?,
        (None, Some(b)) => b,
        (None, None) => Fabric::linen_plain(),
    };
    if let Some(eta) = args.eta {
        f.eta = eta;
    }
    if let Some(a) = &args.albedo {
        let parts: Vec<&str> = a.split(',').collect();
        let values: Option<Vec<f64>> = parts.iter().map(|p| p.trim().parse().ok()).collect();
        match values {
            Some(v) if v.len() == 3 => f.albedo = [v[0], v[1], v[2]],
            _ => bail!("invalid --albedo {a:?}: expected three numbers R,G,B"),
        }
    }
    if let Some(kd) = args.kd {
        f.kd = kd;
    }
    if let Some(g) = args.gamma_s {
        f.gamma_s = g.to_radians();
    }
    if let Some(g) = args.gamma_v {
        f.gamma_v = g.to_radians();
    }
    f.validate()?;
    Ok(f)
}

/// Checks an output path before any work: its directory exists, it is not a directory, and
/// it has the expected extension.
fn check_out_path(path: &Path, extension: &str) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            bail!("{}: output directory does not exist", dir.display());
        }
    }
    if path.is_dir() {
        bail!(
            "{}: is a directory, expected a .{extension} file",
            path.display()
        );
    }
    let ok = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case(extension));
    if !ok {
        bail!("{}: expected a .{extension} file", path.display());
    }
    Ok(())
}

/// Fails when the validation layer reported anything (before outputs are written).
fn check_validation() -> Result<()> {
    let messages = sgcloth::gpu::context::validation_messages();
    if !messages.is_empty() {
        bail!(
            "{} Vulkan validation messages; no output written:\n{}",
            messages.len(),
            messages.join("\n")
        );
    }
    Ok(())
}

fn load_gbuffer(path: &Path) -> Result<(GBufferInput, u32, u32)> {
    let g = sgcloth::gbuffer::load(path)?;
    if g.invalid > 0 {
        eprintln!(
            "{}: {} texels with NaN/Inf vectors treated as background",
            path.display(),
            g.invalid
        );
    }
    Ok((GBufferInput::Texels(g.gpu_texels()), g.width, g.height))
}

/// The objects of a scene of several: each source with the scene's camera, each fabric and
/// effect set overridden by the command line's fabric options and `--effects` (they apply
/// to every object). The image is `--size` or the camera's size; every G-buffer file must
/// have that size.
fn scene_objects(
    args: &RenderArgs,
    scene: &Scene,
    path: &Path,
    shade: ShadeConfig,
) -> Result<(Vec<ObjectSettings>, u32, u32)> {
    let n = scene.objects.len();
    if args.gbuffer.is_some() || args.shape.is_some() || args.mesh.is_some() {
        bail!(
            "{}: {n} objects; --gbuffer, --shape and --mesh replace the object of a one-object \
             scene only",
            path.display()
        );
    }
    let (width, height) = match &args.size {
        Some(s) => parse_size(s, "--size")?,
        None => (scene.camera.width, scene.camera.height),
    };
    let camera = scene.camera.camera();
    let effects = args.effects.as_deref().map(Effects::parse).transpose()?;
    let mut objects = Vec::with_capacity(n);
    for (i, o) in scene.objects.iter().enumerate() {
        let gbuffer = match &o.source {
            ObjectSource::Shape(shape) => GBufferInput::Shape(*shape, camera),
            ObjectSource::Mesh(p) => GBufferInput::Mesh(sgcloth::mesh::load_obj(p)?, camera),
            ObjectSource::GBuffer(p) => {
                let (input, w, h) = load_gbuffer(p)?;
                if (w, h) != (width, height) {
                    bail!(
                        "{}: G-buffer of object[{i}] is {w}x{h}, but the image is \
                         {width}x{height} (camera.size or --size); in a scene of several \
                         objects every G-buffer must have the image's size",
                        p.display()
                    );
                }
                input
            }
        };
        objects.push(ObjectSettings {
            gbuffer,
            fabric: fabric_from(args, Some(o.fabric))?,
            shade: ShadeConfig {
                effects: effects.unwrap_or(o.effects),
                ..shade
            },
        });
    }
    Ok((objects, width, height))
}

/// The G-buffer: `--gbuffer`/`--shape` first, then the scene's object, then the sphere.
fn gbuffer_input(args: &RenderArgs, scene: Option<&Scene>) -> Result<(GBufferInput, u32, u32)> {
    if let Some(path) = &args.gbuffer {
        return load_gbuffer(path);
    }
    let object = scene.and_then(|s| s.objects.first());
    if let Some(path) = &args.mesh {
        let (w, h) = match &args.size {
            Some(s) => parse_size(s, "--size")?,
            None => (512, 512),
        };
        let camera = scene
            .map(|sc| sc.camera.camera())
            .unwrap_or(Camera::default_for(Shape::Drape));
        return Ok((
            GBufferInput::Mesh(sgcloth::mesh::load_obj(path)?, camera),
            w,
            h,
        ));
    }
    let size = match (&args.size, scene) {
        (Some(s), _) => parse_size(s, "--size")?,
        (None, Some(sc)) => (sc.camera.width, sc.camera.height),
        (None, None) => (512, 512),
    };
    let shape = match (args.shape, object.map(|o| &o.source)) {
        (Some(ShapeArg::Sphere), _) => Shape::Sphere,
        (Some(ShapeArg::Drape), _) => Shape::Drape,
        (None, Some(ObjectSource::Shape(s))) => *s,
        (None, Some(ObjectSource::GBuffer(p))) => return load_gbuffer(p),
        (None, Some(ObjectSource::Mesh(p))) => {
            let mesh = sgcloth::mesh::load_obj(p)?;
            let camera = scene
                .map(|sc| sc.camera.camera())
                .unwrap_or(Camera::default_for(Shape::Drape));
            return Ok((GBufferInput::Mesh(mesh, camera), size.0, size.1));
        }
        (None, None) => Shape::Sphere,
    };
    let camera = match scene {
        Some(sc) => sc.camera.camera(),
        None => Camera::default_for(shape),
    };
    Ok((GBufferInput::Shape(shape, camera), size.0, size.1))
}

/// The fit settings of `--lobes`, `--fit-steps` and `--fit-grid`, checked by
/// [`FitConfig::validate`]; the command line also refuses 0 steps (a fit without its
/// optimiser is for the accuracy sweep only).
fn fit_config(lobes: usize, opts: &FitOptions) -> Result<FitConfig> {
    if opts.fit_steps == 0 {
        bail!("invalid --fit-steps 0: must lie in 1..={MAX_STEPS}");
    }
    let config = FitConfig {
        lobes,
        steps: opts.fit_steps,
        grid_width: opts.fit_grid,
        ..FitConfig::default()
    };
    config.validate()?;
    Ok(config)
}

fn run_render(args: &RenderArgs) -> Result<()> {
    check_out_path(&args.out, "exr")?;
    if let Some(p) = &args.save_lobes {
        check_out_path(p, "json")?;
    }
    exposure_for(&args.exposure, &[])?;
    let scene = args.scene.as_deref().map(scene::load).transpose()?;
    // A scene of several objects; one object (or none) takes the single-object path.
    let several = scene.as_ref().filter(|s| s.objects.len() > 1);
    if let (Some(sc), Some(p)) = (several, &args.scene) {
        if args.method != MethodArg::Sg {
            let method = args
                .method
                .to_possible_value()
                .map(|v| v.get_name().to_string())
                .unwrap_or_default();
            bail!(
                "{}: {} objects; --method {method} renders one object (--method sg renders \
                 several)",
                p.display(),
                sc.objects.len()
            );
        }
    }
    let object = scene.as_ref().and_then(|s| s.objects.first());
    let quality = scene.as_ref().map(|s| &s.quality);
    let fabric = fabric_from(args, object.map(|o| o.fabric))?;
    let lobe_count = args.lobes.or(quality.map(|q| q.lobes)).unwrap_or(10);
    let mut lobes = match &args.lobes_file {
        Some(p) => LobeSource::Given(sg::load_lobes(p)?),
        None => LobeSource::Fit(fit_config(lobe_count, &args.fit)?),
    };
    if !(1..=MAX_FRAMES).contains(&args.frames) {
        bail!(
            "invalid --frames {}: must lie in 1..={MAX_FRAMES}",
            args.frames
        );
    }
    if args.frames > 1 && args.method != MethodArg::Sg {
        bail!("--frames needs --method sg");
    }
    let animated_fabrics = match several {
        Some(sc) => sc
            .objects
            .iter()
            .map(|o| fabric_from(args, Some(o.fabric)))
            .collect::<Result<Vec<_>>>()?,
        None => vec![fabric],
    };
    let animation = match &args.animate {
        Some(a) => Some(parse_animation(a, &animated_fabrics, args.frames)?),
        None => None,
    };
    let table = match (&args.table_size, quality) {
        (Some(t), _) => {
            let (tw, th) = parse_size(t, "--table-size")?;
            TableConfig {
                lambda_samples: tw,
                u_samples: th,
                ..TableConfig::default()
            }
        }
        (None, Some(q)) => q.table,
        (None, None) => TableConfig::default(),
    };
    table.validate()?;
    if let Some(w) = args.reference_width {
        if w < 2 {
            bail!("invalid --reference-width {w}: must be at least 2");
        }
    }
    let shade = ShadeConfig {
        intervals: args
            .intervals
            .or(quality.map(|q| q.intervals))
            .unwrap_or(ShadeConfig::default().intervals),
        lambda_phi: match (args.lambda_phi, quality) {
            (Some(LambdaPhiArg::Node), _) => LambdaPhiMode::PerNode,
            (Some(LambdaPhiArg::Frozen), _) => LambdaPhiMode::Frozen,
            (None, Some(q)) => q.lambda_phi,
            (None, None) => LambdaPhiMode::PerNode,
        },
        effects: match (&args.effects, object) {
            (Some(list), _) => Effects::parse(list)?,
            (None, Some(o)) => o.effects,
            (None, None) => Effects::ALL,
        },
        auto_effects: true,
    };
    shade.validate()?;
    let mut env = match (
        &args.env.env,
        scene.as_ref().and_then(|s| s.environment.path.clone()),
    ) {
        (None, Some(path)) => load_env(&EnvArgs {
            env: Some(path),
            fix_nonfinite: args.env.fix_nonfinite,
            device: None,
        })?,
        _ => load_env(&args.env)?,
    };
    if let Some(sc) = &scene {
        sc.apply_rotation_intensity(&mut env);
    }
    let (objects, width, height) = match (several, &args.scene) {
        (Some(sc), Some(p)) => scene_objects(args, sc, p, shade)?,
        _ => {
            let (gbuffer, width, height) = gbuffer_input(args, scene.as_ref())?;
            let object = ObjectSettings {
                gbuffer,
                fabric,
                shade,
            };
            (vec![object], width, height)
        }
    };
    // A static map is fitted once: the cache holds fits keyed by content and settings.
    let mut cached_error = None;
    let fit_to_store = match &lobes {
        LobeSource::Fit(config) if !args.no_cache => match sgcloth::cache::lookup(&env, config) {
            Some((l, e)) => {
                println!(
                    "fit: cached ({} lobes, key {:016x})",
                    l.len(),
                    sgcloth::cache::key(&env, config)
                );
                cached_error = Some(e);
                lobes = LobeSource::Given(l);
                None
            }
            None => Some(*config),
        },
        _ => None,
    };
    let ctx = Context::new(&ContextOptions::from_env(args.env.device.clone()))?;
    println!("device: {}", ctx.describe());
    let settings = SceneSettings {
        width,
        height,
        objects,
        lobes,
        table,
    };
    if args.frames > 1 {
        return run_frames(
            args,
            &ctx,
            &env,
            &settings,
            animation.as_ref(),
            fit_to_store,
        );
    }
    let mut out = match args.method {
        MethodArg::Sg => render::render_scene(&ctx, &env, &settings)?,
        MethodArg::Reference | MethodArg::SgReference => {
            let settings = settings
                .single_object()
                .expect("scenes of several objects were refused for this method");
            let source = if args.method == MethodArg::Reference {
                ReferenceSource::Map
            } else {
                ReferenceSource::Lobes
            };
            let reduced;
            let env = match args.reference_width {
                Some(w) => {
                    reduced = env.downsample(w);
                    &reduced
                }
                None => &env,
            };
            let bar = indicatif::ProgressBar::new(env.texels.len() as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "reference {bar:40} {pos}/{len} texels, {elapsed} (eta {eta})",
                )
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
            );
            let out = render::render_reference(&ctx, env, &settings, source, |done, _| {
                bar.set_position(done)
            })?;
            bar.finish_and_clear();
            out
        }
        MethodArg::MonteCarlo => {
            let settings = settings
                .single_object()
                .expect("scenes of several objects were refused for this method");
            let reduced;
            let env = match args.reference_width {
                Some(w) => {
                    reduced = env.downsample(w);
                    &reduced
                }
                None => &env,
            };
            render::render_monte_carlo(
                &ctx,
                env,
                &settings,
                args.sampling.into(),
                args.samples,
                args.seed,
            )?
        }
    };
    if let (Some(config), Some(e)) = (fit_to_store, out.fit_error) {
        sgcloth::cache::store(&env, &config, &out.lobes, e);
    }
    out.fit_error = out.fit_error.or(cached_error);
    if let Some(e) = out.fit_error {
        println!(
            "fit: {} lobes, relative error {:.2}%",
            out.lobes.len(),
            100.0 * e
        );
    }
    for (name, ms) in &out.pass_ms {
        println!("gpu {name:<16} {ms:10.3} ms");
    }
    println!("host wall (submit to fence) {:.3} ms", out.wall_s * 1e3);
    check_validation()?;
    let exposure = exposure_for(&args.exposure, &out.rgba)?;
    // The lobe file first: if the images then fail, it is removed again.
    if let Some(p) = &args.save_lobes {
        sg::save_lobes(p, &out.lobes)?;
    }
    match sgcloth::output::write_render(&args.out, width, height, &out.rgba, exposure) {
        Ok(png) => println!("wrote {} and {}", args.out.display(), png.display()),
        Err(e) => {
            if let Some(p) = &args.save_lobes {
                let _ = std::fs::remove_file(p);
            }
            return Err(e.into());
        }
    }
    if let Some(p) = &args.save_lobes {
        println!("wrote {}", p.display());
    }
    Ok(())
}

/// Most frames of one `render --frames` call.
const MAX_FRAMES: usize = 100_000;

/// A fabric parameter animated linearly over the frames.
struct Animation {
    param: String,
    from: f64,
    to: f64,
}

/// Parses `--animate`; the parameter is animated on every fabric of `bases` (one per
/// object), whose fabrics at both ends must be valid.
fn parse_animation(arg: &str, bases: &[Fabric], frames: usize) -> Result<Animation> {
    let parts: Vec<&str> = arg.split(':').collect();
    let bad = || {
        anyhow::anyhow!("invalid --animate {arg:?}: expected PARAM:FROM:TO with PARAM kd, eta, gamma-s or gamma-v")
    };
    if parts.len() != 3 || !["kd", "eta", "gamma-s", "gamma-v"].contains(&parts[0]) {
        return Err(bad());
    }
    let from: f64 = parts[1].trim().parse().map_err(|_| bad())?;
    let to: f64 = parts[2].trim().parse().map_err(|_| bad())?;
    let a = Animation {
        param: parts[0].to_string(),
        from,
        to,
    };
    // Both ends must be valid fabrics.
    for base in bases {
        animated(base, Some(&a), 0, frames).validate()?;
        animated(base, Some(&a), frames.saturating_sub(1), frames).validate()?;
    }
    Ok(a)
}

fn animated(base: &Fabric, a: Option<&Animation>, k: usize, frames: usize) -> Fabric {
    let Some(a) = a else { return *base };
    let t = if frames > 1 {
        k as f64 / (frames - 1) as f64
    } else {
        0.0
    };
    let v = a.from + t * (a.to - a.from);
    let mut f = *base;
    match a.param.as_str() {
        "kd" => f.kd = v,
        "eta" => f.eta = v,
        "gamma-s" => f.gamma_s = v.to_radians(),
        _ => f.gamma_v = v.to_radians(),
    }
    f
}

/// `out.exr` -> `out_0007.exr`.
fn numbered(path: &Path, k: usize) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!("{stem}_{k:04}.exr"))
}

fn run_frames(
    args: &RenderArgs,
    ctx: &std::sync::Arc<Context>,
    env: &EnvMap,
    settings: &SceneSettings,
    animation: Option<&Animation>,
    fit_to_store: Option<FitConfig>,
) -> Result<()> {
    let mut renderer = render::Renderer::new_scene(ctx, env, settings)?;
    for k in 0..args.frames {
        let fabrics: Vec<Fabric> = settings
            .objects
            .iter()
            .map(|o| animated(&o.fabric, animation, k, args.frames))
            .collect();
        let mode = if k == 0 {
            render::FrameMode::Full
        } else {
            render::FrameMode::ShadeOnly
        };
        let t = renderer.frame_objects(&fabrics, mode)?;
        if k == 0 {
            if let (Some(config), (lobes, Some(e))) = (fit_to_store, renderer.lobes()?) {
                sgcloth::cache::store(env, &config, &lobes, e);
            }
        }
        let passes: Vec<String> = t
            .pass_ms
            .iter()
            .map(|(n, ms)| format!("{n} {ms:.3} ms"))
            .collect();
        println!(
            "frame {k}: {} (host {:.3} ms)",
            passes.join(", "),
            t.wall_s * 1e3
        );
        check_validation()?;
        let rgba = renderer.image()?;
        let exposure = exposure_for(&args.exposure, &rgba)?;
        let path = numbered(&args.out, k);
        sgcloth::output::write_render(&path, settings.width, settings.height, &rgba, exposure)?;
    }
    println!(
        "wrote {} .. {}",
        numbered(&args.out, 0).display(),
        numbered(&args.out, args.frames - 1).display()
    );
    if let Some(p) = &args.save_lobes {
        sg::save_lobes(p, &renderer.lobes()?.0)?;
        println!("wrote {}", p.display());
    }
    Ok(())
}

/// The PNG exposure: a number, or `auto` from the median luminance of covered pixels.
fn exposure_for(arg: &str, rgba: &[[f32; 4]]) -> Result<f32> {
    if arg != "auto" {
        return match arg.parse::<f32>() {
            Ok(e) if e.is_finite() && e > 0.0 => Ok(e),
            _ => bail!("invalid --exposure {arg:?}: expected a positive number or auto"),
        };
    }
    Ok(sgcloth::output::auto_exposure(rgba))
}

fn run_fit(args: &FitArgs) -> Result<()> {
    check_out_path(&args.out, "json")?;
    let config = fit_config(args.lobes, &args.fit)?;
    let env = load_env(&args.env)?;
    let ctx = Context::new(&ContextOptions::from_env(args.env.device.clone()))?;
    println!("device: {}", ctx.describe());
    let (result, ms) = render::fit(&ctx, &env, config)?;
    let used = result.lobes.iter().filter(|l| l.is_used()).count();
    println!(
        "fit: {} lobes ({used} used), relative error {:.2}% (solid-angle weighted L2 against \
         the map prefiltered by a vMF of sharpness {})",
        result.lobes.len(),
        100.0 * result.relative_error,
        config.prefilter
    );
    println!("gpu sg fit {ms:.3} ms");
    if args.check_size > 0 {
        let checks = sgcloth::fit_check::check_presets(&ctx, &env, &result.lobes, args.check_size)?;
        for c in checks {
            println!(
                "check: {n}x{n} sphere ({} pixels), {}: SG render vs reference over {}x{} \
                 texels: relative RMSE {:.2}%, worst 1% {:.2}% (reference {:.1} s)",
                c.covered_pixels,
                c.preset,
                env.width,
                env.height,
                100.0 * c.error.relative_rmse,
                100.0 * c.error.worst_1pct,
                c.reference_ms / 1e3,
                n = args.check_size,
            );
        }
    }
    check_validation()?;
    sg::save_lobes(&args.out, &result.lobes)
        .with_context(|| format!("saving lobes to {}", args.out.display()))?;
    println!("wrote {}", args.out.display());
    Ok(())
}

fn run_bench_fit(args: &BenchFitArgs) -> Result<()> {
    if args.lobes.is_empty() {
        bail!("invalid --lobes: give at least one lobe count");
    }
    let env = load_env(&args.env)?;
    let ctx = Context::new(&ContextOptions::from_env(args.env.device.clone()))?;
    println!("device: {}", ctx.describe());
    let base = FitConfig::default();
    println!(
        "map {}x{}, fit grid at most {}x{}, {} Adam steps, prefilter kappa {}; {} timed runs \
         after {} warm-up",
        env.width,
        env.height,
        base.grid_width,
        base.grid_width / 2,
        base.steps,
        base.prefilter,
        args.frames,
        args.warmup
    );
    for t in bench::fit_timings(&ctx, &env, &base, &args.lobes, args.frames, args.warmup)? {
        println!(
            "J = {:>2}: sg fit min {:.1} ms, median {:.1} ms, p95 {:.1} ms; relative error {:.2}%",
            t.lobes,
            t.ms.0,
            t.ms.1,
            t.ms.2,
            100.0 * t.relative_error
        );
    }
    check_validation()
}

/// What every benchmark starts with: the size, the map, the context (device printed).
fn bench_setup(
    env: &EnvArgs,
    size: &str,
    frames: usize,
) -> Result<(u32, u32, EnvMap, std::sync::Arc<Context>)> {
    if frames == 0 {
        bail!("invalid --frames 0: need at least one timed frame");
    }
    let (width, height) = parse_size(size, "--size")?;
    let map = load_env(env)?;
    let ctx = Context::new(&ContextOptions::from_env(env.device.clone()))?;
    println!("device: {}", ctx.describe());
    Ok((width, height, map, ctx))
}

fn run_bench_frame(args: &BenchFrameArgs) -> Result<()> {
    let (width, height, env, ctx) = bench_setup(&args.env, &args.size, args.frames)?;
    let mode = match args.mode {
        FrameModeArg::Full => render::FrameMode::Full,
        FrameModeArg::Shade => render::FrameMode::ShadeOnly,
    };
    let b = bench::frame_timings(&ctx, &env, width, height, mode, args.frames, args.warmup)?;
    println!(
        "{} frames of {width}x{height} after {} warm-up, mode {}; milliseconds min / median / p95",
        args.frames,
        args.warmup,
        if mode == render::FrameMode::Full {
            "full"
        } else {
            "shade"
        }
    );
    for (name, (a, m, c)) in &b.passes {
        println!("gpu {name:<16} {a:10.3} {m:10.3} {c:10.3}");
    }
    let (a, gpu, c) = b.frame_gpu;
    println!("gpu frame (sum)      {a:10.3} {gpu:10.3} {c:10.3}");
    let (wa, wall, wc) = b.wall;
    println!("host wall            {wa:10.3} {wall:10.3} {wc:10.3}");
    // Cross-check: on lavapipe, timestamps collapse after any draw call on the device; the
    // GPU sum must stay close to (below) the host's submit-to-fence time.
    let ratio = gpu / wall;
    println!("gpu/host median ratio {ratio:.3}");
    if let Some(ns) = b.shade_ns_per_pixel_lobe() {
        println!(
            "shade {ns:.1} ns per pixel-lobe ({} covered pixels x {} lobes, median)",
            b.covered_pixels, b.lobes
        );
    }
    let mem = ctx.memory_usage();
    let mib = |b: u64| b as f64 / (1024.0 * 1024.0);
    println!(
        "device memory: peak {:.1} MiB reserved, {:.1} MiB in live buffers and images",
        mib(mem.peak_reserved),
        mib(mem.allocated)
    );
    if !(0.5..=1.05).contains(&ratio) {
        eprintln!(
            "warning: GPU timestamps ({gpu:.3} ms) and host wall time ({wall:.3} ms) disagree; \
             trust the host time"
        );
    }
    check_validation()
}

fn run_bench_effects(args: &BenchEffectsArgs) -> Result<()> {
    let (width, height, env, ctx) = bench_setup(&args.env, &args.size, args.frames)?;
    println!(
        "default scene (bundled map, linen-plain, sphere {width}x{height}, 10 lobes); median of {} frames, ms",
        args.frames
    );
    println!(
        "{:<28} {:>10} {:>10} {:>8}",
        "effects", "shade", "table", "powers"
    );
    let b = bench::effects_timings(&ctx, &env, width, height, args.frames)?;
    for r in &b.rows {
        println!(
            "{:<28} {:>10.3} {:>10.3} {:>8}",
            r.effects, r.shade_ms, r.table_ms, r.table_powers
        );
    }
    let all = &b.rows[0];
    println!("caches (all effects):");
    println!(
        "  lobe cache hit saves the fit pass:       {:10.3} ms",
        b.fit_ms
    );
    println!(
        "  table reused across frames saves:        {:10.3} ms per frame",
        all.table_ms
    );
    println!(
        "  fabric edit: full frame {:.3} ms, only the shade pass re-runs ({:.3} ms)",
        b.full_frame_ms, all.shade_ms
    );
    check_validation()
}

/// The bundled maps, sorted by name.
fn bundled_maps() -> Result<Vec<PathBuf>> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/envmaps");
    let mut maps: Vec<PathBuf> = std::fs::read_dir(&dir)
        .with_context(|| format!("reading {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "exr"))
        .collect();
    maps.sort();
    // The default map first.
    if let Some(i) = maps.iter().position(|p| p == Path::new(BUNDLED_ENV)) {
        let m = maps.remove(i);
        maps.insert(0, m);
    }
    Ok(maps)
}

fn run_bench_accuracy(args: &BenchAccuracyArgs) -> Result<()> {
    use sgcloth::accuracy::{self, Knobs, SweepOptions};
    if args.frames < 10 {
        bail!(
            "invalid --frames {}: the sweep times at least 10 frames per point",
            args.frames
        );
    }
    let mut paths = if args.envs.is_empty() {
        bundled_maps()?
    } else {
        args.envs.clone()
    };
    let mut fabrics = if args.fabrics.is_empty() {
        vec!["linen-plain".to_string(), "satin-charmeuse".to_string()]
    } else {
        args.fabrics.clone()
    };
    if args.quick {
        paths.truncate(1);
        fabrics.truncate(1);
    }
    let sizes = if !args.size.is_empty() {
        args.size.clone()
    } else if args.quick {
        vec!["32x32".to_string()]
    } else {
        vec!["256x256".to_string(), "512x512".to_string()]
    };
    let sizes = sizes
        .iter()
        .map(|s| parse_size(s, "--size"))
        .collect::<Result<Vec<_>>>()?;
    if args.mc_frames == 0 {
        bail!("invalid --mc-frames 0: need at least one estimate");
    }
    if let Some(w) = args.reference_width {
        if w < 2 {
            bail!("invalid --reference-width {w}: must be at least 2");
        }
    }
    let presets = fabrics
        .iter()
        .map(|f| Ok((f.clone(), Fabric::preset(f)?)))
        .collect::<Result<Vec<_>>>()?;
    let maps = paths
        .iter()
        .map(|p| {
            let name = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| p.display().to_string());
            let env = load_env(&EnvArgs {
                env: Some(p.clone()),
                fix_nonfinite: args.fix_nonfinite,
                device: None,
            })?;
            Ok((name, env))
        })
        .collect::<Result<Vec<_>>>()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let ctx = Context::new(&ContextOptions::from_env(args.device.clone()))?;
    println!("device: {}", ctx.describe());
    for &(width, height) in &sizes {
        let options = SweepOptions {
            width,
            height,
            frames: args.frames,
            warmup: args.warmup,
            reference_width: args
                .reference_width
                .or(if args.quick { Some(256) } else { None }),
            knobs: if args.quick {
                Knobs::quick()
            } else if args.race {
                Knobs::race()
            } else {
                Knobs::full()
            },
            seed: args.seed,
            error_pixels: (args.error_pixels > 0).then_some(args.error_pixels),
            monte_carlo_frames: args.mc_frames,
            split_errors: !args.race,
        };
        let out = if sizes.len() > 1 {
            args.out.join(format!("{width}x{height}"))
        } else {
            args.out.clone()
        };
        std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
        let bar = indicatif::ProgressBar::new(1);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "accuracy {bar:30} {pos}/{len} {elapsed} (eta {eta}) {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        // Without a terminal the bar is hidden: progress goes to stderr line by line instead.
        let started = std::time::Instant::now();
        let sweep = accuracy::run(&ctx, &maps, &presets, &options, |done, total, what| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
            bar.set_message(what.to_string());
            if bar.is_hidden() {
                eprintln!(
                    "accuracy {width}x{height} [{done}/{total}] {:.0} s: {what}",
                    started.elapsed().as_secs_f64()
                );
            }
        })?;
        bar.finish_and_clear();
        check_validation()?;
        let csv = out.join("accuracy.csv");
        let json = out.join("accuracy.json");
        accuracy::write_csv(&sweep, &csv)?;
        accuracy::write_json(&sweep, &json)?;
        let plots = sgcloth::plot::all(&sweep, &out)?;
        let summary = accuracy::summary(&sweep);
        let summary_path = out.join("summary.txt");
        std::fs::write(&summary_path, &summary)
            .with_context(|| format!("writing {}", summary_path.display()))?;
        print!("{summary}");
        println!(
            "wrote {}, {}, {}",
            csv.display(),
            json.display(),
            summary_path.display()
        );
        for p in plots {
            println!("wrote {}", p.display());
        }
    }
    Ok(())
}

/// Whether the output path `out` names the existing file `input` (through any spelling).
fn same_file(out: &Path, input: &Path) -> bool {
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

/// `sgcloth compare`: exit 0 within the limits, 1 over one, 2 on bad input (an `Err`).
fn run_compare(args: &CompareArgs) -> Result<ExitCode> {
    use sgcloth::compare::{self, Image, Limit, Metric, Options};
    let mut metrics = args
        .metrics
        .iter()
        .map(|m| Metric::parse(m))
        .collect::<sgcloth::Result<Vec<_>>>()?;
    for (k, m) in metrics.iter().enumerate() {
        if metrics[..k].contains(m) {
            bail!("--metric {} is given twice", m.name());
        }
    }
    if args.maxes.len() > metrics.len() {
        bail!(
            "{} --max values for {} --metric names: each --max goes with the --metric at its \
             position",
            args.maxes.len(),
            metrics.len()
        );
    }
    let mut limits = Vec::new();
    for (&metric, &max) in metrics.iter().zip(&args.maxes) {
        if !(max.is_finite() && max >= 0.0) {
            bail!(
                "invalid --max {max} for {}: must be finite and >= 0",
                metric.name()
            );
        }
        limits.push(Limit { metric, max });
    }
    if metrics.is_empty() {
        metrics = Metric::ALL.to_vec();
    }
    let exposure = match args.exposure.as_str() {
        "auto" => None,
        e => Some(exposure_for(e, &[])?),
    };
    let options = Options {
        floor: args.floor,
        exposure,
        flip: metrics.contains(&Metric::Flip),
    };
    if let Some(diff) = &args.diff {
        let (a, e) = compare::diff_companions(diff);
        for out in [diff, &a, &e] {
            for input in [&args.actual, &args.expected] {
                if same_file(out, input) {
                    bail!(
                        "--diff {} would overwrite the input {}",
                        diff.display(),
                        input.display()
                    );
                }
            }
        }
    }
    let actual = Image::load(&args.actual)?;
    let expected = Image::load(&args.expected)?;
    let report = compare::compare(&actual, &expected, &options)?;
    let failures = report.failures(&limits);
    if let Some(diff) = &args.diff {
        compare::write_diff(diff, &actual, &expected, &report, args.floor)?;
    }
    if args.json {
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
        println!("{}", serde_json::to_string_pretty(&json)?);
    } else {
        println!(
            "{} against {}: {}x{}, {:?}, {} covered pixels",
            args.actual.display(),
            args.expected.display(),
            report.width,
            report.height,
            report.space,
            report.stats.covered
        );
        for m in &metrics {
            let limit = limits.iter().find(|l| l.metric == *m);
            let value = report.value(*m).unwrap_or(f64::NAN);
            let verdict = match limit {
                Some(l) if value <= l.max => format!("(max {:.4e}) ok", l.max),
                Some(l) => format!("(max {:.4e}) FAIL", l.max),
                None => String::new(),
            };
            println!("  {:<9} {value:>12.4e}  {verdict}", m.name());
        }
        println!(
            "  non-finite pixels: {} actual, {} expected; coverage mismatches: {}",
            report.nonfinite_actual, report.nonfinite_expected, report.coverage_mismatches
        );
        if let Some(diff) = &args.diff {
            let (a, e) = compare::diff_companions(diff);
            println!("wrote {}, {}, {}", diff.display(), a.display(), e.display());
        }
    }
    for f in &failures {
        eprintln!("fail: {f}");
    }
    Ok(if failures.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Compare(args) => {
            return match run_compare(args) {
                Ok(code) => code,
                Err(e) => {
                    eprintln!("error: {e:#}");
                    ExitCode::from(2)
                }
            }
        }
        Command::Render(a) => run_render(a),
        Command::Fit(a) => run_fit(a),
        Command::Bench(BenchCommand::Frame(a)) => run_bench_frame(a),
        Command::Bench(BenchCommand::Effects(a)) => run_bench_effects(a),
        Command::Bench(BenchCommand::Accuracy(a)) => run_bench_accuracy(a),
        Command::Bench(BenchCommand::Fit(a)) => run_bench_fit(a),
    };
    match result {
        Ok(()) => {
            let messages = sgcloth::gpu::context::validation_messages();
            if !messages.is_empty() {
                eprintln!("error: {} Vulkan validation messages", messages.len());
                return ExitCode::FAILURE;
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
