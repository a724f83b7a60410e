//! Helpers shared by the test modules: the `jamflow` command, its success and input-error
//! checks, file readers, and the one start-and-signal helper of the resume tests.

use std::fs;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The `jamflow` binary under test.
pub fn exe() -> PathBuf {
    assert_cmd::cargo::cargo_bin("jamflow")
}

/// `jamflow` with its working directory set to `dir`, so relative paths (and the file names
/// in messages) are those of the test.
pub fn jamflow(dir: &Path) -> assert_cmd::Command {
    let mut c = assert_cmd::Command::cargo_bin("jamflow").expect("the jamflow binary is built");
    c.current_dir(dir);
    c
}

/// A fresh temporary directory, removed when dropped.
pub fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().expect("a temporary directory")
}

pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

pub fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Runs `args` in `dir` and asserts success; returns the output.
pub fn ok(dir: &Path, args: &[&str]) -> Output {
    let out = jamflow(dir).args(args).output().unwrap();
    assert!(
        out.status.success(),
        "`jamflow {}` failed ({:?})\nstderr: {}",
        args.join(" "),
        out.status.code(),
        stderr(&out)
    );
    out
}

/// Runs `args` in `dir`, asserts exit code 2 and that stderr holds every `needle`; returns stderr.
pub fn input_error(dir: &Path, args: &[&str], needles: &[&str]) -> String {
    let out = jamflow(dir).args(args).output().unwrap();
    let err = stderr(&out);
    assert_eq!(
        out.status.code(),
        Some(2),
        "`jamflow {}` should fail with exit code 2\nstderr: {err}",
        args.join(" ")
    );
    for n in needles {
        assert!(
            err.contains(n),
            "`jamflow {}`: stderr should mention {n:?}\nstderr: {err}",
            args.join(" ")
        );
    }
    err
}

/// The text of `p`; panics naming the file.
pub fn read(p: impl AsRef<Path>) -> String {
    let p = p.as_ref();
    fs::read_to_string(p).unwrap_or_else(|e| panic!("reading {}: {e}", p.display()))
}

/// The JSON document in `p`.
pub fn json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&read(p)).unwrap_or_else(|e| panic!("parsing {}: {e}", p.display()))
}

/// The number of complete (newline-terminated) lines of `p`, 0 if it does not exist yet: a
/// file that another process is appending to is counted without its partial last line.
pub fn count_lines(p: &Path) -> usize {
    fs::read(p)
        .map(|b| b.iter().filter(|&&c| c == b'\n').count())
        .unwrap_or(0)
}

/// A CSV file as its header line and its rows of fields.
pub fn csv_rows(p: &Path) -> (String, Vec<Vec<String>>) {
    let t = read(p);
    let mut lines = t.lines();
    let header = lines.next().unwrap_or("").to_string();
    (
        header,
        lines
            .map(|l| l.split(',').map(String::from).collect())
            .collect(),
    )
}

/// The rows of an all-numeric CSV file (header skipped).
pub fn csv_numbers(p: &Path) -> Vec<Vec<f64>> {
    read(p)
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect()
}

/// An NPY file as jamflow writes it: its header, shape and raw data.
pub struct Npy {
    pub shape: Vec<usize>,
    pub header: String,
    pub data: Vec<u8>,
}

impl Npy {
    /// The data of an (N, 2) float64 array (little-endian, C order) as points.
    pub fn xy(&self) -> Vec<[f64; 2]> {
        self.data
            .chunks_exact(16)
            .map(|c| {
                [
                    f64::from_le_bytes(c[..8].try_into().unwrap()),
                    f64::from_le_bytes(c[8..].try_into().unwrap()),
                ]
            })
            .collect()
    }
}

