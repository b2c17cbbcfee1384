//! The sweep's analysis and files: the Pareto front, Monte Carlo's time to an error and error
//! at a time (interpolated over N), the race's rows, the CSV, JSON and text summary.

use super::*;

/// Indices of the points on the Pareto front of (frame time, relative RMSE): no other point
/// is both faster and more accurate. Sorted by time.
pub fn pareto_front(points: &[&Point]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| {
        points[a]
            .timing
            .frame_ms
            .total_cmp(&points[b].timing.frame_ms)
            .then(
                points[a]
                    .error
                    .relative_rmse
                    .total_cmp(&points[b].error.relative_rmse),
            )
    });
    let mut front = Vec::new();
    let mut best = f64::INFINITY;
    for i in order {
        if points[i].error.relative_rmse < best {
            best = points[i].error.relative_rmse;
            front.push(i);
        }
    }
    front
}

/// Monte Carlo's (time ms, relative RMSE) with `sampling`, by time (points of zero error
/// left out: their logarithm is undefined).
fn monte_carlo_curve(points: &[&Point], sampling: Sampling) -> Vec<(f64, f64)> {
    let mut mc: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| {
            p.method == "monte-carlo" && p.sampling == Some(sampling) && p.error.relative_rmse > 0.0
        })
        .map(|p| (p.timing.frame_ms.max(1e-6), p.error.relative_rmse))
        .collect();
    mc.sort_by(|a, b| a.0.total_cmp(&b.0));
    mc
}

/// The time (ms) Monte Carlo with `sampling` takes to reach `target` relative RMSE,
/// interpolated in log-log between the measured sample counts, or extrapolated along
/// 1/sqrt(N) beyond the last (flagged).
pub fn monte_carlo_time_to(
    points: &[&Point],
    sampling: Sampling,
    target: f64,
) -> Option<(f64, bool)> {
    let mc = monte_carlo_curve(points, sampling);
    if mc.is_empty() || target.is_nan() || target <= 0.0 {
        return None;
    }
    for pair in mc.windows(2) {
        let ((t0, e0), (t1, e1)) = (pair[0], pair[1]);
        if e0 >= target && e1 <= target && e0 > e1 {
            let f = (e0.ln() - target.ln()) / (e0.ln() - e1.ln());
            return Some(((t0.ln() + f * (t1.ln() - t0.ln())).exp(), false));
        }
    }
    if mc[0].1 <= target {
        return Some((mc[0].0, false));
    }
    // Beyond the last point: time grows as N, error falls as 1/sqrt(N), so time ~ 1/e^2.
    let (t, e) = mc[mc.len() - 1];
    Some((t * (e / target).powi(2), true))
}

/// The error Monte Carlo with `sampling` reaches in `time_ms` (the equal-time comparison),
/// interpolated in log-log between the measured points, or extrapolated along 1/sqrt(N)
/// (error ~ time^-1/2) outside them (flagged).
pub fn monte_carlo_error_at(
    points: &[&Point],
    sampling: Sampling,
    time_ms: f64,
) -> Option<(f64, bool)> {
    let mc = monte_carlo_curve(points, sampling);
    if mc.is_empty() || time_ms.is_nan() || time_ms <= 0.0 {
        return None;
    }
    for pair in mc.windows(2) {
        let ((t0, e0), (t1, e1)) = (pair[0], pair[1]);
        if t0 <= time_ms && time_ms <= t1 && t1 > t0 {
            let f = (time_ms.ln() - t0.ln()) / (t1.ln() - t0.ln());
            return Some(((e0.ln() + f * (e1.ln() - e0.ln())).exp(), false));
        }
    }
    let (t, e) = if time_ms < mc[0].0 {
        mc[0]
    } else {
        mc[mc.len() - 1]
    };
    Some((e * (t / time_ms).sqrt(), true))
}

/// A Monte Carlo estimate beside an SG point: a time or an error, and whether it was
/// extrapolated along 1/sqrt(N).
pub type Estimate = Option<(f64, bool)>;

/// One SG point of the race against Monte Carlo.
#[derive(Clone, Debug)]
pub struct RaceRow {
    /// `default` (the default setting) or `best` (the Pareto point Monte Carlo (MIS) is
    /// furthest behind).
    pub label: &'static str,
    /// Knob and value of the point.
    pub setting: String,
    /// SG frame with fit and table cached, GPU ms.
    pub cached_ms: f64,
    /// SG frame with every pass, GPU ms.
    pub frame_ms: f64,
    /// Its relative RMSE.
    pub error: f64,
    /// Per strategy: Monte Carlo's time to the same error (ms, extrapolated) and its error in
    /// the cached SG frame's time (extrapolated).
    pub monte_carlo: Vec<(Sampling, Estimate, Estimate)>,
}

