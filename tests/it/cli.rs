//! Command-line tests of the `jamflow` binary: input validation (exit code 2, a message that
//! names the field / file / line, nothing written), `eval` output, the AQS run directory,
//! reproduction from the written `run.toml`, bit-identical resume after SIGKILL, determinism
//! across runs and thread counts, and `--help`.
//!
//! Every command runs with its working directory set to a fresh temporary directory and uses
//! relative paths, so messages can be checked for the exact file names.

use crate::util::{
    count_lines, csv_rows, input_error, jamflow, ok, read, read_npy, start_and_kill, stderr,
    stdout, tmp,
};
use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

// ---------------------------------------------------------------------------------------------
// helpers

/// Every file below `root` with its bytes (relative paths).
fn tree(root: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(root: &Path, d: &Path, m: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for e in fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                m.insert(p.strip_prefix(root).unwrap().join(""), Vec::new());
                walk(root, &p, m);
            } else {
                m.insert(
                    p.strip_prefix(root).unwrap().to_path_buf(),
                    fs::read(&p).unwrap(),
                );
            }
        }
    }
    let mut m = BTreeMap::new();
    walk(root, root, &mut m);
    m
}

/// Names of the entries of `dir`, sorted.
fn entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

fn prepare(dir: &Path, n: usize, phi: f64, seed: u64, name: &str) -> PathBuf {
    ok(
        dir,
        &[
            "prepare",
            "--n",
            &n.to_string(),
            "--phi",
            &phi.to_string(),
            "--seed",
            &seed.to_string(),
            "--out",
            name,
        ],
    );
    dir.join(name)
}

fn eval_json(dir: &Path, file: &str) -> serde_json::Map<String, serde_json::Value> {
    let out = ok(dir, &["eval", file, "--json"]);
    let text = stdout(&out);
    assert_eq!(
        text.lines().count(),
        1,
        "eval --json prints one line: {text}"
    );
    match serde_json::from_str::<serde_json::Value>(&text).expect("eval --json prints JSON") {
        serde_json::Value::Object(m) => m,
        v => panic!("eval --json should print an object, got {v}"),
    }
}

fn num(m: &serde_json::Map<String, serde_json::Value>, k: &str) -> f64 {
    m.get(k)
        .and_then(|v| v.as_f64())
        .unwrap_or_else(|| panic!("key {k} missing or not a number in {m:?}"))
}

const OBS_HEADER: &str = "step,strain,energy,pressure,shear_stress,pxx,pyy,contacts,z,z_nr,rattlers,iterations,force_evals,residual_force,converged,born_modulus,shear_modulus,lowest_eigenvalue";
const EVENTS_HEADER: &str =
    "step,strain,stress_drop,energy_drop,dissipation,raises_stress,max_nonaffine,moved";

// ---------------------------------------------------------------------------------------------
// 1. bad input: exit 2, a message naming the field, nothing written

#[test]
fn aqs_rejects_bad_parameters_and_writes_nothing() {
    let d = tmp();
    // (overrides, the field the message must name)
    let cases: &[(&[&str], &str)] = &[
        (&["--phi", "0"], "system.phi"),
        (&["--phi=-0.5"], "system.phi"),
        (&["--phi", "1.25"], "system.phi"),
        (&["--phi", "NaN"], "system.phi"),
        (&["--phi", "inf"], "system.phi"),
        (&["--n", "1"], "system.n"),
        (&["--n", "0"], "system.n"),
        (&["--n", "65"], "system.n"),
        (&["--dgamma", "0"], "aqs.dgamma"),
        (&["--dgamma=-1e-5"], "aqs.dgamma"),
        (&["--dgamma", "NaN"], "aqs.dgamma"),
        (&["--dgamma", "inf"], "aqs.dgamma"),
        (&["--dgamma", "0.02"], "aqs.dgamma"),
        (&["--dgamma", "1"], "aqs.dgamma"),
        (&["--ftol", "0"], "minimize.ftol"),
        (&["--ftol", "NaN"], "minimize.ftol"),
    ];
    for (over, field) in cases {
        let mut args: Vec<&str> = vec![
            "aqs", "--steps", "2", "--seed", "1", "--out", "run", "--quiet",
        ];
        if !over.iter().any(|a| a.starts_with("--n")) {
            args.extend(["--n", "64"]);
        }
        if !over.iter().any(|a| a.starts_with("--phi")) {
            args.extend(["--phi", "0.9"]);
        }
        args.extend(over.iter());
        input_error(d.path(), &args, &[field, "invalid value"]);
        assert!(
            !d.path().join("run").exists(),
            "{over:?} left a run directory behind"
        );
    }
    assert!(
        entries(d.path()).is_empty(),
        "nothing at all is written: {:?}",
        entries(d.path())
    );
}

#[test]
fn prepare_rejects_bad_parameters_and_writes_nothing() {
    let d = tmp();
    let cases: &[(&[&str], &str)] = &[
        (&["--n", "3"], "`n`"),
        (&["--n", "1"], "`n`"),
        (&["--n", "0"], "`n`"),
        (&["--phi", "0"], "`phi`"),
        (&["--phi=-1"], "`phi`"),
        (&["--phi", "1.3"], "`phi`"),
        (&["--phi", "NaN"], "`phi`"),
        (&["--ftol", "0"], "`ftol`"),
    ];
    for (over, field) in cases {
        let mut args: Vec<&str> = vec!["prepare", "--out", "init.data"];
        args.extend(over.iter());
        input_error(d.path(), &args, &[field]);
        assert!(
            !d.path().join("init.data").exists(),
            "{over:?} wrote init.data"
        );
    }
    assert!(entries(d.path()).is_empty(), "{:?}", entries(d.path()));
}

