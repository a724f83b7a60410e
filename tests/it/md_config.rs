//! `jamflow md --config`: an MD run that starts from a walled MD data file (a previous run's
//! final.data) instead of a quench, its geometry checks, and `jamflow eval` on MD data files.

use crate::util::{csv_numbers, input_error, ok, tmp};
use std::fs;

/// 120 mobile discs between walls 12 d apart; one row per step, so the last row of a run is
/// its final state's instantaneous observables.
const SPEC: &str = "[system]\nn = 120\nphi = 0.9\nseed = 4\n\n[md]\nstrain_rate = 1e-2\nsteps = 1000\n\n[walls]\ngap = 12.0\nthickness = 3.0\n\n[minimize]\nftol = 1e-10\n\n[output]\nsample_every = 1\nsnapshot_every = 500\ncheckpoint_every = 1000\nprofile_bins = 6\n";

/// A run continued from another's final.data starts where that one stopped: its initial.data
/// is the final.data (every line after the title, bit for bit: positions, types and
/// velocities carry over), and its first sample has the same kinetic energy and contacts
/// (exact: same velocities, same positions), potential energy (1e-12 relative: the same pairs
/// summed in another list order) and stresses within 5e-3 relative (the damping forces of
/// the first evaluation come from the full-step velocities, those of the last step of the
/// previous run from half-step ones: they differ by b dt/2 |a_n|; seen 6e-4). Then
/// `jamflow eval` of the MD file gives the same potential energy.
#[test]
fn continuing_from_final_data_matches_the_last_sample() {
    let d = tmp();
    let p = d.path();
    fs::write(p.join("s.toml"), SPEC).unwrap();
    ok(p, &["md", "--spec", "s.toml", "--quiet", "--out", "A"]);
    ok(
        p,
        &[
            "md",
            "--spec",
            "s.toml",
            "--config",
            "A/final.data",
            "--steps",
            "100",
            "--quiet",
            "--out",
            "B",
        ],
    );
    let fin = fs::read_to_string(p.join("A/final.data")).unwrap();
    let ini = fs::read_to_string(p.join("B/initial.data")).unwrap();
    assert!(
        fin.lines().skip(1).eq(ini.lines().skip(1)),
        "initial.data != final.data"
    );
    let run = fs::read_to_string(p.join("B/run.toml")).unwrap();
    assert!(
        run.contains("config = ") && run.contains("A/final.data"),
        "{run}"
    );

    let last = csv_numbers(&p.join("A/observables.csv")).pop().unwrap();
    let first = csv_numbers(&p.join("B/observables.csv")).remove(0);
    assert_eq!((last[0], first[0]), (1000.0, 0.0), "step");
    let h: Vec<&str> = jamflow::run::columns::MD_OBSERVABLES.names().collect();
    let col = |name: &str| h.iter().position(|c| *c == name).unwrap();
    for c in ["kinetic_energy", "contacts", "z"] {
        assert_eq!(first[col(c)], last[col(c)], "{c}");
    }
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    let pe = col("potential_energy");
    assert!(rel(first[pe], last[pe]) < 1e-12, "potential energy");
    for c in [
        "shear_stress_wall",
        "shear_stress_bottom",
        "normal_stress_wall",
        "shear_stress_virial",
        "pressure",
    ] {
        let r = rel(first[col(c)], last[col(c)]);
        assert!(
            r < 5e-3 && first[col(c)] != 0.0,
            "{c}: {} vs {} ({r:e})",
            first[col(c)],
            last[col(c)]
        );
    }
    assert_eq!(first[col("work_injected")], 0.0);
    assert_eq!(csv_numbers(&p.join("B/observables.csv")).len(), 101);

    // eval: every disc (walls included) as a plain disc, contact forces only
    let out = ok(p, &["eval", "A/final.data", "--json", "--forces", "f.txt"]);
    let e: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let nt = fin.lines().find(|l| l.ends_with(" atoms")).unwrap();
    assert_eq!(e["n"].to_string(), nt.split(' ').next().unwrap());
    assert!(rel(e["energy"].as_f64().unwrap(), last[pe]) < 1e-12, "{e}");
    let forces = fs::read_to_string(p.join("f.txt")).unwrap();
    assert_eq!(
        forces.lines().count(),
        1 + e["n"].as_u64().unwrap() as usize
    );
}

/// Data files that do not fit the spec are refused (exit 2), naming the file, and nothing is
/// written: another wall geometry, a Lees-Edwards spec, an AQS (atomic) file, a walled file
/// without its top wall, and a wrong diameter.
#[test]
fn mismatched_data_files_are_refused() {
    let d = tmp();
    let p = d.path();
    fs::write(p.join("s.toml"), SPEC.replace("steps = 1000", "steps = 10")).unwrap();
    ok(p, &["md", "--spec", "s.toml", "--quiet", "--out", "A"]);
    let run = |spec: &str, data: &str, needles: &[&str]| {
        fs::write(p.join("t.toml"), spec).unwrap();
        input_error(
            p,
            &[
                "md", "--spec", "t.toml", "--config", data, "--quiet", "--out", "r",
            ],
            needles,
        );
        assert!(!p.join("r").exists(), "nothing written on bad input");
    };
    run(
        &SPEC.replace("gap = 12.0", "gap = 13.0"),
        "A/final.data",
        &["A/final.data", "box height", "[walls]"],
    );
    run(
        &SPEC.replace("[md]\n", "[md]\nboundary = \"lees-edwards\"\n"),
        "A/final.data",
        &["A/final.data", "only walled runs"],
    );
    ok(
        p,
        &["prepare", "--n", "64", "--phi", "0.9", "--out", "aqs.data"],
    );
    run(SPEC, "aqs.data", &["aqs.data", "atom_style sphere"]);
    let fin = fs::read_to_string(p.join("A/final.data")).unwrap();
    let no_top: String = fin
        .lines()
        .map(|l| {
            let t: Vec<&str> = l.split(' ').collect();
            if t.len() == 7 && (t[1] == "5" || t[1] == "6") {
                format!(
                    "{} {} {}",
                    t[0],
                    if t[1] == "5" { "3" } else { "4" },
                    t[2..].join(" ")
                )
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    fs::write(p.join("no_top.data"), no_top).unwrap();
    run(SPEC, "no_top.data", &["no_top.data", "no top wall discs"]);
    let bad_d = fin.replacen(" 1 1 ", " 1 1.2 ", 1);
    assert_ne!(bad_d, fin);
    fs::write(p.join("bad_d.data"), bad_d).unwrap();
    run(SPEC, "bad_d.data", &["bad_d.data", "diameter 1.2"]);
    // eval names a broken MD file too
    input_error(p, &["eval", "bad_d.data"], &["bad_d.data", "diameter"]);
}
