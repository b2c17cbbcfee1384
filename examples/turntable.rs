//! A turntable of the environment through the library: the map is fitted once, and each
//! frame turns the fitted lobes and the background with the map
//! (`Renderer::set_environment_rotation`) and shades the same G-buffer again; the table, the
//! G-buffer and the pipelines are built once. One exposure, from the first frame, for every
//! PNG.
//!
//! ```text
//! cargo run --release --example turntable -- [OUT_DIR] [FRAMES]
//! ```

use std::path::PathBuf;

use sgcloth::config::{Camera, FitConfig, ShadeConfig, Shape};
use sgcloth::envmap::{self, NonFinitePolicy};
use sgcloth::fabric::Fabric;
use sgcloth::gpu::{Context, ContextOptions};
use sgcloth::output::{auto_exposure, write_png_tonemapped};
use sgcloth::passes::gbuffer::GBufferInput;
use sgcloth::render::{resolve_lobes, FrameMode, LobeSource, Renderer, SceneSettings};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let dir = args
        .next()
        .map_or_else(|| std::env::temp_dir().join("turntable"), PathBuf::from);
    let frames: u32 = args.next().map_or(Ok(12), |s| s.parse())?;
    if frames == 0 {
        return Err("FRAMES must be at least 1".into());
    }
    std::fs::create_dir_all(&dir)?;
    let ctx = Context::new(&ContextOptions::default())?;
    let map = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/envmaps/sunrise.exr");
    let env = envmap::load(&map, NonFinitePolicy::Error)?;
    // One fit (no cache: LobeSource::Cached { fit, dir } would read and store one).
    let fitted = resolve_lobes(&ctx, &env, &LobeSource::Fit(FitConfig::default()))?;
    println!(
        "{}: one fit, {} lobes, {:.2}% error, {:.0} ms",
        ctx.describe(),
        fitted.lobes.len(),
        100.0 * fitted.relative_error.unwrap_or(f64::NAN),
        fitted.fit_ms.unwrap_or(0.0)
    );
    let (w, h) = (128, 128);
    let fabric = Fabric::preset("satin-charmeuse")?;
    let sphere = GBufferInput::Shape(Shape::Sphere, Camera::default_for(Shape::Sphere));
    let settings = SceneSettings::single(
        w,
        h,
        sphere,
        fabric.clone(),
        LobeSource::Given(fitted.lobes),
        ShadeConfig::default(),
    );
    let mut renderer = Renderer::new(&ctx, &env, &settings)?;
    let mut exposure = None;
    for frame in 0..frames {
        let rotation = 360.0 * frame as f64 / frames as f64;
        renderer.set_environment_rotation(rotation)?;
        let mode = if frame == 0 {
            FrameMode::Full
        } else {
            FrameMode::ShadeOnly
        };
        let times = renderer.frame(&fabric, mode)?;
        let rgba = renderer.image()?;
        let exposure = *exposure.get_or_insert_with(|| auto_exposure(&rgba));
        let path = dir.join(format!("turntable-{frame:03}.png"));
        write_png_tonemapped(&path, w, h, &rgba, exposure)?;
        let gpu_ms: f64 = times.pass_ms.iter().map(|p| p.1).sum();
        println!(
            "frame {frame:3}: map turned {rotation:5.1} deg, GPU {gpu_ms:7.2} ms ({}), exposure \
             {exposure:.3} -> {}",
            times
                .pass_ms
                .iter()
                .map(|p| p.0.as_str())
                .collect::<Vec<_>>()
                .join(" + "),
            path.display()
        );
    }
    Ok(())
}