/// A malformed copy of a good data file: (file name, text, substrings the error must contain).
fn malformed_data_files(good: &str) -> Vec<(String, String, Vec<String>)> {
    let lines: Vec<&str> = good.lines().collect();
    let atoms_kw = lines
        .iter()
        .position(|l| l.starts_with("Atoms"))
        .expect("an Atoms section");
    // line index (0-based) of the atom with id 5
    let at5 = lines.iter().position(|l| l.starts_with("5 ")).unwrap();
    assert!(at5 > atoms_kw);
    let join = |v: Vec<&str>| v.join("\n") + "\n";
    let mut out = Vec::new();

    // a bad number in the x column of atom 5
    let mut v = lines.clone();
    let t: Vec<&str> = v[at5].split_whitespace().collect();
    let bad = format!("{} {} 1.5x {} {}", t[0], t[1], t[3], t[4]);
    v[at5] = &bad;
    out.push((
        "bad_number.data".into(),
        join(v),
        vec![format!("bad_number.data:{}:", at5 + 1), "1.5x".into()],
    ));

    // an unknown atom type
    let mut v = lines.clone();
    let bad = format!("{} 7 {} {} {}", t[0], t[2], t[3], t[4]);
    v[at5] = &bad;
    out.push((
        "bad_type.data".into(),
        join(v),
        vec![format!("bad_type.data:{}:", at5 + 1), "atom type 7".into()],
    ));

    // one atom missing (the header still says 64)
    let mut v = lines.clone();
    v.remove(at5);
    let last = v.len();
    out.push((
        "missing_atom.data".into(),
        join(v),
        vec![
            format!("missing_atom.data:{last}:"),
            "ends after 63 of 64".into(),
        ],
    ));

    // the Atoms section cut in the middle of a line
    let text = join(lines.clone());
    let cut = &text[..text.len() - 30];
    let last = cut.lines().count();
    out.push((
        "truncated.data".into(),
        cut.to_string(),
        vec![format!("truncated.data:{last}:"), "columns".into()],
    ));

    // the Atoms keyword with no lines after it
    let v = lines[..=atoms_kw].to_vec();
    out.push((
        "empty_atoms.data".into(),
        join(v),
        vec!["empty_atoms.data:".into(), "ends after 0 of 64".into()],
    ));

    // no Atoms section at all
    let v = lines[..atoms_kw].to_vec();
    out.push((
        "no_atoms.data".into(),
        join(v),
        vec!["no_atoms.data:".into(), "atom id 1 is missing".into()],
    ));

    // the same id twice
    let mut v = lines.clone();
    let dup = v[at5 - 1].to_string();
    v[at5] = &dup;
    out.push((
        "duplicate.data".into(),
        join(v),
        vec![
            format!("duplicate.data:{}:", at5 + 1),
            "appears twice".into(),
        ],
    ));

    // a misspelt header keyword (line 3 is `64 atoms`)
    let mut v = lines.clone();
    assert_eq!(v[2], "64 atoms");
    v[2] = "64 atomz";
    out.push((
        "bad_header.data".into(),
        join(v),
        vec!["bad_header.data:3:".into(), "atomz".into()],
    ));
    out
}

#[test]
fn malformed_data_files_are_rejected_with_file_and_line() {
    let d = tmp();
    let good = read(prepare(d.path(), 64, 0.9, 1, "good.data"));
    for (name, text, needles) in malformed_data_files(&good) {
        fs::write(d.path().join(&name), &text).unwrap();
        let needles: Vec<&str> = needles.iter().map(String::as_str).collect();
        // eval, with side files that must not appear
        input_error(
            d.path(),
            &[
                "eval",
                &name,
                "--json",
                "--forces",
                "f.txt",
                "--rattlers",
                "r.txt",
            ],
            &needles,
        );
        assert!(
            !d.path().join("f.txt").exists() && !d.path().join("r.txt").exists(),
            "{name}: eval wrote side files"
        );
        // aqs --config
        input_error(
            d.path(),
            &[
                "aqs", "--config", &name, "--steps", "1", "--out", "run", "--quiet",
            ],
            &needles,
        );
        assert!(
            !d.path().join("run").exists(),
            "{name}: aqs left a run directory"
        );
    }
}

#[test]
fn nonexistent_files_are_input_errors() {
    let d = tmp();
    input_error(
        d.path(),
        &[
            "aqs",
            "--config",
            "missing.data",
            "--steps",
            "1",
            "--out",
            "run",
            "--quiet",
        ],
        &["missing.data"],
    );
    assert!(!d.path().join("run").exists());
    input_error(
        d.path(),
        &["eval", "missing.data", "--forces", "f.txt"],
        &["missing.data"],
    );
    assert!(!d.path().join("f.txt").exists());
    input_error(
        d.path(),
        &["aqs", "--spec", "missing.toml", "--out", "run", "--quiet"],
        &["missing.toml"],
    );
    assert!(!d.path().join("run").exists());
    input_error(
        d.path(),
        &["aqs", "--resume", "no_such_run", "--quiet"],
        &["no_such_run"],
    );
    assert!(!d.path().join("no_such_run").exists());
    assert!(entries(d.path()).is_empty(), "{:?}", entries(d.path()));
}

