//! CLI tests of `jamflow analyze`, `scaling` and `figures` on small real AQS runs (N = 64,
//! a few hundred coarse steps, about a second each), cross-checked against the engine's own
//! `events.csv`, plus the input errors (exit code 2, the file and line named).

use crate::util::{jamflow, json, ok, stderr, tmp};
use serde_json::Value;
use std::fs;
use std::path::Path;
use std::sync::OnceLock;

/// Two small runs (phi 0.86 and 0.9), made once for all tests of this file.
fn runs() -> &'static Path {
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let t = tmp();
        for (phi, name) in [("0.86", "r086"), ("0.9", "r090")] {
            ok(
                t.path(),
                &[
                    "aqs",
                    "--n",
                    "64",
                    "--phi",
                    phi,
                    "--seed",
                    "3",
                    "--steps",
                    "600",
                    "--dgamma",
                    "2e-4",
                    "--snapshot-every",
                    "0",
                    "--dump-every",
                    "0",
                    "--quiet",
                    "--out",
                    name,
                ],
            );
        }
        t
    })
    .path()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

#[test]
fn analyze_scaling_and_figures_on_real_runs() {
    let dir = runs();
    let t = tmp();
    let an = t.path().join("an");
    let out = jamflow(dir)
        .args(["analyze", "r086", "r090", "--transient", "0.02", "--out"])
        .arg(&an)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    for name in ["r086", "r090"] {
        let a = json(&an.join(name).join("analysis.json"));
        assert_eq!(a["schema"], "jamflow-analysis/5");
        assert_eq!(a["run"]["n"], 64);
        let first = a["steady"]["first"].as_u64().unwrap();
        // 0.02 / 2e-4 = 100 steps discarded (to rounding of the cumulative strain)
        assert!((99..=101).contains(&first), "{first}");
        // the segmentation (recomputed from observables.csv) must find exactly the engine's
        // events after the window start, with the same mean drop over the stress-dropping
        // ones (events.csv is written by the engine at run time)
        let ev = fs::read_to_string(dir.join(name).join("events.csv")).unwrap();
        assert!(ev.starts_with(
            "step,strain,stress_drop,energy_drop,dissipation,raises_stress,max_nonaffine,moved\n"
        ));
        let rows: Vec<Vec<String>> = ev
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(String::from).collect())
            .filter(|c: &Vec<String>| c[0].parse::<u64>().unwrap() > first)
            .collect();
        let drops: Vec<f64> = rows
            .iter()
            .filter(|c| c[5] == "0")
            .map(|c| c[2].parse().unwrap())
            .collect();
        assert!(drops.len() >= 3, "{name}: only {} drops", drops.len());
        assert!(drops.iter().all(|&d| d > 0.0));
        assert_eq!(a["run"]["events"].as_u64().unwrap() as usize, rows.len());
        assert_eq!(
            a["run"]["stress_raising_events"].as_u64().unwrap() as usize,
            rows.len() - drops.len()
        );
        // every event dissipated more than eps_D and moved some disc non-affinely
        let eps = f(&a["run"]["dissipation_threshold"]);
        for c in &rows {
            assert!(c[4].parse::<f64>().unwrap() > eps, "{c:?}");
            assert!(c[6].parse::<f64>().unwrap() > 0.0, "{c:?}");
        }
        assert_eq!(a["run"]["max_nonaffine_known"], true);
        let m = drops.iter().sum::<f64>() / drops.len() as f64;
        let pl = &a["plasticity"];
        assert!((f(&pl["stress_drop"]["mean"]["value"]) / m - 1.0).abs() < 1e-12);
        let smallest = drops.iter().copied().fold(f64::INFINITY, f64::min);
        assert_eq!(f(&pl["smallest_drop"]), smallest);
        // every histogram table is there and counts its samples
        for (k, file) in a["tables"].as_object().unwrap() {
            let text = fs::read_to_string(an.join(name).join(file.as_str().unwrap())).unwrap();
            assert!(text.starts_with("lo,hi,center,count,density"), "{k}");
        }
        let h = fs::read_to_string(an.join(name).join("hist_stress_drop.csv")).unwrap();
        let counted: u64 = h
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(3).unwrap().parse::<u64>().unwrap())
            .sum();
        assert_eq!(counted as usize, drops.len());
        // physical sanity at phi well above phi_c: jammed, z above isostatic-with-rattlers
        assert!(f(&a["pressure"]["mean"]["value"]) > 1e-3);
        assert!(f(&a["z_nr"]["mean"]["value"]) > 4.0);
        assert_eq!(a["jamming"]["events"], 0);
        // (sigma_y itself may still be near 0 in 0.1 strain of a 64-disc box: only finite)
        assert!(f(&a["plasticity"]["yield_stress"]["mean"]["value"]).is_finite());
    }
    let sc = t.path().join("sc");
    let out = jamflow(dir)
        .args(["scaling"])
        .arg(an.join("r086"))
        .arg(an.join("r090"))
        .arg("--out")
        .arg(&sc)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let s = json(&sc.join("scaling.json"));
    assert_eq!(s["points"].as_array().unwrap().len(), 2);
    // two phi values: the pressure rises with phi, a power law is fitted, phi_c is not
    // estimated (no intermittent run) and the notes say so
    let p0 = f(&s["points"][0]["pressure"]["value"]);
    let p1 = f(&s["points"][1]["pressure"]["value"]);
    assert!(p1 > p0);
    assert!(s["g_vs_p"]["exponent"]["value"].is_number());
    assert!(s["phi_c"].is_null());
    assert!(s["notes"].to_string().contains("phi_c"));
    assert!(fs::read_to_string(sc.join("collapse_g.csv"))
        .unwrap()
        .starts_with("n,phi,x,density"));
    let figs = t.path().join("figs");
    let out = jamflow(dir)
        .args(["figures", "--analysis"])
        .arg(&an)
        .arg("--out")
        .arg(&figs)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    for k in 1..=6 {
        let png: Vec<_> = fs::read_dir(&figs)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(&format!("fig{k}_")))
            .collect();
        assert_eq!(png.len(), 2, "fig{k}: {png:?}");
        for n in png {
            let bytes = fs::read(figs.join(&n)).unwrap();
            // a drawn figure with axes and text, not an empty canvas (an empty 900 x 1100
            // PNG or SVG is well under 2 kB)
            assert!(bytes.len() > 4_000, "{n}: {} bytes", bytes.len());
            if n.ends_with(".png") {
                assert_eq!(&bytes[1..4], b"PNG");
            } else {
                assert!(String::from_utf8_lossy(&bytes).contains("<svg"));
            }
        }
    }
}

