//! Issue 13: jamflow never loses or corrupts a user's data. `--force` replaces only a jamflow
//! run directory; a failed write leaves no temporary file; a resume verifies the checkpoint's
//! checksum and schema, the frozen spec and the tables' checkpointed prefixes; one process per
//! run directory.

use crate::util::{input_error, ok, read, tmp};
use std::fs;
use std::path::{Path, PathBuf};

const AQS: [&str; 9] = [
    "aqs", "--n", "64", "--phi", "0.9", "--steps", "4", "--quiet", "--out",
];

/// A small walled MD run: 40 mobile discs, 400 steps, a checkpoint every 200.
const MD_SPEC: &str = "[system]\nn = 40\nphi = 0.9\nseed = 4\n\n[md]\nstrain_rate = 1e-2\nsteps = 400\n\n[walls]\ngap = 8.0\nthickness = 3.0\n\n[minimize]\nftol = 1e-10\n\n[output]\nsample_every = 100\nsnapshot_every = 0\ncheckpoint_every = 200\nprofile_bins = 4\n";

fn aqs(dir: &Path, out: &str) {
    ok(dir, &[&AQS[..], &[out]].concat());
}

fn md(dir: &Path, out: &str) {
    fs::write(dir.join("md.toml"), MD_SPEC).unwrap();
    ok(dir, &["md", "--spec", "md.toml", "--quiet", "--out", out]);
}

/// Every file under `dir` with its bytes.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v = Vec::new();
    for e in fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            v.extend(files(&p));
        } else {
            v.push((p.display().to_string(), fs::read(&p).unwrap()));
        }
    }
    v.sort();
    v
}

fn temps(dir: &Path) -> Vec<String> {
    fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect()
}

#[test]
fn force_never_removes_a_directory_that_is_not_a_jamflow_run() {
    let d = tmp();
    let p = d.path();
    fs::create_dir_all(p.join("some/dir")).unwrap();
    fs::write(p.join("some/dir/thesis.tex"), "mine").unwrap();
    input_error(
        p,
        &[&AQS[..], &["some/dir", "--force"]].concat(),
        &["some/dir", "run.toml", "nothing was removed"],
    );
    assert_eq!(read(p.join("some/dir/thesis.tex")), "mine");

    // the current directory (and its parent) are never replaced
    fs::write(p.join("notes.txt"), "mine").unwrap();
    for out in [".", ".."] {
        input_error(
            p,
            &[&AQS[..], &[out, "--force"]].concat(),
            &["nothing was removed"],
        );
    }
    assert_eq!(read(p.join("notes.txt")), "mine");

    // a run directory holding a file of the user's is not replaced either
    aqs(p, "run");
    fs::write(p.join("run/my_notes.txt"), "mine").unwrap();
    let before = files(&p.join("run"));
    input_error(
        p,
        &[&AQS[..], &["run", "--force"]].concat(),
        &["my_notes.txt", "nothing was removed"],
    );
    assert_eq!(files(&p.join("run")), before);

    // a plain run directory (analyze's files included) is replaced, and nothing is left aside
    fs::remove_file(p.join("run/my_notes.txt")).unwrap();
    fs::write(p.join("run/analysis.json"), "{}").unwrap();
    ok(p, &[&AQS[..], &["run", "--force"]].concat());
    assert!(!p.join("run/analysis.json").exists());
    let left: Vec<_> = fs::read_dir(p)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("replaced"))
        .collect();
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn force_keeps_the_old_run_when_the_new_one_fails_to_start() {
    let d = tmp();
    let p = d.path();
    md(p, "r");
    let before = files(&p.join("r"));
    // a spec that cannot start fails before the old run is touched (the restore of a run
    // moved aside is the unit test run::tests::an_uncommitted_replacement_restores_the_old_run)
    fs::write(
        p.join("bad.toml"),
        MD_SPEC.replace("strain_rate = 1e-2", "strain_rate = 0.5"),
    )
    .unwrap();
    input_error(
        p,
        &[
            "md", "--spec", "bad.toml", "--quiet", "--out", "r", "--force",
        ],
        &["md.strain_rate"],
    );
    assert_eq!(files(&p.join("r")), before);
}

#[test]
fn a_failed_write_leaves_no_temporary_file_and_names_the_users_path() {
    let d = tmp();
    let p = d.path();
    fs::create_dir(p.join("DIR")).unwrap();
    let err = input_error(
        p,
        &["prepare", "--n", "16", "--phi", "0.9", "--out", "DIR"],
        &["DIR", "is a directory"],
    );
    assert!(!err.contains(".tmp"), "{err}");
    assert!(temps(p).is_empty(), "{:?}", temps(p));
    ok(
        p,
        &["prepare", "--n", "16", "--phi", "0.9", "--out", "a.data"],
    );
    let err = input_error(
        p,
        &["eval", "a.data", "--forces", "DIR"],
        &["DIR", "is a directory"],
    );
    assert!(!err.contains(".tmp"), "{err}");
    assert!(temps(p).is_empty(), "{:?}", temps(p));
}

