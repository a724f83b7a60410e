//! Sweeps: `jamflow sweep init | run | status | slurm`, `jamflow run DIR`, row's workflow,
//! and `export-lammps` with the import of a real LAMMPS run.
//!
//! Every AQS job is N = 64 with a few dozen AQS steps (about 10 ms a step), every MD job
//! N = 120 for 20000 timesteps (about half a second), so the file runs in seconds. Tests
//! that need an outside program (signac's Python, row, LAMMPS) are ignored; the LAMMPS one
//! runs in CI by name once `.venv` exists.

use crate::util::{
    count_lines, exe, jamflow, kill_when, ok, read, start_and_kill, stderr, tmp, Kill,
};
use std::fs;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const SPEC: &str = "[grid]
protocol = \"aqs\"
n = 64
phi = [0.86, 0.9]
seed = [1, 2]
[base.aqs]
steps = 30
[base.output]
checkpoint_every = 10
dump_every = 0
snapshot_every = 10
";

/// A workspace `ws` in `dir` made from `spec`.
fn init(dir: &Path, spec: &str) -> PathBuf {
    fs::write(dir.join("spec.toml"), spec).unwrap();
    ok(dir, &["sweep", "init", "spec.toml", "--workspace", "ws"]);
    dir.join("ws")
}

