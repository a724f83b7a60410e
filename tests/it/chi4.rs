//! Command-line tests of chi4 and of the per-event dump on a small real AQS run: the in-run
//! and the offline (snapshot) path give the same bits, a run killed and resumed gives the
//! same chi4.json and events.lammpstrj, the dump's displacement columns equal the snapshot
//! differences, bad input exits with code 2, and --plot draws figures 7 and 8.

use crate::util::{input_error, json, ok, read_npy, start_and_kill, stdout, tmp};
use serde_json::Value;
use std::fs;

/// chi4.json without the run paths (which name the directory).
fn without_runs(mut v: Value) -> Value {
    v["sums"].as_object_mut().unwrap().remove("runs");
    v
}

const SPEC: &str = "[chi4]\nenabled = true\ngamma_max = 5e-3\ntransient = 0.002\n";

/// N = 64 at phi = 0.9, 300 steps of 1e-4 (a few plastic events), positions at every step.
const RUN: &[&str] = &[
    "aqs",
    "--spec",
    "spec.toml",
    "--n",
    "64",
    "--phi",
    "0.9",
    "--seed",
    "3",
    "--steps",
    "300",
    "--dgamma",
    "1e-4",
    "--snapshot-every",
    "1",
    "--checkpoint-every",
    "25",
    "--quiet",
    "--out",
];

#[test]
fn in_run_and_snapshot_chi4_agree_to_the_bit_and_survive_a_kill() {
    let d = tmp();
    let p = d.path();
    fs::write(p.join("spec.toml"), SPEC).unwrap();
    ok(p, &[RUN, &["A"]].concat());
    let inrun = json(&p.join("A/chi4.json"));
    assert_eq!(inrun["sums"]["source"], "in-run");
    assert_eq!(inrun["sums"]["n"], 64);

    // offline: stream the 301 snapshots with the same grids and transient
    ok(
        p,
        &[
            "chi4",
            "A",
            "--source",
            "snapshots",
            "--transient",
            "0.002",
            "--gamma-max",
            "5e-3",
            "--out",
            "off",
        ],
    );
    let off = json(&p.join("off/chi4.json"));
    assert_eq!(off["sums"]["source"], "snapshots");
    assert_eq!(off["sums"]["frame_dgamma"], inrun["sums"]["frame_dgamma"]);
    assert_eq!(
        off["sums"]["windows"], inrun["sums"]["windows"],
        "sums differ"
    );
    assert_eq!(off["windows"], inrun["windows"]);
    assert_eq!(off["peak"], inrun["peak"]);
    // the windows: 1 step (1e-4) up to 50 steps (5e-3), origins from strain 0.002
    let w = inrun["windows"].as_array().unwrap();
    assert_eq!(w[0]["lag"], 1);
    assert_eq!(w.last().unwrap()["lag"], 50);
    assert_eq!(w[0]["samples"], 300 - 20);
    // chi4 is a variance: >= 0 (up to rounding), and a real run has a positive peak
    let peak = &inrun["peak"];
    assert!(peak["h"].as_f64().unwrap() > 0.0);
    let xi_l = peak["xi_over_l"].as_f64().unwrap();
    assert!(xi_l > 0.0 && xi_l < 1.0, "xi/L = {xi_l}");
    // xi / L = sqrt(h / N): h counts correlated discs, L = sqrt(N) of them
    let h = peak["h"].as_f64().unwrap();
    assert!(
        (xi_l - (h / 64.0).sqrt()).abs() < 1e-15,
        "{xi_l} vs h = {h}"
    );
    assert_eq!(inrun["format"], 2);
    for win in w {
        for c in win["chi4"].as_array().unwrap() {
            assert!(c.as_f64().unwrap() > -1e-9);
        }
    }

    // auto keeps the in-run sums (and adds nothing new here)
    ok(p, &["chi4", "A", "--out", "auto"]);
    assert_eq!(
        without_runs(json(&p.join("auto/chi4.json"))),
        without_runs(inrun.clone())
    );
    // the in-run sums cannot be re-cut
    input_error(
        p,
        &["chi4", "A", "--source", "in-run", "--transient", "0.01"],
        &["transient"],
    );
    // nor replaced by a snapshot result (the in-run sums cannot be made again)
    input_error(p, &["chi4", "A", "--source", "snapshots"], &["in-run sums"]);
    assert_eq!(json(&p.join("A/chi4.json")), inrun);

    // killed once and resumed: the same chi4.json and events.lammpstrj
    let obs = p.join("B/observables.csv");
    if !start_and_kill(p, &[RUN, &["B"]].concat(), &obs, 140) {
        eprintln!("note: the run finished before the kill");
    }
    ok(p, &["aqs", "--resume", "B", "--quiet"]);
    assert_eq!(
        without_runs(json(&p.join("B/chi4.json"))),
        without_runs(inrun)
    );
    for f in [
        "events.lammpstrj",
        "chi4.csv",
        "chi4_peaks.csv",
        "checkpoint.bin",
    ] {
        assert!(
            fs::read(p.join("A").join(f)).unwrap() == fs::read(p.join("B").join(f)).unwrap(),
            "{f} differs after kill and resume"
        );
    }
}