/// Each damaged checkpoint is refused with exit 2 and the run left as it was.
fn refuses_damaged_checkpoints(p: &Path, cmd: &str, run: &str) {
    let ck = p.join(run).join("checkpoint.bin");
    let good = fs::read(&ck).unwrap();
    let mut flipped_mid = good.clone();
    flipped_mid[good.len() / 2] ^= 0x01;
    let mut flipped_end = good.clone();
    *flipped_end.last_mut().unwrap() ^= 0x80;
    let mut appended = good.clone();
    appended.extend_from_slice(b"garbage");
    let truncated = good[..good.len() - 3].to_vec();
    for (what, bytes, needle) in [
        ("a byte in the middle", flipped_mid, "checksum"),
        ("the last byte", flipped_end, "checksum"),
        ("garbage appended", appended, "garbage"),
        ("truncated", truncated, "truncated"),
    ] {
        fs::write(&ck, &bytes).unwrap();
        let before = files(&p.join(run));
        let err = input_error(
            p,
            &[cmd, "--resume", run, "--quiet"],
            &["checkpoint", needle],
        );
        assert!(!err.contains("panicked"), "{what}: {err}");
        assert_eq!(files(&p.join(run)), before, "{what}: the run changed");
    }
    fs::write(&ck, &good).unwrap();
    ok(p, &[cmd, "--resume", run, "--quiet"]);
}

#[test]
fn resume_refuses_a_damaged_checkpoint_aqs_and_md() {
    let d = tmp();
    let p = d.path();
    aqs(p, "a");
    refuses_damaged_checkpoints(p, "aqs", "a");
    md(p, "m");
    refuses_damaged_checkpoints(p, "md", "m");
}

#[test]
fn resume_refuses_a_checkpoint_of_the_old_format_naming_it() {
    let d = tmp();
    let p = d.path();
    aqs(p, "a");
    let ck = p.join("a/checkpoint.bin");
    let mut old = b"JAMFLOW1".to_vec();
    old.extend_from_slice(&fs::read(&ck).unwrap()[20..]);
    fs::write(&ck, old).unwrap();
    input_error(
        p,
        &["aqs", "--resume", "a", "--quiet"],
        &["format 1", "--force"],
    );
}

#[test]
fn resume_refuses_edited_tables_naming_the_file() {
    let d = tmp();
    let p = d.path();
    aqs(p, "a");
    let obs = p.join("a/observables.csv");
    let good = read(&obs);
    // one digit of a value in the checkpointed prefix
    let at = good.find("\n1,").unwrap() + 6;
    let mut edited = good.clone().into_bytes();
    edited[at] = if edited[at] == b'7' { b'3' } else { b'7' };
    fs::write(&obs, &edited).unwrap();
    input_error(
        p,
        &["aqs", "--resume", "a", "--quiet"],
        &["observables.csv", "edited"],
    );
    assert_eq!(
        fs::read(&obs).unwrap(),
        edited,
        "a refused resume cut the table"
    );
    // the header
    fs::write(&obs, good.replacen("step,strain", "Step,strain", 1)).unwrap();
    input_error(
        p,
        &["aqs", "--resume", "a", "--quiet"],
        &["observables.csv", "edited"],
    );
    fs::write(&obs, &good).unwrap();
    ok(p, &["aqs", "--resume", "a", "--quiet"]);
}

#[test]
fn resume_refuses_a_changed_spec_but_extends_steps() {
    let d = tmp();
    let p = d.path();
    aqs(p, "a");
    let spec = p.join("a/run.toml");
    let good = read(&spec);
    for (from, to) in [
        ("dgamma = 0.00005", "dgamma = 0.0001"),
        ("checkpoint_every = ", "checkpoint_every = 9"),
    ] {
        assert!(good.contains(from), "{from}");
        fs::write(&spec, good.replacen(from, to, 1)).unwrap();
        input_error(
            p,
            &["aqs", "--resume", "a", "--quiet"],
            &["run.toml", "steps"],
        );
    }
    fs::write(&spec, good.replacen("steps = 4", "steps = 6", 1)).unwrap();
    ok(p, &["aqs", "--resume", "a", "--quiet"]);
    assert_eq!(read(p.join("a/observables.csv")).lines().count(), 1 + 7);
    fs::write(&spec, good.replacen("steps = 4", "steps = 2", 1)).unwrap();
    input_error(
        p,
        &["aqs", "--resume", "a", "--quiet"],
        &["steps", "extended"],
    );
}

