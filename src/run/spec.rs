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
    /// Checks every parameter's range; errors name the TOML key. The first error is
    /// reported, in the order of run.toml's tables (system and the box it makes, potential,
    /// aqs and the run's length, minimize, neighbor, chi4, event_dump).
    pub fn validate(&self) -> Result<()> {
        first(self.errors())
    }

    /// [`AqsSpec::validate`] for a spec read from `file` (then overridden by flags): the
    /// error reported is the one whose key comes first in the file, named with the file and
    /// line ([`first_in_file`]).
    pub fn check(&self, file: Option<&Path>) -> Result<()> {
        first_in_file(self.errors(), file, toml::Value::try_from(self).ok())
    }

    /// Every section's first error, in [`AqsSpec::validate`]'s order.
    fn errors(&self) -> Vec<Error> {
        let mut errors = Vec::new();
        let mut add = |r: Result<()>| errors.extend(r.err());
        if self.config.is_none() {
            let system = self.system.validate("system.");
            let valid = system.is_ok();
            add(system);
            if valid {
                self.box_fits().into_iter().for_each(|e| add(Err(e)));
            }
        }
        add(self.potential.validate("potential."));
        let aqs = self.aqs.validate("aqs.");
        let valid = aqs.is_ok();
        add(aqs);
        if valid {
            add(run_length(
                "aqs.steps",
                self.aqs.steps,
                self.aqs.steps as f64 * self.aqs.dgamma,
                "steps x dgamma",
            ));
        }
        add(self.minimize.validate("minimize."));
        let skin = self.neighbor.skin;
        if !(skin.is_finite() && skin > 0.0) {
            add(Err(Error::invalid(
                "neighbor.skin",
                skin,
                "must be positive",
            )));
        }
        add(self.chi4.validate("chi4."));
        add(self.event_dump.validate("event_dump."));
        errors
    }

    /// The box of a fresh configuration must hold a pair through one image only, and the
    /// event dump's D2min neighborhood. Refused naming `system.n` (the box follows from N and
    /// phi); a D2min neighborhood too large for the box also names
    /// `event_dump.d2min_cutoff`, reported instead where the spec file sets that key first
    /// ([`first_in_file`]), so the message names the user's own input.
    fn box_fits(&self) -> Vec<Error> {
        let (n, phi) = (self.system.n, self.system.phi);
        let l = self.system.box_length();
        // the smallest even N whose box exceeds `need`, at this phi
        let n_for = |need: f64| {
            let per_disc = crate::state::disc_area(2) / 2.0;
            let m = (need * need * phi / per_disc).floor() + 1.0;
            format!("{:.0}", 2.0 * (m / 2.0).ceil())
        };
        let need = 2.0 * crate::state::MAX_CONTACT;
        if l < need {
            return vec![Error::invalid(
                "system.n",
                n,
                &format!(
                    "at phi = {phi} the box is L = {l:.3} d, shorter than twice the largest contact distance ({need} d): a pair would interact through two images; use N >= {}",
                    n_for(need)
                ),
            )];
        }
        let cutoff = self.event_dump.d2min_cutoff;
        // the tilt leaves the box width between L and L / sqrt(1.25)
        let half = 0.5 * l / 1.25f64.sqrt();
        if !(self.event_dump.enabled && cutoff.is_finite() && cutoff >= half) {
            return Vec::new();
        }
        let n_min = n_for(2.0 * 1.25f64.sqrt() * cutoff);
        vec![
            Error::invalid(
                "system.n",
                n,
                &format!(
                    "at phi = {phi} the box is L = {l:.3} d, too small for the event dump's D2min neighborhood: event_dump.d2min_cutoff = {cutoff} d must stay below half the sheared box width ({half:.3} d); use N >= {n_min}, lower event_dump.d2min_cutoff, or set event_dump.enabled = false"
                ),
            ),
            Error::invalid(
                "event_dump.d2min_cutoff",
                cutoff,
                &format!(
                    "must stay below half the sheared box width ({half:.3} d) of the box of N = {n} at phi = {phi} (L = {l:.3} d), for one minimum image per pair; lower it, raise system.n to {n_min} or more, or set event_dump.enabled = false"
                ),
            ),
        ]
    }
}

/// Discs of the run of `config` (read from it; 0 when it cannot be read: the run's own
/// error follows) or of a fresh `system`.
fn discs(config: &Option<PathBuf>, system: &SystemParams, md: bool) -> usize {
    match config {
        None => system.n,
        Some(p) if md => crate::io::lammps::read_md_data(p).map_or(0, |d| d.state.len()),
        Some(p) => crate::io::lammps::read_data(p).map_or(0, |s| s.len()),
    }
}

/// Frames written over `steps` steps every `every` steps (0: never; step 0 is written).
fn frames(steps: u64, every: u64) -> f64 {
    steps.checked_div(every).map_or(0.0, |k| 1.0 + k as f64)
}