#[test]
fn bad_specs_name_the_key_and_the_file() {
    let d = tmp();
    let cases: &[(&str, &str, &[&str])] = &[
        (
            "unknown.toml",
            "[aqs]\nsteps = 3\nstepz = 4\n",
            &["unknown.toml", "stepz", "line 3"],
        ),
        (
            "unknown_top.toml",
            "bogus = 1\n",
            &["unknown_top.toml", "bogus"],
        ),
        (
            "unknown_table.toml",
            "[sytem]\nn = 64\n",
            &["unknown_table.toml", "sytem"],
        ),
        (
            "mistyped.toml",
            "[aqs]\nsteps = 3\ndgamma = \"big\"\n",
            &["mistyped.toml", "dgamma", "line 3", "string"],
        ),
        (
            "mistyped_phi.toml",
            "[system]\nn = 64\nphi = \"0.9\"\n",
            &["mistyped_phi.toml", "phi", "string"],
        ),
        (
            "negative.toml",
            "[output]\nsnapshot_every = -1\n",
            &["negative.toml", "snapshot_every"],
        ),
        (
            "syntax.toml",
            "[aqs\nsteps = 3\n",
            &["syntax.toml", "line 1"],
        ),
        // well-formed, but out of range: the TOML key is named
        (
            "range.toml",
            "[system]\nn = 64\nphi = 1.5\n",
            &["system.phi"],
        ),
        (
            "range_dgamma.toml",
            "[system]\nn = 64\n[aqs]\ndgamma = 0.5\n",
            &["aqs.dgamma"],
        ),
    ];
    for (name, text, needles) in cases {
        fs::write(d.path().join(name), text).unwrap();
        input_error(
            d.path(),
            &["aqs", "--spec", name, "--out", "run", "--quiet"],
            needles,
        );
        assert!(
            !d.path().join("run").exists(),
            "{name} left a run directory"
        );
    }
}

#[test]
fn existing_run_directory_needs_force() {
    let d = tmp();
    let p = d.path();
    let base = [
        "aqs", "--n", "64", "--phi", "0.9", "--seed", "2", "--out", "run", "--quiet",
    ];
    ok(p, &[&base[..], &["--steps", "3"]].concat());
    let before = tree(&p.join("run"));
    assert!(before.contains_key(Path::new("observables.csv")));

    // no --force: refused, untouched
    input_error(
        p,
        &[&base[..], &["--steps", "5"]].concat(),
        &["--force", "run"],
    );
    assert_eq!(
        tree(&p.join("run")),
        before,
        "the refused run changed the directory"
    );

    // --force with bad input: still refused before anything is removed
    input_error(
        p,
        &[&base[..], &["--steps", "5", "--dgamma", "0", "--force"]].concat(),
        &["aqs.dgamma"],
    );
    assert_eq!(tree(&p.join("run")), before);
    input_error(
        p,
        &[
            "aqs",
            "--config",
            "missing.data",
            "--steps",
            "5",
            "--out",
            "run",
            "--force",
            "--quiet",
        ],
        &["missing.data"],
    );
    assert_eq!(tree(&p.join("run")), before);

    // --force: overwritten by the new run
    ok(p, &[&base[..], &["--steps", "5", "--force"]].concat());
    let obs = read(p.join("run/observables.csv"));
    assert_eq!(obs.lines().count(), 1 + 6, "{obs}");
    assert!(read(p.join("run/run.toml")).contains("steps = 5"));
}

#[test]
fn resume_rejects_other_flags() {
    let d = tmp();
    let p = d.path();
    ok(
        p,
        &[
            "aqs", "--n", "64", "--phi", "0.9", "--steps", "3", "--out", "run", "--quiet",
        ],
    );
    let before = tree(&p.join("run"));
    for extra in [
        &["--steps", "10"][..],
        &["--n", "100"],
        &["--dgamma", "1e-4"],
        &["--force"],
    ] {
        let args = [&["aqs", "--resume", "run", "--quiet"][..], extra].concat();
        input_error(p, &args, &[extra[0]]);
        assert_eq!(tree(&p.join("run")), before);
    }
}

#[test]
fn bad_number_in_header_names_its_line() {
    let d = tmp();
    let good = read(prepare(d.path(), 64, 0.9, 1, "good.data"));
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    let k = lines.iter().position(|l| l.ends_with("xlo xhi")).unwrap();
    let t: Vec<&str> = lines[k].split_whitespace().collect();
    assert_eq!(t[0], "0");
    lines[k] = format!("0 {}x xlo xhi", t[1]);
    fs::write(d.path().join("bad.data"), lines.join("\n") + "\n").unwrap();
    input_error(
        d.path(),
        &["eval", "bad.data"],
        &[&format!("bad.data:{}:", k + 1)],
    );
}

#[test]
fn absurd_atom_count_is_an_input_error() {
    let d = tmp();
    let good = read(prepare(d.path(), 64, 0.9, 1, "good.data"));
    for (name, count) in [
        ("huge.data", "100000000000000000000"),
        ("big.data", "1000000000000"),
    ] {
        let text = good.replacen("64 atoms", &format!("{count} atoms"), 1);
        fs::write(d.path().join(name), text).unwrap();
        input_error(d.path(), &["eval", name], &[name]);
    }
}

