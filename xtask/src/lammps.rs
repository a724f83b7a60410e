//! The LAMMPS side: a project venv with the PyPI `lammps` package, created on first use, and
//! calls of `reference/lammps_driver.py`, which runs the decks in `lammps-inputs/`.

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

/// The project venv's python, after creating the venv and installing LAMMPS if needed.
pub fn python() -> Result<PathBuf> {
    let venv = root().join(".venv");
    let py = venv.join("bin/python");
    let ok = py.exists()
        && Command::new(&py)
            .args([
                "-c",
                "import importlib.metadata as m; m.version('lammps'); import numpy",
            ])
            .status()
            .is_ok_and(|s| s.success());
    if !ok {
        eprintln!(
            "xtask: creating {} with {LAMMPS_PACKAGE} and numpy (first use only)",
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
        let st = Command::new(&py)
            .args(["-m", "pip", "install", "--quiet", LAMMPS_PACKAGE, "numpy"])
            .status()
            .context("pip install lammps")?;
        if !st.success() {
            bail!("pip install {LAMMPS_PACKAGE} numpy failed");
        }
    }
    Ok(py)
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
