//! The Hertzian potential end to end through the `jamflow` binary: `eval --potential
//! hertzian` against an independent O(N^2) evaluation of sum k (r_c - r)^(5/2), `prepare`,
//! `aqs` and `md` with `--potential` and with a spec's `[potential]` table (bad keys named),
//! resume, `export-lammps`'s pair style, and sweep state points.

use crate::util::{input_error, ok};
use std::fs;
use std::path::Path;

fn eval_json(dir: &Path, args: &[&str]) -> serde_json::Value {
    let mut a = vec!["eval"];
    a.extend(args);
    a.push("--json");
    serde_json::from_slice(&ok(dir, &a).stdout).expect("one JSON object")
}

fn num(v: &serde_json::Value, k: &str) -> f64 {
    v[k].as_f64()
        .unwrap_or_else(|| panic!("{k} is not a number: {v}"))
}

/// Energy and virial W_xy, W_xx, W_yy of the Hertzian potential k (r_c - r)^(5/2) by brute
/// force over all pairs and the 9 nearest lattice images (boxes of these tests are > 2 r_c
/// wide), from the data file's atoms, box and tilt: no neighbor list, no pair kernel.
fn brute_force(path: &Path, k: f64) -> (f64, [f64; 3], f64) {
    let st = jamflow::io::lammps::read_data(path).unwrap();
    let (lx, ly, xy) = (st.cell.lx, st.cell.ly, st.cell.tilt * st.cell.ly);
    let (mut e, mut w) = (0.0, [0.0; 3]);
    let n = st.pos.len();
    for i in 0..n {
        for j in i + 1..n {
            for m in -1..=1 {
                for q in -1..=1 {
                    let dx = st.pos[j].x - st.pos[i].x + m as f64 * lx + q as f64 * xy;
                    let dy = st.pos[j].y - st.pos[i].y + q as f64 * ly;
                    let r = (dx * dx + dy * dy).sqrt();
                    let rc = st.radius[i] + st.radius[j];
                    if r < rc {
                        let h = rc - r;
                        e += k * h.powf(2.5);
                        let f = 2.5 * k * h.powf(1.5) / r; // force on j per unit separation
                        w[0] += dx * dx * f;
                        w[1] += dy * dy * f;
                        w[2] += dx * dy * f;
                    }
                }
            }
        }
    }
    (e, w, lx * ly)
}

#[test]
fn eval_gives_the_hertzian_energy_and_stresses_of_an_independent_sum() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    ok(
        p,
        &[
            "prepare",
            "--n",
            "64",
            "--phi",
            "0.92",
            "--seed",
            "4",
            "--out",
            "harm.data",
        ],
    );
    ok(
        p,
        &[
            "prepare",
            "--n",
            "64",
            "--phi",
            "0.92",
            "--seed",
            "4",
            "--potential",
            "hertzian",
            "--out",
            "hertz.data",
        ],
    );
    for file in ["harm.data", "hertz.data"] {
        let (e, w, a) = brute_force(&p.join(file), 1.0);
        let v = eval_json(p, &[file, "--potential", "hertzian"]);
        let rel = |x: f64, y: f64| (x - y).abs() / y.abs();
        assert!(e > 0.0);
        assert!(rel(num(&v, "energy"), e) < 1e-12, "{file}: {v} vs E = {e}");
        assert!(rel(num(&v, "pxx"), w[0] / a) < 1e-12, "{file}: pxx");
        assert!(rel(num(&v, "pyy"), w[1] / a) < 1e-12, "{file}: pyy");
        let scale = (w[0] / a).abs();
        assert!(
            (num(&v, "pxy") - w[2] / a).abs() < 1e-12 * scale,
            "{file}: pxy"
        );
        assert!(
            (num(&v, "pressure") - 0.5 * (w[0] + w[1]) / a).abs() < 1e-12 * scale,
            "{file}: pressure"
        );
        // the harmonic evaluation of the same file differs (another potential)
        let h = eval_json(p, &[file]);
        assert!(rel(num(&h, "energy"), e) > 0.1, "{file}: {h}");
    }
    // the Hertzian quench is a Hertzian minimum, not a harmonic one
    let v = eval_json(p, &["hertz.data", "--potential", "hertzian"]);
    assert!(num(&v, "force_norm") <= 1e-12, "{v}");
    assert!(num(&eval_json(p, &["hertz.data"]), "force_norm") > 1e-6);
    assert!(num(&v, "shear_modulus") > 0.0, "{v}");
}