#[test]
fn negative_flag_values_are_parsed_as_values() {
    let d = tmp();
    input_error(
        d.path(),
        &["aqs", "--n", "64", "--phi", "-1", "--out", "run"],
        &["phi"],
    );
    input_error(
        d.path(),
        &["aqs", "--n", "64", "--dgamma", "-1e-5", "--out", "run"],
        &["dgamma"],
    );
}

#[test]
fn io_errors_are_not_repeated() {
    let d = tmp();
    let err = input_error(d.path(), &["eval", "missing.data"], &["missing.data"]);
    assert_eq!(err.matches("os error 2").count(), 1, "{err}");
}

// ---------------------------------------------------------------------------------------------
// 2. eval

#[test]
fn eval_json_forces_and_rattlers() {
    let d = tmp();
    let p = d.path();
    // near jamming: this configuration has a few rattlers
    prepare(p, 100, 0.85, 3, "init.data");
    let out = ok(
        p,
        &[
            "eval",
            "init.data",
            "--json",
            "--forces",
            "forces.txt",
            "--rattlers",
            "rattlers.txt",
        ],
    );
    let text = stdout(&out);
    assert_eq!(text.lines().count(), 1);
    let m: serde_json::Map<String, serde_json::Value> =
        serde_json::from_str(&text).expect("a JSON object");
    for k in [
        "energy",
        "pressure",
        "pxx",
        "pyy",
        "pxy",
        "shear_stress",
        "contacts",
        "z",
        "z_nr",
        "rattlers",
    ] {
        assert!(m.contains_key(k), "eval --json lacks {k}: {text}");
    }
    for (k, v) in &m {
        assert!(v.is_number(), "eval --json is flat: {k} = {v}");
    }
    let n = 100.0;
    assert_eq!(num(&m, "n"), n);
    assert!(num(&m, "energy") > 0.0 && num(&m, "pressure") > 0.0);
    assert_eq!(num(&m, "pxy"), -num(&m, "shear_stress"));
    let p_mean = 0.5 * (num(&m, "pxx") + num(&m, "pyy"));
    assert!((num(&m, "pressure") - p_mean).abs() <= 1e-14 * p_mean.abs().max(1.0));
    let contacts = m["contacts"].as_u64().expect("contacts is an integer");
    let rattlers = m["rattlers"].as_u64().expect("rattlers is an integer");
    assert!((num(&m, "z") - 2.0 * contacts as f64 / n).abs() < 1e-12);
    assert!(rattlers > 0, "this state was chosen to have rattlers");
    // the Hessian response of a minimum: 0 < G < G_Born, a positive softest mode
    let (g, born) = (num(&m, "shear_modulus"), num(&m, "born_modulus"));
    assert!(0.0 < g && g < born, "G = {g}, G_Born = {born}");
    assert!(num(&m, "lowest_eigenvalue") > 0.0);

    // forces: N lines `id fx fy` (comments allowed), ids 1..=N in order, |F|_2 <= 1e-12
    let forces = read(p.join("forces.txt"));
    let rows: Vec<&str> = forces
        .lines()
        .filter(|l| !l.trim_start().starts_with('#'))
        .collect();
    assert_eq!(rows.len(), 100);
    let mut f2 = 0.0;
    for (i, r) in rows.iter().enumerate() {
        let t: Vec<&str> = r.split_whitespace().collect();
        assert_eq!(t.len(), 3, "{r}");
        assert_eq!(t[0].parse::<usize>().unwrap(), i + 1);
        let (fx, fy): (f64, f64) = (t[1].parse().unwrap(), t[2].parse().unwrap());
        f2 += fx * fx + fy * fy;
    }
    let fnorm = f2.sqrt();
    assert!(fnorm <= 1e-12, "a prepared minimum has |F|_2 = {fnorm:e}");
    if let Some(v) = m.get("force_norm") {
        let reported = v.as_f64().unwrap();
        assert!(reported <= 1e-12);
        assert!(
            (reported - fnorm).abs() <= 1e-6 * reported.max(1e-300),
            "{reported} vs {fnorm}"
        );
    }

    // rattlers: one id per line, ascending, within 1..=N, as many as reported
    let ids: Vec<usize> = read(p.join("rattlers.txt"))
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.trim().parse().unwrap())
        .collect();
    assert_eq!(ids.len() as u64, rattlers);
    assert!(
        ids.windows(2).all(|w| w[0] < w[1]) && ids.iter().all(|&i| (1..=100).contains(&i)),
        "{ids:?}"
    );

    // the plain-text report carries the same keys
    let plain = stdout(&ok(p, &["eval", "init.data"]));
    for k in m.keys() {
        assert!(
            plain
                .lines()
                .any(|l| l.split_whitespace().next() == Some(k)),
            "plain output lacks {k}:\n{plain}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// 3. the AQS run directory

#[test]
fn aqs_run_directory_layout_and_spec_reproduction() {
    let d = tmp();
    let p = d.path();
    let (n, steps) = (100usize, 40u64);
    ok(
        p,
        &[
            "aqs",
            "--n",
            "100",
            "--phi",
            "0.9",
            "--seed",
            "5",
            "--steps",
            "40",
            "--checkpoint-every",
            "10",
            "--dump-every",
            "7",
            "--snapshot-every",
            "5",
            "--out",
            "run",
            "--quiet",
        ],
    );
    let run = p.join("run");
    for f in [
        "run.toml",
        "observables.csv",
        "events.csv",
        "snapshots/index.csv",
        "trajectory.lammpstrj",
        "final.data",
        "initial.data",
        "checkpoint.bin",
    ] {
        assert!(
            run.join(f).is_file(),
            "run directory lacks {f}: {:?}",
            entries(&run)
        );
    }

    // run.toml: the resolved spec
    let spec = read(run.join("run.toml"));
    for s in [
        "[system]",
        "n = 100",
        "phi = 0.9",
        "seed = 5",
        "[aqs]",
        "steps = 40",
        "[output]",
        "checkpoint_every = 10",
        "dump_every = 7",
        "snapshot_every = 5",
    ] {
        assert!(
            spec.lines().any(|l| l.trim() == s),
            "run.toml lacks `{s}`:\n{spec}"
        );
    }

    // observables.csv
    let (header, rows) = csv_rows(&run.join("observables.csv"));
    assert_eq!(header, OBS_HEADER);
    assert_eq!(rows.len() as u64, steps + 1);
    let mut last_strain = -1.0;
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r.len(), 18, "row {i}: {r:?}");
        assert_eq!(
            r[0].parse::<u64>().unwrap(),
            i as u64,
            "row {i} is step {i}"
        );
        let strain: f64 = r[1].parse().unwrap();
        assert!(strain > last_strain, "strain increases: {r:?}");
        last_strain = strain;
        // every column finite, except lowest_eigenvalue: off by default, so NaN
        for (c, v) in r.iter().enumerate().take(17) {
            assert!(
                v.parse::<f64>().is_ok_and(f64::is_finite),
                "row {i} column {c} = {v:?}"
            );
        }
        assert_eq!(r[17], "NaN", "lowest_eigenvalue is off by default");
        let (born, g): (f64, f64) = (r[15].parse().unwrap(), r[16].parse().unwrap());
        assert!(0.0 < g && g < born, "0 < G < G_Born: {r:?}");
        assert!(r[14] == "0" || r[14] == "1", "converged is 0/1: {r:?}");
        assert_eq!(
            r[7].parse::<usize>().unwrap() as f64 * 2.0 / n as f64,
            r[8].parse::<f64>().unwrap()
        );
    }
    assert_eq!(rows[0][1], "0", "row 0 has strain 0");
    assert!((last_strain - steps as f64 * 5e-5).abs() < 1e-12);

    // events.csv
    let (header, events) = csv_rows(&run.join("events.csv"));
    assert_eq!(header, EVENTS_HEADER);
    for e in &events {
        assert_eq!(e.len(), 8, "{e:?}");
        let step: u64 = e[0].parse().unwrap();
        assert!((1..=steps).contains(&step));
        // an event dissipates; it drops the stress unless marked stress-raising
        assert!(e[4].parse::<f64>().unwrap() > 0.0, "{e:?}");
        assert_eq!(e[2].parse::<f64>().unwrap() > 0.0, e[5] == "0", "{e:?}");
        assert!(e[6].parse::<f64>().unwrap() > 0.0, "{e:?}");
        assert!(e[7].parse::<usize>().unwrap() <= n);
        assert_eq!(
            e[1], rows[step as usize][1],
            "event strain is that step's strain"
        );
    }

    // snapshots: index.csv and one (N, 2) float64 NPY per 5 steps
    let (header, index) = csv_rows(&run.join("snapshots/index.csv"));
    assert_eq!(header, "step,strain,file");
    let want_steps: Vec<u64> = (0..=steps).step_by(5).collect();
    assert_eq!(
        index
            .iter()
            .map(|r| r[0].parse::<u64>().unwrap())
            .collect::<Vec<_>>(),
        want_steps
    );
    let mut npys: Vec<String> = entries(&run.join("snapshots"))
        .into_iter()
        .filter(|f| f.ends_with(".npy"))
        .collect();
    npys.sort();
    let mut listed: Vec<String> = index.iter().map(|r| r[2].clone()).collect();
    listed.sort();
    assert_eq!(
        npys, listed,
        "every snapshot is indexed and every index row has its file"
    );
    for r in &index {
        assert_eq!(
            r[1],
            rows[r[0].parse::<usize>().unwrap()][1],
            "snapshot strain matches observables"
        );
        let npy = read_npy(&run.join("snapshots").join(&r[2]));
        assert_eq!(npy.shape, vec![n, 2], "{}: header {}", r[2], npy.header);
        assert!(
            npy.header.contains("'descr': '<f8'") && npy.header.contains("'fortran_order': False"),
            "{}",
            npy.header
        );
        assert_eq!(npy.data.len(), n * 2 * 8);
    }

    // trajectory.lammpstrj: one frame per 7 steps
    let traj = read(run.join("trajectory.lammpstrj"));
    let lines: Vec<&str> = traj.lines().collect();
    let frames: Vec<usize> = lines
        .iter()
        .enumerate()
        .filter(|(_, l)| **l == "ITEM: TIMESTEP")
        .map(|(i, _)| i)
        .collect();
    let want_frames: Vec<u64> = (0..=steps).step_by(7).collect();
    assert_eq!(frames.len(), want_frames.len());
    assert_eq!(
        lines.len(),
        frames.len() * (9 + n),
        "every frame is 9 lines + N atoms"
    );
    for (f, &at) in frames.iter().enumerate() {
        assert_eq!(lines[at + 1].parse::<u64>().unwrap(), want_frames[f]);
        assert_eq!(lines[at + 2], "ITEM: NUMBER OF ATOMS");
        assert_eq!(lines[at + 3].parse::<usize>().unwrap(), n);
        assert_eq!(lines[at + 4], "ITEM: BOX BOUNDS xy xz yz pp pp pp");
        for b in 5..8 {
            assert_eq!(
                lines[at + b]
                    .split_whitespace()
                    .filter_map(|x| x.parse::<f64>().ok())
                    .count(),
                3,
                "{}",
                lines[at + b]
            );
        }
        assert_eq!(lines[at + 8], "ITEM: ATOMS id type x y z radius");
        for (k, a) in lines[at + 9..at + 9 + n].iter().enumerate() {
            let t: Vec<&str> = a.split_whitespace().collect();
            assert_eq!(t.len(), 6, "{a}");
            assert_eq!(t[0].parse::<usize>().unwrap(), k + 1);
            assert!(t[1] == "1" || t[1] == "2");
        }
    }

    // checkpoint.bin
    let ck = fs::read(run.join("checkpoint.bin")).unwrap();
    assert!(ck.starts_with(b"JAMFLOW"), "checkpoint magic");

    // initial.data and final.data are readable by eval and match the first and last rows
    let ini = eval_json(&run, "initial.data");
    let fin = eval_json(&run, "final.data");
    assert_eq!(num(&ini, "n"), n as f64);
    assert_eq!(num(&fin, "n"), n as f64);
    let close = |a: f64, b: &str| {
        let b: f64 = b.parse().unwrap();
        (a - b).abs() <= 1e-9 * b.abs().max(1e-12)
    };
    assert!(
        close(num(&ini, "energy"), &rows[0][2]),
        "initial energy {} vs {}",
        num(&ini, "energy"),
        rows[0][2]
    );
    assert!(
        close(num(&fin, "energy"), &rows[steps as usize][2]),
        "final energy {} vs {}",
        num(&fin, "energy"),
        rows[steps as usize][2]
    );
    let s_last: f64 = rows[steps as usize][4].parse().unwrap();
    assert!(
        (num(&fin, "shear_stress") - s_last).abs() < 1e-12,
        "final stress {} vs {s_last}",
        num(&fin, "shear_stress")
    );
    assert!(
        (num(&fin, "tilt") - last_strain).abs() < 1e-12,
        "no flip at this strain: tilt == strain"
    );
    assert!(read(run.join("final.data"))
        .lines()
        .next()
        .unwrap()
        .contains("cumulative strain"));

    // the written run.toml reproduces the run bit for bit
    ok(
        p,
        &["aqs", "--spec", "run/run.toml", "--out", "again", "--quiet"],
    );
    let again = p.join("again");
    for f in [
        "observables.csv",
        "events.csv",
        "snapshots/index.csv",
        "trajectory.lammpstrj",
        "final.data",
        "initial.data",
        "run.toml",
    ] {
        assert!(
            fs::read(run.join(f)).unwrap() == fs::read(again.join(f)).unwrap(),
            "{f} differs after --spec run/run.toml"
        );
    }
    for f in &npys {
        assert!(
            fs::read(run.join("snapshots").join(f)).unwrap()
                == fs::read(again.join("snapshots").join(f)).unwrap(),
            "{f} differs"
        );
    }
}

