//! The sweep spec (`SPEC.toml`): a grid of state points and a base run spec for
//! everything else.
//!
//! ```toml
//! [grid]
//! protocol = "aqs"            # or ["aqs", "md"]
//! n = [64, 256]
//! phi = [0.86, 0.90]
//! seed = [1, 2, 3]
//! # strain_rate = [1e-4, 1e-3]  # MD grids only (required there, rejected for AQS)
//!
//! [base.aqs]                  # the AQS jobs' run.toml, minus [system] (the grid's)
//! steps = 2000
//! [base.minimize]
//! ftol = 1e-12
//! [base.output]
//! checkpoint_every = 100
//! # [base.md]                 # the MD jobs' [md] table, all but strain_rate (the grid's)
//! # steps = 100000
//! # [base.walls]              # their [walls]
//! # [base.md_output]          # their [output] (in timesteps)
//! # sample_every = 100
//! ```

use super::Protocol;
use crate::error::{Error, Result};
use crate::minimize::MinimizeParams;
use crate::neighbor::NeighborParams;
use crate::protocol::aqs::AqsParams;
use crate::protocol::prepare::SystemParams;
use crate::run::spec::{AqsSpec, OutputParams};
use serde::{Deserialize, Deserializer, Serialize};
use std::path::{Path, PathBuf};

/// A list in the spec that may also be written as one value (`seed = 1`).
fn one_or_many<'de, D, T>(d: D) -> std::result::Result<Vec<T>, D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de>,
{
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum OneOrMany<T> {
        One(T),
        Many(Vec<T>),
    }
    Ok(match OneOrMany::deserialize(d)? {
        OneOrMany::One(x) => vec![x],
        OneOrMany::Many(v) => v,
    })
}

/// The grid: every combination of these values is one job.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    /// Protocols.
    #[serde(deserialize_with = "one_or_many")]
    pub protocol: Vec<Protocol>,
    /// Numbers of discs N (even).
    #[serde(deserialize_with = "one_or_many")]
    pub n: Vec<usize>,
    /// Packing fractions phi.
    #[serde(deserialize_with = "one_or_many")]
    pub phi: Vec<f64>,
    /// Seeds of the initial configurations.
    #[serde(deserialize_with = "one_or_many")]
    pub seed: Vec<u64>,
    /// MD shear rates gamma-dot, in 1/t_0 (MD grids only).
    #[serde(default, deserialize_with = "one_or_many")]
    pub strain_rate: Vec<f64>,
}

/// Everything a job's run spec holds besides its grid coordinates.
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Base {
    /// The pair potential of every job (`[base.potential]`; harmonic if absent). A
    /// potential other than the default enters the state point, so job ids of harmonic
    /// sweeps stay as they were.
    #[serde(default)]
    pub potential: crate::potential::PotentialSpec,
    /// The AQS protocol of the AQS jobs.
    #[serde(default)]
    pub aqs: AqsParams,
    /// The minimizer.
    #[serde(default)]
    pub minimize: MinimizeParams,
    /// The neighbor list.
    #[serde(default)]
    pub neighbor: NeighborParams,
    /// Output intervals.
    #[serde(default)]
    pub output: OutputParams,
    /// The MD jobs' `[md]` table (all but `strain_rate`, which the grid gives).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub md: Option<toml::Table>,
    /// The MD jobs' wall geometry (`[walls]` of their run spec).
    #[serde(default)]
    pub walls: crate::protocol::walls::WallParams,
    /// The MD jobs' output intervals in timesteps (`[output]` of their run spec).
    #[serde(default)]
    pub md_output: crate::protocol::md::MdOutputParams,
}

/// A sweep spec file.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// The grid.
    pub grid: Grid,
    /// The base run spec.
    #[serde(default)]
    pub base: Base,
    /// Where the spec was read from (for messages).
    #[serde(skip)]
    pub path: PathBuf,
}

/// One job: its grid coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    /// Protocol.
    pub protocol: Protocol,
    /// N.
    pub n: usize,
    /// phi.
    pub phi: f64,
    /// Seed.
    pub seed: u64,
    /// MD shear rate (None for AQS).
    pub strain_rate: Option<f64>,
    /// The pair potential (in the state point only when it is not the default).
    pub potential: crate::potential::PotentialSpec,
}

impl Point {
    /// The signac state point: `{"protocol", "n", "phi", "seed"}`, for MD
    /// `"strain_rate"`, and `"potential": {"kind", "k"}` unless it is the default (harmonic,
    /// k = 1), so the ids of harmonic jobs do not depend on the potential's existence.
    pub fn statepoint(&self) -> serde_json::Value {
        let mut m = serde_json::Map::new();
        m.insert("protocol".into(), self.protocol.name().into());
        m.insert("n".into(), self.n.into());
        m.insert("phi".into(), self.phi.into());
        m.insert("seed".into(), self.seed.into());
        if let Some(r) = self.strain_rate {
            m.insert("strain_rate".into(), r.into());
        }
        if !self.potential.is_default() {
            m.insert(
                "potential".into(),
                serde_json::to_value(self.potential).expect("a potential serializes"),
            );
        }
        serde_json::Value::Object(m)
    }

