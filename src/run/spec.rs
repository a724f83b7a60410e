//! Run specs (`run.toml`): every parameter of an AQS or MD run, with defaults. Command-line
//! flags override them; the fully resolved spec is written into the run directory.

use crate::error::{Error, Result};
use crate::minimize::MinimizeParams;
use crate::neighbor::NeighborParams;
use crate::observables::chi4::Chi4Params;
use crate::observables::d2min::EventDumpParams;
use crate::potential::PotentialSpec;
use crate::protocol::aqs::AqsParams;
use crate::protocol::prepare::SystemParams;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Output intervals, in strain steps (0 means never; step 0 is always written).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputParams {
    /// Steps between checkpoints.
    pub checkpoint_every: u64,
    /// Steps between LAMMPS dump frames (trajectory.lammpstrj).
    pub dump_every: u64,
    /// Steps between position snapshots (`snapshots/pos_<step>.npy`).
    pub snapshot_every: u64,
}

/// The file methods of a spec type: `read` and `parse` (unknown or mistyped keys are errors
/// naming the key, line and column) and `to_toml`.
macro_rules! spec_file {
    ($t:ty) => {
        impl $t {
            /// Reads a spec; unknown or mistyped keys are errors naming the key, line and column.
            pub fn read(path: &Path) -> Result<$t> {
                read_toml(path)
            }

            /// Parses spec text; `path` is used in messages only.
            pub fn parse(path: &Path, text: &str) -> Result<$t> {
                parse_toml(path, text)
            }

            /// The spec as TOML text.
            pub fn to_toml(&self) -> String {
                toml::to_string_pretty(self).expect("a spec always serializes")
            }
        }
    };
}

/// Reads a TOML file into `T`; unknown or mistyped keys are errors naming the key, line and
/// column (serde's `deny_unknown_fields` on every spec table).
pub fn read_toml<T: serde::de::DeserializeOwned>(path: &Path) -> Result<T> {
    let text = crate::io::read_text(path)?;
    parse_toml(path, &text)
}

/// Parses TOML text into `T`; `path` is used in messages only.
pub fn parse_toml<T: serde::de::DeserializeOwned>(path: &Path, text: &str) -> Result<T> {
    toml::from_str(text).map_err(|e| Error::Spec {
        path: path.to_path_buf(),
        msg: e.to_string().trim_end().to_string(),
    })
}

impl Default for OutputParams {
    fn default() -> Self {
        OutputParams {
            checkpoint_every: 100,
            dump_every: 100,
            snapshot_every: 10,
        }
    }
}

/// A complete AQS run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AqsSpec {
    /// jamflow version that resolved the spec (informational).
    #[serde(default = "version")]
    pub jamflow_version: String,
    /// Start from this LAMMPS data file instead of a random quench of `system`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config: Option<PathBuf>,
    /// N, phi and seed for a fresh configuration.
    #[serde(default)]
    pub system: SystemParams,
    /// The pair potential (`[potential]`; harmonic if absent, and not written when it is
    /// the default, so harmonic run.toml files read and compare as before).
    #[serde(default, skip_serializing_if = "PotentialSpec::is_default")]
    pub potential: PotentialSpec,
    /// The strain protocol.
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
    /// chi4 accumulated during the run (off by default).
    #[serde(default)]
    pub chi4: Chi4Params,
    /// The per-event dump with non-affine displacements and D2min.
    #[serde(default)]
    pub event_dump: EventDumpParams,
}

fn version() -> String {
    env!("CARGO_PKG_VERSION").to_string()
}

impl Default for AqsSpec {
    fn default() -> Self {
        AqsSpec {
            jamflow_version: version(),
            config: None,
            system: SystemParams::default(),
            potential: PotentialSpec::default(),
            aqs: AqsParams::default(),
            minimize: MinimizeParams::default(),
            neighbor: NeighborParams::default(),
            output: OutputParams::default(),
            chi4: Chi4Params::default(),
            event_dump: EventDumpParams::default(),
        }
    }
}

spec_file!(AqsSpec);