#[test]
fn figure_1_draws_from_an_exported_stress_trace_when_the_run_directory_is_gone() {
    // the compact results of `xtask paper --export`: analysis.json whose run.dir no longer
    // exists, and stress_strain.csv beside it (step, strain, shear_stress of observables.csv)
    let dir = runs();
    let t = tmp();
    let an = t.path().join("an");
    ok(
        dir,
        &[
            "analyze",
            "r090",
            "--transient",
            "0.02",
            "--out",
            an.to_str().unwrap(),
        ],
    );
    let run = an.join("r090");
    let a = fs::read_to_string(run.join("analysis.json")).unwrap();
    let gone = t.path().join("gone");
    let moved = a.replace(dir.join("r090").to_str().unwrap(), gone.to_str().unwrap());
    assert_ne!(a, moved, "analysis.json names its run directory");
    fs::write(run.join("analysis.json"), moved).unwrap();
    let polylines = |figs: &str| {
        ok(t.path(), &["figures", "--analysis", "an", "--out", figs]);
        let svg = fs::read_to_string(t.path().join(figs).join("fig1_stress_strain.svg")).unwrap();
        (
            svg.contains("no run with a stress trace"),
            svg.matches("<polyline").count(),
        )
    };
    // without the trace there is nothing to draw, and the figure says so
    let (empty, without) = polylines("figs0");
    assert!(empty);
    let obs = fs::read_to_string(dir.join("r090/observables.csv")).unwrap();
    let trace: String = obs
        .lines()
        .map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            format!("{},{},{}\n", c[0], c[1], c[4])
        })
        .collect();
    assert!(trace.starts_with("step,strain,shear_stress\n"));
    fs::write(run.join("stress_strain.csv"), trace).unwrap();
    let (empty, lines) = polylines("figs1");
    assert!(
        !empty && lines > without,
        "{lines} polylines, {without} without the trace"
    );
}