#[test]
fn the_event_dump_holds_the_nonaffine_displacement_and_d2min_of_each_event() {
    let d = tmp();
    let p = d.path();
    fs::write(p.join("spec.toml"), "").unwrap();
    ok(p, &[RUN, &["A"]].concat());
    let events: Vec<(u64, usize, f64)> = fs::read_to_string(p.join("A/events.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[0].parse().unwrap(),
                f[7].parse().unwrap(),
                f[6].parse().unwrap(),
            )
        })
        .collect();
    assert!(!events.is_empty(), "the run should have plastic events");
    assert!(!p.join("A/chi4.json").exists(), "chi4 is off by default");
    let dump = fs::read_to_string(p.join("A/events.lammpstrj")).unwrap();
    let lines: Vec<&str> = dump.lines().collect();
    let frames: Vec<usize> = (0..lines.len())
        .filter(|&k| lines[k] == "ITEM: TIMESTEP")
        .collect();
    assert_eq!(frames.len(), events.len(), "one frame per event");
    let dgamma = 1e-4;
    for (&k, &(step, moved, max_u)) in frames.iter().zip(&events) {
        assert_eq!(lines[k + 1].parse::<u64>().unwrap(), step);
        assert_eq!(lines[k + 3], "64");
        assert_eq!(
            lines[k + 8],
            "ITEM: ATOMS id type x y z radius ux uy u d2min"
        );
        // the displacement columns against the snapshots before and after the event step
        let s = |t: u64| read_npy(&p.join(format!("A/snapshots/pos_{t:08}.npy"))).xy();
        let (b, a) = (s(step - 1), s(step));
        let mut d2 = Vec::new();
        let mut n_moved = 0;
        let mut largest: f64 = 0.0;
        for i in 0..64 {
            let f: Vec<f64> = lines[k + 9 + i]
                .split(' ')
                .map(|x| x.parse().unwrap())
                .collect();
            let (ux, uy) = (a[i][0] - b[i][0] - dgamma * b[i][1], a[i][1] - b[i][1]);
            // the same f64 operations on the same bits: exact up to the last ulp
            assert!(
                (f[6] - ux).abs() < 1e-14 && (f[7] - uy).abs() < 1e-14,
                "disc {i}"
            );
            assert!((f[8] - ux.hypot(uy)).abs() < 1e-14);
            n_moved += usize::from(f[8] > 0.01);
            largest = largest.max(ux.hypot(uy));
            assert!(f[9] >= 0.0);
            d2.push(f[9]);
        }
        // events.csv counts discs that moved more than 0.01 d (moved_threshold)
        assert_eq!(n_moved, moved, "step {step}");
        // and max_nonaffine is the largest single-disc |u| of the step
        assert!(
            (largest - max_u).abs() < 1e-14,
            "step {step}: {largest} vs {max_u}"
        );
        // an event is non-affine: the largest D2min is far above an elastic step's
        // (displacements ~ dgamma ~ 1e-4 d give D2min ~ 1e-8 d^2)
        let max = d2.iter().cloned().fold(0.0, f64::max);
        assert!(max > 1e-6, "step {step}: max D2min {max}");
    }
}