impl AqsSpec {
    /// An estimate of the bytes the run writes, for the free-space warning (it errs high):
    /// a row of observables.csv (~400 bytes) per step, a dump frame (~60 bytes per disc)
    /// per `dump_every`, a snapshot (16 bytes per disc) per `snapshot_every`, and with the
    /// event dump a frame (~120 bytes per disc) for one step in ten (events are rarer).
    pub fn output_bytes(&self) -> f64 {
        let n = discs(&self.config, &self.system, false) as f64;
        let (steps, o) = (self.aqs.steps, &self.output);
        let events = if self.event_dump.enabled {
            0.1 * steps as f64
        } else {
            0.0
        };
        400.0 * steps as f64
            + frames(steps, o.dump_every) * 60.0 * n
            + frames(steps, o.snapshot_every) * (16.0 * n + 128.0)
            + events * 120.0 * n
    }
}

impl MdSpec {
    /// An estimate of the bytes the run writes, for the free-space warning (it errs high): a
    /// row of observables.csv (~400 bytes) and `profile_bins` rows of profile.csv (~100
    /// bytes) per `sample_every`, a snapshot (16 bytes per disc) per `snapshot_every`.
    pub fn output_bytes(&self) -> f64 {
        let n = discs(&self.config, &self.system, true) as f64;
        let (steps, o) = (self.md.steps, &self.output);
        frames(steps, o.sample_every) * (400.0 + 100.0 * o.profile_bins as f64)
            + frames(steps, o.snapshot_every) * (16.0 * n + 128.0)
    }
}

/// Longest run accepted, in steps (AQS strain steps, MD timesteps): 10^9. The cumulative
/// strain (or time) after k steps, k x dgamma in f64, resolves one step only to
/// k x 1.1e-16 of itself, 1e-7 at this limit; such a run would also take years.
pub const MAX_STEPS: u64 = 1_000_000_000;

/// Largest cumulative strain accepted, gamma = 10^6 (AQS: steps x dgamma; MD: steps x dt x
/// strain_rate). Unwrapped positions (snapshots, D2min, chi4) grow as gamma L, so their
/// absolute precision is gamma x 2.2e-16 box lengths: 2e-10 L at this limit.
pub const MAX_STRAIN: f64 = 1e6;

/// Refuses a run of `steps` (the key `key`) longer than [`MAX_STEPS`] or with a cumulative
/// `strain` (computed as `how`) above [`MAX_STRAIN`].
fn run_length(key: &str, steps: u64, strain: f64, how: &str) -> Result<()> {
    if steps > MAX_STEPS {
        return Err(Error::invalid(
            key,
            steps,
            &format!(
                "at most {MAX_STEPS} steps: beyond, the cumulative strain (or time) resolves one step only to steps x 1.1e-16 of itself (f64), and the run would take years"
            ),
        ));
    }
    if strain > MAX_STRAIN {
        return Err(Error::invalid(
            key,
            steps,
            &format!(
                "the cumulative strain {how} = {strain:e} exceeds {MAX_STRAIN:e}: unwrapped positions grow as strain x L and would keep less than 2e-10 box lengths of precision"
            ),
        ));
    }
    Ok(())
}

/// The first of `errors`, if any.
fn first(errors: Vec<Error>) -> Result<()> {
    errors.into_iter().next().map_or(Ok(()), Err)
}

/// The error to report of `errors` (in the documented order of a spec's `validate`): with
/// the spec `file`, the one whose key comes first in the file, as `file:line: ...`; keys the
/// file does not set (defaults) or that a flag overrode (the `resolved` spec holds another
/// value than the file) have no line, and come after, in the documented order.
pub fn first_in_file(
    errors: Vec<Error>,
    file: Option<&Path>,
    resolved: Option<toml::Value>,
) -> Result<()> {
    let located = file.zip(resolved).and_then(|(path, resolved)| {
        let text = crate::io::read_text(path).ok()?;
        let given: toml::Value = toml::from_str::<toml::Table>(&text).ok()?.into();
        let at = errors
            .iter()
            .enumerate()
            .filter_map(|(i, e)| {
                let Error::InvalidParameter { field, .. } = e else {
                    return None;
                };
                let line = key_line(&text, field)?;
                same(value_at(&given, field)?, value_at(&resolved, field)?).then_some((line, i))
            })
            .min()?;
        Some((path, at))
    });
    match located {
        Some((path, (line, i))) => Err(Error::Parse {
            path: path.to_path_buf(),
            line,
            msg: errors[i].to_string(),
        }),
        None => first(errors),
    }
}

