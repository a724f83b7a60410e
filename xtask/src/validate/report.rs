//! The check table of `cargo xtask validate`: one [`Row`] per compared quantity, printed
//! and written as `validate.md` and `validate.json`.

use super::Sabotage;
use anyhow::Result;
use serde::Serialize;
use std::path::Path;

/// One line of the table.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    tier: String,
    case: String,
    quantity: String,
    jamflow: f64,
    lammps: f64,
    difference: f64,
    /// NaN for an informational row.
    tolerance: f64,
    pass: bool,
}

impl Row {
    /// The quantity compared.
    pub fn quantity(&self) -> &str {
        &self.quantity
    }

    /// Whether the row passes (always, for an informational row).
    pub fn pass(&self) -> bool {
        self.pass
    }

    fn informational(&self) -> bool {
        self.tolerance.is_nan()
    }
}

/// What one row compares: which tier, case and quantity, both engines' values, their
/// difference in the tier's measure and the tolerance on it (NaN: information only).
#[derive(Clone, Copy, Debug)]
pub struct Check<'a> {
    /// Tier label, e.g. "T1".
    pub tier: &'a str,
    /// The configuration or run.
    pub case: &'a str,
    /// The quantity, with its measure where it is not plain.
    pub quantity: &'a str,
    /// jamflow's value.
    pub jamflow: f64,
    /// LAMMPS's value (or the target).
    pub lammps: f64,
    /// The difference in the tier's measure (absolute, relative, in standard errors, ...).
    pub difference: f64,
    /// The row passes when `difference <= tolerance`.
    pub tolerance: f64,
}

impl From<Check<'_>> for Row {
    fn from(c: Check<'_>) -> Row {
        Row {
            tier: c.tier.into(),
            case: c.case.into(),
            quantity: c.quantity.into(),
            jamflow: c.jamflow,
            lammps: c.lammps,
            difference: c.difference,
            tolerance: c.tolerance,
            pass: c.tolerance.is_nan() || c.difference <= c.tolerance,
        }
    }
}

/// The markdown table of `rows`.
fn markdown(rows: &[Row]) -> String {
    let mut md = String::from("| tier | case | quantity | jamflow | LAMMPS | difference | tolerance | result |\n|---|---|---|---|---|---|---|---|\n");
    for r in rows {
        let tol = if r.informational() {
            "info".to_string()
        } else {
            format!("{:.1e}", r.tolerance)
        };
        let res = if r.informational() {
            ""
        } else if r.pass {
            "PASS"
        } else {
            "FAIL"
        };
        let esc = |t: &str| t.replace('|', "\\|");
        md.push_str(&format!(
            "| {} | {} | {} | {:.12e} | {:.12e} | {:.3e} | {} | {} |\n",
            r.tier,
            esc(&r.case),
            esc(&r.quantity),
            r.jamflow,
            r.lammps,
            r.difference,
            tol,
            res
        ));
    }
    md
}

/// Prints the table and a summary line, writes `validate.md` and `validate.json` into
/// `out`; errors if any row fails.
pub fn write(rows: &[Row], out: &Path, seconds: f64, sabotage: Option<Sabotage>) -> Result<()> {
    let md = markdown(rows);
    let fails = rows.iter().filter(|r| !r.pass).count();
    let checked = rows.iter().filter(|r| !r.informational()).count();
    print!("{md}");
    println!(
        "\n{} passed, {} failed ({} informational rows; {:.0} s)",
        checked - fails,
        fails,
        rows.len() - checked,
        seconds
    );
    std::fs::create_dir_all(out)?;
    std::fs::write(out.join("validate.md"), &md)?;
    let json = serde_json::json!({
        "sabotage": sabotage.map(|s| format!("{s:?}")),
        "seconds": seconds,
        "rows": rows,
    });
    std::fs::write(
        out.join("validate.json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    if fails > 0 {
        anyhow::bail!(
            "{fails} validation rows FAILED (see {}/validate.md)",
            out.display()
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{markdown, Check, Row};

    fn row(difference: f64, tolerance: f64) -> Row {
        Row::from(Check {
            tier: "T1",
            case: "N=8 | tilt",
            quantity: "energy",
            jamflow: 1.0,
            lammps: 1.0,
            difference,
            tolerance,
        })
    }

    #[test]
    fn a_row_passes_within_its_tolerance_and_an_info_row_always() {
        assert!(row(1e-11, 1e-10).pass());
        assert!(row(1e-10, 1e-10).pass());
        assert!(!row(2e-10, 1e-10).pass());
        assert!(row(1e9, f64::NAN).pass());
    }

    #[test]
    fn the_table_marks_pass_fail_and_info_and_escapes_bars() {
        let md = markdown(&[row(0.0, 1e-10), row(1.0, 0.0), row(1.0, f64::NAN)]);
        let lines: Vec<&str> = md.lines().collect();
        assert_eq!(lines.len(), 5);
        assert!(lines[2].ends_with("| 1.0e-10 | PASS |"), "{}", lines[2]);
        assert!(lines[3].ends_with("| 0.0e0 | FAIL |"), "{}", lines[3]);
        assert!(lines[4].ends_with("| info |  |"), "{}", lines[4]);
        assert!(lines[2].contains("N=8 \\| tilt"), "{}", lines[2]);
    }
}
