//! The `sgcloth` command line: `render`, `fit`, `bench` and `compare`. It parses the options
//! ([`sgcloth::cli`]), calls the library and reports: what each command does lives in
//! [`sgcloth::request`], [`sgcloth::render`], [`sgcloth::bench`] and [`sgcloth::compare`].

use std::process::ExitCode;
use std::sync::Arc;

use anyhow::{bail, Context as _, Result};
use clap::Parser;

use sgcloth::bench::{self, Report};
use sgcloth::cache::CacheUse;
use sgcloth::cli::{BenchAccuracyArgs, BenchCommand, Cli, Command, EnvArgs, FitArgs, RenderArgs};
use sgcloth::envmap::EnvMap;
use sgcloth::gpu::{Context, ContextOptions};
use sgcloth::output::Exposure;
use sgcloth::render::Method;
use sgcloth::render::RenderOutput;
use sgcloth::request::{self, RenderRequest};
use sgcloth::sg;

/// Prints warnings about the inputs to standard error.
fn print_notes(notes: &[String]) {
    for n in notes {
        eprintln!("{n}");
    }
}

/// Prints a benchmark's report and warnings.
fn print_report(r: &Report) {
    for l in &r.lines {
        println!("{l}");
    }
    for w in &r.warnings {
        eprintln!("{w}");
    }
}

/// The Vulkan context on the device asked for; prints which it is.
fn context(device: Option<String>) -> sgcloth::Result<Arc<Context>> {
    let ctx = Context::new(&ContextOptions::from_env(device))?;
    println!("device: {}", ctx.describe());
    Ok(ctx)
}

