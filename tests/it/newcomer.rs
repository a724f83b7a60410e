//! A newcomer's first hour (issue 15): `--help` with defaults, units, ranges and examples; the
//! commands printed after a run; numbers for people; `analyze` on a directory of runs; the
//! README's key tables held to the spec structs and to `--help`.

use crate::util::{ok, stderr, stdout, tmp};
use jamflow::run::spec::{AqsSpec, MdSpec};

/// The help text of one option: its line and the lines below it up to the next option.
fn option_help<'a>(help: &'a str, flag: &str) -> &'a str {
    let start = help
        .find(&format!("{flag} "))
        .or_else(|| help.find(&format!("{flag}\n")))
        .unwrap_or_else(|| panic!("{flag} missing from\n{help}"));
    let rest = &help[start + flag.len()..];
    let end = rest
        .find("\n      --")
        .or_else(|| rest.find("\n  -h"))
        .unwrap_or(rest.len());
    &help[start..start + flag.len() + end]
}

#[test]
fn every_numeric_option_shows_its_unit_range_and_default() {
    let d = tmp();
    let cases: &[(&[&str], &[&str])] = &[
        (
            &["aqs"],
            &[
                "--n",
                "--phi",
                "--seed",
                "--steps",
                "--dgamma",
                "--ftol",
                "--checkpoint-every",
                "--dump-every",
                "--snapshot-every",
            ],
        ),
        (
            &["md"],
            &[
                "--n",
                "--phi",
                "--seed",
                "--strain-rate",
                "--steps",
                "--dt",
                "--damping",
                "--mass",
                "--sample-every",
                "--snapshot-every",
                "--checkpoint-every",
            ],
        ),
        (&["prepare"], &["--n", "--phi", "--seed", "--ftol"]),
        (
            &["export-lammps"],
            &["--n", "--phi", "--seed", "--steps", "--dgamma", "--ftol"],
        ),
        (&["analyze"], &["--bins", "--zero-pressure"]),
        (
            &["chi4"],
            &[
                "--a-min",
                "--a-max",
                "--na",
                "--gamma-min",
                "--gamma-max",
                "--ngamma",
            ],
        ),
    ];
    for (cmd, flags) in cases {
        let args: Vec<&str> = cmd.iter().copied().chain(["--help"]).collect();
        let help = stdout(&ok(d.path(), &args));
        for f in *flags {
            let h = option_help(&help, f);
            for tag in ["[unit: ", "[range: ", "[default: "] {
                assert!(
                    h.contains(tag),
                    "`jamflow {}` {f} lacks {tag}:\n{h}",
                    cmd.join(" ")
                );
            }
        }
    }
}

#[test]
fn help_defaults_are_the_spec_defaults() {
    let d = tmp();
    let aqs = stdout(&ok(d.path(), &["aqs", "--help"]));
    let s = AqsSpec::default();
    let want = [
        ("--steps", s.aqs.steps.to_string()),
        ("--dgamma", jamflow::io::fmt_human(s.aqs.dgamma)),
        ("--ftol", jamflow::io::fmt_human(s.minimize.ftol)),
        ("--n", s.system.n.to_string()),
        ("--snapshot-every", s.output.snapshot_every.to_string()),
    ];
    for (f, v) in want {
        let h = option_help(&aqs, f);
        assert!(
            h.contains(&format!("[default: {v}]")),
            "{f}: want {v}:\n{h}"
        );
    }
    let md = stdout(&ok(d.path(), &["md", "--help"]));
    let m = MdSpec::default();
    let h = option_help(&md, "--steps");
    assert!(h.contains(&format!("[default: {}]", m.md.steps)), "{h}");
}