/// Reads an NPY file, checking its magic and the 16-byte padding of its header.
pub fn read_npy(p: &Path) -> Npy {
    let b = fs::read(p).unwrap();
    assert_eq!(&b[..6], b"\x93NUMPY", "{}: NPY magic", p.display());
    let (hlen, start) = match b[6] {
        1 => (u16::from_le_bytes([b[8], b[9]]) as usize, 10),
        2 | 3 => (u32::from_le_bytes([b[8], b[9], b[10], b[11]]) as usize, 12),
        v => panic!("{}: NPY version {v}", p.display()),
    };
    assert_eq!(
        (start + hlen) % 16,
        0,
        "{}: NPY header is padded to 16 bytes",
        p.display()
    );
    let header = String::from_utf8(b[start..start + hlen].to_vec()).unwrap();
    let open = header.find("'shape':").expect("a shape") + "'shape':".len();
    let rest = &header[open..];
    let inner = &rest[rest.find('(').unwrap() + 1..rest.find(')').unwrap()];
    let shape = inner
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().unwrap())
        .collect();
    Npy {
        shape,
        header,
        data: b[start + hlen..].to_vec(),
    }
}

/// What [`signal_when`] signals.
pub enum Kill {
    /// The started process only.
    Process,
    /// The process group the started process leads: it and every job it started.
    Group,
}

/// Spawns `cmd` (stdout discarded), polls `ready` every 2 ms, and sends `signal` (kill(1)'s
/// name: "KILL", "TERM", "INT") to the process (or its group) as soon as `ready` holds.
/// Returns its exit status and stderr (empty for KILL, which discards it: nothing drains the
/// pipe while it runs) once it has ended after the signal, or None when it finished first
/// (and then asserts that it succeeded). Panics when neither happens within 60 s.
pub fn signal_when(
    mut cmd: Command,
    target: Kill,
    signal: &str,
    mut ready: impl FnMut() -> bool,
) -> Option<(std::process::ExitStatus, String)> {
    if let Kill::Group = target {
        cmd.process_group(0);
    }
    let what = format!("{cmd:?}");
    let mut child = cmd
        .stdout(Stdio::null())
        .stderr(if signal == "KILL" {
            Stdio::null()
        } else {
            Stdio::piped()
        })
        .spawn()
        .unwrap_or_else(|e| panic!("starting {what}: {e}"));
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            assert!(status.success(), "{what} failed: {status}");
            return None;
        }
        if ready() {
            // std has no killpg or kill with a signal; kill(1) takes a negative pid as the
            // group. It fails harmlessly when the process has just exited.
            let pid = match target {
                Kill::Process => child.id().to_string(),
                Kill::Group => format!("-{}", child.id()),
            };
            Command::new("kill")
                .args([&format!("-{signal}"), "--", &pid])
                .status()
                .unwrap();
            let out = child.wait_with_output().unwrap();
            return Some((
                out.status,
                String::from_utf8_lossy(&out.stderr).into_owned(),
            ));
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "{what} made no progress"
        );
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// [`signal_when`] with SIGKILL; true when it was killed, false when it finished first.
pub fn kill_when(cmd: Command, target: Kill, ready: impl FnMut() -> bool) -> bool {
    signal_when(cmd, target, "KILL", ready).is_some()
}

/// Starts `jamflow args` in `dir` and SIGKILLs it once `watch` has more than `lines`
/// complete lines (see [`kill_when`]). Returns false if it finished first.
pub fn start_and_kill(dir: &Path, args: &[&str], watch: &Path, lines: usize) -> bool {
    let mut cmd = Command::new(exe());
    cmd.args(args).current_dir(dir);
    kill_when(cmd, Kill::Process, || count_lines(watch) > lines)
}

/// Neighbor settings whose force loop runs in parallel blocks from 16384 pairs (N ~ 6000):
/// the default threshold needs ~5*10^4 discs, too many for a test.
pub fn parallel_at_small_n() -> jamflow::neighbor::NeighborParams {
    jamflow::neighbor::NeighborParams {
        parallel_min_pairs: 16 * jamflow::force::CHUNK,
        ..Default::default()
    }
}

/// AQS from `sys` with the default minimizer (Newton, CG fallback).
pub fn default_aqs<P: jamflow::potential::PairPotential>(
    sys: jamflow::system::System<P>,
    params: jamflow::protocol::aqs::AqsParams,
) -> jamflow::protocol::aqs::Aqs<P> {
    use jamflow::minimize::{MinimizeParams, Minimizer};
    jamflow::protocol::aqs::Aqs::start(sys, Minimizer::new(MinimizeParams::default()), params)
}