fn job_dirs(ws: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = fs::read_dir(ws.join("workspace"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    v.sort();
    v
}

fn status(dir: &Path) -> String {
    String::from_utf8(ok(dir, &["sweep", "status", "ws"]).stdout).unwrap()
}

/// The ids of the jobs the status table shows in `state`.
fn ids_in(table: &str, state: &str) -> Vec<String> {
    table
        .lines()
        .skip(1)
        .filter(|l| l.split_whitespace().nth(6) == Some(state))
        .map(|l| l.split_whitespace().next().unwrap().to_string())
        .collect()
}

// -------------------------------------------------------------------------------------------

/// The same spec gives the same directories, byte for byte, and the ids are signac's: one
/// pinned id computed by signac 2.4.1 (all of them are re-hashed by signac itself in
/// `signac_rehashes_every_state_point`).
#[test]
fn init_is_stable_and_ids_are_signacs() {
    let (a, b) = (tmp(), tmp());
    let (wa, wb) = (init(a.path(), SPEC), init(b.path(), SPEC));
    let names = |ws: &Path| -> Vec<String> {
        job_dirs(ws)
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect()
    };
    assert_eq!(names(&wa).len(), 4);
    assert_eq!(names(&wa), names(&wb));
    for (x, y) in job_dirs(&wa).iter().zip(job_dirs(&wb)) {
        for f in ["signac_statepoint.json", "run.toml"] {
            assert_eq!(read(x.join(f)), read(y.join(f)), "{f}");
        }
    }
    // signac 2.4.1: open_job({"protocol": "aqs", "n": 64, "phi": 0.86, "seed": 1}).id
    let id = "6e99b0eeecdf7557ca3cda240713883b";
    assert!(names(&wa).contains(&id.to_string()));
    let sp: serde_json::Value = serde_json::from_str(&read(
        wa.join("workspace").join(id).join("signac_statepoint.json"),
    ))
    .unwrap();
    assert_eq!(
        sp,
        serde_json::json!({"protocol": "aqs", "n": 64, "phi": 0.86, "seed": 1})
    );
    let run: toml::Table =
        toml::from_str(&read(wa.join("workspace").join(id).join("run.toml"))).unwrap();
    assert_eq!(run["system"]["n"].as_integer(), Some(64));
    assert_eq!(run["aqs"]["steps"].as_integer(), Some(30));
}

/// signac itself opens the workspace, checks it, and finds every job under the id jamflow
/// gave it (SIGNAC_PYTHON names the Python, else python3).
#[test]
#[ignore = "needs a Python with signac (`pip install signac`; SIGNAC_PYTHON names it)"]
fn signac_rehashes_every_state_point() {
    let d = tmp();
    let ws = init(d.path(), SPEC);
    let names: Vec<String> = job_dirs(&ws)
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    let py = std::env::var("SIGNAC_PYTHON").unwrap_or_else(|_| "python3".into());
    let o = std::process::Command::new(&py)
        .arg("-c")
        .arg(
            "import signac, sys\np = signac.get_project(sys.argv[1])\np.check()\n\
             print(' '.join(sorted(j.id for j in p)))",
        )
        .arg(&ws)
        .output()
        .unwrap_or_else(|e| panic!("starting {py}: {e}"));
    assert!(
        o.status.success(),
        "{py} with signac: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let ids = String::from_utf8(o.stdout).unwrap();
    assert_eq!(ids.trim(), names.join(" "), "signac's ids");
}

/// Re-running init with more points adds only the new ones; a changed base spec for an
/// existing point is refused (exit 2, naming the key) and changes nothing.
#[test]
fn reinit_adds_only_new_points() {
    let d = tmp();
    let ws = init(d.path(), SPEC);
    let before = job_dirs(&ws);
    let marker = before[0].join("user-file");
    fs::write(&marker, "kept").unwrap();
    let mtime = fs::metadata(before[0].join("run.toml"))
        .unwrap()
        .modified()
        .unwrap();
    let more = SPEC.replace("seed = [1, 2]", "seed = [1, 2, 3]");
    fs::write(d.path().join("spec.toml"), &more).unwrap();
    let out = ok(
        d.path(),
        &["sweep", "init", "spec.toml", "--workspace", "ws"],
    );
    let msg = stderr(&out);
    assert!(msg.contains("2 jobs created, 4 existing kept"), "{msg}");
    let after = job_dirs(&ws);
    assert_eq!(after.len(), 6);
    assert!(before.iter().all(|p| after.contains(p)));
    assert_eq!(read(&marker), "kept");
    assert_eq!(
        fs::metadata(before[0].join("run.toml"))
            .unwrap()
            .modified()
            .unwrap(),
        mtime
    );

    fs::write(
        d.path().join("spec.toml"),
        more.replace("steps = 30", "steps = 31"),
    )
    .unwrap();
    let out = jamflow(d.path())
        .args(["sweep", "init", "spec.toml", "--workspace", "ws"])
        .output()
        .unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("aqs.steps") && err.contains("one state point is one run"),
        "{err}"
    );
    assert_eq!(job_dirs(&ws), after);
}

/// A job killed (SIGKILL) after a checkpoint resumes with `jamflow run DIR` and ends with the
/// same observables, bit for bit, as an uninterrupted run of the same job.
#[test]
fn run_resumes_after_sigkill() {
    let spec = SPEC
        .replace("phi = [0.86, 0.9]", "phi = 0.9")
        .replace("seed = [1, 2]", "seed = 1")
        .replace("steps = 30", "steps = 400");
    let (a, b) = (tmp(), tmp());
    let (wa, wb) = (init(a.path(), &spec), init(b.path(), &spec));
    let (ja, jb) = (job_dirs(&wa).remove(0), job_dirs(&wb).remove(0));
    ok(b.path(), &["run", jb.to_str().unwrap(), "--quiet"]);

    let mut killed = false;
    for _attempt in 0..3 {
        let args = ["run", ja.to_str().unwrap(), "--quiet"];
        if start_and_kill(a.path(), &args, &ja.join("observables.csv"), 50) {
            killed = true;
            break;
        }
        // finished before the kill: start over
        fs::remove_file(ja.join("done.json")).unwrap();
        fs::remove_file(ja.join("checkpoint.bin")).unwrap();
    }
    assert!(killed, "the job always finished before it could be killed");
    assert!(!ja.join("done.json").exists());
    // the times of the last two checkpoints, written before each
    let wall: serde_json::Value = serde_json::from_str(&read(ja.join("wall_time.json"))).unwrap();
    let before: Vec<f64> = wall["checkpoints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c[1].as_f64().unwrap())
        .collect();
    assert!(!before.is_empty() && before.len() <= 2, "{wall}");
    let t = status(a.path());
    assert_eq!(
        ids_in(&t, "pending").len(),
        1,
        "a killed job is pending again:\n{t}"
    );
    ok(a.path(), &["run", ja.to_str().unwrap(), "--quiet"]);
    let done: serde_json::Value = serde_json::from_str(&read(ja.join("done.json"))).unwrap();
    assert_eq!(done["resumed"], true);
    assert_eq!(done["steps"], 400);
    // wall time over every invocation: the killed one's up to the checkpoint resumed from
    // (one of the two wall_time.json holds) plus this one's, which starts after the job's
    // own clock; an uninterrupted job's total is within its one invocation
    let secs = |d: &serde_json::Value, k: &str| d[k].as_f64().unwrap_or_else(|| panic!("{k}: {d}"));
    let total = secs(&done, "seconds_total");
    let (lo, hi) = (
        before.iter().copied().fold(f64::INFINITY, f64::min),
        before.iter().copied().fold(0.0, f64::max),
    );
    assert!(
        total >= lo && total <= hi + secs(&done, "seconds"),
        "{total} against {before:?} and {done}"
    );
    let once: serde_json::Value = serde_json::from_str(&read(jb.join("done.json"))).unwrap();
    let t = secs(&once, "seconds_total");
    assert!(t > 0.0 && t <= secs(&once, "seconds"), "{once}");
    for f in [
        "observables.csv",
        "events.csv",
        "final.data",
        "snapshots/index.csv",
    ] {
        assert!(
            read(ja.join(f)) == read(jb.join(f)),
            "{f} differs after the resume"
        );
    }
    // a done job is left alone
    let out = ok(a.path(), &["run", ja.to_str().unwrap()]);
    assert!(stderr(&out).contains("done already"));
}

/// One job with a broken run.toml fails (error.txt, sweep exit 1); the others finish;
/// status counts 3 done and 1 failed; a second sweep leaves the failed job alone unless
/// --retry-failed.
#[test]
fn failing_job_leaves_the_others_done() {
    let d = tmp();
    let ws = init(d.path(), SPEC);
    let bad = job_dirs(&ws)[1].clone();
    let orig = read(bad.join("run.toml"));
    fs::write(bad.join("run.toml"), "[aqs]\nsteps = \"many\"\n").unwrap();
    let out = jamflow(d.path())
        .args(["sweep", "run", "ws", "--jobs", "2"])
        .output()
        .unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("1 jobs failed") && err.contains("ETA"),
        "{err}"
    );
    let e = read(bad.join("error.txt"));
    assert!(e.contains("run.toml") && e.contains("steps"), "{e}");
    let t = status(d.path());
    assert!(
        t.contains("4 jobs: 3 done, 0 running, 1 failed, 0 pending"),
        "{t}"
    );
    let bad_id = bad.file_name().unwrap().to_string_lossy().into_owned();
    assert_eq!(ids_in(&t, "failed"), vec![bad_id]);
    for j in job_dirs(&ws).iter().filter(|j| **j != bad) {
        assert!(j.join("done.json").exists());
        assert_eq!(read(j.join("observables.csv")).lines().count(), 32); // header, 0..=30
    }
    // nothing to run: the failed job is left alone
    let out = ok(d.path(), &["sweep", "run", "ws"]);
    assert!(stderr(&out).contains("0 jobs to run"));
    // fixed, and retried
    fs::write(bad.join("run.toml"), orig).unwrap();
    ok(
        d.path(),
        &["sweep", "run", "ws", "--retry-failed", "--quiet"],
    );
    assert!(status(d.path()).contains("4 jobs: 4 done, 0 running, 0 failed, 0 pending"));
    assert!(!bad.join("error.txt").exists());
}

/// Status tells the four states apart: a lock held by this process is "running" (and
/// `jamflow run` refuses that job), error.txt is "failed", done.json is "done".
#[test]
fn status_counts_every_state() {
    let d = tmp();
    let ws = init(d.path(), SPEC);
    let j = job_dirs(&ws);
    ok(d.path(), &["run", j[0].to_str().unwrap(), "--quiet"]);
    fs::write(j[1].join("run.toml"), "[md]\n[aqs]\n").unwrap();
    let out = jamflow(d.path())
        .args(["run", j[1].to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let lock = fs::File::create(j[2].join("job.lock")).unwrap();
    lock.lock().unwrap();
    let t = status(d.path());
    assert!(
        t.contains("4 jobs: 1 done, 1 running, 1 failed, 1 pending"),
        "{t}"
    );
    assert!(t.contains("30/30") && t.contains("0/30"), "{t}");
    let out = jamflow(d.path())
        .args(["run", j[2].to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("holds job.lock"));
    drop(lock);
    assert!(status(d.path()).contains("1 done, 0 running, 1 failed, 2 pending"));
}

/// The Slurm script passes `bash -n`, has one array task per pending job, and task k runs
/// `jamflow run` on the k-th pending job.
#[test]
fn slurm_script_has_one_task_per_pending_job() {
    let d = tmp();
    let ws = init(d.path(), SPEC);
    ok(
        d.path(),
        &["run", job_dirs(&ws)[0].to_str().unwrap(), "--quiet"],
    );
    ok(
        d.path(),
        &[
            "sweep",
            "slurm",
            "ws",
            "--time",
            "01:00:00",
            "--max-running",
            "2",
        ],
    );
    let script = ws.join("sweep.sbatch");
    let text = read(&script);
    let n = std::process::Command::new("bash")
        .arg("-n")
        .arg(&script)
        .status()
        .unwrap();
    assert!(n.success(), "bash -n failed on\n{text}");
    assert!(text.contains("#SBATCH --array=0-2%2\n"), "{text}");
    assert!(text.contains("#SBATCH --time=01:00:00\n"));
    // the exec'd job gets SIGTERM before the limit, and stops checkpointed
    assert!(text.contains("#SBATCH --signal=B:TERM@120\n"), "{text}");
    let pending = ids_in(&status(d.path()), "pending");
    assert_eq!(pending.len(), 3);
    for id in &pending {
        assert_eq!(text.matches(id.as_str()).count(), 1, "{id}");
    }
    for (k, id) in pending.iter().enumerate() {
        let o = std::process::Command::new("bash")
            .arg(&script)
            .env("JAMFLOW", "echo")
            .env("SLURM_ARRAY_TASK_ID", k.to_string())
            .output()
            .unwrap();
        let line = String::from_utf8(o.stdout).unwrap();
        assert!(
            line.starts_with("run /") && line.trim_end().ends_with(&format!("/workspace/{id}")),
            "{line}"
        );
    }
    let out = jamflow(d.path())
        .args(["sweep", "slurm", "ws", "--time", "1h; rm -rf /"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// row reads the generated workflow.toml and the state points: it lists every directory
/// with its value, its dry-run script runs `jamflow run workspace/<id>`, and a finished job
/// (done.json) counts as completed.
#[test]
#[ignore = "needs row (`cargo install row`; ROW names another binary)"]
fn row_reads_the_workflow() {
    let row = std::env::var("ROW").unwrap_or_else(|_| "row".into());
    let d = tmp();
    let ws = init(d.path(), SPEC);
    let j = job_dirs(&ws);
    ok(d.path(), &["run", j[0].to_str().unwrap(), "--quiet"]);
    let rowc = |args: &[&str]| {
        let o = std::process::Command::new(&row)
            .args(args)
            .args(["--no-progress", "--color", "never"])
            .current_dir(&ws)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "row {args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        String::from_utf8(o.stdout).unwrap()
    };
    let s = rowc(&["show", "status"]);
    let line = s.lines().find(|l| l.starts_with("run ")).expect(&s);
    let nums: Vec<&str> = line.split_whitespace().collect();
    assert_eq!(
        &nums[1..4],
        &["1", "0", "3"],
        "completed, submitted, eligible:\n{s}"
    );
    let dirs = rowc(&["show", "directories", "--action", "run", "--value", "/phi"]);
    for p in &j {
        assert!(
            dirs.contains(p.file_name().unwrap().to_str().unwrap()),
            "{dirs}"
        );
    }
    assert!(dirs.contains("0.86") && dirs.contains("0.9"), "{dirs}");
    let script = rowc(&["submit", "--dry-run", "--cluster", "none"]);
    assert!(script.contains(" run workspace/$directory"), "{script}");
    for p in &j[1..] {
        assert!(
            script.contains(p.file_name().unwrap().to_str().unwrap()),
            "{script}"
        );
    }
    assert!(!script.contains(j[0].file_name().unwrap().to_str().unwrap()));
}

/// An MD grid: 120 mobile discs between walls 12 d apart, 20000 timesteps (about half a
/// second each), two strain rates.
const MD_SPEC: &str = "[grid]
protocol = \"md\"
n = 120
phi = 0.9
seed = 4
strain_rate = [1e-2, 3e-3]
[base.md]
steps = 20000
[base.walls]
gap = 12.0
thickness = 3.0
[base.minimize]
ftol = 1e-10
[base.md_output]
sample_every = 100
snapshot_every = 1000
checkpoint_every = 1000
profile_bins = 6
";

/// MD grids end to end: init writes one job per strain rate (the rate in the state point and
/// in run.toml's [md], the timestep resolved) and is stable; status and slurm count the
/// pending jobs and their timesteps; one job killed (SIGKILL) under `jamflow run DIR` is
/// pending again and `sweep run` resumes it, ending with every file equal, bit for bit, to an
/// uninterrupted sweep of the same spec; status then counts both done.
#[test]
fn md_grid_inits_runs_resumes_and_counts() {
    let (a, b) = (tmp(), tmp());
    let (wa, wb) = (init(a.path(), MD_SPEC), init(b.path(), MD_SPEC));
    let (ja, jb) = (job_dirs(&wa), job_dirs(&wb));
    assert_eq!(ja.len(), 2);
    let mut rates = Vec::new();
    for j in &ja {
        let sp: serde_json::Value =
            serde_json::from_str(&read(j.join("signac_statepoint.json"))).unwrap();
        assert_eq!(sp["protocol"], "md");
        assert_eq!(sp["n"], 120);
        let run: toml::Table = toml::from_str(&read(j.join("run.toml"))).unwrap();
        assert_eq!(
            run["md"]["strain_rate"].as_float(),
            sp["strain_rate"].as_f64()
        );
        assert_eq!(run["md"]["steps"].as_integer(), Some(20000));
        assert_eq!(
            run["md"]["dt"].as_float(),
            Some(std::f64::consts::PI / 100.0)
        );
        assert_eq!(run["walls"]["gap"].as_float(), Some(12.0));
        assert_eq!(run["output"]["profile_bins"].as_integer(), Some(6));
        rates.push(sp["strain_rate"].as_f64().unwrap());
        assert_eq!(
            read(j.join("run.toml")),
            read(jb[ja.iter().position(|x| x == j).unwrap()].join("run.toml"))
        );
    }
    rates.sort_by(f64::total_cmp);
    assert_eq!(rates, [3e-3, 1e-2]);
    let out = ok(
        a.path(),
        &["sweep", "init", "spec.toml", "--workspace", "ws"],
    );
    assert!(stderr(&out).contains("0 jobs created, 2 existing kept"));
    let t = status(a.path());
    assert!(
        t.contains("2 jobs: 0 done, 0 running, 0 failed, 2 pending"),
        "{t}"
    );
    assert_eq!(t.matches("0/20000").count(), 2, "{t}");
    assert!(t.contains("1e-2") && t.contains("3e-3"), "{t}");
    ok(b.path(), &["sweep", "slurm", "ws"]);
    assert!(read(wb.join("sweep.sbatch")).contains("#SBATCH --array=0-1\n"));

    // B: one uninterrupted sweep
    ok(b.path(), &["sweep", "run", "ws", "--jobs", "2", "--quiet"]);
    assert!(status(b.path()).contains("2 jobs: 2 done"));

    // A: job 0 killed under `jamflow run`, after its first checkpoints
    let mut killed = false;
    for _attempt in 0..3 {
        let args = ["run", ja[0].to_str().unwrap(), "--quiet"];
        if start_and_kill(a.path(), &args, &ja[0].join("observables.csv"), 25) {
            killed = true;
            break;
        }
        fs::remove_file(ja[0].join("done.json")).unwrap();
        fs::remove_file(ja[0].join("checkpoint.bin")).unwrap();
    }
    assert!(killed, "the job always finished before it could be killed");
    let t = status(a.path());
    assert_eq!(
        ids_in(&t, "pending").len(),
        2,
        "a killed job is pending again:\n{t}"
    );
    let line = t
        .lines()
        .find(|l| l.starts_with(ja[0].file_name().unwrap().to_str().unwrap()))
        .unwrap();
    let steps = line.split_whitespace().nth(7).unwrap();
    assert!(steps != "0/20000" && steps != "20000/20000", "{t}");
    ok(a.path(), &["sweep", "run", "ws", "--jobs", "2", "--quiet"]);
    let t = status(a.path());
    assert!(
        t.contains("2 jobs: 2 done, 0 running, 0 failed, 0 pending"),
        "{t}"
    );
    assert_eq!(t.matches("20000/20000").count(), 2, "{t}");
    let done: serde_json::Value = serde_json::from_str(&read(ja[0].join("done.json"))).unwrap();
    assert_eq!(
        (done["protocol"].as_str(), done["resumed"].as_bool()),
        (Some("md"), Some(true))
    );
    assert_eq!(done["steps"], 20000);
    for (x, y) in ja.iter().zip(&jb) {
        for f in [
            "observables.csv",
            "profile.csv",
            "snapshots/index.csv",
            "snapshots/pos_00010000.npy",
            "initial.data",
            "final.data",
            "checkpoint.bin",
            "run.toml",
            "signac_statepoint.json",
        ] {
            assert!(
                fs::read(x.join(f)).unwrap() == fs::read(y.join(f)).unwrap(),
                "{f} differs"
            );
        }
    }
    let out = ok(a.path(), &["run", ja[0].to_str().unwrap()]);
    assert!(stderr(&out).contains("done already"));
    let out = ok(a.path(), &["sweep", "slurm", "ws"]);
    assert!(stderr(&out).contains("no pending jobs"));
}

/// A strain rate in [base.md] is refused (the grid gives it), naming the key; so is a bad
/// MD parameter, before anything is written.
#[test]
fn md_grid_errors_are_named() {
    let d = tmp();
    for (spec, needle) in [
        (
            MD_SPEC.replace("steps = 20000", "steps = 10\nstrain_rate = 1e-3"),
            "base.md.strain_rate",
        ),
        (MD_SPEC.replace("steps = 20000", "stepz = 10"), "stepz"),
        (MD_SPEC.replace("gap = 12.0", "gap = 2.0"), "walls.gap"),
        (
            MD_SPEC.replace("strain_rate = [1e-2, 3e-3]", "strain_rate = [1e-2, 0.5]"),
            "md.strain_rate",
        ),
        (
            MD_SPEC.replace("profile_bins = 6", "profile_bin = 6"),
            "profile_bin",
        ),
    ] {
        fs::write(d.path().join("spec.toml"), &spec).unwrap();
        let out = jamflow(d.path())
            .args(["sweep", "init", "spec.toml", "--workspace", "ws"])
            .output()
            .unwrap();
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(needle), "{needle}: {err}");
        assert!(!d.path().join("ws").exists());
    }
}

/// export-lammps writes a job directory that LAMMPS runs as is; the import converts its CSV
/// to jamflow's observables.csv and events.csv. Checked: sigma = -pxy row by row (exact: a
/// sign flip), the cumulative strain (exact), jamflow's own stress of LAMMPS's final.data
/// against the last imported row (1e-9 of the pressure: write_data re-wraps the discs, which
/// moves some by an ulp, so the two agree to ~1e-14, far inside), and the events against
/// jamflow's rule.
#[test]
#[ignore = "needs the LAMMPS venv .venv/bin/lmp (`cargo xtask venv`)"]
fn lammps_export_runs_and_imports() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let lmp = root.join(".venv/bin/lmp");
    assert!(
        lmp.exists(),
        "{} missing: run `cargo xtask venv`",
        lmp.display()
    );
    let d = tmp();
    ok(
        d.path(),
        &[
            "export-lammps",
            "--n",
            "64",
            "--phi",
            "0.9",
            "--seed",
            "3",
            "--steps",
            "100",
            "--dgamma",
            "1e-3",
            "--out",
            "lx",
        ],
    );
    let lx = d.path().join("lx");
    let o = std::process::Command::new(&lmp)
        .args(["-in", "job.in", "-screen", "none"])
        .current_dir(&lx)
        .env("LD_LIBRARY_PATH", root.join(".venv/lib"))
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "lmp: {}",
        String::from_utf8_lossy(&o.stdout)
    );
    let r = jamflow::run::lammps::import_lammps_run(&lx).unwrap();
    assert_eq!(r.rows, 101);
    let csv = read(lx.join("aqs.csv"));
    let obs = read(lx.join("observables.csv"));
    let head: Vec<&str> = obs.lines().next().unwrap().split(',').collect();
    assert_eq!(head.join(","), jamflow::run::columns::OBSERVABLES.header());
    let rows: Vec<Vec<f64>> = obs
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let lrows: Vec<Vec<String>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    for (k, (a, l)) in rows.iter().zip(&lrows).enumerate() {
        assert_eq!(a[0], k as f64);
        assert_eq!(a[1], l[1].parse::<f64>().unwrap(), "strain");
        assert_eq!(a[4], -l[10].parse::<f64>().unwrap(), "sigma = -pxy");
        assert_eq!(a[2], l[2].parse::<f64>().unwrap(), "energy");
        assert_eq!(a[14] == 1.0, l[12] == "force tolerance", "converged");
    }
    // the events follow jamflow's rule on the imported series
    let ev = read(lx.join("events.csv"));
    let steps: Vec<usize> = ev
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    let start = jamflow::io::lammps::read_data(&lx.join("start.data")).unwrap();
    let rule =
        jamflow::observables::events::EventRule::new(start.cell.area(), start.len(), 1e-3, None);
    let want: Vec<usize> = (1..rows.len())
        .filter(|&k| {
            rule.classify(
                rows[k][1] - rows[k - 1][1],
                rows[k - 1][4],
                rows[k - 1][2],
                rows[k][4],
                rows[k][2],
            )
            .event
        })
        .collect();
    assert_eq!(steps, want);
    assert_eq!(r.events, want.len());
    assert!(
        !want.is_empty(),
        "100 steps of 1e-3 at phi = 0.9 have plastic events"
    );
    // jamflow's own evaluation of LAMMPS's final configuration: the signs agree
    let out = ok(&lx, &["eval", "final.data", "--json"]);
    let e: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let last = rows.last().unwrap();
    let sigma = e["shear_stress"].as_f64().unwrap();
    assert!(
        (sigma - last[4]).abs() <= 1e-9 * last[3].abs(),
        "{sigma} vs {}",
        last[4]
    );
    assert!((e["pressure"].as_f64().unwrap() - last[3]).abs() <= 1e-9 * last[3].abs());
    // `jamflow analyze` accepts the LAMMPS job directory as it is: it imports aqs.csv itself
    fs::remove_file(lx.join("observables.csv")).unwrap();
    fs::remove_file(lx.join("events.csv")).unwrap();
    ok(d.path(), &["analyze", "lx", "--transient", "0"]);
    assert_eq!(read(lx.join("observables.csv")), obs, "the same import");
    let a: serde_json::Value = serde_json::from_str(&read(lx.join("analysis.json"))).unwrap();
    assert_eq!(a["run"]["events"].as_u64(), Some(want.len() as u64), "{a}");
}

/// A sweep killed as a whole (SIGKILL to its process group: the sweep and its running
/// jobs) resumes cleanly: the next `sweep run` finishes every job, resuming the killed ones
/// from their checkpoints.
#[test]
fn killed_sweep_resumes() {
    let d = tmp();
    let ws = init(d.path(), &SPEC.replace("steps = 30", "steps = 300"));
    let mut sweep = std::process::Command::new(exe());
    sweep
        .args(["sweep", "run", "ws", "--jobs", "2", "--quiet"])
        .current_dir(d.path());
    let started = |j: &PathBuf| {
        j.join("checkpoint.bin").exists() && count_lines(&j.join("observables.csv")) > 30
    };
    let killed = kill_when(sweep, Kill::Group, || job_dirs(&ws).iter().any(started));
    assert!(killed, "the sweep finished before it could be killed");
    // the group's children die too, and the kernel drops their locks as they go
    let t1 = Instant::now();
    while !ids_in(&status(d.path()), "running").is_empty() && t1.elapsed() < Duration::from_secs(10)
    {
        std::thread::sleep(Duration::from_millis(20));
    }
    let t = status(d.path());
    assert!(ids_in(&t, "done").len() < 4, "killed too late:\n{t}");
    assert!(ids_in(&t, "running").is_empty(), "{t}");
    ok(d.path(), &["sweep", "run", "ws", "--jobs", "2", "--quiet"]);
    assert!(status(d.path()).contains("4 jobs: 4 done"));
    let resumed = job_dirs(&ws)
        .iter()
        .filter(|j| read(j.join("done.json")).contains("\"resumed\": true"))
        .count();
    assert!(resumed >= 1, "no job resumed from its checkpoint");
}

/// Without a terminal, `sweep run` shows its progress as plain lines: a total with the job
/// counts, the steps and an ETA, and under it one line per running job with its step, strain
/// and rate; the last total has every step done and ETA 0.
#[test]
fn sweep_run_progress_is_plain_lines_without_a_terminal() {
    let d = tmp();
    let ws = init(d.path(), SPEC);
    let ids: Vec<String> = job_dirs(&ws)
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    let err = stderr(&ok(d.path(), &["sweep", "run", "ws", "--jobs", "2"]));
    let lines: Vec<&str> = err.lines().collect();
    // the first total comes right after the first two jobs started (on a loaded machine
    // they may have taken a few steps by then, so the step count is not fixed)
    let first = lines
        .iter()
        .position(|l| l.contains("0 of 4 done, 2 running, 0 failed, 2 pending; steps "))
        .unwrap_or_else(|| panic!("no first total line:\n{err}"));
    assert!(lines[first].starts_with("[0 s] "), "{err}");
    for l in &lines[first + 1..first + 3] {
        let id = l
            .strip_prefix("  job ")
            .and_then(|r| r.split(':').next())
            .unwrap_or_else(|| panic!("not a job line: {l}\n{err}"));
        assert!(ids.iter().any(|i| i == id), "{l}");
        assert!(l.contains(": step ") && l.contains("/30, strain "), "{l}");
    }
    // every job line names a step of 30, a strain and, after its first sample, two rates
    for l in lines.iter().filter(|l| l.starts_with("  job ")) {
        assert!(l.contains("/30, strain "), "{l}");
        assert!(
            l.ends_with("rate after the next sample")
                || (l.contains(" strain/s, ") && l.ends_with(" steps/s")),
            "{l}"
        );
    }
    let last = lines
        .iter()
        .rev()
        .find(|l| l.starts_with('['))
        .unwrap_or_else(|| panic!("no total line:\n{err}"));
    assert!(
        last.ends_with("4 of 4 done, 0 running, 0 failed, 0 pending; steps 120/120; ETA 0 s"),
        "{err}"
    );
}

/// `sweep status` of a job running elsewhere (its lock held here, three steps in its table)
/// shows that job's step and strain from its files, with rates over the sample, and the
/// total; `--sample 0` prints the table only.
#[test]
fn sweep_status_shows_a_running_job_from_its_files() {
    let d = tmp();
    let ws = init(d.path(), SPEC);
    let j = job_dirs(&ws)[0].clone();
    let id = j.file_name().unwrap().to_string_lossy().into_owned();
    fs::write(
        j.join("observables.csv"),
        "step,strain,energy\n0,0,1\n1,5e-5,1\n2,1e-4,1\n3,1.5e-4,1\n",
    )
    .unwrap();
    let lock = fs::File::create(j.join("job.lock")).unwrap();
    lock.lock().unwrap();
    let out = ok(d.path(), &["sweep", "status", "ws", "--sample", "0.2"]);
    let t = String::from_utf8(out.stdout).unwrap();
    assert!(
        t.contains("0 of 4 done, 1 running, 0 failed, 3 pending; steps 3/120; ETA ?"),
        "{t}"
    );
    assert!(
        t.contains(&format!(
            "  job {id}: step 3/30, strain 0.00015, 0 strain/s, 0 steps/s\n"
        )),
        "{t}"
    );
    let out = ok(d.path(), &["sweep", "status", "ws", "--sample", "0"]);
    let t = String::from_utf8(out.stdout).unwrap();
    assert!(
        t.contains("4 jobs: 0 done, 1 running") && !t.contains("  job "),
        "{t}"
    );
    drop(lock);
}

/// `sweep status --watch` follows a job running elsewhere and returns once none runs, with a
/// last total line.
#[test]
fn sweep_status_watch_follows_until_no_job_runs() {
    let d = tmp();
    let ws = init(d.path(), SPEC);
    let j = job_dirs(&ws)[0].clone();
    let lock = fs::File::create(j.join("job.lock")).unwrap();
    lock.lock().unwrap();
    let mut watch = std::process::Command::new(exe())
        .args(["sweep", "status", "ws", "--watch", "--sample", "0.2"])
        .current_dir(d.path())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(700));
    assert!(
        watch.try_wait().unwrap().is_none(),
        "--watch ended while a job ran"
    );
    drop(lock);
    let t0 = Instant::now();
    while watch.try_wait().unwrap().is_none() && t0.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(50));
    }
    let out = watch.wait_with_output().unwrap();
    assert!(out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("0 of 4 done, 1 running, 0 failed, 3 pending"),
        "{err}"
    );
    let last = err.lines().rev().find(|l| l.starts_with('[')).unwrap_or("");
    assert!(
        last.contains("0 of 4 done, 0 running, 0 failed, 4 pending; steps 0/120"),
        "{err}"
    );
}