#[test]
fn aqs_runs_and_resumes_with_the_hertzian_potential() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let run = |out: &str, steps: &str| {
        ok(
            p,
            &[
                "aqs",
                "--n",
                "64",
                "--phi",
                "0.9",
                "--seed",
                "2",
                "--potential",
                "hertzian",
                "--steps",
                steps,
                "--checkpoint-every",
                "5",
                "--out",
                out,
                "--quiet",
            ],
        )
    };
    run("a", "10");
    let spec = fs::read_to_string(p.join("a/run.toml")).unwrap();
    assert!(
        spec.contains("[potential]\nkind = \"hertzian\"\nk = 1.0"),
        "{spec}"
    );
    let rows = fs::read_to_string(p.join("a/observables.csv")).unwrap();
    assert_eq!(rows.lines().count(), 12, "header, step 0 and 10 steps");
    // the last row's energy is the Hertzian energy of final.data
    let last: Vec<&str> = rows.lines().last().unwrap().split(',').collect();
    let e: f64 = last[2].parse().unwrap();
    let v = eval_json(p, &["a/final.data", "--potential", "hertzian"]);
    assert_eq!(num(&v, "energy"), e);
    // a run of 5 steps, extended to 10 through its run.toml and resumed from its last
    // checkpoint, writes the bytes of the 10-step run
    ok(
        p,
        &[
            "aqs",
            "--spec",
            "a/run.toml",
            "--steps",
            "5",
            "--checkpoint-every",
            "5",
            "--out",
            "c",
            "--quiet",
        ],
    );
    let text = fs::read_to_string(p.join("c/run.toml"))
        .unwrap()
        .replace("steps = 5\n", "steps = 10\n");
    fs::write(p.join("c/run.toml"), text).unwrap();
    ok(p, &["aqs", "--resume", "c", "--quiet"]);
    assert_eq!(
        fs::read(p.join("a/observables.csv")).unwrap(),
        fs::read(p.join("c/observables.csv")).unwrap()
    );
    assert_eq!(
        fs::read(p.join("a/final.data")).unwrap(),
        fs::read(p.join("c/final.data")).unwrap()
    );
}

#[test]
fn the_potential_table_is_read_checked_and_defaults_to_harmonic() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let base = "[system]\nn = 64\nphi = 0.9\n[aqs]\nsteps = 2\n";
    fs::write(p.join("old.toml"), base).unwrap();
    ok(p, &["aqs", "--spec", "old.toml", "--out", "old", "--quiet"]);
    let spec = fs::read_to_string(p.join("old/run.toml")).unwrap();
    assert!(
        !spec.contains("[potential]"),
        "harmonic specs stay as they were: {spec}"
    );
    fs::write(
        p.join("k2.toml"),
        format!("{base}[potential]\nkind = \"hertzian\"\nk = 2.0\n"),
    )
    .unwrap();
    ok(p, &["aqs", "--spec", "k2.toml", "--out", "k2", "--quiet"]);
    let spec = fs::read_to_string(p.join("k2/run.toml")).unwrap();
    assert!(spec.contains("kind = \"hertzian\"\nk = 2.0"), "{spec}");
    // --potential keeps the spec's k
    ok(
        p,
        &[
            "aqs",
            "--spec",
            "k2.toml",
            "--potential",
            "harmonic",
            "--out",
            "h2",
            "--quiet",
        ],
    );
    let spec = fs::read_to_string(p.join("h2/run.toml")).unwrap();
    assert!(spec.contains("kind = \"harmonic\"\nk = 2.0"), "{spec}");
    fs::write(
        p.join("bad.toml"),
        format!("{base}[potential]\nkind = \"hertz\"\n"),
    )
    .unwrap();
    input_error(
        p,
        &["aqs", "--spec", "bad.toml", "--out", "x"],
        &["bad.toml", "hertz"],
    );
    fs::write(
        p.join("badk.toml"),
        format!("{base}[potential]\nk = -1.0\n"),
    )
    .unwrap();
    input_error(
        p,
        &["aqs", "--spec", "badk.toml", "--out", "x"],
        &["potential.k"],
    );
    fs::write(
        p.join("badkey.toml"),
        format!("{base}[potential]\nkappa = 1.0\n"),
    )
    .unwrap();
    input_error(
        p,
        &["aqs", "--spec", "badkey.toml", "--out", "x"],
        &["kappa"],
    );
    assert!(!p.join("x").exists());
}