#[test]
fn one_process_per_run_directory() {
    let d = tmp();
    let p = d.path();
    aqs(p, "a");
    md(p, "m");
    for (cmd, run) in [("aqs", "a"), ("md", "m")] {
        let lock = fs::File::create(p.join(run).join("job.lock")).unwrap();
        lock.lock().unwrap();
        let before = files(&p.join(run));
        input_error(
            p,
            &[cmd, "--resume", run, "--quiet"],
            &["holds job.lock", &format!("process {}", std::process::id())],
        );
        assert_eq!(files(&p.join(run)), before);
        drop(lock);
        ok(p, &[cmd, "--resume", run, "--quiet"]);
    }
    // --force does not replace a run another process is writing
    let lock = fs::File::create(p.join("a/job.lock")).unwrap();
    lock.lock().unwrap();
    input_error(
        p,
        &[&AQS[..], &["a", "--force"]].concat(),
        &["holds job.lock"],
    );
    assert!(p.join("a/checkpoint.bin").exists());
}

/// `a.data` (16 discs at phi = 0.9) with `edit` applied to its lines; returns the 1-based
/// line of atom id 1.
fn edited_data(p: &Path, name: &str, edit: impl Fn(&mut Vec<String>, usize)) -> usize {
    if !p.join("a.data").exists() {
        ok(
            p,
            &["prepare", "--n", "16", "--phi", "0.9", "--out", "a.data"],
        );
    }
    let mut lines: Vec<String> = read(p.join("a.data")).lines().map(String::from).collect();
    let at = lines.iter().position(|l| l.starts_with("1 1 ")).unwrap();
    edit(&mut lines, at);
    fs::write(p.join(name), lines.join("\n") + "\n").unwrap();
    at + 1
}

#[test]
fn impossible_configurations_are_refused_at_input_naming_disc_and_line() {
    let d = tmp();
    let p = d.path();
    // coincident discs: atom 2 moved onto atom 1
    let l1 = edited_data(p, "same.data", |l, at| {
        let t: Vec<String> = l[at].split_whitespace().map(String::from).collect();
        let u: Vec<String> = l[at + 1].split_whitespace().map(String::from).collect();
        l[at + 1] = format!("{} {} {} {} {}", u[0], u[1], t[2], t[3], t[4]);
    });
    for cmd in [
        &["eval", "same.data"][..],
        &["aqs", "--config", "same.data", "--out", "r"],
    ] {
        input_error(
            p,
            cmd,
            &[
                &format!("same.data:{}", l1 + 1),
                "atom id 2",
                "atom id 1",
                "coincident",
            ],
        );
    }
    // a coordinate so far out that wrapping would lose its digits
    for far in ["1e20", "1e300"] {
        let l1 = edited_data(p, "far.data", |l, at| {
            l[at + 2] = l[at + 2].replacen(" 1 ", &format!(" 1 {far} "), 1);
            let t: Vec<&str> = l[at + 2].split_whitespace().collect();
            l[at + 2] = format!("{} {} {} {} {}", t[0], t[1], t[2], t[4], t[5]);
        });
        input_error(
            p,
            &["eval", "far.data"],
            &[
                &format!("far.data:{}", l1 + 2),
                "atom id 3",
                "1000 box lengths",
            ],
        );
    }
    // 16 discs in a 3 x 3 box: phi far above what prepare accepts, named at the box line
    edited_data(p, "dense.data", |l, _| {
        for k in 0..l.len() {
            if l[k].ends_with("xlo xhi") || l[k].ends_with("ylo yhi") {
                let tail = &l[k][l[k].len() - 7..];
                l[k] = format!("0 3 {tail}");
            }
        }
    });
    input_error(
        p,
        &["eval", "dense.data"],
        &["dense.data:9", "phi = 2.066", "1.2"],
    );
    assert!(!p.join("r").exists());
}

#[test]
fn md_velocities_that_break_the_neighbor_list_are_refused_at_input() {
    let d = tmp();
    let p = d.path();
    md(p, "m");
    let text = read(p.join("m/final.data"));
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let at = lines.iter().position(|l| l == "Velocities").unwrap() + 2;
    assert!(lines[at].starts_with("1 "));
    for v in ["1e200", "20"] {
        lines[at] = format!("1 {v} 0 0 0 0 0");
        fs::write(p.join("v.data"), lines.join("\n") + "\n").unwrap();
        input_error(
            p,
            &[
                "md", "--spec", "md.toml", "--config", "v.data", "--quiet", "--out", "m2",
            ],
            &["v.data", "atom id 1", "Velocities", "skin"],
        );
        assert!(!p.join("m2").exists());
    }
}