#[test]
fn aqs_from_a_config_file_records_it_in_the_spec() {
    let d = tmp();
    let p = d.path();
    prepare(p, 64, 0.9, 4, "init.data");
    ok(
        p,
        &[
            "aqs",
            "--config",
            "init.data",
            "--steps",
            "5",
            "--out",
            "run",
            "--quiet",
        ],
    );
    let spec = read(p.join("run/run.toml"));
    // the path is recorded absolute, so that the spec works from any directory
    let abs = std::fs::canonicalize(p.join("init.data")).unwrap();
    assert!(
        spec.contains(&format!("config = \"{}\"", abs.display())),
        "{spec}"
    );
    let (_, rows) = csv_rows(&p.join("run/observables.csv"));
    assert_eq!(rows.len(), 6);
    // the data file is already a minimum at ftol: step 0 reproduces its energy
    let m = eval_json(p, "init.data");
    let e0: f64 = rows[0][2].parse().unwrap();
    assert!((num(&m, "energy") - e0).abs() <= 1e-9 * e0);
    ok(
        p,
        &["aqs", "--spec", "run/run.toml", "--out", "again", "--quiet"],
    );
    assert_eq!(
        fs::read(p.join("run/observables.csv")).unwrap(),
        fs::read(p.join("again/observables.csv")).unwrap()
    );
}