/// The 1-based line of the dotted `key` ("aqs.steps") in TOML `text`, where it is set as
/// `key = value` under its `[table]` (or as a dotted key).
pub fn key_line(text: &str, key: &str) -> Option<usize> {
    let mut table = String::new();
    for (i, l) in text.lines().enumerate() {
        let l = l.trim();
        if let Some(h) = l.strip_prefix('[') {
            table = h.split(']').next().unwrap_or("").trim().to_string();
        } else if let Some((k, _)) = l.split_once('=') {
            let k = k.trim().trim_matches('"');
            let full = if table.is_empty() {
                k.to_string()
            } else {
                format!("{table}.{k}")
            };
            if full == key {
                return Some(i + 1);
            }
        }
    }
    None
}

fn value_at<'a>(v: &'a toml::Value, key: &str) -> Option<&'a toml::Value> {
    key.split('.').try_fold(v, |v, k| v.get(k))
}

/// Equal TOML values, an integer equal to a float (`dgamma = 1` is 1.0).
fn same(a: &toml::Value, b: &toml::Value) -> bool {
    let num = |v: &toml::Value| v.as_float().or(v.as_integer().map(|i| i as f64));
    match (num(a), num(b)) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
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
    /// Checks every parameter's range; errors name the TOML key. The first error is
    /// reported, in the order of run.toml's tables (system, potential, md and the run's
    /// length, walls, minimize, neighbor, output).
    pub fn validate(&self) -> Result<()> {
        first(self.errors())
    }

    /// [`MdSpec::validate`] for a spec read from `file` (then overridden by flags): the error
    /// reported is the one whose key comes first in the file, named with the file and line
    /// ([`first_in_file`]).
    pub fn check(&self, file: Option<&Path>) -> Result<()> {
        first_in_file(self.errors(), file, toml::Value::try_from(self).ok())
    }

    /// Every section's first error, in [`MdSpec::validate`]'s order.
    fn errors(&self) -> Vec<Error> {
        let mut errors = Vec::new();
        let mut add = |r: Result<()>| errors.extend(r.err());
        if self.config.is_none() {
            let system = self.system.validate("system.");
            let valid = system.is_ok();
            add(system);
            if valid {
                self.box_fits().into_iter().for_each(|e| add(Err(e)));
            }
        }
        add(self.potential.validate("potential."));
        let stiffness = self.potential.contact_stiffness();
        let md = self.md.validate("md.", stiffness);
        let valid = md.is_ok();
        add(md);
        if valid {
            let dt = self.md.timestep(stiffness);
            add(run_length(
                "md.steps",
                self.md.steps,
                self.md.steps as f64 * dt * self.md.strain_rate,
                "steps x dt x strain_rate",
            ));
        }
        if self.md.boundary == crate::protocol::md::Boundary::Walls {
            add(self.walls.validate("walls."));
        }
        add(self.minimize.validate("minimize."));
        let skin = self.neighbor.skin;
        if !(skin.is_finite() && skin > 0.0 && skin < 2.0) {
            add(Err(Error::invalid(
                "neighbor.skin",
                skin,
                "must lie in (0, 2) (the walls' y margin is 4 d)",
            )));
        }
        add(self.output.validate("output."));
        errors
    }
}

impl MdSpec {
    /// The box of a fresh configuration must hold a pair through one image only: refused
    /// naming `system.n` (the box follows from N, phi and, between walls, the gap), and
    /// `walls.gap`, reported instead where the spec file sets it first ([`first_in_file`]).
    fn box_fits(&self) -> Vec<Error> {
        use crate::protocol::md::Boundary;
        let (n, phi) = (self.system.n, self.system.phi);
        let need = 2.0 * crate::state::MAX_CONTACT;
        let walls = self.md.boundary == Boundary::Walls;
        if walls && self.walls.validate("walls.").is_err() {
            return Vec::new();
        }
        let width = |n: usize| {
            if walls {
                self.walls.box_length_x(n, phi)
            } else {
                SystemParams { n, ..self.system }.box_length()
            }
        };
        let l = width(n);
        if l >= need {
            return Vec::new();
        }
        // the smallest even N whose box is wide enough (the width grows with N): doubled
        // past it, then bisected
        let (mut lo, mut hi) = (n, n + 2 - n % 2);
        for _ in 0..64 {
            if width(hi) >= need {
                break;
            }
            (lo, hi) = (hi, 2 * hi);
        }
        while hi - lo > 2 {
            let mid = (lo + hi) / 4 * 2;
            if width(mid) >= need {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let n_min = hi;
        let what = if walls {
            format!(
                "between walls {} d apart the box is Lx = {l:.3} d wide",
                self.walls.gap
            )
        } else {
            format!("the box is L = {l:.3} d")
        };
        let reason = format!(
            "at phi = {phi} {what}, narrower than twice the largest contact distance ({need} d): a pair would interact through two images"
        );
        let mut e = vec![Error::invalid(
            "system.n",
            n,
            &format!("{reason}; use N >= {n_min}"),
        )];
        if walls {
            e.push(Error::invalid(
                "walls.gap",
                self.walls.gap,
                &format!("with N = {n}, {reason}; narrow the gap or raise system.n"),
            ));
        }
        e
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