#[test]
fn an_older_run_directory_is_analyzed_with_its_events_recomputed() {
    // a run of the old rule: run.toml sets aqs.stress_drop_tol, events.csv has the old five
    // columns (and other rows); analyze recomputes the same events as a new run's, and says
    // that max_nonaffine is unknown
    let dir = runs();
    let t = tmp();
    let old = t.path().join("old");
    fs::create_dir_all(&old).unwrap();
    for f in ["observables.csv", "initial.data"] {
        fs::copy(dir.join("r090").join(f), old.join(f)).unwrap();
    }
    let spec = fs::read_to_string(dir.join("r090").join("run.toml")).unwrap();
    let spec = spec.replace("[aqs]\n", "[aqs]\nstress_drop_tol = 1e-9\n");
    assert!(spec.contains("stress_drop_tol"));
    fs::write(old.join("run.toml"), spec).unwrap();
    fs::write(
        old.join("events.csv"),
        "step,strain,stress_drop,energy_drop,moved\n7,0.0014,1e-5,1e-6,3\n",
    )
    .unwrap();
    let out = jamflow(t.path())
        .args(["analyze", "old", "--transient", "0.02", "--out", "an_old"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let e = stderr(&out);
    assert!(
        e.contains("max_nonaffine") && e.contains("stress_drop_tol"),
        "{e}"
    );
    let a = json(&t.path().join("an_old/old/analysis.json"));
    assert_eq!(a["run"]["max_nonaffine_known"], false);
    assert!(a["plasticity"]["max_nonaffine"]["mean"]["value"].is_null());
    let out = jamflow(dir)
        .args(["analyze", "r090", "--transient", "0.02", "--out"])
        .arg(t.path().join("an_new"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let b = json(&t.path().join("an_new/r090/analysis.json"));
    assert_eq!(a["run"]["events"], b["run"]["events"]);
    assert_eq!(
        a["plasticity"]["stress_drop"],
        b["plasticity"]["stress_drop"]
    );
    // a new run from that spec is refused with what the key now means
    let out = jamflow(t.path())
        .args([
            "aqs",
            "--spec",
            "old/run.toml",
            "--steps",
            "1",
            "--out",
            "x",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let e = stderr(&out);
    assert!(
        e.contains("stress_drop_tol") && e.contains("dissipation_threshold"),
        "{e}"
    );
}

#[test]
fn bad_input_names_the_file_and_line() {
    let dir = runs();
    let t = tmp();
    // a missing run directory
    let out = jamflow(t.path())
        .args(["analyze", "nope"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("nope"));
    // a corrupted observables.csv: the message names the file, the line and the column
    let bad = t.path().join("bad");
    fs::create_dir(&bad).unwrap();
    for f in ["run.toml", "initial.data", "events.csv"] {
        fs::copy(dir.join("r090").join(f), bad.join(f)).unwrap();
    }
    let obs = fs::read_to_string(dir.join("r090").join("observables.csv")).unwrap();
    let mut lines: Vec<String> = obs.lines().map(String::from).collect();
    lines[5] = lines[5].replacen(',', ",x", 2);
    fs::write(bad.join("observables.csv"), lines.join("\n")).unwrap();
    let out = jamflow(t.path()).args(["analyze", "bad"]).output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("observables.csv:6") && err.contains("column"),
        "{err}"
    );
    // scaling on a run that was never analyzed
    let out = jamflow(dir)
        .args(["scaling", "r090", "--out"])
        .arg(t.path().join("s"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("jamflow analyze"));
    // a negative transient
    let out = jamflow(dir)
        .args(["analyze", "r090", "--transient", "-1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("transient"));
}