#[test]
fn resume_refuses_a_corrupt_checkpoint_without_touching_the_run() {
    let d = tmp();
    let p = d.path();
    ok(
        p,
        &[
            "aqs", "--n", "64", "--phi", "0.9", "--steps", "4", "--out", "run", "--quiet",
        ],
    );
    fs::write(p.join("run/checkpoint.bin"), b"garbage").unwrap();
    let before = tree(&p.join("run"));
    input_error(p, &["aqs", "--resume", "run", "--quiet"], &["checkpoint"]);
    assert_eq!(tree(&p.join("run")), before);

    // a table shorter than the checkpoint recorded
    ok(
        p,
        &[
            "aqs", "--n", "64", "--phi", "0.9", "--steps", "4", "--out", "run2", "--quiet",
        ],
    );
    let obs = p.join("run2/observables.csv");
    let text = read(&obs);
    fs::write(&obs, &text[..text.len() / 2]).unwrap();
    let before = tree(&p.join("run2"));
    input_error(
        p,
        &["aqs", "--resume", "run2", "--quiet"],
        &["observables.csv", "shorter"],
    );
    assert_eq!(tree(&p.join("run2")), before);
}

// ---------------------------------------------------------------------------------------------
// 4. SIGKILL and resume

const KILL_ARGS: &[&str] = &[
    "aqs",
    "--n",
    "200",
    "--phi",
    "0.9",
    "--seed",
    "3",
    "--steps",
    "300",
    "--checkpoint-every",
    "7",
    "--snapshot-every",
    "5",
    "--dump-every",
    "11",
    "--quiet",
    "--out",
];