/// Fuzzing: every mutated data file, spec and checkpoint gives Ok or a clean error, never a
/// panic. 10^4 cases per parser (about a second each in release).
mod fuzz {
    use jamflow::io::lammps::{data_file_text, parse_data, parse_md_data};
    use jamflow::run::spec::{AqsSpec, MdSpec};
    use proptest::prelude::*;
    use std::path::Path;

    const CASES: u32 = 10_000;

    /// Tokens that parsers stumble on, spliced in for a whitespace-separated token.
    const NASTY: &[&str] = &[
        "nan",
        "inf",
        "-inf",
        "1e308",
        "-1e308",
        "1e-320",
        "-0",
        "0",
        "-1",
        "18446744073709551616",
        "99999999999999999999",
        "",
        "Atoms",
        "Velocities",
        "# sphere",
        "atoms",
        "xy",
        "\u{0}",
        "\u{fffd}",
        "[",
        "]",
        "=",
        "\"",
        "1e20",
        "3",
        "7",
    ];

    /// A mutation of `text`: byte replacements, token replacements from [`NASTY`], line
    /// deletions or duplications, and a truncation.
    #[derive(Clone, Debug)]
    struct Mutation {
        bytes: Vec<(usize, u8)>,
        tokens: Vec<(usize, usize)>,
        lines: Vec<(usize, bool)>,
        cut: Option<usize>,
    }

    fn mutation() -> impl Strategy<Value = Mutation> {
        (
            prop::collection::vec((any::<usize>(), any::<u8>()), 0..4),
            prop::collection::vec((any::<usize>(), 0..NASTY.len()), 0..4),
            prop::collection::vec((any::<usize>(), any::<bool>()), 0..3),
            prop::option::weighted(0.1, any::<usize>()),
        )
            .prop_map(|(bytes, tokens, lines, cut)| Mutation {
                bytes,
                tokens,
                lines,
                cut,
            })
    }

    fn apply(text: &str, m: &Mutation) -> String {
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        for &(at, dup) in &m.lines {
            let i = at % lines.len().max(1);
            if i < lines.len() {
                if dup {
                    let l = lines[i].clone();
                    lines.insert(i, l);
                } else {
                    lines.remove(i);
                }
            }
        }
        let mut toks: Vec<String> = lines.join("\n").split(' ').map(String::from).collect();
        for &(at, k) in &m.tokens {
            let i = at % toks.len();
            toks[i] = NASTY[k].to_string();
        }
        let mut b = toks.join(" ").into_bytes();
        for &(at, v) in &m.bytes {
            if !b.is_empty() {
                let i = at % b.len();
                b[i] = v;
            }
        }
        if let Some(c) = m.cut {
            b.truncate(c % (b.len() + 1));
        }
        String::from_utf8_lossy(&b).into_owned()
    }

    fn atomic_text() -> String {
        data_file_text(&jamflow::protocol::prepare::random_state(12, 0.9, 3).unwrap())
    }

    fn sphere_text() -> String {
        let spec = MdSpec::parse(Path::new("md.toml"), super::MD_SPEC).unwrap();
        let md = jamflow::run::md::start(&spec, jamflow::potential::Harmonic::default()).unwrap();
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("m.data");
        jamflow::run::md::write_md_data(&p, &md).unwrap();
        std::fs::read_to_string(p).unwrap()
    }

    fn config() -> ProptestConfig {
        ProptestConfig {
            cases: CASES,
            failure_persistence: None,
            ..ProptestConfig::default()
        }
    }