#[test]
fn every_subcommand_has_examples_and_aqs_warns_of_a_full_run() {
    let d = tmp();
    for cmd in [
        &["prepare"][..],
        &["aqs"],
        &["eval"],
        &["run"],
        &["sweep", "init"],
        &["sweep", "run"],
        &["sweep", "slurm"],
        &["export-lammps"],
        &["chi4"],
        &["md"],
        &["analyze"],
        &["scaling"],
        &["figures"],
    ] {
        let args: Vec<&str> = cmd.iter().copied().chain(["--help"]).collect();
        let help = stdout(&ok(d.path(), &args));
        let ex = help
            .split("Examples:\n")
            .nth(1)
            .unwrap_or_else(|| panic!("`jamflow {}` has no examples:\n{help}", cmd.join(" ")));
        let n = ex.lines().take_while(|l| l.starts_with("  ")).count();
        assert!(
            (2..=4).contains(&n)
                && ex
                    .lines()
                    .take(n)
                    .all(|l| l.contains("jamflow") || l.contains("lmp")),
            "`jamflow {}`: {n} examples:\n{ex}",
            cmd.join(" ")
        );
    }
    let aqs = stdout(&ok(d.path(), &["aqs", "--help"]));
    let s = AqsSpec::default();
    assert!(
        aqs.contains("A bare `jamflow aqs` starts a full run")
            && aqs.contains(&format!("{} steps", s.aqs.steps)),
        "{aqs}"
    );
}

#[test]
fn a_run_prints_its_next_commands_and_analyze_takes_a_directory_of_runs() {
    let d = tmp();
    let p = d.path();
    let out = ok(
        p,
        &[
            "aqs", "--n", "64", "--phi", "0.9", "--steps", "60", "--out", "runs/a", "--quiet",
        ],
    );
    let err = stderr(&out);
    for c in [
        "jamflow analyze runs/a",
        "jamflow figures --analysis runs/a --out runs/a/figures",
        "jamflow eval runs/a/final.data",
    ] {
        assert!(err.contains(c), "no `{c}` in\n{err}");
    }
    ok(
        p,
        &[
            "aqs", "--n", "64", "--phi", "0.9", "--seed", "2", "--steps", "60", "--out", "runs/b",
            "--quiet",
        ],
    );
    // the parent directory of two runs: both analyzed, as `figures --analysis runs` takes it
    let err = stderr(&ok(p, &["analyze", "runs"]));
    assert!(p.join("runs/a/analysis.json").exists() && p.join("runs/b/analysis.json").exists());
    assert!(
        err.contains("next: jamflow figures --analysis runs"),
        "{err}"
    );
    // phi for people: 6 significant digits at most, not 0.9000000000000012
    for l in err.lines().filter(|l| l.contains("phi=")) {
        let phi = l
            .split("phi=")
            .nth(1)
            .unwrap()
            .split_whitespace()
            .next()
            .unwrap();
        let digits = phi.trim_start_matches("0.").trim_start_matches('0').len();
        assert!(digits <= 6, "phi printed as {phi}: {l}");
    }
    // a short run's warning says how long a run would be needed, and the command
    for w in err.lines().filter(|l| l.contains("no steady state")) {
        assert!(
            w.contains("steps of") && w.contains("jamflow aqs --spec runs/"),
            "{w}"
        );
    }
    // figure 1 with runs at one phi: one panel (the run near 0.847 is the lowest-phi run)
    ok(p, &["figures", "--analysis", "runs", "--out", "figs"]);
    let svg = std::fs::read_to_string(p.join("figs/fig1_stress_strain.svg")).unwrap();
    assert_eq!(svg.matches("Stress-strain").count(), 1, "figure 1 panels");
}

#[test]
fn eval_text_is_in_the_json_order_aligned_and_rounded() {
    let d = tmp();
    let p = d.path();
    ok(
        p,
        &["prepare", "--n", "64", "--phi", "0.9", "--out", "init.data"],
    );
    let json = stdout(&ok(p, &["eval", "init.data", "--json"]));
    // the keys in the order the JSON text has them (the documented order)
    let keys: Vec<String> = json
        .trim()
        .trim_matches(|c| c == '{' || c == '}')
        .split(',')
        .map(|kv| kv.split(':').next().unwrap().trim_matches('"').to_string())
        .collect();
    assert_eq!(&keys[..3], ["n", "phi", "tilt"], "{json}");
    let text = stdout(&ok(p, &["eval", "init.data"]));
    let lines: Vec<&str> = text.lines().collect();
    let text_keys: Vec<&str> = lines
        .iter()
        .map(|l| l.split_whitespace().next().unwrap())
        .collect();
    assert_eq!(text_keys, keys, "{text}");
    // values start in one column, past the longest key
    let col = keys.iter().map(|k| k.len()).max().unwrap() + 2;
    for l in &lines {
        assert!(
            l.len() > col && l.as_bytes()[col - 1] == b' ' && l.as_bytes()[col] != b' ',
            "{text}"
        );
        let v = l[col..].trim();
        if v.parse::<f64>().is_ok() {
            let mantissa = v.split('e').next().unwrap().replace(['-', '.'], "");
            assert!(
                mantissa.trim_start_matches('0').len() <= 6,
                "{v} has more than 6 digits"
            );
        }
    }
}