/// The map of `args` (its notes printed) and the context.
fn setup(args: &EnvArgs) -> sgcloth::Result<(EnvMap, Arc<Context>)> {
    let mut notes = Vec::new();
    let env = request::load_env(args.env.as_deref(), args.fix_nonfinite, &mut notes)?;
    print_notes(&notes);
    Ok((env, context(args.device.clone())?))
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

/// "N lobes", and "and M sources as spot lights (the error is the lobes' against the rest)"
/// where the map's sources were taken out (docs/method.md §5.1).
fn lobe_count_text(lobes: &[sgcloth::sg::Lobe]) -> String {
    let sources = lobes.iter().filter(|l| l.source).count();
    let fitted = lobes.len() - sources;
    if sources == 0 {
        return format!("{fitted} lobes");
    }
    format!(
        "{fitted} lobes and {sources} source(s) as spot lights (the error: the lobes against \
         the map without the sources)"
    )
}

/// The fit, the cache and the GPU and host times of a render.
fn print_render(out: &RenderOutput) {
    let lobes = lobe_count_text(&out.lobes);
    if let CacheUse::Hit { key, .. } = out.cache {
        println!("fit: cached ({lobes}, key {key:016x})");
    }
    if let Some(e) = out.fit_error {
        println!("fit: {lobes}, relative error {:.2}%", 100.0 * e);
    }
    for (name, ms) in &out.pass_ms {
        println!("gpu {name:<16} {ms:10.3} ms");
    }
    println!("host wall (submit to fence) {:.3} ms", out.wall_s * 1e3);
}

/// A progress bar on a terminal, hidden in logs, with the lines printed beside it.
struct Progress {
    bar: indicatif::ProgressBar,
}

impl Progress {
    fn new(template: &str, len: u64) -> Self {
        let bar = indicatif::ProgressBar::new(len);
        bar.set_style(
            indicatif::ProgressStyle::with_template(template)
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        Progress { bar }
    }

    /// Prints `line` above the bar, or alone without a terminal.
    fn line(&self, line: String) {
        if self.bar.is_hidden() {
            println!("{line}");
        } else {
            self.bar.println(line);
        }
    }
}

/// Times the full model's row bands of a frame (each every `FULL_MODEL_BANDS`-th row, a
/// sample of the whole image): from the second band (the first also compiles the pipeline
/// on lavapipe), the estimate of the shading.
#[derive(Default)]
struct BandClock {
    started: Option<std::time::Instant>,
    told: bool,
}

impl BandClock {
    /// `done` of `total` steps (the first is the frame's other passes); the estimate line,
    /// once, after the second band.
    fn tick(&mut self, done: u64, total: u64) -> Option<String> {
        if self.told || total <= 3 {
            return None;
        }
        if done == 2 {
            self.started = Some(std::time::Instant::now());
            return None;
        }
        let band = self.started.filter(|_| done == 3)?.elapsed().as_secs_f64();
        self.told = true;
        Some(format!(
            "full model: about {:.1} s to shade a frame ({} row bands; the second took {band:.2} s)",
            band * (total - 1) as f64,
            total - 1
        ))
    }
}

fn run_render(args: &RenderArgs) -> Result<()> {
    let mut request = RenderRequest::from_args(args)?;
    print_notes(&request.notes);
    let ctx = context(request.device.clone())?;
    for note in request.cost_notes() {
        println!("{note}");
    }
    if request.animation.frames > 1 {
        return run_frames(&mut request, &ctx);
    }
    let (what, unit) = match request.settings.method {
        Method::Sg => ("shade", "bands"),
        Method::Reference(_) => ("reference", "texels"),
        Method::MonteCarlo { .. } => ("monte carlo", "samples"),
    };
    let progress = Progress::new(
        &format!("{what} {{bar:40}} {{pos}}/{{len}} {unit}, {{elapsed}} (eta {{eta}})"),
        0,
    );
    let mut clock = BandClock::default();
    let sg = request.settings.method == Method::Sg;
    let out = request.render(&ctx, |done, total| {
        progress.bar.set_length(total);
        progress.bar.set_position(done);
        if let Some(line) = clock.tick(done, total).filter(|_| sg) {
            progress.line(line);
        }
    })?;
    progress.bar.finish_and_clear();
    print_notes(&request.coverage_warnings(&out.object_pixels));
    print_render(&out);
    check_validation()?;
    let exposure = request.exposure.for_image(&out.rgba);
    // All or nothing: the G-buffer first, removed again if the images fail.
    if let Some(p) = &request.save_gbuffer {
        request.save_gbuffer_to(&ctx, p)?;
    }
    let png = request
        .write_exposed(&request.out, &out.rgba, Some(&out.lobes), exposure)
        .inspect_err(|_| {
            if let Some(p) = &request.save_gbuffer {
                let _ = std::fs::remove_file(p);
            }
        })?;
    println!("exposure {exposure} (PNG; the EXR is linear)");
    println!("wrote {} and {}", request.out.display(), png.display());
    if let Some(p) = &request.save_gbuffer {
        println!(
            "wrote {} (the G-buffer; render it with --gbuffer)",
            p.display()
        );
    }
    if let Some(p) = &request.save_lobes {
        println!("wrote {}", p.display());
    }
    Ok(())
}

fn run_frames(request: &mut RenderRequest, ctx: &Arc<Context>) -> Result<()> {
    let range = request.frame_range.clone();
    let animated: Vec<&str> = request
        .animation
        .tracks
        .iter()
        .map(|t| t.channel.name())
        .collect();
    println!(
        "sequence: {} frames, writing {}..{}; animated: {}",
        request.animation.frames,
        range.start(),
        range.end(),
        if animated.is_empty() {
            "nothing".to_string()
        } else {
            animated.join(", ")
        }
    );
    // One fit (or cache read) for the sequence: the lobes turn with the map.
    let resolved = request.resolve_lobes(ctx)?;
    let fit_error = resolved.as_ref().and_then(|r| r.relative_error);
    if let Some(r) = &resolved {
        let error = fit_error.map_or(String::new(), |e| {
            format!(", relative error {:.2}%", 100.0 * e)
        });
        match (r.cache, r.fit_ms) {
            (CacheUse::Hit { key, .. }, _) => {
                println!(
                    "fit: cached ({}, key {key:016x}{error}), for every frame",
                    lobe_count_text(&r.lobes)
                )
            }
            (_, ms) => println!(
                "fit: {}{error}, fitted once for every frame (gpu sg fit {:.3} ms)",
                lobe_count_text(&r.lobes),
                ms.unwrap_or(0.0)
            ),
        }
    }
    let request = &*request;
    // One exposure for the whole sequence: given, or frame 0's (rendered first, unwritten,
    // when the range starts later), so that the PNGs do not flicker.
    let for_exposure = (*range.start() > 0 && request.exposure == Exposure::Auto).then_some(0);
    let frames: Vec<usize> = for_exposure.into_iter().chain(range.clone()).collect();
    let progress = Progress::new(
        "frames {bar:30} {pos}/{len}, {elapsed} (eta {eta}) {msg}",
        frames.len() as u64,
    );
    let clock = std::cell::RefCell::new(BandClock::default());
    let mut exposure = None;
    let turns = request.animation.turns_environment();
    let on_bands = |k: usize, done: u64, total: u64| {
        if total > 1 {
            progress
                .bar
                .set_message(format!("frame {k}: shade {done}/{total}"));
        }
        if let Some(line) = clock.borrow_mut().tick(done, total) {
            progress.line(line);
        }
    };
    let renderer = request.render_frames(ctx, frames, on_bands, |k, times, rgba| {
        let passes: Vec<String> = times
            .pass_ms
            .iter()
            .map(|(n, ms)| format!("{n} {ms:.3} ms"))
            .collect();
        let state = match (turns, fit_error) {
            (true, Some(e)) => format!(
                "rotation {:.2} deg, fit error {:.2}%, ",
                request.animation.rotation_at(k),
                100.0 * e
            ),
            (true, None) => format!("rotation {:.2} deg, ", request.animation.rotation_at(k)),
            _ => String::new(),
        };
        let written = if range.contains(&k) {
            ""
        } else {
            " (for the exposure; not written)"
        };
        progress.line(format!(
            "frame {k}: {state}{} (host {:.3} ms){written}",
            passes.join(", "),
            times.wall_s * 1e3
        ));
        check_validation()?;
        let e = *exposure.get_or_insert_with(|| {
            let e = request.exposure.for_image(&rgba);
            progress.line(format!(
                "exposure {e} for every frame's PNG (from frame {k}; the EXRs are linear)"
            ));
            e
        });
        if range.contains(&k) {
            request.write_exposed(&request.numbered_out(k), &rgba, None, e)?;
        }
        progress.bar.inc(1);
        Ok::<(), anyhow::Error>(())
    })?;
    progress.bar.finish_and_clear();
    print_notes(&request.coverage_warnings(&renderer.object_coverage()?));
    println!(
        "wrote {} .. {}",
        request.numbered_out(*range.start()).display(),
        request.numbered_out(*range.end()).display()
    );
    if let Some(p) = &request.save_lobes {
        // The lobes as resolved, unturned: the frames' are these rotated by their angle.
        let lobes = match &request.settings.lobes {
            sgcloth::render::LobeSource::Given(l) => l.clone(),
            _ => renderer.lobes()?.0,
        };
        sg::save_lobes(p, &lobes)?;
        println!("wrote {} (the lobes before any rotation)", p.display());
    }
    Ok(())
}

fn run_fit(args: &FitArgs) -> Result<()> {
    request::check_out_path(&args.out, "json")?;
    if args.check_size > sgcloth::config::MAX_IMAGE_SIDE {
        return Err(sgcloth::Error::param(
            "--check-size",
            args.check_size,
            format!(
                "the check sphere's side must lie in 0..={} (0: no check)",
                sgcloth::config::MAX_IMAGE_SIDE
            ),
        )
        .into());
    }
    let config = request::fit_config(args.lobes, &args.fit)?;
    let (env, ctx) = setup(&args.env)?;
    let (result, ms) = sgcloth::render::fit(&ctx, &env, config)?;
    let used = result.lobes.iter().filter(|l| l.is_used()).count();
    println!(
        "fit: {} lobes ({used} used), relative error {:.2}% (solid-angle weighted L2 against \
         the map prefiltered by a vMF of sharpness {})",
        result.lobes.len(),
        100.0 * result.relative_error,
        config.prefilter
    );
    if config.sources.is_some() {
        println!(
            "sources: {} of the lobes are the map's sources, taken out before the fit (the \
             error above is that of the other lobes against the rest of the map)",
            result.lobes.len() - config.lobes
        );
    }
    println!("gpu sg fit {ms:.3} ms");
    if args.check_size > 0 {
        let progress = Progress::new("check {spinner} {elapsed} {msg}", 0);
        progress
            .bar
            .set_message("the test spheres against the brute-force reference");
        progress
            .bar
            .enable_steady_tick(std::time::Duration::from_millis(200));
        let checks = sgcloth::fit_check::check_presets(&ctx, &env, &result.lobes, args.check_size);
        progress.bar.finish_and_clear();
        let checks = checks?;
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

fn run_bench_accuracy(args: &BenchAccuracyArgs) -> Result<()> {
    let plan = bench::accuracy_plan(args)?;
    print_notes(&plan.notes);
    let ctx = context(args.device.clone())?;
    for (options, out) in &plan.sweeps {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        let bar = indicatif::ProgressBar::new(1);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "accuracy {bar:30} {pos}/{len} {elapsed} (eta {eta}) {msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        // Without a terminal the bar is hidden: progress goes to stderr line by line instead.
        let started = std::time::Instant::now();
        let (maps, presets) = (&plan.maps, &plan.presets);
        let sweep = sgcloth::accuracy::run(&ctx, maps, presets, options, |done, total, what| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
            bar.set_message(what.to_string());
            if bar.is_hidden() {
                eprintln!(
                    "accuracy {}x{} [{done}/{total}] {:.0} s: {what}",
                    options.width,
                    options.height,
                    started.elapsed().as_secs_f64()
                );
            }
        })?;
        bar.finish_and_clear();
        check_validation()?;
        print_report(&bench::write_accuracy(&sweep, out)?);
    }
    Ok(())
}

fn run_bench(command: &BenchCommand) -> Result<()> {
    // A spinner with the step and the time on a terminal; hidden in logs.
    let progress = Progress::new("bench {spinner} {elapsed} {msg}", 0);
    progress
        .bar
        .enable_steady_tick(std::time::Duration::from_millis(200));
    let mut tick = |what: &str| progress.bar.set_message(what.to_string());
    let report = match command {
        BenchCommand::Frame(a) => bench::frame(a, &mut || setup(&a.env), &mut tick),
        BenchCommand::Effects(a) => bench::effects(a, &mut || setup(&a.env), &mut tick),
        BenchCommand::Fit(a) => bench::fit(a, &mut || setup(&a.env), &mut tick),
        BenchCommand::Accuracy(a) => {
            progress.bar.finish_and_clear();
            return run_bench_accuracy(a);
        }
    };
    progress.bar.finish_and_clear();
    let report = report?;
    print_report(&report);
    check_validation()
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Compare(args) => {
            // Exit 0 within the limits, 1 over one, 2 on bad input.
            return match sgcloth::compare::run(args) {
                Ok(outcome) => {
                    println!("{}", outcome.report);
                    if args.maxes.is_empty() {
                        eprintln!(
                            "note: no --max given: the metrics are only reported, and the exit \
                             status is 0 at any difference (the non-finite pixels and coverage \
                             excepted)"
                        );
                    }
                    for f in &outcome.failures {
                        eprintln!("fail: {f}");
                    }
                    ExitCode::from(u8::from(!outcome.failures.is_empty()))
                }
                Err(e) => {
                    eprintln!("error: {e:#}");
                    ExitCode::from(2)
                }
            };
        }
        Command::Render(a) => run_render(a),
        Command::Fit(a) => run_fit(a),
        Command::Bench(b) => run_bench(b),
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
