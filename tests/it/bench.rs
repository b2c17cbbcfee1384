//! The benchmarks as library calls (`sgcloth::bench`): what they return, not how fast (the
//! machines are noisy). The CLI tests check the printing (`bench effects` only there: each of
//! its eight combinations compiles a renderer, 24 s).

use crate::common;

use sgcloth::bench::{effects_timings, fit_timings, frame_timings};
use sgcloth::config::FitConfig;
use sgcloth::envmap::EnvMap;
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
    common::with_gpu(|ctx| {
        let full = frame_timings(ctx, &env, 8, 8, FrameMode::Full, 2, 0).expect("full frames");
        let names: Vec<&str> = full.passes.iter().map(|p| p.0.as_str()).collect();
        for pass in ["azimuthal table", "sg fit", "shade"] {
            assert!(names.contains(&pass), "{pass} missing from {names:?}");
        }
        assert!(full.passes.iter().all(|p| positive(p.1)), "{full:?}");
        assert!(positive(full.frame_gpu) && positive(full.wall), "{full:?}");
        let edit = frame_timings(ctx, &env, 8, 8, FrameMode::ShadeOnly, 2, 1).expect("edits");
        let names: Vec<&str> = edit.passes.iter().map(|p| p.0.as_str()).collect();
        assert_eq!(
            names,
            ["shade"],
            "a fabric edit re-runs only the shade pass"
        );
        assert!(frame_timings(ctx, &env, 8, 8, FrameMode::Full, 0, 0).is_err());

        assert!(effects_timings(ctx, &env, 8, 8, 0).is_err());

        let base = FitConfig::default();
        let fits = fit_timings(ctx, &env, &base, &[3], 2, 0).expect("fits");
        assert_eq!(fits.iter().map(|f| f.lobes).collect::<Vec<_>>(), [3]);
        assert!(fits
            .iter()
            .all(|f| positive(f.ms) && f.relative_error.is_finite()));
        assert!(fit_timings(ctx, &env, &base, &[1], 0, 0).is_err());
        assert!(fit_timings(ctx, &env, &base, &[65], 1, 0).is_err());
    });
}
