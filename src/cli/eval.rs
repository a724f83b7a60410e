//! `jamflow eval`: energy, stresses, contacts and the Hessian response of one configuration.

use super::help;
use anyhow::Context;
use clap::Args;
use jamflow::io::{fmt_f64, fmt_human};
use jamflow::potential::{PotentialKind, PotentialSpec};
use std::path::PathBuf;

#[derive(Args)]
#[command(after_help = help::examples(&[
    ("jamflow eval runs/aqs_N900_phi0.86_seed1/final.data", "the last minimum of a run"),
    ("jamflow eval init.data --json", "one JSON object, full precision"),
    ("jamflow eval init.data --forces f.txt --rattlers r.txt", "per-disc forces, rattler ids"),
]))]
pub struct EvalArgs {
    /// LAMMPS data file: atom_style atomic, or an MD file (atom_style sphere: every disc,
    /// walls included, as a plain disc in the periodic box; contact forces only).
    pub data: PathBuf,
    /// Print one flat JSON object with round-trip precision (default: aligned text, 6
    /// significant digits).
    #[arg(long)]
    pub json: bool,
    /// Also write per-disc forces (id fx fy) to this file.
    #[arg(long)]
    pub forces: Option<PathBuf>,
    /// Also write the rattler ids, one per line, to this file.
    #[arg(long)]
    pub rattlers: Option<PathBuf>,
    /// Pair potential (k = 1).
    #[arg(long, value_enum, default_value_t = PotentialKind::Harmonic)]
    pub potential: PotentialKind,
}

/// Runs the command.
pub fn run(a: EvalArgs) -> anyhow::Result<()> {
    let state = jamflow::io::lammps::read_any_data(&a.data)?;
    let potential = PotentialSpec::new(a.potential, 1.0);
    let r = jamflow::with_potential!(potential, |p| {
        jamflow::protocol::evaluate_state_with(state, p)
    });
    if let Some(p) = &a.forces {
        let mut t = String::from("# id fx fy\n");
        for (i, f) in r.forces.iter().enumerate() {
            t.push_str(&format!("{} {} {}\n", i + 1, fmt_f64(f.x), fmt_f64(f.y)));
        }
        jamflow::io::write_atomic(p, t.as_bytes()).context("writing forces")?;
    }
    if let Some(p) = &a.rattlers {
        let t: String = r.rattler_ids.iter().map(|i| format!("{i}\n")).collect();
        jamflow::io::write_atomic(p, t.as_bytes()).context("writing rattlers")?;
    }
    if a.json {
        println!("{}", serde_json::to_string(&r.summary)?);
    } else {
        print!("{}", text(&r.summary)?);
    }
    Ok(())
}

/// The summary as aligned text for people: one `name value` line per field in the documented
/// (the struct's, the JSON's) order, names padded to the longest, numbers to 6 digits.
fn text(summary: &impl serde::Serialize) -> anyhow::Result<String> {
    let rows = ordered_fields(&serde_json::to_string(summary)?)?;
    let w = rows.iter().map(|(k, _)| k.len()).max().unwrap_or(0);
    let mut s = String::new();
    for (k, v) in rows {
        let v = match v {
            serde_json::Value::Number(x) if x.is_f64() => fmt_human(x.as_f64().unwrap_or(f64::NAN)),
            other => other.to_string(),
        };
        s.push_str(&format!("{k:<w$}  {v}\n"));
    }
    Ok(s)
}

/// The fields of a flat JSON object in the order they appear (serde_json's `Map` sorts them).
fn ordered_fields(json: &str) -> anyhow::Result<Vec<(String, serde_json::Value)>> {
    struct Ordered(Vec<(String, serde_json::Value)>);
    impl<'de> serde::Deserialize<'de> for Ordered {
        fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V;
            impl<'de> serde::de::Visitor<'de> for V {
                type Value = Ordered;
                fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                    f.write_str("a JSON object")
                }
                fn visit_map<A: serde::de::MapAccess<'de>>(
                    self,
                    mut m: A,
                ) -> Result<Ordered, A::Error> {
                    let mut v = Vec::new();
                    while let Some(e) = m.next_entry()? {
                        v.push(e);
                    }
                    Ok(Ordered(v))
                }
            }
            d.deserialize_map(V)
        }
    }
    Ok(serde_json::from_str::<Ordered>(json)?.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_keeps_the_documented_order_and_aligns() {
        #[derive(serde::Serialize)]
        struct S {
            n: usize,
            phi: f64,
            lowest_eigenvalue: Option<f64>,
        }
        let t = text(&S {
            n: 900,
            phi: 0.8600000000000048,
            lowest_eigenvalue: None,
        })
        .unwrap();
        assert_eq!(
            t,
            "n                  900\nphi                0.86\nlowest_eigenvalue  null\n"
        );
    }
}