    /// Reads a state point written by [`Point::statepoint`]; `path` names the file in errors.
    pub fn from_statepoint(path: &Path, v: &serde_json::Value) -> Result<Point> {
        let bad = |msg: &str| Error::Parse {
            path: path.to_path_buf(),
            line: 1,
            msg: msg.to_string(),
        };
        let o = v.as_object().ok_or_else(|| bad("not a JSON object"))?;
        let protocol = match o.get("protocol").and_then(|p| p.as_str()) {
            Some("aqs") => Protocol::Aqs,
            Some("md") => Protocol::Md,
            _ => return Err(bad("`protocol` must be \"aqs\" or \"md\"")),
        };
        let n = o
            .get("n")
            .and_then(|x| x.as_u64())
            .ok_or_else(|| bad("`n` must be a whole number"))? as usize;
        let phi = o
            .get("phi")
            .and_then(|x| x.as_f64())
            .ok_or_else(|| bad("`phi` must be a number"))?;
        let seed = o
            .get("seed")
            .and_then(|x| x.as_u64())
            .ok_or_else(|| bad("`seed` must be a whole number"))?;
        let strain_rate = o.get("strain_rate").and_then(|x| x.as_f64());
        let potential = match o.get("potential") {
            None => Default::default(),
            Some(p) => {
                serde_json::from_value(p.clone()).map_err(|e| bad(&format!("`potential`: {e}")))?
            }
        };
        Ok(Point {
            protocol,
            n,
            phi,
            seed,
            strain_rate,
            potential,
        })
    }
}