impl RaceRow {
    /// Monte Carlo's time to the SG error over the cached SG frame's, for `sampling`.
    pub fn ratio(&self, sampling: Sampling) -> Option<f64> {
        self.monte_carlo
            .iter()
            .find(|m| m.0 == sampling)
            .and_then(|m| m.1)
            .map(|(t, _)| t / self.cached_ms.max(1e-9))
    }
}

/// The race of one case's points (one map and preset): the default setting and the SG
/// Pareto point (by cached frame time) with the largest MIS ratio.
pub fn race(points: &[&Point]) -> Vec<RaceRow> {
    let sg: Vec<&Point> = points
        .iter()
        .copied()
        .filter(|p| p.method == "sg")
        .collect();
    let strategies: Vec<Sampling> = Sampling::ALL
        .into_iter()
        .filter(|&m| points.iter().any(|p| p.sampling == Some(m)))
        .collect();
    let row = |label, p: &Point| {
        let cached_ms = p.timing.cached_frame_ms();
        RaceRow {
            label,
            setting: format!("{} = {}", p.knob, p.value),
            cached_ms,
            frame_ms: p.timing.frame_ms,
            error: p.error.relative_rmse,
            monte_carlo: strategies
                .iter()
                .map(|&m| {
                    (
                        m,
                        monte_carlo_time_to(points, m, p.error.relative_rmse),
                        monte_carlo_error_at(points, m, cached_ms),
                    )
                })
                .collect(),
        }
    };
    let mut out = Vec::new();
    if let Some(chosen) = sg.iter().find(|p| p.knob == "default") {
        out.push(row("default", chosen));
    }
    // The Pareto front over cached frame time.
    let mut order: Vec<&Point> = sg.clone();
    order.sort_by(|a, b| {
        a.timing
            .cached_frame_ms()
            .total_cmp(&b.timing.cached_frame_ms())
            .then(a.error.relative_rmse.total_cmp(&b.error.relative_rmse))
    });
    let mut best_error = f64::INFINITY;
    let mut best: Option<RaceRow> = None;
    for p in order {
        if p.error.relative_rmse >= best_error {
            continue;
        }
        best_error = p.error.relative_rmse;
        let r = row("best", p);
        let key = |r: &RaceRow| r.ratio(Sampling::Mis).unwrap_or(0.0);
        if best.as_ref().is_none_or(|b| key(&r) > key(b)) {
            best = Some(r);
        }
    }
    out.extend(best);
    out
}

/// Writes the points as CSV (one row per point; pass times as columns).
pub fn write_csv(sweep: &Sweep, path: &std::path::Path) -> Result<()> {
    let mut passes: Vec<String> = Vec::new();
    for p in &sweep.points {
        for (n, _) in &p.timing.pass_ms {
            if !passes.contains(n) {
                passes.push(n.clone());
            }
        }
    }
    let mut s = String::from(
        "map,preset,method,knob,value,lobes,intervals,pieces,table,lambda_phi,fit_grid,fit_steps,\
         tangent_samples,fresnel,visibility_points,samples,sampling,",
    );
    for n in &passes {
        s.push_str(&format!("{}_ms,", n.replace(' ', "_")));
    }
    s.push_str(
        "frame_ms,wall_ms,frames,rmse,mean_rel,worst_1pct,fit_rmse,fit_mean_rel,fit_worst_1pct,\
         integration_rmse,integration_mean_rel,integration_worst_1pct\n",
    );
    let opt = |e: &Option<ErrorStats>| match e {
        Some(e) => format!(
            "{:.6e},{:.6e},{:.6e}",
            e.relative_rmse, e.mean_relative, e.worst_1pct
        ),
        None => ",,".to_string(),
    };
    for p in &sweep.points {
        let setting = match &p.setting {
            Some(x) => format!(
                "{},{},{},{}x{},{},{},{},{},{},{}",
                x.lobes,
                x.intervals,
                x.pieces.name(),
                x.table_width,
                x.table_height,
                x.lambda_phi.name(),
                x.fit_grid,
                x.fit_steps,
                x.tangent_samples,
                match x.exact_fresnel {
                    Some(true) => "exact",
                    Some(false) => "schlick",
                    None => "",
                },
                x.visibility_points
            ),
            None => ",,,,,,,,,".to_string(),
        };
        s.push_str(&format!(
            "{},{},{},{},\"{}\",{},{},{},",
            p.map,
            p.preset,
            p.method,
            p.knob,
            p.value,
            setting,
            p.samples.map(|n| n.to_string()).unwrap_or_default(),
            p.sampling.map(Sampling::name).unwrap_or_default()
        ));
        for n in &passes {
            match p.timing.pass_ms.iter().find(|x| &x.0 == n) {
                Some((_, ms)) => s.push_str(&format!("{ms:.4},")),
                None => s.push(','),
            }
        }
        s.push_str(&format!(
            "{:.4},{:.4},{},{},{},{}\n",
            p.timing.frame_ms,
            p.timing.wall_ms,
            p.timing.frames,
            opt(&Some(p.error)),
            opt(&p.fit_error),
            opt(&p.integration_error)
        ));
    }
    crate::output::write_atomically(path, s.as_bytes())
}