/// The exported job starts from jamflow's step-0 minimum: start.data is converged, has the
/// energy of the `jamflow aqs` run's initial.data, and job.in says which start it is.
#[test]
fn export_lammps_writes_the_step0_minimum() {
    let d = tmp();
    let p = d.path();
    let sys = ["--n", "64", "--phi", "0.9", "--seed", "3", "--steps", "5"];
    ok(
        p,
        &[&["export-lammps"][..], &sys, &["--out", "lx"]].concat(),
    );
    ok(
        p,
        &[&["aqs"][..], &sys, &["--out", "run", "--quiet"]].concat(),
    );
    let job = std::fs::read_to_string(p.join("lx/job.in")).unwrap();
    assert!(
        job.contains("# Start (start.data): jamflow's step-0 minimum"),
        "{job}"
    );
    let eval = |f: &str| -> serde_json::Value {
        serde_json::from_slice(&ok(p, &["eval", f, "--json"]).stdout).unwrap()
    };
    let (s, i) = (eval("lx/start.data"), eval("run/initial.data"));
    let ftol = AqsSpec::default().minimize.ftol;
    assert!(s["force_norm"].as_f64().unwrap() <= ftol, "{s}");
    assert_eq!(s["energy"], i["energy"], "the same minimum as jamflow aqs");
    assert_eq!(s["shear_stress"], i["shear_stress"]);
    // the unminimized start stays on offer
    ok(
        p,
        &[
            &["export-lammps"][..],
            &sys,
            &["--start", "unminimized", "--out", "lu"],
        ]
        .concat(),
    );
    assert!(eval("lu/start.data")["force_norm"].as_f64().unwrap() > 1.0);
}

/// The exported job under MPI on 2 ranks, from the minimized start, follows `jamflow aqs` up
/// to the first plastic event within the T3 tolerance (|d sigma| <= 1e-9 k), and `analyze`
/// reads the job directory back.
#[test]
#[ignore = "needs the LAMMPS venv .venv/bin/{lmp,mpiexec} (`cargo xtask venv`)"]
fn lammps_export_under_mpi_follows_jamflow_to_the_first_event() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let (lmp, mpiexec) = (root.join(".venv/bin/lmp"), root.join(".venv/bin/mpiexec"));
    assert!(lmp.exists() && mpiexec.exists(), "run `cargo xtask venv`");
    let d = tmp();
    let p = d.path();
    let sys = [
        "--n", "900", "--phi", "0.86", "--seed", "1", "--steps", "100",
    ];
    ok(
        p,
        &[&["export-lammps"][..], &sys, &["--out", "lx"]].concat(),
    );
    ok(
        p,
        &[&["aqs"][..], &sys, &["--out", "run", "--quiet"]].concat(),
    );
    let o = std::process::Command::new(&mpiexec)
        .args(["-np", "2"])
        .arg(&lmp)
        .args(["-in", "job.in", "-screen", "none"])
        .current_dir(p.join("lx"))
        .env("LD_LIBRARY_PATH", root.join(".venv/lib"))
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "mpiexec lmp: {}",
        String::from_utf8_lossy(&o.stdout)
    );
    jamflow::run::lammps::import_lammps_run(&p.join("lx")).unwrap();
    let sigma = |f: &str| -> Vec<f64> {
        std::fs::read_to_string(p.join(f))
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(4).unwrap().parse().unwrap())
            .collect()
    };
    let (j, l) = (sigma("run/observables.csv"), sigma("lx/observables.csv"));
    assert_eq!(j.len(), l.len());
    let first_event: usize = std::fs::read_to_string(p.join("run/events.csv"))
        .unwrap()
        .lines()
        .nth(1)
        .map_or(j.len(), |r| r.split(',').next().unwrap().parse().unwrap());
    assert!(first_event > 1, "an event at step {first_event}");
    for k in 0..first_event {
        assert!(
            (j[k] - l[k]).abs() <= 1e-9,
            "step {k}: jamflow {} LAMMPS {}",
            j[k],
            l[k]
        );
    }
    ok(p, &["analyze", "lx", "--transient", "0"]);
    assert!(p.join("lx/analysis.json").exists());
}