#[test]
fn md_uses_the_hertzian_contact_time() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    ok(
        p,
        &[
            "md",
            "--n",
            "100",
            "--phi",
            "0.9",
            "--potential",
            "hertzian",
            "--boundary",
            "lees-edwards",
            "--steps",
            "200",
            "--sample-every",
            "100",
            "--out",
            "m",
            "--quiet",
        ],
    );
    let spec = fs::read_to_string(p.join("m/run.toml")).unwrap();
    assert!(spec.contains("kind = \"hertzian\""), "{spec}");
    // t_c = pi sqrt(m / (2 k_c)) at the reference overlap: k_c = (15/4) sqrt(0.01)
    let kc = 3.75 * 0.1f64;
    let dt = std::f64::consts::PI * (1.0 / (2.0 * kc)).sqrt() / 50.0;
    let line = spec.lines().find(|l| l.starts_with("dt = ")).unwrap();
    let got: f64 = line[5..].parse().unwrap();
    assert!((got - dt).abs() < 1e-15 * dt, "{line} vs {dt}");
    let rows = fs::read_to_string(p.join("m/observables.csv")).unwrap();
    assert_eq!(rows.lines().count(), 4, "header and steps 0, 100, 200");
    ok(p, &["md", "--resume", "m", "--quiet"]);
}

#[test]
fn export_lammps_writes_the_lepton_pair_style() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    ok(
        p,
        &[
            "export-lammps",
            "--n",
            "64",
            "--out",
            "h",
            "--potential",
            "hertzian",
        ],
    );
    let job = fs::read_to_string(p.join("h/job.in")).unwrap();
    assert!(
        job.contains("variable        pair_deck  index hertzian.in"),
        "{job}"
    );
    let deck = fs::read_to_string(p.join("h/hertzian.in")).unwrap();
    assert!(deck.contains("pair_style      lepton"), "{deck}");
    assert!(
        deck.contains("pair_coeff      1 2 ${k}*(1.2-r)^2.5 1.2"),
        "{deck}"
    );
    ok(p, &["export-lammps", "--n", "64", "--out", "g"]);
    let job = fs::read_to_string(p.join("g/job.in")).unwrap();
    assert!(
        !job.contains("pair_deck"),
        "harmonic jobs use common.in's harmonic/cut"
    );
}

#[test]
fn a_hertzian_sweep_has_its_own_state_points() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let spec = "[grid]\nprotocol = \"aqs\"\nn = 64\nphi = 0.9\nseed = 1\n[base.aqs]\nsteps = 2\n";
    let ids = |name: &str, text: &str| -> Vec<String> {
        fs::write(p.join(format!("{name}.toml")), text).unwrap();
        ok(
            p,
            &[
                "sweep",
                "init",
                &format!("{name}.toml"),
                "--workspace",
                name,
            ],
        );
        fs::read_dir(p.join(name).join("workspace"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect()
    };
    let h = ids("h", spec);
    let z = ids(
        "z",
        &format!("{spec}[base.potential]\nkind = \"hertzian\"\n"),
    );
    assert_eq!((h.len(), z.len()), (1, 1));
    assert_ne!(h, z, "the potential is a coordinate of the state point");
    let sp = fs::read_to_string(
        p.join("z/workspace")
            .join(&z[0])
            .join("signac_statepoint.json"),
    )
    .unwrap();
    assert!(
        sp.contains("\"potential\": {\"k\": 1.0, \"kind\": \"hertzian\"}"),
        "{sp}"
    );
    let sp = fs::read_to_string(
        p.join("h/workspace")
            .join(&h[0])
            .join("signac_statepoint.json"),
    )
    .unwrap();
    assert!(!sp.contains("potential"), "{sp}");
    ok(p, &["run", &format!("z/workspace/{}", z[0]), "--quiet"]);
}