fn assert_same_run(a: &Path, b: &Path) {
    for f in [
        "observables.csv",
        "events.csv",
        "snapshots/index.csv",
        "trajectory.lammpstrj",
        "final.data",
        "initial.data",
        "run.toml",
        "checkpoint.bin",
    ] {
        let (x, y) = (fs::read(a.join(f)).unwrap(), fs::read(b.join(f)).unwrap());
        assert!(
            x == y,
            "{f} differs between {} and {} ({} vs {} bytes)",
            a.display(),
            b.display(),
            x.len(),
            y.len()
        );
    }
    let npy = |d: &Path| -> Vec<String> {
        entries(&d.join("snapshots"))
            .into_iter()
            .filter(|f| f.ends_with(".npy"))
            .collect()
    };
    let names = npy(a);
    assert_eq!(names, npy(b), "the same snapshot files");
    assert_eq!(names.len(), 61);
    for f in &names {
        assert!(
            fs::read(a.join("snapshots").join(f)).unwrap()
                == fs::read(b.join("snapshots").join(f)).unwrap(),
            "snapshot {f} differs"
        );
    }
}

#[test]
fn sigkill_and_resume_is_bit_identical() {
    let d = tmp();
    let p = d.path();
    ok(p, &[KILL_ARGS, &["A"]].concat());
    assert_eq!(count_lines(&p.join("A/observables.csv")), 302);

    // kill once past step 100, resume, kill again past step 200, resume to the end
    let obs = p.join("B/observables.csv");
    let killed = start_and_kill(p, &[KILL_ARGS, &["B"]].concat(), &obs, 101);
    assert!(
        killed,
        "the reference run takes ~1 s; the first kill should land before it ends"
    );
    assert!(count_lines(&obs) < 302, "killed before the end");
    assert!(
        !p.join("B/final.data").exists(),
        "a killed run has no final.data"
    );
    assert!(p.join("B/checkpoint.bin").exists());
    let killed_again = start_and_kill(p, &["aqs", "--resume", "B", "--quiet"], &obs, 201);
    if killed_again {
        assert!(!p.join("B/final.data").exists());
    } else {
        eprintln!("note: the resumed run finished before the second kill");
    }
    ok(p, &["aqs", "--resume", "B", "--quiet"]);
    assert_same_run(&p.join("A"), &p.join("B"));

    // resuming a finished run changes nothing
    let before = tree(&p.join("B"));
    ok(p, &["aqs", "--resume", "B", "--quiet"]);
    assert_eq!(tree(&p.join("B")), before);
}

/// SIGTERM (Slurm's time limit, `timeout`) and SIGINT (Ctrl-C) stop a run at its next step
/// boundary with a checkpoint there: exit 75, a message naming the step and the command that
/// continues it, every table cut at that step, no final.data. That command resumes it to the
/// bits of an uninterrupted run.
#[test]
fn sigterm_and_sigint_stop_at_a_checkpoint_and_resume_to_the_same_bits() {
    use crate::util::{exe, signal_when, Kill};
    let d = tmp();
    let p = d.path();
    ok(p, &[KILL_ARGS, &["A"]].concat());
    for (signal, out) in [("TERM", "B"), ("INT", "C")] {
        let obs = p.join(out).join("observables.csv");
        let mut cmd = std::process::Command::new(exe());
        cmd.args([KILL_ARGS, &[out]].concat()).current_dir(p);
        let (status, err) = signal_when(cmd, Kill::Process, signal, || count_lines(&obs) > 51)
            .expect("the reference run takes ~1 s; the signal should land before it ends");
        assert_eq!(status.code(), Some(75), "SIG{signal}: {status}, {err}");
        let rows = count_lines(&obs);
        let at = format!("at step {} of 300", rows - 2);
        assert!(
            err.contains(&format!("stopped by SIG{signal} {at}, checkpoint written"))
                && err.contains(&format!("`jamflow aqs --resume {out}` continues it"))
                && !err.contains("error"),
            "SIG{signal}: {err}"
        );
        assert!((52..302).contains(&rows), "{rows} rows");
        assert!(!p.join(out).join("final.data").exists());
        ok(p, &["aqs", "--resume", out, "--quiet"]);
        assert_same_run(&p.join("A"), &p.join(out));
    }
}