// ------------------------------------------------------------------------------------------
// The README's key tables against the spec structs (one source for help and docs): `--help`
// takes its defaults from the structs' `Default` impls (src/cli/help.rs), and this test holds
// the README's tables to the same impls, so neither can drift from the code.

/// One row of a README key table: its keys (full TOML paths), its default, unit and meaning
/// cells.
#[derive(Debug)]
struct KeyRow {
    keys: Vec<String>,
    defaults: String,
    units: String,
    meaning: String,
}

/// The rows of the first key table after the line containing `title`. Keys after the first
/// of a row may omit the table (`minimize.ftol`, `max_iterations` = `minimize.max_iterations`).
fn key_table(readme: &str, title: &str) -> Vec<KeyRow> {
    let at = readme
        .find(title)
        .unwrap_or_else(|| panic!("README has no `{title}`"));
    readme[at..]
        .lines()
        .skip_while(|l| !l.starts_with("| key |"))
        .skip(2)
        .take_while(|l| l.starts_with("| "))
        .map(|l| {
            let cells: Vec<&str> = l
                .trim_start_matches("| ")
                .trim_end_matches(" |")
                .splitn(4, " | ")
                .collect();
            assert_eq!(cells.len(), 4, "a key row has 4 cells: {l}");
            let names: Vec<&str> = cells[0].split(", ").map(|k| k.trim_matches('`')).collect();
            let prefix = names[0].rsplit_once('.').map_or("", |(p, _)| p);
            let keys = names
                .iter()
                .map(|k| {
                    if k.contains('.') || prefix.is_empty() {
                        k.to_string()
                    } else {
                        format!("{prefix}.{k}")
                    }
                })
                .collect();
            KeyRow {
                keys,
                defaults: cells[1].to_string(),
                units: cells[2].to_string(),
                meaning: cells[3].to_string(),
            }
        })
        .collect()
}

/// Every leaf of a TOML table by its dotted path.
fn leaves(
    prefix: &str,
    v: &toml::Value,
    out: &mut std::collections::BTreeMap<String, toml::Value>,
) {
    match v {
        toml::Value::Table(t) => {
            for (k, v) in t {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                leaves(&p, v, out);
            }
        }
        _ => {
            out.insert(prefix.to_string(), v.clone());
        }
    }
}

/// The default spec's keys and values, `[potential]` included (the spec leaves it out when
/// it is the default).
fn default_keys<T: serde::Serialize>(spec: &T) -> std::collections::BTreeMap<String, toml::Value> {
    let mut out = std::collections::BTreeMap::new();
    leaves("", &toml::Value::try_from(spec).unwrap(), &mut out);
    let pot = toml::Value::try_from(jamflow::potential::PotentialSpec::default()).unwrap();
    leaves("potential", &pot, &mut out);
    out.remove("jamflow_version");
    out
}

/// A README default against the struct's: numbers as numbers (1e6 is 1000000), names without
/// their backticks.
fn same_default(readme: &str, code: &toml::Value) -> bool {
    let r = readme.trim().trim_matches('`');
    match code {
        toml::Value::Integer(i) => r.parse::<f64>().is_ok_and(|x| x == *i as f64),
        toml::Value::Float(f) => r.parse::<f64>().is_ok_and(|x| x == *f),
        toml::Value::Boolean(b) => r == b.to_string(),
        toml::Value::String(s) => r == s,
        _ => false,
    }
}

