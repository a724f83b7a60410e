//! The MD part of `cargo xtask paper`: its runs (`jamflow md` from the plan's specs, resumed
//! when a run directory of the same spec exists), their chi4 with jackknife blocks and their
//! profiles in blocks of strain, and their compact results for `--export` / `--from`.

use super::md_report::{CHI4_BLOCKS_DIR, PROFILE_BLOCKS};
use super::plan::{MdBoundary, MdRun};
use super::{copy_chi4, write_export, CHI4_BLOCKS};
use crate::pool;
use anyhow::Result;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Runs (or resumes, or leaves alone when complete) one MD run from its spec file; a run
/// directory of another spec is refused ([`ensure_same_run`]).
pub fn run_one(bin: &Path, dir: &Path, r: &MdRun) -> Result<()> {
    let what = format!("jamflow md {}", dir.display());
    if dir.join("checkpoint.bin").exists() {
        ensure_same_run(dir, r)?;
        return pool::command(
            Command::new(bin)
                .args(["md", "--quiet", "--resume"])
                .arg(dir),
            &what,
        );
    }
    // beside the run (not with_extension: the name holds dots)
    let parent = dir.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(parent)?;
    let spec = parent.join(format!("{}.toml", r.name()));
    std::fs::write(&spec, r.spec())?;
    pool::command(
        Command::new(bin)
            .args(["md", "--quiet", "--force", "--spec"])
            .arg(&spec)
            .arg("--out")
            .arg(dir),
        &what,
    )
}

/// Refuses to resume the run in `dir` when its run.toml is not the spec of `r` (e.g. a run
/// of an older plan with other snapshots or another box under the same name).
fn ensure_same_run(dir: &Path, r: &MdRun) -> Result<()> {
    use jamflow::run::spec::MdSpec;
    let mut want = MdSpec::parse(Path::new("plan"), &r.spec())?;
    let have = MdSpec::read(&dir.join("run.toml"))?;
    // what jamflow md resolves when it starts a run
    want.jamflow_version.clone_from(&have.jamflow_version);
    if want.md.dt.is_none() {
        want.md.dt = have.md.dt;
    }
    if !matches!(r.boundary, MdBoundary::Walls { .. }) {
        want.walls = have.walls;
    }
    anyhow::ensure!(
        want == have,
        "{}: its run.toml is not the plan's spec of {} (a run of an older plan?); remove it \
         or use another --dir",
        dir.display(),
        r.name()
    );
    Ok(())
}

/// Runs the MD set with `jobs` workers, then `jamflow chi4` on each run (strain windows from
/// one snapshot to a third of the run, 30 log-spaced, origins after strain 0.2 of start-up)
/// with its jackknife blocks, and keeps its profile in the blocks' intervals
/// ([`PROFILE_BLOCKS`]). Returns the run directories, in the order of `runs`.
pub fn run_all(bin: &Path, base: &Path, runs: &[MdRun], jobs: usize) -> Result<Vec<PathBuf>> {
    let t0 = std::time::Instant::now();
    pool::run(runs.iter().cloned(), jobs, "MD run", |r| {
        let dir = base.join(r.name());
        let t = std::time::Instant::now();
        run_one(bin, &dir, &r)?;
        let transient = (0.2 * r.strain).min(0.2);
        let grid = [
            "--gamma-min".to_string(),
            r.frame_strain().to_string(),
            "--gamma-max".into(),
            ((r.strain - transient) / 3.0).to_string(),
            "--ngamma".into(),
            "30".into(),
        ];
        super::chi4_with_blocks(bin, &dir, transient, &grid)?;
        // the profile in the chi4 blocks' intervals: what the report and the compact results
        // keep of profile.csv
        let prof = jamflow::analysis::md::ProfileBlocks::of_run(&dir, transient, CHI4_BLOCKS)?;
        jamflow::io::write_atomic(
            &dir.join(PROFILE_BLOCKS),
            serde_json::to_string(&prof)?.as_bytes(),
        )?;
        eprintln!(
            "paper: {} done in {:.0} s (MD total {:.0} s)",
            r.name(),
            t.elapsed().as_secs_f64(),
            t0.elapsed().as_secs_f64()
        );
        Ok(())
    })?;
    Ok(runs.iter().map(|r| base.join(r.name())).collect())
}

/// True when the MD run in `dir` has finished and its chi4 and profile blocks are made
/// (final.data, chi4_blocks/done.txt, profile_blocks.json).
fn finished(dir: &Path) -> bool {
    dir.join("final.data").exists()
        && dir.join(CHI4_BLOCKS_DIR).join("done.txt").exists()
        && dir.join(PROFILE_BLOCKS).exists()
}

/// True when `out` holds the export of `r` (its done marker, written last).
pub fn exported(out: &Path, r: &MdRun) -> bool {
    out.join(r.name())
        .join(CHI4_BLOCKS_DIR)
        .join("done.txt")
        .exists()
}

/// `--export` of the MD set: each run of `runs` under `base` that has [`finished`] is copied
/// to `out/<name>`: run.toml, chi4.json, its jackknife blocks (`chi4_blocks/<k>/chi4.json` and
/// done.txt, which records the snapshots they came from: the export's done marker) and
/// profile_blocks.json, ~0.2 MB where the run takes up to 100 MB. Written beside it, then
/// renamed, so an export is whole or absent; a run whose export holds the same done.txt is
/// skipped. Returns how many runs were exported.
pub fn export_finished(base: &Path, runs: &[MdRun], out: &Path) -> Result<usize> {
    let mut exported = 0;
    let done = |d: &Path| std::fs::read_to_string(d.join(CHI4_BLOCKS_DIR).join("done.txt")).ok();
    for r in runs {
        let (src, dst) = (base.join(r.name()), out.join(r.name()));
        if !finished(&src) || (done(&dst).is_some() && done(&dst) == done(&src)) {
            continue;
        }
        write_export(out, &r.name(), |tmp| {
            copy_chi4(&src, tmp)?;
            for f in ["run.toml", PROFILE_BLOCKS] {
                std::fs::copy(src.join(f), tmp.join(f))?;
            }
            Ok(())
        })?;
        exported += 1;
    }
    Ok(exported)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run directory of the plan's run resumes; one whose run.toml has other snapshots
    /// (an older plan under the same name) is refused.
    #[test]
    fn an_md_run_of_another_spec_is_not_resumed() {
        let r = super::super::plan::md_plan(false, true).remove(0);
        let dir = std::env::temp_dir().join(format!("jamflow-xtask-md-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let write = |text: &str| {
            let mut s = jamflow::run::spec::MdSpec::parse(Path::new("plan"), text).unwrap();
            s.md.dt = Some(0.0314); // jamflow md writes the timestep it resolved
            std::fs::write(dir.join("run.toml"), s.to_toml()).unwrap();
        };
        write(&r.spec());
        ensure_same_run(&dir, &r).unwrap();
        let other = MdRun {
            snap_strain: 2.0 * r.snap_strain,
            ..r.clone()
        };
        write(&other.spec());
        let e = ensure_same_run(&dir, &r).unwrap_err().to_string();
        assert!(e.contains("not the plan's spec"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