#[test]
fn located_events_change_no_bit_of_the_run_and_resume_to_the_same_bits() {
    let d = tmp();
    let p = d.path();
    let args = |out: &'static str, locate: bool| {
        let mut a: Vec<&str> = [KILL_ARGS, &[out]].concat();
        if locate {
            a.push("--locate-events");
        }
        a
    };
    ok(p, &args("plain", false));
    ok(p, &args("A", true));
    for f in ["observables.csv", "events.csv", "final.data"] {
        assert!(
            fs::read(p.join("plain").join(f)).unwrap() == fs::read(p.join("A").join(f)).unwrap(),
            "{f}: location changed the run"
        );
    }
    assert!(!p.join("plain/instabilities.csv").exists());
    let (_, events) = csv_rows(&p.join("A/events.csv"));
    let (head, rows) = csv_rows(&p.join("A/instabilities.csv"));
    assert!(
        head.starts_with("step,located,strain_before,stress_before"),
        "{head}"
    );
    assert!(!events.is_empty(), "the run crosses events");
    let steps = |r: &[Vec<String>]| r.iter().map(|r| r[0].clone()).collect::<Vec<_>>();
    assert_eq!(steps(&rows), steps(&events), "one row per event, by step");
    assert!(rows.iter().any(|r| r[1] == "1"), "some events located");

    // killed mid-run and resumed: the same table, bit for bit
    let obs = p.join("B/observables.csv");
    let killed = start_and_kill(p, &args("B", true), &obs, 101);
    assert!(killed, "the kill should land before the run ends");
    ok(p, &["aqs", "--resume", "B", "--quiet"]);
    for f in [
        "observables.csv",
        "events.csv",
        "instabilities.csv",
        "checkpoint.bin",
    ] {
        assert!(
            fs::read(p.join("A").join(f)).unwrap() == fs::read(p.join("B").join(f)).unwrap(),
            "{f} differs after the resume"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// 5. determinism

#[test]
fn runs_are_deterministic_across_invocations_and_thread_counts() {
    let d = tmp();
    let p = d.path();
    let args = [
        "aqs",
        "--n",
        "144",
        "--phi",
        "0.88",
        "--seed",
        "9",
        "--steps",
        "60",
        "--snapshot-every",
        "20",
        "--dump-every",
        "30",
        "--quiet",
        "--out",
    ];
    let run = |out: &str, threads: Option<&str>| {
        let mut c = jamflow(p);
        c.args(args).arg(out);
        match threads {
            Some(t) => c.env("RAYON_NUM_THREADS", t),
            None => c.env_remove("RAYON_NUM_THREADS"),
        };
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
    };
    run("default1", None);
    run("default2", None);
    run("t1", Some("1"));
    run("t2", Some("2"));
    let files = [
        "observables.csv",
        "events.csv",
        "snapshots/index.csv",
        "trajectory.lammpstrj",
        "final.data",
        "checkpoint.bin",
        "snapshots/pos_00000060.npy",
    ];
    for f in files {
        let a = fs::read(p.join("default1").join(f)).unwrap();
        for other in ["default2", "t1", "t2"] {
            assert!(
                a == fs::read(p.join(other).join(f)).unwrap(),
                "{f} differs between default1 and {other}"
            );
        }
    }
    // and for the FIRE minimizer
    let fire = [
        "aqs",
        "--n",
        "64",
        "--phi",
        "0.9",
        "--seed",
        "2",
        "--steps",
        "10",
        "--minimizer",
        "fire",
        "--quiet",
        "--out",
    ];
    ok(p, &[&fire[..], &["f1"]].concat());
    ok(p, &[&fire[..], &["f2"]].concat());
    assert_eq!(
        read(p.join("f1/observables.csv")),
        read(p.join("f2/observables.csv"))
    );
    assert!(read(p.join("f1/run.toml")).contains("minimizer = \"fire\""));
}

#[test]
fn prepare_is_deterministic_and_its_minimum_is_converged() {
    let d = tmp();
    let p = d.path();
    prepare(p, 64, 0.9, 7, "a.data");
    prepare(p, 64, 0.9, 7, "b.data");
    prepare(p, 64, 0.9, 8, "c.data");
    assert_eq!(read(p.join("a.data")), read(p.join("b.data")));
    assert_ne!(
        read(p.join("a.data")),
        read(p.join("c.data")),
        "the seed matters"
    );
    let m = eval_json(p, "a.data");
    assert!(num(&m, "force_norm") <= 1e-12);
    assert!((num(&m, "phi") - 0.9).abs() < 1e-12);
}

// ---------------------------------------------------------------------------------------------
// 6. --help

#[test]
fn help_documents_every_flag() {
    let d = tmp();
    let cases: &[(&[&str], &[&str])] = &[
        (&["--help"], &["prepare", "aqs", "eval"]),
        (
            &["prepare", "--help"],
            &["--n", "--phi", "--seed", "--minimizer", "--ftol", "--out"],
        ),
        (
            &["aqs", "--help"],
            &[
                "--spec",
                "--resume",
                "--config",
                "--n",
                "--phi",
                "--seed",
                "--steps",
                "--dgamma",
                "--ftol",
                "--minimizer",
                "--checkpoint-every",
                "--dump-every",
                "--snapshot-every",
                "--out",
                "--force",
                "--quiet",
            ],
        ),
        (
            &["eval", "--help"],
            &["--json", "--forces", "--rattlers", "<DATA>"],
        ),
    ];
    for (args, flags) in cases {
        let out = ok(d.path(), args);
        let text = stdout(&out);
        for f in *flags {
            assert!(
                text.contains(f),
                "`jamflow {}` does not document {f}:\n{text}",
                args.join(" ")
            );
        }
    }
    assert!(stdout(&ok(d.path(), &["--version"])).contains(env!("CARGO_PKG_VERSION")));
    // no subcommand: a usage error
    let out = jamflow(d.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}