/// Checks `rows` against `code` (removing what they cover): each key exists with the default
/// the README gives. Three forms are not a list of values: `unset` (the key is absent by
/// default), `t_c/50` (md.dt: absent, resolved from the contact time at run time) and a
/// `table.*` row whose meaning lists `` `name` value `` pairs (`minimize.fire.*`).
fn check_rows(
    rows: &[KeyRow],
    code: &mut std::collections::BTreeMap<String, toml::Value>,
    errors: &mut Vec<String>,
) {
    for row in rows {
        if row.keys.len() == 1 && row.keys[0].ends_with(".*") {
            let table = row.keys[0].trim_end_matches(".*");
            // `name` value pairs in the meaning
            let pairs: Vec<(String, String)> = row
                .meaning
                .split(", ")
                .filter_map(|p| {
                    let p = p.trim().strip_prefix('`')?;
                    let (name, value) = p.split_once("` ")?;
                    Some((format!("{table}.{name}"), value.to_string()))
                })
                .collect();
            if pairs.is_empty() {
                continue; // "as AQS": the caller compares the tables
            }
            for (k, v) in pairs {
                match code.remove(&k) {
                    Some(c) if same_default(&v, &c) => {}
                    Some(c) => errors.push(format!("`{k}`: README {v}, code {c}")),
                    None => errors.push(format!("`{k}`: in the README, not in the spec")),
                }
            }
            continue;
        }
        let values: Vec<&str> = row.defaults.split(", ").collect();
        let units = row.units.split(", ").count();
        if values.len() != row.keys.len() || units != row.keys.len() {
            errors.push(format!(
                "{:?}: {} keys, {} defaults, {units} units",
                row.keys,
                row.keys.len(),
                values.len()
            ));
            continue;
        }
        for (k, v) in row.keys.iter().zip(values) {
            if ["unset", "t_c/50"].contains(&v) {
                if let Some(c) = code.get(k) {
                    errors.push(format!(
                        "`{k}`: README {v}, but the code has the default {c}"
                    ));
                }
                continue;
            }
            match code.remove(k) {
                Some(c) if same_default(v, &c) => {}
                Some(c) => errors.push(format!("`{k}`: README {v}, code {c}")),
                None => errors.push(format!("`{k}`: in the README, not in the spec")),
            }
        }
    }
}

#[test]
fn readme_key_tables_match_the_spec_structs() {
    let readme = include_str!("../../README.md");
    let mut errors = Vec::new();

    // AQS: every key of AqsSpec::default(), with its default
    let aqs_rows = key_table(readme, "### run.toml keys");
    let mut aqs = default_keys(&AqsSpec::default());
    check_rows(&aqs_rows, &mut aqs, &mut errors);
    for k in aqs.keys() {
        errors.push(format!(
            "`{k}` (AQS): in the spec, not in the README's run.toml keys"
        ));
    }

    // MD: its own table; `[system]`, `[potential]` and `config` as for AQS, `minimize.*` "as
    // AQS" (so the MD minimizer defaults must be the AQS ones)
    let md_rows = key_table(readme, "MD spec keys");
    let mut md = default_keys(&MdSpec::default());
    check_rows(&md_rows, &mut md, &mut errors);
    let aqs_all = default_keys(&AqsSpec::default());
    let shared = |k: &str| {
        k.starts_with("system.") || k.starts_with("potential.") || k.starts_with("minimize.")
    };
    assert!(md_rows
        .iter()
        .any(|r| r.keys == ["minimize.*"] && r.defaults == "as AQS"));
    for (k, v) in &md {
        if !shared(k) {
            errors.push(format!(
                "`{k}` (MD): in the spec, not in the README's MD spec keys"
            ));
        } else if aqs_all.get(k) != Some(v) {
            errors.push(format!(
                "`{k}` (MD): README says as for AQS, but MD {v} and AQS {:?}",
                aqs_all.get(k)
            ));
        }
    }
    assert!(
        errors.is_empty(),
        "README key tables out of date:\n{}",
        errors.join("\n")
    );
    // the test reads what it should: both tables, and the fire pairs
    assert!(
        aqs_rows.len() >= 15 && md_rows.len() >= 7,
        "{aqs_rows:?}\n{md_rows:?}"
    );
}

/// The check above fails on a stale table: a changed default, a key the README lacks, and a
/// key the spec lacks.
#[test]
fn a_stale_readme_key_table_is_caught() {
    let readme = include_str!("../../README.md");
    let check = |text: &str| {
        let mut code = default_keys(&AqsSpec::default());
        let mut errors = Vec::new();
        check_rows(
            &key_table(text, "### run.toml keys"),
            &mut code,
            &mut errors,
        );
        errors.extend(code.keys().map(|k| format!("`{k}` missing")));
        errors
    };
    assert!(check(readme).is_empty(), "{:?}", check(readme));
    let row = "| `neighbor.skin` | 0.3 |";
    assert!(readme.contains(row));
    let changed = check(&readme.replace(row, "| `neighbor.skin` | 0.4 |"));
    assert!(
        changed
            .iter()
            .any(|e| e.contains("neighbor.skin") && e.contains("0.4")),
        "{changed:?}"
    );
    let renamed = check(&readme.replace(row, "| `neighbor.skins` | 0.3 |"));
    assert!(
        renamed
            .iter()
            .any(|e| e.contains("neighbor.skins") && e.contains("not in the spec")),
        "{renamed:?}"
    );
    assert!(
        renamed
            .iter()
            .any(|e| e.contains("`neighbor.skin` missing")),
        "{renamed:?}"
    );
    let fire = check(&readme.replace("`dtgrow` 1.1", "`dtgrow` 1.2"));
    assert!(
        fire.iter().any(|e| e.contains("minimize.fire.dtgrow")),
        "{fire:?}"
    );
}

