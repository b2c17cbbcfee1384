//! `sgcloth bench accuracy --quick` runs in the test suite: its CSV, JSON and PNG plots must
//! exist and be well-formed (their timings are not checked: machines are noisy). Bad
//! arguments fail before any output is written.

use crate::common;

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_sgcloth"));
    c.env("SGCLOTH_VALIDATION", "1");
    c
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sgcloth-bench-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

#[test]
fn quick_sweep_writes_well_formed_csv_json_and_plots() {
    let dir = temp_dir("quick");
    // A 64 x 32 map: what is checked is the sweep's outputs, not the bundled map's fit, and
    // the fit of the bundled map in every frame of every point made this the slowest test.
    let map = dir.join("sky.exr");
    common::write_small_sky(&map, 64);
    let start = std::time::Instant::now();
    let out = bin()
        .args([
            "bench",
            "accuracy",
            "--quick",
            "--error-pixels",
            "200",
            "--env",
        ])
        .arg(&map)
        .arg("--out")
        .arg(&dir)
        .output()
        .expect("run sgcloth");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "stdout:\n{stdout}\nstderr:\n{stderr}");
    println!(
        "{stdout}\n(quick sweep took {:.1} s)",
        start.elapsed().as_secs_f64()
    );
    assert!(stdout.contains("device: "), "{stdout}");
    assert!(stdout.contains("Pareto front"), "{stdout}");
    let by_j = stdout
        .lines()
        .find(|l| l.contains("fit error by J"))
        .unwrap_or_else(|| panic!("no fit error by J: {stdout}"));
    for j in ["J=1 ", "J=4 ", "J=10 "] {
        assert!(by_j.contains(j), "{j} missing from {by_j}");
    }

    // CSV: a header and one row per point, same column count, numbers where numbers belong.
    let csv = std::fs::read_to_string(dir.join("accuracy.csv")).expect("accuracy.csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("column {name} missing from {header:?}"))
    };
    let (method, knob, frame, rmse, fit, integ, sampling) = (
        col("method"),
        col("knob"),
        col("frame_ms"),
        col("rmse"),
        col("fit_rmse"),
        col("integration_rmse"),
        col("sampling"),
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert!(rows.len() >= 10, "{} rows", rows.len());
    let mut knobs = std::collections::BTreeSet::new();
    let mut strategies = std::collections::BTreeMap::new();
    let (mut sg, mut mc) = (0, 0);
    for r in &rows {
        assert_eq!(r.len(), header.len(), "row {r:?}");
        let num = |i: usize| -> f64 {
            r[i].parse::<f64>()
                .unwrap_or_else(|_| panic!("{} = {:?} is not a number", header[i], r[i]))
        };
        assert!(num(frame) > 0.0 && num(frame).is_finite(), "{r:?}");
        assert!(num(rmse) >= 0.0 && num(rmse).is_finite(), "{r:?}");
        match r[method] {
            "sg" => {
                sg += 1;
                assert!(num(fit) >= 0.0 && num(integ) >= 0.0, "{r:?}");
                assert!(r[sampling].is_empty(), "{r:?}");
            }
            "monte-carlo" => {
                mc += 1;
                assert!(r[fit].is_empty() && r[integ].is_empty(), "{r:?}");
                *strategies.entry(r[sampling].to_string()).or_insert(0) += 1;
            }
            other => panic!("unknown method {other}"),
        }
        knobs.insert(r[knob].to_string());
    }
    assert!(sg > 0 && mc > 0, "sg {sg}, monte carlo {mc}");
    // Every strategy at every sample count of the quick sweep (1, 16, 256), and a line of the
    // summary each: its error by N and its time to the default setting's error.
    for name in ["map", "bsdf", "mis"] {
        assert_eq!(strategies.get(name), Some(&3), "{strategies:?}");
        for what in ["error by N", "reaches the default setting"] {
            let line = format!("Monte Carlo ({name}) {what}");
            assert!(stdout.contains(&line), "{line} missing: {stdout}");
        }
    }
    assert_eq!(strategies.len(), 3, "{strategies:?}");
    for k in [
        "default",
        "lobes",
        "intervals",
        "table",
        "lambda_phi",
        "fit_steps",
        "tangent_samples",
        "fresnel",
        "visibility_points",
        "samples",
    ] {
        assert!(knobs.contains(k), "knob {k} missing: {knobs:?}");
    }

    // JSON: the same points, the device, per-case references.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("accuracy.json")).expect("json"))
            .expect("accuracy.json parses");
    assert!(json["device"].as_str().is_some_and(|d| !d.is_empty()));
    assert_eq!(json["points"].as_array().map(Vec::len), Some(rows.len()));
    let reference = &json["references"][0];
    assert!(reference["reference_ms"].as_f64().is_some_and(|x| x > 0.0));
    assert!(reference["covered_pixels"]
        .as_u64()
        .is_some_and(|x| x > 200));
    // The errors are taken on the fixed subset of 200 covered pixels.
    assert_eq!(reference["error_pixels"].as_u64(), Some(200));

    // The race: the default setting and the best Pareto point against every strategy, in the
    // printed summary and in summary.txt.
    let summary = std::fs::read_to_string(dir.join("summary.txt")).expect("summary.txt");
    assert!(
        stdout.contains(&summary),
        "summary.txt differs from the printed summary"
    );
    let race: Vec<&str> = summary.lines().filter(|l| l.contains(" | map: ")).collect();
    assert_eq!(race.len(), 2, "{summary}");
    for (line, label) in race.iter().zip(["default ", "best "]) {
        assert!(line.trim_start().starts_with(label), "{label} row: {line}");
        for name in ["| bsdf: ", "| mis: ", "x), "] {
            assert!(line.contains(name), "{name} missing from {line}");
        }
    }

    // Plots: decodable PNGs, the Pareto plot and one per knob.
    for name in [
        "pareto",
        "knob-lobes",
        "knob-intervals",
        "knob-table",
        "knob-samples",
    ] {
        let p = dir.join(format!("{name}.png"));
        let img = image::open(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        assert!(img.width() >= 640 && img.height() >= 480, "{name}");
        // Not blank: a plot has dark (axes, text) and light (background) pixels.
        let rgb = img.to_rgb8();
        let dark = rgb.pixels().filter(|p| p.0.iter().all(|&c| c < 80)).count();
        assert!(dark > 500, "{name}: {dark} dark pixels");
    }
}

#[test]
fn bad_arguments_fail_before_writing() {
    let dir = temp_dir("bad");
    let out = dir.join("out");
    for (args, needle) in [
        (vec!["--frames", "3"], "frames"),
        (vec!["--size", "0x4"], "size"),
        (vec!["--fabric", "velvet"], "velvet"),
        (
            vec!["--env", "/nonexistent/map.exr"],
            "/nonexistent/map.exr",
        ),
        (vec!["--reference-width", "1"], "reference-width"),
        (vec!["--mc-frames", "0"], "mc-frames"),
    ] {
        let o = bin()
            .args(["bench", "accuracy", "--quick", "--out"])
            .arg(&out)
            .args(&args)
            .output()
            .expect("run");
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} should fail");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
        assert!(
            !out.join("accuracy.csv").exists(),
            "{args:?} left accuracy.csv"
        );
    }
}
