//! Command-line tests of `jamflow md`: bad input (exit code 2, the field / file / line named,
//! nothing written), the run-directory layout and columns, snapshots readable by the chi4
//! analysis, and a bit-identical resume after SIGKILL.

use crate::util::{count_lines, input_error, ok, start_and_kill, tmp};
use std::fs;

/// A small walled system: 120 mobile discs in a gap of 12 d.
const SPEC: &str = "[system]\nn = 120\nphi = 0.9\nseed = 4\n\n[md]\nstrain_rate = 1e-2\nsteps = 30000\n\n[walls]\ngap = 12.0\nthickness = 3.0\n\n[minimize]\nftol = 1e-10\n\n[output]\nsample_every = 100\nsnapshot_every = 500\ncheckpoint_every = 1000\nprofile_bins = 6\n";

#[test]
fn bad_input_is_named_and_writes_nothing() {
    let d = tmp();
    let p = d.path();
    input_error(
        p,
        &["md", "--strain-rate", "0.5", "--out", "r"],
        &["md.strain_rate", "0.5"],
    );
    input_error(
        p,
        &["md", "--dt", "1.0", "--out", "r"],
        &["md.dt", "t_c/10"],
    );
    input_error(p, &["md", "--mass", "-1", "--out", "r"], &["md.mass"]);
    input_error(p, &["md", "--n", "7", "--out", "r"], &["system.n"]);
    input_error(
        p,
        &[
            "md",
            "--sample-every",
            "30",
            "--checkpoint-every",
            "100",
            "--out",
            "r",
        ],
        &["output.checkpoint_every"],
    );
    fs::write(p.join("bad.toml"), "[md]\nstrain_rate = 1e-3\ndampin = 2\n").unwrap();
    input_error(
        p,
        &["md", "--spec", "bad.toml", "--out", "r"],
        &["bad.toml", "dampin", "line 3"],
    );
    fs::write(p.join("bad2.toml"), "[walls]\ngap = 2.0\n").unwrap();
    input_error(
        p,
        &["md", "--spec", "bad2.toml", "--out", "r"],
        &["walls.gap"],
    );
    input_error(p, &["md", "--resume", "nowhere"], &["nowhere"]);
    assert!(!p.join("r").exists(), "nothing written on bad input");
}

#[test]
fn run_directory_has_the_aqs_shape_and_the_md_columns() {
    let d = tmp();
    let p = d.path();
    let spec = SPEC.replace("steps = 30000", "steps = 1000");
    fs::write(p.join("s.toml"), spec).unwrap();
    ok(p, &["md", "--spec", "s.toml", "--quiet", "--out", "r"]);
    let r = p.join("r");
    for f in [
        "run.toml",
        "observables.csv",
        "profile.csv",
        "snapshots/index.csv",
        "checkpoint.bin",
        "initial.data",
        "final.data",
    ] {
        assert!(r.join(f).exists(), "{f}");
    }
    let obs = fs::read_to_string(r.join("observables.csv")).unwrap();
    assert_eq!(
        obs.lines().next().unwrap(),
        jamflow::run::columns::MD_OBSERVABLES.header()
    );
    assert_eq!(
        obs.lines().count(),
        1 + 11,
        "step 0 and one row per 100 steps"
    );
    assert_eq!(count_lines(&r.join("profile.csv")), 1 + 11 * 6);
    // snapshots: step 0, 500, 1000 of the 120 mobile discs, (N, 2) float64
    let idx = fs::read_to_string(r.join("snapshots/index.csv")).unwrap();
    assert_eq!(idx.lines().collect::<Vec<_>>()[0], "step,strain,file");
    assert_eq!(idx.lines().count(), 4);
    let npy = fs::read(r.join("snapshots/pos_00000500.npy")).unwrap();
    assert_eq!(npy.len() % 16, 0);
    let hdr = String::from_utf8_lossy(&npy[..128]);
    assert!(hdr.contains("(120, 2") && hdr.contains("<f8"), "{hdr}");
    // the data file carries walls as types 3-6 and velocities
    let data = fs::read_to_string(r.join("initial.data")).unwrap();
    assert!(data.contains("6 atom types") && data.contains("Velocities"));
    assert!(data.contains("Atoms # sphere") && !data.contains("xy xz yz"));
    // the resolved spec records the default timestep t_c / 50 = pi / 100
    let toml = fs::read_to_string(r.join("run.toml")).unwrap();
    assert!(toml.contains("dt = 0.031415926535897934"), "{toml}");
    // rerunning the resolved spec reproduces the run bit for bit
    ok(p, &["md", "--spec", "r/run.toml", "--quiet", "--out", "r2"]);
    for f in ["observables.csv", "profile.csv", "final.data"] {
        assert!(
            fs::read(r.join(f)).unwrap() == fs::read(p.join("r2").join(f)).unwrap(),
            "{f}"
        );
    }
}

#[test]
fn sigkill_and_resume_is_bit_identical() {
    let d = tmp();
    let p = d.path();
    fs::write(p.join("s.toml"), SPEC).unwrap();
    ok(p, &["md", "--spec", "s.toml", "--quiet", "--out", "A"]);
    let obs = p.join("B/observables.csv");
    let killed = start_and_kill(
        p,
        &["md", "--spec", "s.toml", "--quiet", "--out", "B"],
        &obs,
        25,
    );
    assert!(
        killed,
        "the run takes about a second; the kill should land before its end"
    );
    assert!(!p.join("B/final.data").exists());
    ok(p, &["md", "--resume", "B", "--quiet"]);
    for f in [
        "observables.csv",
        "profile.csv",
        "snapshots/index.csv",
        "final.data",
        "initial.data",
        "run.toml",
        "checkpoint.bin",
    ] {
        assert!(
            fs::read(p.join("A").join(f)).unwrap() == fs::read(p.join("B").join(f)).unwrap(),
            "{f} differs"
        );
    }
    for e in fs::read_dir(p.join("A/snapshots")).unwrap() {
        let name = e.unwrap().file_name();
        let a = fs::read(p.join("A/snapshots").join(&name)).unwrap();
        let b = fs::read(p.join("B/snapshots").join(&name)).unwrap();
        assert!(a == b, "{name:?}");
    }
    assert_eq!(count_lines(&p.join("A/snapshots/index.csv")), 1 + 61);
}