/// Writes the whole sweep as JSON.
pub fn write_json(sweep: &Sweep, path: &std::path::Path) -> Result<()> {
    let text = serde_json::to_string_pretty(sweep)
        .map_err(|e| Error::file(path, format!("cannot serialise the sweep: {e}")))?;
    crate::output::write_atomically(path, text.as_bytes())
}

/// Least-squares line through `points`: (slope, intercept, r^2).
pub fn line_fit(points: &[(f64, f64)]) -> (f64, f64, f64) {
    let n = points.len() as f64;
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let syy: f64 = points.iter().map(|p| (p.1 - my).powi(2)).sum();
    let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    let r2 = if sxx > 0.0 && syy > 0.0 {
        sxy * sxy / (sxx * syy)
    } else {
        1.0
    };
    (slope, my - slope * mx, r2)
}

/// A text summary: per case, the reference's cost, the default setting, the Pareto front,
/// and what Monte Carlo needs to match the default setting.
pub fn summary(sweep: &Sweep) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(s, "device: {}", sweep.device);
    let _ = writeln!(
        s,
        "sphere {}x{}, medians of {} frames; errors are relative RMSE against the reference",
        sweep.size.0, sweep.size.1, sweep.frames
    );
    for r in &sweep.references {
        let pts: Vec<&Point> = sweep
            .points
            .iter()
            .filter(|p| p.map == r.map && p.preset == r.preset)
            .collect();
        let sg: Vec<&Point> = pts.iter().copied().filter(|p| p.method == "sg").collect();
        let _ =
            writeln!(
            s,
            "\n{} / {}: reference over {}x{} texels at {} of the {} covered pixels (the errors' \
             pixels): {:.1} ms ({:.2} ns per pixel-texel)",
            r.map, r.preset, r.map_size.0, r.map_size.1, r.error_pixels, r.covered_pixels,
            r.reference_ms, r.ns_per_pixel_texel
        );
        let rows = race(&pts);
        if rows.iter().any(|r| !r.monte_carlo.is_empty()) {
            let _ = writeln!(
                s,
                "  race: SG frame (fit and table cached / every pass) against the Monte Carlo \
                 time to the same error (x the cached frame), and Monte Carlo's error in the \
                 cached frame's time (* extrapolated along 1/sqrt(N))"
            );
            for row in &rows {
                let mut line = format!(
                    "  {:<5} {:<16} {:>9.1} / {:>9.1} ms {:>6.2}%",
                    row.label,
                    row.setting,
                    row.cached_ms,
                    row.frame_ms,
                    100.0 * row.error
                );
                for (m, to, at) in &row.monte_carlo {
                    let star = |x: bool| if x { "*" } else { "" };
                    let to = match to {
                        Some((t, x)) => {
                            format!(
                                "{t:.0} ms{} ({:.1}x)",
                                star(*x),
                                t / row.cached_ms.max(1e-9)
                            )
                        }
                        None => "-".into(),
                    };
                    let at = match at {
                        Some((e, x)) => format!("{:.2}%{}", 100.0 * e, star(*x)),
                        None => "-".into(),
                    };
                    line.push_str(&format!(" | {m}: {to}, {at}"));
                }
                let _ = writeln!(s, "{line}");
            }
        }
        let _ = writeln!(
            s,
            "  {:<12} {:<14} {:>10} {:>10} {:>9} {:>9} {:>9} {:>9}",
            "knob", "value", "frame ms", "shade ms", "error", "fit", "integr.", "worst 1%"
        );
        let row = |s: &mut String, p: &Point| {
            let shade = p
                .timing
                .pass_ms
                .iter()
                .find(|x| x.0 == "shade" || x.0 == "monte carlo")
                .map(|x| x.1)
                .unwrap_or(0.0);
            let pct = |e: Option<ErrorStats>| match e {
                Some(e) => format!("{:.2}%", 100.0 * e.relative_rmse),
                None => "-".to_string(),
            };
            let _ = writeln!(
                s,
                "  {:<12} {:<14} {:>10.2} {:>10.2} {:>9} {:>9} {:>9} {:>8.2}%",
                p.knob,
                p.value,
                p.timing.frame_ms,
                shade,
                pct(Some(p.error)),
                pct(p.fit_error),
                pct(p.integration_error),
                100.0 * p.error.worst_1pct
            );
        };
        let Some(chosen) = sg.iter().find(|p| p.knob == "default") else {
            continue;
        };
        row(&mut s, chosen);
        let _ = writeln!(s, "  Pareto front (SG):");
        for i in pareto_front(&sg) {
            row(&mut s, sg[i]);
        }
        // The fit's own error per J (SG reference against the reference: what the lobes
        // cost, whatever the closed form adds), with the fit pass's GPU time.
        let mut fits: Vec<(usize, f64, Option<f64>)> = sg
            .iter()
            .filter(|p| p.knob == "lobes")
            .filter_map(|p| {
                let fit_ms = p
                    .timing
                    .pass_ms
                    .iter()
                    .find(|x| x.0 == "sg fit")
                    .map(|x| x.1);
                Some((p.setting?.lobes, p.fit_error?.relative_rmse, fit_ms))
            })
            .collect();
        fits.sort_by_key(|f| f.0);
        if !fits.is_empty() {
            let list: Vec<String> = fits
                .iter()
                .map(|(j, e, ms)| match ms {
                    Some(ms) => format!("J={j} {:.2}% ({ms:.0} ms)", 100.0 * e),
                    None => format!("J={j} {:.2}%", 100.0 * e),
                })
                .collect();
            let _ = writeln!(
                s,
                "  fit error by J (SG reference vs reference; fit GPU time): {}",
                list.join(", ")
            );
        }
        // Shade time against J: a line, whose slope per covered pixel is the cost of one
        // pixel-lobe.
        let by_j: Vec<(f64, f64)> = sg
            .iter()
            .filter(|p| p.knob == "lobes")
            .filter_map(|p| {
                let shade = p.timing.pass_ms.iter().find(|x| x.0 == "shade")?.1;
                Some((p.setting?.lobes as f64, shade))
            })
            .collect();
        if by_j.len() >= 3 {
            let (slope, intercept, r2) = line_fit(&by_j);
            let _ = writeln!(
                s,
                "  shade time vs J: {intercept:.2} ms + {slope:.3} ms per lobe (r^2 {r2:.4}): \
                 {:.0} ns per covered pixel-lobe",
                slope * 1e6 / r.covered_pixels.max(1) as f64
            );
        }
        let ratio = r.reference_ms / chosen.timing.frame_ms.max(1e-9);
        let _ = writeln!(
            s,
            "  reference / SG frame at the default setting: {ratio:.0}x"
        );
        let strategies: Vec<Sampling> = Sampling::ALL
            .into_iter()
            .filter(|&m| pts.iter().any(|p| p.sampling == Some(m)))
            .collect();
        if strategies.is_empty() {
            let _ = writeln!(s, "  Monte Carlo: no points");
        }
        let cached = chosen.timing.cached_frame_ms();
        for sampling in strategies {
            // The error at each sample count, then the time to the default setting's error.
            let mut by_n: Vec<(u32, f64)> = pts
                .iter()
                .filter(|p| p.sampling == Some(sampling))
                .filter_map(|p| Some((p.samples?, p.error.relative_rmse)))
                .collect();
            by_n.sort_by_key(|x| x.0);
            let list: Vec<String> = by_n
                .iter()
                .map(|(n, e)| format!("N={n} {:.2}%", 100.0 * e))
                .collect();
            let _ = writeln!(
                s,
                "  Monte Carlo ({sampling}) error by N: {}",
                list.join(", ")
            );
            if let Some((t, extrapolated)) =
                monte_carlo_time_to(&pts, sampling, chosen.error.relative_rmse)
            {
                let _ = writeln!(
                    s,
                    "  Monte Carlo ({sampling}) reaches the default setting's {:.2}% in {:.1} ms{}: \
                     {:.2}x the SG frame ({:.1} ms), {:.2}x the SG frame with fit and table \
                     cached ({:.1} ms)",
                    100.0 * chosen.error.relative_rmse,
                    t,
                    if extrapolated {
                        " (extrapolated along 1/sqrt(N))"
                    } else {
                        ""
                    },
                    t / chosen.timing.frame_ms.max(1e-9),
                    chosen.timing.frame_ms,
                    t / cached.max(1e-9),
                    cached
                );
            }
        }
    }
    s
}