#[test]
fn chi4_bad_input_and_plots() {
    let d = tmp();
    let p = d.path();
    input_error(p, &["chi4", "nope"], &["nope"]);
    fs::create_dir(p.join("empty")).unwrap();
    input_error(p, &["chi4", "empty"], &["index.csv"]);
    input_error(p, &["chi4", "empty", "--a-min", "-1"], &["--a-min"]);
    input_error(p, &["chi4", "empty", "--na", "0"], &["--na"]);
    input_error(
        p,
        &["chi4", "empty", "--dgamma-avg", "0"],
        &["--dgamma-avg"],
    );

    fs::write(p.join("spec.toml"), "[event_dump]\nenabled = false\n").unwrap();
    let mut args = RUN.to_vec();
    let k = args.iter().position(|a| *a == "--steps").unwrap();
    args[k + 1] = "120";
    ok(p, &[&args[..], &["A"]].concat());
    assert!(!p.join("A/events.lammpstrj").exists());
    ok(
        p,
        &["chi4", "A", "--gamma-max", "5e-3", "--na", "11", "--plot"],
    );
    let r = json(&p.join("A/chi4.json"));
    assert_eq!(r["sums"]["a"].as_array().unwrap().len(), 11);
    for f in ["fig7_chi4.png", "fig7_chi4.svg", "fig8_h.png", "fig8_h.svg"] {
        let len = fs::metadata(p.join("A").join(f))
            .map(|m| m.len())
            .unwrap_or(0);
        assert!(len > 1000, "{f}: {len} bytes");
    }
    let csv = fs::read_to_string(p.join("A/chi4.csv")).unwrap();
    assert!(csv.starts_with("lag,gamma,samples,a,q_mean,chi4\n"));
    assert_eq!(
        csv.lines().count(),
        1 + 11 * r["windows"].as_array().unwrap().len()
    );
    // bad [chi4] keys name the key
    fs::write(p.join("spec.toml"), "[chi4]\nenabled = true\na_min = -1\n").unwrap();
    input_error(p, &[RUN, &["C"]].concat(), &["chi4.a_min"]);
    fs::write(p.join("spec.toml"), "[chi4]\nenabeld = true\n").unwrap();
    input_error(p, &[RUN, &["C"]].concat(), &["enabeld"]);
    // a too large D2min cutoff is refused before the run starts
    fs::write(p.join("spec.toml"), "[event_dump]\nd2min_cutoff = 9.0\n").unwrap();
    input_error(p, &[RUN, &["C"]].concat(), &["event_dump.d2min_cutoff"]);
    assert!(!p.join("C").exists(), "nothing written");
}

#[test]
fn chi4_help_documents_every_flag() {
    let d = tmp();
    let out = ok(d.path(), &["chi4", "--help"]);
    let text = stdout(&out);
    for f in [
        "<RUNS>...",
        "--out",
        "--source",
        "--transient",
        "--a-min",
        "--a-max",
        "--na",
        "--gamma-min",
        "--gamma-max",
        "--ngamma",
        "--dgamma-avg",
        "--box-length",
        "--plot",
    ] {
        assert!(text.contains(f), "`jamflow chi4 --help` lacks {f}:\n{text}");
    }
    let top = ok(d.path(), &["--help"]);
    assert!(String::from_utf8_lossy(&top.stdout).contains("chi4"));
}