impl SweepSpec {
    /// Reads and checks a spec; errors name the file, the key and the line.
    pub fn read(path: &Path) -> Result<SweepSpec> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::parse(path, &text)
    }

    /// Parses spec text; `path` is used in messages only.
    pub fn parse(path: &Path, text: &str) -> Result<SweepSpec> {
        let mut s: SweepSpec = crate::run::spec::parse_toml(path, text)?;
        s.path = path.to_path_buf();
        s.check()?;
        Ok(s)
    }

    fn check(&self) -> Result<()> {
        let g = &self.grid;
        let spec_err = |msg: String| Error::Spec {
            path: self.path.clone(),
            msg,
        };
        for (k, len) in [
            ("grid.protocol", g.protocol.len()),
            ("grid.n", g.n.len()),
            ("grid.phi", g.phi.len()),
            ("grid.seed", g.seed.len()),
        ] {
            if len == 0 {
                return Err(spec_err(format!("`{k}` is empty: give at least one value")));
            }
        }
        let has_md = g.protocol.contains(&Protocol::Md);
        if has_md && g.strain_rate.is_empty() {
            return Err(spec_err(
                "`grid.strain_rate` is required when grid.protocol has md".into(),
            ));
        }
        if !has_md && !g.strain_rate.is_empty() {
            return Err(spec_err(
                "`grid.strain_rate`: AQS grids have no strain rate (AQS is the zero-rate limit)"
                    .into(),
            ));
        }
        for &r in &g.strain_rate {
            if !(r.is_finite() && r > 0.0) {
                return Err(Error::invalid("grid.strain_rate", r, "must be positive"));
            }
        }
        fn dupes<T: PartialEq + std::fmt::Debug>(k: &str, v: &[T]) -> Result<()> {
            for (i, x) in v.iter().enumerate() {
                if v[..i].contains(x) {
                    return Err(Error::invalid(k, format!("{x:?}"), "appears twice"));
                }
            }
            Ok(())
        }
        dupes("grid.protocol", &g.protocol)?;
        dupes("grid.n", &g.n)?;
        dupes("grid.phi", &g.phi)?;
        dupes("grid.seed", &g.seed)?;
        dupes("grid.strain_rate", &g.strain_rate)?;
        for &n in &g.n {
            for &phi in &g.phi {
                SystemParams { n, phi, seed: 0 }.validate("grid.")?;
            }
        }
        if g.protocol.contains(&Protocol::Aqs) {
            self.aqs_spec(&Point {
                protocol: Protocol::Aqs,
                n: g.n[0],
                phi: g.phi[0],
                seed: g.seed[0],
                strain_rate: None,
                potential: self.base.potential,
            })?
            .validate()
            .map_err(|e| spec_err(format!("[base]: {e}")))?;
        }
        if has_md {
            for &strain_rate in &g.strain_rate {
                super::md::md_spec(
                    &self.base,
                    &Point {
                        protocol: Protocol::Md,
                        n: g.n[0],
                        phi: g.phi[0],
                        seed: g.seed[0],
                        strain_rate: Some(strain_rate),
                        potential: self.base.potential,
                    },
                )
                .and_then(|s| s.validate())
                .map_err(|e| spec_err(format!("[base]: {e}")))?;
            }
        }
        Ok(())
    }

    /// Every point of the grid, in a fixed order (protocol, n, phi, seed, strain rate).
    pub fn points(&self) -> Vec<Point> {
        let g = &self.grid;
        let mut out = Vec::new();
        for &protocol in &g.protocol {
            let rates: Vec<Option<f64>> = match protocol {
                Protocol::Aqs => vec![None],
                Protocol::Md => g.strain_rate.iter().map(|&r| Some(r)).collect(),
            };
            for &n in &g.n {
                for &phi in &g.phi {
                    for &seed in &g.seed {
                        for &strain_rate in &rates {
                            out.push(Point {
                                protocol,
                                n,
                                phi,
                                seed,
                                strain_rate,
                                potential: self.base.potential,
                            });
                        }
                    }
                }
            }
        }
        out
    }

    /// The resolved AQS run spec of an AQS point.
    pub fn aqs_spec(&self, p: &Point) -> Result<AqsSpec> {
        let b = &self.base;
        Ok(AqsSpec {
            config: None,
            system: SystemParams {
                n: p.n,
                phi: p.phi,
                seed: p.seed,
            },
            potential: p.potential,
            aqs: b.aqs,
            minimize: b.minimize,
            neighbor: b.neighbor,
            output: b.output,
            ..AqsSpec::default()
        })
    }

    /// The text of the job's `run.toml`.
    pub fn run_toml(&self, p: &Point) -> Result<String> {
        match p.protocol {
            Protocol::Aqs => Ok(self.aqs_spec(p)?.to_toml()),
            Protocol::Md => super::md::run_toml(&self.base, p),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(t: &str) -> Result<SweepSpec> {
        SweepSpec::parse(Path::new("s.toml"), t)
    }

    #[test]
    fn grid_expands_in_order() {
        let s = parse(
            "[grid]\nprotocol = \"aqs\"\nn = [64, 100]\nphi = 0.9\nseed = [1, 2, 3]\n[base.aqs]\nsteps = 10\n",
        )
        .unwrap();
        let p = s.points();
        assert_eq!(p.len(), 6);
        assert_eq!((p[0].n, p[0].seed), (64, 1));
        assert_eq!((p[5].n, p[5].seed), (100, 3));
        let spec = s.aqs_spec(&p[4]).unwrap();
        assert_eq!(spec.aqs.steps, 10);
        assert_eq!(spec.system.seed, 2);
    }

    #[test]
    fn bad_grids_are_named() {
        let base = "n = [64]\nphi = [0.9]\nseed = [1]\n";
        let e = parse(&format!(
            "[grid]\nprotocol = \"aqs\"\nstrain_rate = 1e-3\n{base}"
        ));
        assert!(e
            .unwrap_err()
            .to_string()
            .contains("AQS grids have no strain rate"));
        let e = parse(&format!("[grid]\nprotocol = [\"aqs\", \"md\"]\n{base}"));
        assert!(e.unwrap_err().to_string().contains("grid.strain_rate"));
        let e = parse("[grid]\nprotocol = \"aqs\"\nn = [63]\nphi = [0.9]\nseed = [1]\n");
        assert!(e.unwrap_err().to_string().contains("grid.n"));
        let e = parse("[grid]\nprotocol = \"aqs\"\nn = [64, 64]\nphi = [0.9]\nseed = [1]\n");
        assert!(e.unwrap_err().to_string().contains("appears twice"));
        let e = parse(&format!(
            "[grid]\nprotocol = \"aqs\"\n{base}[base.aqs]\nstepz = 3\n"
        ))
        .unwrap_err()
        .to_string();
        assert!(e.contains("stepz") && e.contains("line 7"), "{e}");
        let e = parse(&format!(
            "[grid]\nprotocol = \"aqs\"\n{base}[base.aqs]\ndgamma = 1\n"
        ))
        .unwrap_err()
        .to_string();
        assert!(e.contains("aqs.dgamma"), "{e}");
        let e = parse(&format!(
            "[grid]\nprotocol = \"aqs\"\n{base}[base.system]\nn = 4\n"
        ))
        .unwrap_err()
        .to_string();
        assert!(e.contains("system"), "{e}");
    }

    #[test]
    fn statepoint_round_trips() {
        let p = Point {
            protocol: Protocol::Md,
            n: 64,
            phi: 0.9,
            seed: 2,
            strain_rate: Some(1e-5),
            potential: Default::default(),
        };
        let back = Point::from_statepoint(Path::new("x"), &p.statepoint()).unwrap();
        assert_eq!(p, back);
        // the id signac 2.4.1 gives this state point
        assert_eq!(
            super::super::statepoint::job_id(&p.statepoint()).unwrap(),
            "5b54ac54e84a3c85cb9626bbbeca7ec1"
        );
        // another potential is a coordinate of the state point (another job)
        let q = Point {
            potential: crate::potential::PotentialSpec::new(
                crate::potential::PotentialKind::Hertzian,
                1.0,
            ),
            ..p
        };
        let sp = q.statepoint();
        assert_eq!(sp["potential"]["kind"], "hertzian");
        assert_eq!(Point::from_statepoint(Path::new("x"), &sp).unwrap(), q);
        assert_ne!(
            super::super::statepoint::job_id(&sp).unwrap(),
            "5b54ac54e84a3c85cb9626bbbeca7ec1"
        );
    }
}