    proptest! {
        #![proptest_config(config())]

        #[test]
        fn atomic_data_parser(m in mutation()) {
            thread_local!(static TEXT: String = atomic_text());
            let t = TEXT.with(|t| apply(t, &m));
            let _ = parse_data(Path::new("f.data"), &t);
        }

        #[test]
        fn sphere_data_parser(m in mutation()) {
            thread_local!(static TEXT: String = sphere_text());
            let t = TEXT.with(|t| apply(t, &m));
            let _ = parse_md_data(Path::new("f.data"), &t);
        }

        #[test]
        fn aqs_spec_loader(m in mutation()) {
            thread_local!(static TEXT: String = AqsSpec::default().to_toml());
            let t = TEXT.with(|t| apply(t, &m));
            if let Ok(s) = AqsSpec::parse(Path::new("run.toml"), &t) {
                let _ = s.validate();
            }
        }

        #[test]
        fn md_spec_loader(m in mutation()) {
            thread_local!(static TEXT: String = MdSpec::default().to_toml());
            let t = TEXT.with(|t| apply(t, &m));
            if let Ok(s) = MdSpec::parse(Path::new("run.toml"), &t) {
                let _ = s.validate();
            }
        }

        #[test]
        fn checkpoint_reader(
            flips in prop::collection::vec((any::<usize>(), any::<u8>()), 0..4),
            cut in prop::option::weighted(0.2, any::<usize>()),
            body in prop::collection::vec(any::<u8>(), 0..256),
        ) {
            thread_local!(static GOOD: Vec<u8> = {
                let d = tempfile::tempdir().unwrap();
                let p = d.path().join("c.bin");
                let s = jamflow::protocol::prepare::random_state(12, 0.9, 3).unwrap();
                jamflow::io::checkpoint::save(&p, &s).unwrap();
                std::fs::read(p).unwrap()
            });
            let p = Path::new("checkpoint.bin");
            let mut b = GOOD.with(|g| g.clone());
            for &(at, v) in &flips {
                let i = at % b.len();
                b[i] = v;
            }
            if let Some(c) = cut {
                b.truncate(c % (b.len() + 1));
            }
            if let Ok(body) = jamflow::io::checkpoint::verify(p, &b) {
                prop_assert!(cut.is_some() || GOOD.with(|g| *g == b), "a changed checkpoint passed its checksum");
                let _ = jamflow::io::checkpoint::decode::<jamflow::state::State>(p, body);
            }
            // a body that passed a checksum but is garbage decodes to a clean error
            let _ = jamflow::io::checkpoint::decode::<jamflow::state::State>(p, &body);
        }
    }
}