impl AqsSpec {
    /// Checks every parameter's range; errors name the TOML key.
    pub fn validate(&self) -> Result<()> {
        if self.config.is_none() {
            self.system.validate("system.")?;
        }
        self.potential.validate("potential.")?;
        self.aqs.validate("aqs.")?;
        self.minimize.validate("minimize.")?;
        self.chi4.validate("chi4.")?;
        self.event_dump.validate("event_dump.")?;
        let skin = self.neighbor.skin;
        if !(skin.is_finite() && skin > 0.0) {
            return Err(Error::invalid("neighbor.skin", skin, "must be positive"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_spec_round_trips_through_toml() {
        let s = AqsSpec::default();
        let back = AqsSpec::parse(Path::new("run.toml"), &s.to_toml()).unwrap();
        assert_eq!(s, back);
    }

    #[test]
    fn unknown_and_mistyped_keys_are_named() {
        let e = AqsSpec::parse(Path::new("r.toml"), "[aqs]\nstepz = 3\n").unwrap_err();
        let m = e.to_string();
        assert!(
            m.starts_with("r.toml:") && m.contains("stepz") && m.contains("line 2"),
            "{m}"
        );
        let e = AqsSpec::parse(Path::new("r.toml"), "[aqs]\ndgamma = \"big\"\n").unwrap_err();
        assert!(
            e.to_string().contains("dgamma") || e.to_string().contains("line 2"),
            "{e}"
        );
    }
}

/// A complete MD run (`jamflow md`): N mobile discs, phi and seed of the quench, the MD
/// protocol, the wall geometry, the quench's minimizer, the neighbor list and the outputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MdSpec {
    /// jamflow version that resolved the spec (informational).
    #[serde(default = "version")]
    pub jamflow_version: String,
    /// Start from this MD data file (atom_style sphere, types 1/2 mobile, 3/4 bottom wall,
    /// 5/6 top wall, with velocities: e.g. a run's `final.data`) instead of a quench of
    /// `system`; its box must match `[walls]` (walled runs only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config: Option<PathBuf>,
    /// N (mobile discs), phi (over the whole box, walls included) and seed of the quench.
    #[serde(default)]
    pub system: SystemParams,
    /// The pair potential (`[potential]`; harmonic if absent, and not written when it is
    /// the default, so harmonic run.toml files read and compare as before).
    #[serde(default, skip_serializing_if = "PotentialSpec::is_default")]
    pub potential: PotentialSpec,
    /// Boundary, strain rate, steps, dt, damping, mass.
    #[serde(default)]
    pub md: crate::protocol::md::MdParams,
    /// Gap and wall thickness (walls only).
    #[serde(default)]
    pub walls: crate::protocol::walls::WallParams,
    /// The minimizer of the initial quench.
    #[serde(default)]
    pub minimize: MinimizeParams,
    /// The neighbor list.
    #[serde(default)]
    pub neighbor: NeighborParams,
    /// Output intervals.
    #[serde(default)]
    pub output: crate::protocol::md::MdOutputParams,
}

impl Default for MdSpec {
    fn default() -> Self {
        MdSpec {
            jamflow_version: version(),
            config: None,
            system: SystemParams::default(),
            potential: PotentialSpec::default(),
            md: Default::default(),
            walls: Default::default(),
            minimize: MinimizeParams::default(),
            neighbor: NeighborParams::default(),
            output: Default::default(),
        }
    }
}

spec_file!(MdSpec);

impl MdSpec {
    /// Checks every parameter's range; errors name the TOML key.
    pub fn validate(&self) -> Result<()> {
        if self.config.is_none() {
            self.system.validate("system.")?;
        }
        self.potential.validate("potential.")?;
        self.md
            .validate("md.", self.potential.contact_stiffness())?;
        if self.md.boundary == crate::protocol::md::Boundary::Walls {
            self.walls.validate("walls.")?;
        }
        self.minimize.validate("minimize.")?;
        self.output.validate("output.")?;
        let skin = self.neighbor.skin;
        if !(skin.is_finite() && skin > 0.0 && skin < 2.0) {
            return Err(Error::invalid(
                "neighbor.skin",
                skin,
                "must lie in (0, 2) (the walls' y margin is 4 d)",
            ));
        }
        Ok(())
    }
}

/// True when spec text is an MD spec (it has an `[md]` table); a spec with both `[aqs]` and
/// `[md]` is an error, since a run is one protocol.
pub fn is_md_spec(path: &Path, text: &str) -> Result<bool> {
    let t: toml::Table = parse_toml(path, text)?;
    match (t.contains_key("aqs"), t.contains_key("md")) {
        (true, true) => Err(Error::Spec {
            path: path.to_path_buf(),
            msg: "has both [aqs] and [md]: a run is one protocol".into(),
        }),
        (_, md) => Ok(md),
    }
}

/// The spec of either protocol, as a run directory's `run.toml` holds it.
#[derive(Clone, Debug, PartialEq)]
pub enum RunSpec {
    /// Athermal quasistatic shear.
    Aqs(AqsSpec),
    /// Dissipative MD.
    Md(MdSpec),
}

impl RunSpec {
    /// Reads a `run.toml` of either protocol.
    pub fn read(path: &Path) -> Result<RunSpec> {
        RunSpec::parse(path, &crate::io::read_text(path)?)
    }

    /// Parses spec text of either protocol: a spec with an `[md]` table is MD, anything else
    /// AQS; `path` is used in messages only.
    pub fn parse(path: &Path, text: &str) -> Result<RunSpec> {
        if is_md_spec(path, text)? {
            Ok(RunSpec::Md(parse_toml(path, text)?))
        } else {
            Ok(RunSpec::Aqs(parse_toml(path, text)?))
        }
    }

    /// The spec as TOML text.
    pub fn to_toml(&self) -> String {
        match self {
            RunSpec::Aqs(s) => s.to_toml(),
            RunSpec::Md(s) => s.to_toml(),
        }
    }
}

#[cfg(test)]
mod md_spec_tests {
    use super::*;

    #[test]
    fn md_spec_round_trips_and_names_bad_keys() {
        let s = MdSpec::default();
        assert_eq!(MdSpec::parse(Path::new("m.toml"), &s.to_toml()).unwrap(), s);
        let e = MdSpec::parse(
            Path::new("m.toml"),
            "[md]
strain_rat = 1e-3\n",
        )
        .unwrap_err();
        let m = e.to_string();
        assert!(m.starts_with("m.toml:") && m.contains("strain_rat"), "{m}");
        let e = MdSpec::parse(Path::new("m.toml"), "[md]\nboundary = \"pbc\"\n").unwrap_err();
        assert!(e.to_string().contains("line 2"), "{e}");
    }
}
