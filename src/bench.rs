//! Benchmarks run by `sgcloth bench` that the library can run on its own (GPU timestamps,
//! medians after warm-up): so far the SG fit by lobe count (docs/method.md §5).

use std::sync::Arc;

use crate::envmap::EnvMap;
use crate::error::{Error, Result};
use crate::gpu::{Context, Timestamps};
use crate::passes::sg_fit::{FitConfig, SgFit};
use crate::render::{fit_source, upload_environment, upload_source};

/// min, median and 95th percentile of `v` (nearest rank); `v` must not be empty.
pub fn percentiles(v: &mut [f64]) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((q * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
    (v[0], at(0.5), at(0.95))
}

/// GPU time of the fit at one lobe count.
#[derive(Clone, Debug)]
pub struct FitTiming {
    /// Lobe count J.
    pub lobes: usize,
    /// Minimum, median and 95th percentile over the timed runs, milliseconds.
    pub ms: (f64, f64, f64),
    /// Relative error of the fit (the same every run: the fit is deterministic).
    pub relative_error: f64,
}

/// Times the fit of `env` at each lobe count in `lobes` (other settings from `base`): one
/// pass object per count, `warmup` untimed runs (lavapipe compiles each pipeline at its first
/// dispatch), then `runs` timed ones, each its own submission.
pub fn fit_timings(
    ctx: &Arc<Context>,
    env: &EnvMap,
    base: &FitConfig,
    lobes: &[usize],
    runs: usize,
    warmup: usize,
) -> Result<Vec<FitTiming>> {
    if runs == 0 {
        return Err(Error::param("runs", runs, "need at least one timed run"));
    }
    let env = &*upload_source(env);
    let mut out = Vec::new();
    for &j in lobes {
        let config = FitConfig { lobes: j, ..*base };
        config.validate()?;
        let small = fit_source(env, &config);
        let source = small.as_ref().unwrap_or(env);
        let image = upload_environment(ctx, source)?;
        let fit = SgFit::new(ctx, source, &image, config)?;
        let mut timestamps = Timestamps::new(ctx, 1)?;
        let mut times = Vec::new();
        for run in 0..warmup + runs {
            ctx.submit_and_wait(|cmd| {
                timestamps.reset(cmd);
                fit.record(ctx, cmd, &mut timestamps);
                Ok(())
            })?;
            if run >= warmup {
                times.push(timestamps.read()?.first().map(|t| t.1).unwrap_or(0.0));
            }
        }
        out.push(FitTiming {
            lobes: j,
            ms: percentiles(&mut times),
            relative_error: fit.result()?.relative_error,
        });
    }
    Ok(out)
}
