//! The benchmarks as library calls (`sgcloth::bench`): what they return, not how fast (the
//! machines are noisy). The CLI tests check the printing (`bench effects` only there: each of
//! its eight combinations compiles a renderer, 24 s).

use crate::common;

use sgcloth::bench::{effects_timings, fit_timings, frame_timings};
use sgcloth::cli::BenchCommand;
use sgcloth::config::{FitConfig, ShadeConfig};
use sgcloth::envmap::EnvMap;
use sgcloth::fabric::Fabric;
use sgcloth::render::FrameMode;

fn sky() -> EnvMap {
    let (w, h) = (64, 32);
    let mut env = EnvMap::constant(w, h, [0.0; 3]);
    for j in 0..h {
        for i in 0..w {
            let d = EnvMap::direction(w, h, i, j);
            env.texels[(j * w + i) as usize] = [0.2 + d[1].max(0.0) as f32; 3];
        }
    }
    env.texels[(8 * w + 20) as usize] = [3e3; 3];
    env
}

fn positive(s: (f64, f64, f64)) -> bool {
    s.0.is_finite() && s.0 > 0.0 && s.0 <= s.1 && s.1 <= s.2
}

#[test]
fn benchmarks_return_every_pass_and_refuse_zero_frames() {
    let env = sky();
    let linen = Fabric::preset("linen-plain").expect("preset");
    let shade = ShadeConfig::default();
    common::with_gpu(|ctx| {
        let full = frame_timings(ctx, &env, 8, 8, &linen, shade, FrameMode::Full, 2, 0)
            .expect("full frames");
        let names: Vec<&str> = full.passes.iter().map(|p| p.0.as_str()).collect();
        for pass in ["azimuthal table", "sg fit", "shade"] {
            assert!(names.contains(&pass), "{pass} missing from {names:?}");
        }
        assert!(full.passes.iter().all(|p| positive(p.1)), "{full:?}");
        assert!(positive(full.frame_gpu) && positive(full.wall), "{full:?}");
        let edit = frame_timings(ctx, &env, 8, 8, &linen, shade, FrameMode::ShadeOnly, 2, 1)
            .expect("edits");
        let names: Vec<&str> = edit.passes.iter().map(|p| p.0.as_str()).collect();
        assert_eq!(
            names,
            ["shade"],
            "a fabric edit re-runs only the shade pass"
        );
        assert!(frame_timings(ctx, &env, 8, 8, &linen, shade, FrameMode::Full, 0, 0).is_err());
        // A full-model fabric's frame (the shade_full program), with its cost per pixel-lobe.
        let mut velvet = Fabric::preset("sadeghi-velvet").expect("preset");
        velvet.tangent_samples = 4;
        let full_model = frame_timings(ctx, &env, 8, 8, &velvet, shade, FrameMode::ShadeOnly, 1, 0)
            .expect("velvet");
        assert!(full_model
            .shade_ns_per_pixel_lobe()
            .is_some_and(|ns| ns > 0.0));

        assert!(effects_timings(ctx, &env, 8, 8, 0, &mut |_| {}).is_err());

        let base = FitConfig::default();
        let fits = fit_timings(ctx, &env, &base, &[3], 2, 0, &mut |_| {}).expect("fits");
        assert_eq!(fits.iter().map(|f| f.lobes).collect::<Vec<_>>(), [3]);
        assert!(fits
            .iter()
            .all(|f| positive(f.ms) && f.relative_error.is_finite()));
        assert!(fit_timings(ctx, &env, &base, &[1], 0, 0, &mut |_| {}).is_err());
        assert!(fit_timings(ctx, &env, &base, &[65], 1, 0, &mut |_| {}).is_err());
    });
}

/// `sgcloth bench ARGS` as parsed options.
fn bench_command(args: &[&str]) -> BenchCommand {
    use clap::Parser;
    let argv = ["sgcloth", "bench"].into_iter().chain(args.iter().copied());
    match sgcloth::cli::Cli::try_parse_from(argv)
        .expect("parse")
        .command
    {
        sgcloth::cli::Command::Bench(b) => b,
        _ => unreachable!("a bench command"),
    }
}

#[test]
fn bench_options_are_checked_before_the_map_and_the_device() {
    let mut calls = 0;
    let mut setup = || -> sgcloth::Result<(EnvMap, std::sync::Arc<sgcloth::gpu::Context>)> {
        calls += 1;
        Err(sgcloth::Error::usage("no setup"))
    };
    let BenchCommand::Frame(frame) = bench_command(&["frame", "--frames", "0"]) else {
        unreachable!("bench frame")
    };
    let e = sgcloth::bench::frame(&frame, &mut setup, &mut |_| {}).expect_err("0 frames");
    assert!(e.to_string().contains("--frames 0"), "{e}");
    let BenchCommand::Frame(frame) = bench_command(&["frame", "--fabric", "no-such-cloth"]) else {
        unreachable!("bench frame")
    };
    let e = sgcloth::bench::frame(&frame, &mut setup, &mut |_| {}).expect_err("unknown fabric");
    assert!(e.to_string().contains("no-such-cloth"), "{e}");
    let BenchCommand::Effects(effects) = bench_command(&["effects", "--size", "8"]) else {
        unreachable!("bench effects")
    };
    let e = sgcloth::bench::effects(&effects, &mut setup, &mut |_| {}).expect_err("bad size");
    assert!(e.to_string().contains("--size"), "{e}");
    let BenchCommand::Fit(mut fit) = bench_command(&["fit"]) else {
        unreachable!("bench fit")
    };
    fit.lobes.clear();
    let e = sgcloth::bench::fit(&fit, &mut setup, &mut |_| {}).expect_err("no lobe count");
    assert!(e.to_string().contains("--lobes"), "{e}");
    assert_eq!(calls, 0);
}

#[test]
fn bench_fit_reports_each_lobe_count() {
    let BenchCommand::Fit(args) = bench_command(&["fit", "--lobes", "1,4", "--frames", "2"]) else {
        unreachable!("bench fit")
    };
    common::with_gpu(|ctx| {
        let report =
            sgcloth::bench::fit(&args, &mut || Ok((sky(), ctx.clone())), &mut |_| {}).expect("fit");
        for j in ["J =  1: sg fit min", "J =  4: sg fit min"] {
            assert!(
                report.lines.iter().any(|l| l.starts_with(j)),
                "{j}: {:?}",
                report.lines
            );
        }
        assert!(
            report.lines[0].starts_with("map 64x32"),
            "{:?}",
            report.lines
        );
    });
}