/// Key -> (default, unit) of a table's plain rows.
fn key_cells(rows: &[KeyRow]) -> std::collections::BTreeMap<String, (String, String)> {
    let mut out = std::collections::BTreeMap::new();
    for r in rows {
        let d: Vec<&str> = r.defaults.split(", ").collect();
        let u: Vec<&str> = r.units.split(", ").collect();
        if d.len() == r.keys.len() && u.len() == r.keys.len() {
            for (k, (d, u)) in r.keys.iter().zip(d.iter().zip(u)) {
                out.insert(k.clone(), (d.to_string(), u.to_string()));
            }
        }
    }
    out
}

/// `--help` and the README key tables agree on the unit and the default of every option that
/// sets a spec key: the option names its key, e.g. `(aqs.steps)`, or is `--n`, `--phi`,
/// `--seed` (`system.*`).
#[test]
fn help_and_readme_agree_on_units_and_defaults() {
    let readme = include_str!("../../README.md");
    let aqs = key_cells(&key_table(readme, "### run.toml keys"));
    let mut md = aqs.clone();
    md.retain(|k, _| k.starts_with("system.") || k.starts_with("minimize."));
    md.extend(key_cells(&key_table(readme, "MD spec keys")));
    let d = tmp();
    let mut checked = 0;
    for (cmd, table) in [("aqs", &aqs), ("md", &md)] {
        let help = stdout(&ok(d.path(), &[cmd, "--help"]));
        let flags: Vec<&str> = help
            .lines()
            .filter_map(|l| l.trim_start().strip_prefix("--"))
            .filter_map(|l| l.split([' ', '\n']).next())
            .collect();
        for flag in flags {
            let flag = format!("--{flag}");
            let text = option_help(&help, &flag).replace('\n', " ");
            let key = match flag.as_str() {
                "--n" | "--phi" | "--seed" => format!("system.{}", &flag[2..]),
                _ => match table
                    .keys()
                    .find(|k| text.contains(&format!("({k})")) || text.contains(&format!("({k};")))
                {
                    Some(k) => k.clone(),
                    None => continue,
                },
            };
            let (default, unit) = &table[&key];
            let field = |name: &str| {
                let at = text.find(&format!("[{name}: "))? + name.len() + 3;
                // ranges hold brackets: the field ends at the first "] [" or the last "]"
                let rest = &text[at..];
                let end = rest.find("] [").unwrap_or_else(|| rest.rfind(']').unwrap());
                Some(rest[..end].trim().to_string())
            };
            // a name (an enum, a switch) has no unit: "-" in the README
            let h_unit = field("unit").unwrap_or_else(|| "-".into());
            assert_eq!(
                &h_unit, unit,
                "{cmd} {flag} ({key}): unit in --help and README"
            );
            let h_default =
                field("default").unwrap_or_else(|| panic!("{cmd} {flag}: no default in {text}"));
            if default == "t_c/50" {
                assert!(text.contains("default t_c/50"), "{cmd} {flag}: {text}");
            } else {
                let (a, b) = (h_default.parse::<f64>(), default.parse::<f64>());
                assert!(
                    matches!((a, b), (Ok(a), Ok(b)) if a == b)
                        || h_default == default.trim_matches('`'),
                    "{cmd} {flag} ({key}): --help default {h_default}, README {default}"
                );
            }
            checked += 1;
        }
    }
    // n, phi, seed, steps, dgamma, ftol, three intervals (aqs); the same three, strain rate,
    // steps, dt, damping, mass, three intervals (md)
    assert!(checked >= 20, "only {checked} options checked");
}
