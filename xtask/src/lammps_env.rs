//! The LAMMPS environment: the project venv with the PyPI `lammps` package (made by
//! `cargo xtask venv`, or on first use by any task that needs it), calls of
//! `reference/lammps_driver.py`, which runs the decks in `lammps-inputs/`, and readers of
//! what the driver writes.

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The pinned LAMMPS wheel (LAMMPS 22 Jul 2025, update 4); the `mpi` extra brings the
/// libmpi.so.12 that liblammps.so links.
pub const LAMMPS_PACKAGE: &str = "lammps[mpi]==2025.7.22.4.0";

/// Repository root (the parent of xtask/).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask sits in the repo")
        .to_path_buf()
}

/// What the validate tiers need in the venv, as pip requirements: LAMMPS (its `lmp` and
/// Python module), numpy (`lammps_driver.py` reads per-atom arrays with it), and the readers
/// of the round-trip tier TR: OVITO 3.17 (a PySide6 wheel that runs headless with
/// `QT_QPA_PLATFORM=offscreen`), ASE 3.30, pandas and signac 2.4.1, all wheels on PyPI.
pub const REQUIREMENTS: [&str; 6] = [
    LAMMPS_PACKAGE,
    "numpy",
    "ovito==3.17.*",
    "ase==3.30.*",
    "pandas",
    "signac==2.4.1",
];

/// Exits 0 when the venv matches [`REQUIREMENTS`]: the pinned LAMMPS version (`sys.argv[1]`),
/// numpy, the libmpi.so.12 of the `mpi` extra, and the TR readers' versions (read from their
/// metadata, not imported: importing OVITO takes seconds).
const CHECK: &str = "import importlib.metadata as m, os, sys\n\
                     assert m.version('lammps') == sys.argv[1]\n\
                     import numpy\n\
                     assert os.path.exists(os.path.join(sys.prefix, 'lib', 'libmpi.so.12'))\n\
                     assert m.version('ovito').startswith('3.17.')\n\
                     assert m.version('ase').startswith('3.30.')\n\
                     m.version('pandas')\n\
                     assert m.version('signac') == '2.4.1'";

/// The project venv, `.venv/` at the repository root.
pub fn venv_dir() -> PathBuf {
    root().join(".venv")
}

/// The project venv's python, after creating the venv or installing [`REQUIREMENTS`] into it
/// when they are missing or another version (`cargo xtask venv`; idempotent: a venv that
/// matches is left alone).
pub fn python() -> Result<PathBuf> {
    let venv = venv_dir();
    let py = venv.join("bin/python");
    let pinned = LAMMPS_PACKAGE
        .split_once("==")
        .map_or(LAMMPS_PACKAGE, |(_, v)| v);
    let ok = |py: &Path| {
        py.exists()
            && Command::new(py)
                .args(["-c", CHECK, pinned])
                .stderr(std::process::Stdio::null())
                .status()
                .is_ok_and(|s| s.success())
    };
    if ok(&py) {
        return Ok(py);
    }
    let packages = REQUIREMENTS.join(" ");
    if py.exists() {
        eprintln!("xtask: updating {} to {packages}", venv.display());
    } else {
        eprintln!(
            "xtask: creating {} with {packages} (first use only)",
            venv.display()
        );
        let st = Command::new("python3")
            .args(["-m", "venv"])
            .arg(&venv)
            .status()
            .context("python3 -m venv")?;
        if !st.success() {
            bail!("python3 -m venv {} failed", venv.display());
        }
    }
    let st = Command::new(&py)
        .args(["-m", "pip", "install", "--quiet"])
        .args(REQUIREMENTS)
        .status()
        .with_context(|| format!("pip install {packages}"))?;
    if !st.success() {
        bail!("pip install {packages} failed");
    }
    if !ok(&py) {
        bail!(
            "{} still does not hold {packages} after pip install",
            venv.display()
        );
    }
    Ok(py)
}

/// A path as a command argument (the repository's paths are UTF-8).
pub fn path_arg(p: &Path) -> &str {
    p.to_str().expect("utf-8 paths")
}

/// Runs one driver subcommand, e.g. `driver(&py, "eval", &["--data", f, "--out", o])`.
pub fn driver(py: &Path, sub: &str, args: &[&str]) -> Result<()> {
    let script = root().join("reference/lammps_driver.py");
    let out = Command::new(py)
        .arg(&script)
        .arg(sub)
        .args(args)
        .output()
        .with_context(|| format!("running {}", script.display()))?;
    if !out.status.success() {
        bail!(
            "lammps_driver.py {sub} {} failed:\n{}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(())
}

/// Reads a JSON file.
pub fn read_json(path: &Path) -> Result<serde_json::Value> {
    let t = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&t).with_context(|| format!("parsing {}", path.display()))
}

/// Reads a CSV with a header (lines starting with '#' skipped) into named columns of floats.
pub fn read_csv(path: &Path) -> Result<Vec<std::collections::HashMap<String, f64>>> {
    let t = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = t
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty());
    let header: Vec<String> = lines
        .next()
        .context("empty CSV")?
        .split(',')
        .map(|s| s.trim().to_string())
        .collect();
    Ok(lines
        .map(|l| {
            header
                .iter()
                .zip(l.split(','))
                .filter_map(|(h, v)| v.trim().parse::<f64>().ok().map(|x| (h.clone(), x)))
                .collect()
        })
        .collect())
}