/// A workspace `ws` in `p` of four N = 64 jobs of 2000 steps (checkpoints every
/// `checkpoint_every`), its job directories, and the `sweep run ws --jobs 2` to start.
fn four_job_sweep(p: &Path, checkpoint_every: u64) -> (Vec<PathBuf>, std::process::Command) {
    let spec = format!(
        "[grid]\nprotocol = \"aqs\"\nn = 64\nphi = [0.86, 0.9]\nseed = [1, 2]\n[base.aqs]\n\
         steps = 2000\n[base.output]\ncheckpoint_every = {checkpoint_every}\ndump_every = 0\n\
         snapshot_every = 0\n"
    );
    fs::write(p.join("spec.toml"), spec).unwrap();
    ok(p, &["sweep", "init", "spec.toml", "--workspace", "ws"]);
    let jobs: Vec<PathBuf> = fs::read_dir(p.join("ws/workspace"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    let mut sweep = std::process::Command::new(crate::util::exe());
    sweep
        .args(["sweep", "run", "ws", "--jobs", "2", "--quiet"])
        .current_dir(p);
    (jobs, sweep)
}

/// A job of [`four_job_sweep`] that is under way.
fn started(j: &Path) -> bool {
    crate::util::count_lines(&j.join("observables.csv")) > 20
}

/// A SIGKILL of `sweep run` alone (not its group): its jobs die with it within a second, so
/// none is left running as an orphan (the jobs would run for ~20 s more).
#[test]
fn jobs_die_with_a_killed_sweep() {
    use crate::util::{kill_when, Kill};
    let d = tmp();
    let p = d.path();
    let (jobs, sweep) = four_job_sweep(p, 10);
    assert!(
        kill_when(sweep, Kill::Process, || jobs.iter().any(|j| started(j))),
        "the sweep finished before it could be killed"
    );
    let t0 = std::time::Instant::now();
    let running = || {
        jobs.iter()
            .filter(|j| jamflow::sweep::job::is_running(j))
            .count()
    };
    while running() > 0 && t0.elapsed() < std::time::Duration::from_secs(2) {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert_eq!(
        running(),
        0,
        "orphaned jobs still run after the sweep was killed"
    );
}

/// SIGTERM to `sweep run` alone (Slurm's `--signal=B:TERM`, `kill`): it starts no further
/// job and forwards the signal, so its running jobs stop at a checkpoint. It exits 75 naming
/// how to continue; no job is marked failed, and the next `sweep run` finishes them all.
#[test]
fn a_sigterm_to_a_sweep_stops_its_jobs_at_checkpoints_and_a_rerun_finishes_them() {
    use crate::util::{signal_when, Kill};
    let d = tmp();
    let p = d.path();
    let (jobs, sweep) = four_job_sweep(p, 500);
    let (status, err) = signal_when(sweep, Kill::Process, "TERM", || {
        jobs.iter().any(|j| started(j))
    })
    .expect("the sweep finished before the signal");
    assert_eq!(status.code(), Some(75), "{status}: {err}");
    assert!(
        err.contains("stopped by SIGTERM with ")
            && err.contains("`jamflow sweep run ws` continues it"),
        "{err}"
    );
    let status = crate::util::stdout(&ok(p, &["sweep", "status", "ws"]));
    assert!(
        status.contains(" 0 failed") && jobs.iter().all(|j| !j.join("error.txt").exists()),
        "{status}"
    );
    // stopped, not killed: a job's log names the stop (a checkpoint exists from step 0 on)
    let stopped = jobs
        .iter()
        .filter(|j| {
            !j.join("done.json").exists()
                && fs::read_to_string(j.join("job.log"))
                    .is_ok_and(|l| l.contains("stopped by SIGTERM at step "))
        })
        .count();
    assert!(stopped >= 1, "a job stopped at a checkpoint:\n{status}");
    ok(p, &["sweep", "run", "ws", "--jobs", "2", "--quiet"]);
    assert!(jobs.iter().all(|j| j.join("done.json").exists()));
}

/// A rerun of `sweep run` while another process holds jobs' locks (an earlier sweep's jobs)
/// starts no process on them: it names them and their holder and waits; a job locked after
/// the sweep's scan is caught before its spawn too. Once released, the pending jobs run, and
/// the sweep ends with every job done.
#[test]
fn a_sweep_rerun_waits_for_jobs_another_process_holds() {
    use std::time::{Duration, Instant};
    let d = tmp();
    let p = d.path();
    let spec = "[grid]\nprotocol = \"aqs\"\nn = 64\nphi = 0.9\nseed = [1, 2, 3]\n[base.aqs]\nsteps = 150\n[base.output]\ncheckpoint_every = 50\ndump_every = 0\nsnapshot_every = 0\n";
    fs::write(p.join("spec.toml"), spec).unwrap();
    ok(p, &["sweep", "init", "spec.toml", "--workspace", "ws"]);
    let jobs: Vec<_> = jamflow::sweep::workspace::jobs(&p.join("ws"))
        .unwrap()
        .into_iter()
        .map(|j| j.dir)
        .collect();
    let (a, b, c) = (&jobs[0], &jobs[1], &jobs[2]);
    let hold = |j: &Path| {
        let f = fs::File::create(j.join("job.lock")).unwrap();
        f.lock().unwrap();
        f
    };
    let lock_a = hold(a);
    let mut sweep = std::process::Command::new(crate::util::exe())
        .args(["sweep", "run", "ws", "--jobs", "2"])
        .current_dir(p)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // a is held: one slot is left, b runs in it; c is locked while b runs, before its spawn
    let t0 = Instant::now();
    while !b.join("job.log").exists() {
        assert!(t0.elapsed() < Duration::from_secs(60), "b never started");
        std::thread::sleep(Duration::from_millis(5));
    }
    let lock_c = hold(c);
    while !b.join("done.json").exists() {
        assert!(t0.elapsed() < Duration::from_secs(120), "b never finished");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        sweep.try_wait().unwrap().is_none(),
        "the sweep ended without waiting for the held jobs"
    );
    for j in [a, c] {
        assert!(
            !j.join("job.log").exists(),
            "a second process was started on {}: {}",
            j.display(),
            fs::read_to_string(j.join("job.log")).unwrap_or_default()
        );
    }
    drop(lock_a);
    drop(lock_c);
    let out = sweep.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    for j in [a, b, c] {
        assert!(j.join("done.json").exists(), "{}: {err}", j.display());
    }
    let me = format!("process {}", std::process::id());
    for j in [a, c] {
        let id = j.file_name().unwrap().to_string_lossy();
        assert!(
            err.lines()
                .any(|l| l.contains(&*id) && l.contains(&me) && l.contains("waiting")),
            "{id} is not named as waited for: {err}"
        );
    }
}

/// A prefactor whose forces overflow |F|^2 (k = 1.6e307: the starting state's virial is
/// inf) is refused at input, exit 2 naming the key, the file and its line, and nothing is
/// created; it used to run and stop diverged (the run layer's guard for that is tested in
/// `run::aqs`). Between 1e154 and that it ran without ever converging.
#[test]
fn a_prefactor_that_overflows_the_forces_is_refused() {
    let d = tmp();
    let p = d.path();
    for k in ["1.6e307", "1e160"] {
        fs::write(
            p.join("stiff.toml"),
            format!("[system]\nn = 32\nphi = 0.9\n[aqs]\nsteps = 20\n[potential]\nkind = \"harmonic\"\nk = {k}\n"),
        )
        .unwrap();
        let out = crate::util::jamflow(p)
            .args(["aqs", "--spec", "stiff.toml", "--quiet", "--out", "a"])
            .output()
            .unwrap();
        let err = crate::util::stderr(&out);
        assert_eq!(out.status.code(), Some(2), "k = {k}: {err}");
        assert!(
            err.contains("`potential.k`") && err.contains("stiff.toml:8:"),
            "k = {k}: {err}"
        );
        assert!(!p.join("a").exists(), "k = {k}: nothing is created");
    }
    fs::write(
        p.join("ok.toml"),
        "[system]\nn = 32\nphi = 0.9\n[aqs]\nsteps = 2\n[potential]\nkind = \"harmonic\"\nk = 1e150\n",
    )
    .unwrap();
    let out = crate::util::jamflow(p)
        .args(["aqs", "--spec", "ok.toml", "--quiet", "--out", "b"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", crate::util::stderr(&out));
}

/// Spec errors name the user's own input: a box too small for N names `system.n`, not a key
/// the user never set; with a spec file, the first offending key in the file is reported,
/// with the file and line, unless a flag overrode it.
#[test]
fn spec_errors_name_the_users_own_input_in_file_order() {
    let d = tmp();
    let p = d.path();
    for (n, needle) in [("2", "use N >= 6"), ("4", "use N >= 6"), ("8", "d2min")] {
        let err = input_error(
            p,
            &["aqs", "--n", n, "--steps", "2", "--quiet", "--out", "r"],
            &[&format!("`system.n` ({n})"), needle],
        );
        assert!(!err.contains("`event_dump.d2min_cutoff` ("), "{err}");
    }
    fs::write(p.join("a.toml"), "[aqs]\ndgamma = 1.0\n[system]\nn = 3\n").unwrap();
    input_error(
        p,
        &["aqs", "--spec", "a.toml", "--quiet", "--out", "r"],
        &["a.toml:2:", "`aqs.dgamma`"],
    );
    fs::write(p.join("b.toml"), "[system]\nn = 3\n\n[aqs]\ndgamma = 1.0\n").unwrap();
    input_error(
        p,
        &["aqs", "--spec", "b.toml", "--quiet", "--out", "r"],
        &["b.toml:2:", "`system.n`"],
    );
    // a D2min cutoff the user set first is named as such, at its line
    fs::write(
        p.join("c.toml"),
        "[event_dump]\nd2min_cutoff = 9.0\n[system]\nn = 64\n",
    )
    .unwrap();
    input_error(
        p,
        &["aqs", "--spec", "c.toml", "--quiet", "--out", "r"],
        &["c.toml:2:", "`event_dump.d2min_cutoff` (9)", "system.n"],
    );
    // MD: a box too narrow between its walls names N, or the gap where the file sets it first
    input_error(
        p,
        &["md", "--n", "40", "--quiet", "--out", "r"],
        &["`system.n` (40)", "use N >= 110", "walls"],
    );
    fs::write(p.join("w.toml"), "[walls]\ngap = 52.8\n[system]\nn = 40\n").unwrap();
    input_error(
        p,
        &["md", "--spec", "w.toml", "--quiet", "--out", "r"],
        &["w.toml:2:", "`walls.gap` (52.8)", "system.n"],
    );
    // a key a flag overrode has no line in the file
    fs::write(p.join("d.toml"), "[system]\nn = 64\n[aqs]\nsteps = 5\n").unwrap();
    let err = input_error(
        p,
        &[
            "aqs",
            "--spec",
            "d.toml",
            "--steps",
            "2000000000",
            "--quiet",
            "--out",
            "r",
        ],
        &["`aqs.steps` (2000000000)"],
    );
    assert!(!err.contains("d.toml:"), "{err}");
    assert!(!p.join("r").exists());
}

/// Step counts and cumulative strains beyond what f64 resolves are refused at input, naming
/// the key (and the file and line where a spec sets it).
#[test]
fn run_lengths_beyond_precision_are_refused() {
    let d = tmp();
    let p = d.path();
    input_error(
        p,
        &[
            "aqs",
            "--n",
            "64",
            "--steps",
            "18446744073709551615",
            "--quiet",
            "--out",
            "r",
        ],
        &["`aqs.steps`", "at most 1000000000 steps"],
    );
    input_error(
        p,
        &[
            "aqs",
            "--n",
            "64",
            "--steps",
            "500000000",
            "--dgamma",
            "1e-2",
            "--quiet",
            "--out",
            "r",
        ],
        &["`aqs.steps`", "cumulative strain", "5e6"],
    );
    fs::write(
        p.join("m.toml"),
        "[system]\nn = 200\n\n[md]\nsteps = 2000000000\n",
    )
    .unwrap();
    input_error(
        p,
        &["md", "--spec", "m.toml", "--quiet", "--out", "r"],
        &["m.toml:5:", "`md.steps`", "at most 1000000000 steps"],
    );
    assert!(!p.join("r").exists());
}

/// A run without --spec, or with a spec that sets no key (an empty file), says first that it
/// runs on built-in defaults, and where to see them.
#[test]
fn a_run_on_defaults_says_so_first() {
    let d = tmp();
    let p = d.path();
    let out = ok(p, &["aqs", "--n", "64", "--steps", "2", "--out", "r"]);
    let err = crate::util::stderr(&out);
    let first = err.lines().next().unwrap_or("");
    assert!(
        first.contains("built-in defaults")
            && first.contains("jamflow aqs --help")
            && first.contains("r/run.toml"),
        "{err}"
    );
    fs::write(p.join("empty.toml"), "# nothing set\n").unwrap();
    let out = ok(
        p,
        &[
            "aqs",
            "--spec",
            "empty.toml",
            "--n",
            "64",
            "--steps",
            "2",
            "--out",
            "e",
        ],
    );
    let err = crate::util::stderr(&out);
    let first = err.lines().next().unwrap_or("");
    assert!(
        first.contains("empty.toml sets no key")
            && first.contains("built-in default")
            && first.contains("e/run.toml"),
        "{err}"
    );
    fs::write(p.join("s.toml"), "[system]\nn = 64\n[aqs]\nsteps = 2\n").unwrap();
    let out = ok(p, &["aqs", "--spec", "s.toml", "--out", "s"]);
    assert!(!crate::util::stderr(&out).contains("built-in defaults"));
    let md = [
        "md",
        "--n",
        "64",
        "--phi",
        "0.9",
        "--boundary",
        "lees-edwards",
        "--steps",
        "200",
        "--sample-every",
        "100",
        "--checkpoint-every",
        "200",
        "--snapshot-every",
        "0",
        "--out",
        "m",
    ];
    let err = crate::util::stderr(&ok(p, &md));
    let first = err.lines().next().unwrap_or("");
    assert!(
        first.contains("built-in defaults") && first.contains("jamflow md --help"),
        "{err}"
    );
}

/// Binary (non-UTF-8) data files and specs are input errors (exit 2) naming the file, for
/// every command that reads them; so is a data file with more Atoms lines than its header
/// declares.
#[test]
fn binary_files_and_extra_atoms_lines_are_input_errors() {
    let d = tmp();
    let p = d.path();
    let binary = [0x7f, b'E', b'L', b'F', 0xff, 0xfe, 0, 1, b'\n', 0x80];
    fs::write(p.join("bin.data"), binary).unwrap();
    fs::write(p.join("bin.toml"), binary).unwrap();
    for args in [
        &["eval", "bin.data"][..],
        &["aqs", "--config", "bin.data", "--quiet", "--out", "r"],
        &["md", "--config", "bin.data", "--quiet", "--out", "r"],
    ] {
        input_error(p, args, &["bin.data", "not a text file"]);
    }
    for args in [
        &["aqs", "--spec", "bin.toml", "--quiet", "--out", "r"][..],
        &["md", "--spec", "bin.toml", "--quiet", "--out", "r"],
    ] {
        input_error(p, args, &["bin.toml", "not a text file"]);
    }
    // a job directory whose run.toml is binary
    fs::create_dir(p.join("j")).unwrap();
    fs::write(p.join("j/run.toml"), binary).unwrap();
    input_error(p, &["run", "j"], &["j/run.toml", "not a text file"]);
    assert!(!p.join("r").exists());

    edited_data(p, "short.data", |l, _| {
        let k = l.iter().position(|x| x.ends_with(" atoms")).unwrap();
        l[k] = "15 atoms".into();
    });
    input_error(
        p,
        &["eval", "short.data"],
        &["short.data:", "more Atoms lines than the header's 15 atoms"],
    );
}

/// A run whose estimated output exceeds the free disk space is warned about before it
/// starts (here ~250 TB of dump frames; the run then stops on its existing directory).
#[test]
fn a_run_larger_than_the_free_disk_is_warned_about() {
    let d = tmp();
    let p = d.path();
    fs::create_dir(p.join("r")).unwrap();
    let args = [
        "aqs",
        "--n",
        "4096",
        "--steps",
        "999999999",
        "--dump-every",
        "1",
        "--quiet",
        "--out",
        "r",
    ];
    let err = input_error(p, &args, &["warning:", "GB", "free there", "exists"]);
    assert!(err.find("warning:") < err.find("exists"), "{err}");
    // a small run says nothing of the kind
    let out = ok(
        p,
        &["aqs", "--n", "64", "--steps", "2", "--quiet", "--out", "s"],
    );
    assert!(!crate::util::stderr(&out).contains("free there"));
}
