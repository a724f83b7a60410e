//! LAMMPS data files: atom_style atomic (an AQS configuration) and atom_style sphere (an MD
//! configuration with walls and velocities), written and read by one parser over
//! [`AtomStyle`].

use super::MAX_ATOMS;
use crate::cell::Cell;
use crate::error::{Error, Result};
use crate::protocol::prepare::MAX_PHI;
use crate::state::{Species, State};
use crate::vec2::Vec2;
use std::fmt::Write as _;
use std::path::Path;

/// The two atom styles jamflow reads and writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AtomStyle {
    /// `id type x y z [ix iy iz]`, types 1 (small) and 2 (large).
    Atomic,
    /// `id type diameter density x y z [ix iy iz]`, types 1-6 ([`sphere_type`]), with an
    /// optional `Velocities` section `id vx vy vz wx wy wz`.
    Sphere,
}

impl AtomStyle {
    fn name(self) -> &'static str {
        match self {
            AtomStyle::Atomic => "atomic",
            AtomStyle::Sphere => "sphere",
        }
    }

    /// Columns of an Atoms line without and with image flags.
    fn columns(self) -> (usize, usize) {
        match self {
            AtomStyle::Atomic => (5, 8),
            AtomStyle::Sphere => (7, 10),
        }
    }

    /// Index of the x column.
    fn x_column(self) -> usize {
        match self {
            AtomStyle::Atomic => 2,
            AtomStyle::Sphere => 4,
        }
    }

    fn max_types(self) -> u32 {
        match self {
            AtomStyle::Atomic => 2,
            AtomStyle::Sphere => 6,
        }
    }

    fn min_atoms(self) -> usize {
        match self {
            AtomStyle::Atomic => 1,
            AtomStyle::Sphere => 2,
        }
    }
}

/// LAMMPS atom type of a disc of an MD data file in wall group `group` (0 mobile, 1 bottom
/// wall, 2 top wall): 1/2 mobile small/large, 3/4 bottom-wall, 5/6 top-wall
/// (`lammps-inputs/md.in` groups the walls by type).
pub fn sphere_type(species: Species, group: u32) -> u32 {
    2 * group + species.lammps_type()
}

/// The wall group (0, 1, 2) and species of sphere type `t` (1..=6).
fn sphere_group(t: u32) -> (u32, Species) {
    let sp = Species::from_lammps_type((t - 1) % 2 + 1).expect("type 1 or 2");
    ((t - 1) / 2, sp)
}

/// Text of a LAMMPS data file (atom_style atomic, triclinic) for `state`, positions wrapped
/// into the box. The title line records the cumulative strain, which the box tilt does not.
pub fn data_file_text(state: &State) -> String {
    let c = &state.cell;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "LAMMPS data file written by jamflow {} (cumulative strain {})\n",
        env!("CARGO_PKG_VERSION"),
        state.strain
    );
    let _ = writeln!(s, "{} atoms\n2 atom types\n", state.len());
    let _ = writeln!(s, "0 {} xlo xhi", c.lx);
    let _ = writeln!(s, "0 {} ylo yhi", c.ly);
    let _ = writeln!(s, "-0.5 0.5 zlo zhi");
    let _ = writeln!(s, "{} 0 0 xy xz yz\n", c.tilt_length());
    let _ = writeln!(s, "Masses\n\n1 1\n2 1\n\nAtoms # atomic\n");
    let wrapped = state.wrapped_positions();
    for i in state.by_id() {
        let (p, sp) = (wrapped[i], state.species[i]);
        let _ = writeln!(s, "{} {} {} {} 0", state.id[i], sp.lammps_type(), p.x, p.y);
    }
    s
}

/// Writes `state` as a LAMMPS data file, atomically.
pub fn write_data(path: &Path, state: &State) -> Result<()> {
    crate::io::write_atomic(path, data_file_text(state).as_bytes())
}

/// What an MD data file holds: the discs in atom-id order, which is wall-group order (mobile,
/// bottom wall, top wall).
#[derive(Clone, Debug, PartialEq)]
pub struct MdData {
    /// Positions (box origin moved to (0, 0), image flags applied), species, box.
    pub state: State,
    /// Lab-frame velocities, in d sqrt(k/m) (zero when the file has no `Velocities`).
    pub vel: Vec<Vec2>,
    /// Whether the file has a `Velocities` section.
    pub has_velocities: bool,
    /// Mobile discs (types 1/2), ids 1..=n_mobile.
    pub n_mobile: usize,
    /// Bottom-wall discs (types 3/4), the next ids.
    pub n_bottom: usize,
    /// Top-wall discs (types 5/6), the last ids.
    pub n_top: usize,
    /// Whether the header has an `xy xz yz` line (a Lees-Edwards box).
    pub tilted: bool,
}

/// Text of a LAMMPS data file (atom_style sphere: `id type diameter density x y z`, then a
/// `Velocities` section `id vx vy vz wx wy wz`) of an MD configuration, six atom types
/// ([`sphere_type`]), with `title` as its first line. The density column is 1; the deck sets
/// the masses explicitly, since LAMMPS would take them from a 3D sphere volume. Positions are
/// wrapped into the box (unchanged bits for a disc inside it), velocities are lab-frame. A
/// walled box stays orthogonal (`tilted` false: LAMMPS bins chunks in box units only then).
pub fn sphere_data_text(d: &MdData, title: &str) -> String {
    let state = &d.state;
    let c = &state.cell;
    let mut s = String::new();
    let _ = writeln!(s, "{title}\n");
    let _ = writeln!(s, "{} atoms\n6 atom types\n", state.len());
    let _ = writeln!(s, "0 {} xlo xhi", c.lx);
    let _ = writeln!(s, "0 {} ylo yhi", c.ly);
    let _ = writeln!(s, "-0.5 0.5 zlo zhi");
    if d.tilted {
        let _ = writeln!(s, "{} 0 0 xy xz yz", c.tilt_length());
    }
    let _ = writeln!(s, "\nAtoms # sphere\n");
    for (i, p) in state.wrapped_positions().iter().enumerate() {
        let group = u32::from(i >= d.n_mobile) + u32::from(i >= d.n_mobile + d.n_bottom);
        let _ = writeln!(
            s,
            "{} {} {} 1 {} {} 0",
            i + 1,
            sphere_type(state.species[i], group),
            2.0 * state.radius[i],
            p.x,
            p.y
        );
    }
    let _ = writeln!(s, "\nVelocities\n");
    for (i, v) in d.vel.iter().enumerate() {
        let _ = writeln!(s, "{} {} {} 0 0 0 0", i + 1, v.x, v.y);
    }
    s
}

/// Reads a LAMMPS data file (atom_style atomic; types 1 and 2; optional image flags, which
/// are applied). The box origin is moved to (0, 0). Errors name the file and line.
pub fn read_data(path: &Path) -> Result<State> {
    let text = crate::io::read_text(path)?;
    parse_data(path, &text)
}

/// Parses the text of an atomic LAMMPS data file; `path` is only used in error messages.
pub fn parse_data(path: &Path, text: &str) -> Result<State> {
    Ok(parse(path, text, AtomStyle::Atomic)?.state)
}

/// Reads an MD data file (atom_style sphere, types 1-6; see [`sphere_data_text`]).
/// Errors name the file and line.
pub fn read_md_data(path: &Path) -> Result<MdData> {
    let text = crate::io::read_text(path)?;
    parse_md_data(path, &text)
}

/// Parses the text of an MD data file; `path` is only used in error messages.
pub fn parse_md_data(path: &Path, text: &str) -> Result<MdData> {
    parse(path, text, AtomStyle::Sphere)
}

/// True when `text` is an atom_style sphere data file (its `Atoms` line says `# sphere`).
pub fn is_sphere_data(text: &str) -> bool {
    text.lines().any(|l| {
        let mut p = l.splitn(2, '#');
        p.next().map(str::trim) == Some("Atoms") && p.next().map(str::trim) == Some("sphere")
    })
}

/// Reads a data file of either style as a [`State`] of all its discs: atom_style atomic
/// ([`read_data`]) or an MD file (atom_style sphere, [`read_md_data`]; walls become plain
/// discs of their species, velocities are dropped).
pub fn read_any_data(path: &Path) -> Result<State> {
    let text = crate::io::read_text(path)?;
    let style = if is_sphere_data(&text) {
        AtomStyle::Sphere
    } else {
        AtomStyle::Atomic
    };
    Ok(parse(path, &text, style)?.state)
}

/// The header of a data file: counts and box.
struct Header {
    natoms: usize,
    ntypes: usize,
    cell: Cell,
    origin: Vec2,
    tilted: bool,
    /// Index of the first section line.
    end: usize,
    /// The line of the box (the last of `xlo xhi`, `ylo yhi`, `xy xz yz`).
    box_line: usize,
}

/// One parser for both styles; `path` is only used in error messages.
fn parse(path: &Path, text: &str, style: AtomStyle) -> Result<MdData> {
    let err = |line: usize, msg: String| Error::Parse {
        path: path.to_path_buf(),
        line,
        msg,
    };
    let lines: Vec<&str> = text.lines().collect();
    let num = |tok: &str, line: usize, what: &str| -> Result<f64> {
        tok.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| err(line, format!("cannot read {what} from `{tok}`")))
    };
    let h = parse_header(&lines, style, &err, &num)?;
    let (natoms, lx, ly, xy) = (h.natoms, h.cell.lx, h.cell.ly, h.cell.tilt_length());
    let mut pos = vec![None; natoms];
    let mut types = vec![0u32; natoms];
    let mut vel = vec![None; natoms];
    let mut atom_line = vec![0usize; natoms];
    let mut has_velocities = false;
    // the last section read, named when more rows follow it than the header declares
    let mut section = "section";
    let mut k = h.end;
    while k < lines.len() {
        let l = strip(lines[k]);
        let ln = k + 1;
        k += 1;
        if l.is_empty() {
            continue;
        }
        let count = match l {
            "Masses" => h.ntypes,
            "Velocities" => {
                has_velocities = true;
                natoms
            }
            "Atoms" => {
                let declared = lines[k - 1].split('#').nth(1).map(str::trim);
                if let Some(s) = declared.filter(|s| !s.is_empty() && *s != style.name()) {
                    return Err(err(
                        ln,
                        match style {
                            AtomStyle::Atomic => {
                                format!("atom style `{s}` is not supported; use atomic")
                            }
                            AtomStyle::Sphere => {
                                format!("atom style `{s}`: an MD data file is atom_style sphere")
                            }
                        },
                    ));
                }
                natoms
            }
            other if other.split_whitespace().next().is_some_and(is_number) => {
                return Err(err(
                    ln,
                    if section == "Masses" {
                        format!("more Masses lines than the header's {} atom types (or a stray line): `{other}`", h.ntypes)
                    } else {
                        format!("more {section} lines than the header's {natoms} atoms (or a stray line): `{other}`")
                    },
                ));
            }
            other => return Err(err(ln, format!("unsupported section `{other}`"))),
        };
        section = l;
        let mut read = 0;
        while read < count {
            if k >= lines.len() {
                return Err(err(
                    k,
                    format!("section {l} ends after {read} of {count} lines"),
                ));
            }
            let body = strip(lines[k]);
            let bl = k + 1;
            k += 1;
            if body.is_empty() {
                continue;
            }
            read += 1;
            if l == "Masses" || (l == "Velocities" && style == AtomStyle::Atomic) {
                continue;
            }
            let t: Vec<&str> = body.split_whitespace().collect();
            let id: usize = t[0]
                .parse()
                .map_err(|_| err(bl, format!("bad atom id `{}`", t[0])))?;
            if id == 0 || id > natoms {
                return Err(err(bl, format!("atom id {id} outside 1..={natoms}")));
            }
            if l == "Velocities" {
                if t.len() != 7 {
                    return Err(err(
                        bl,
                        format!(
                            "sphere velocities are `id vx vy vz wx wy wz`, got {} columns",
                            t.len()
                        ),
                    ));
                }
                if vel[id - 1].is_some() {
                    return Err(err(bl, format!("atom id {id} appears twice")));
                }
                vel[id - 1] = Some(Vec2::new(num(t[1], bl, "vx")?, num(t[2], bl, "vy")?));
                continue;
            }
            let (plain, imaged) = style.columns();
            if t.len() != plain && t.len() != imaged {
                return Err(err(
                    bl,
                    match style {
                        AtomStyle::Atomic => format!(
                            "atomic style wants `id type x y z [ix iy iz]`, got {} columns",
                            t.len()
                        ),
                        AtomStyle::Sphere => format!(
                            "sphere style wants `id type diameter density x y z [ix iy iz]`, got {} columns",
                            t.len()
                        ),
                    },
                ));
            }
            if pos[id - 1].is_some() {
                return Err(err(bl, format!("atom id {id} appears twice")));
            }
            let ty = atom_type(t[1], style).map_err(|m| err(bl, m))?;
            if style == AtomStyle::Sphere {
                let sp = sphere_group(ty).1;
                let dia = num(t[2], bl, "the diameter")?;
                if (dia - 2.0 * sp.radius()).abs() > 1e-9 {
                    return Err(err(
                        bl,
                        format!(
                            "diameter {dia} of a type-{ty} disc: {:?} discs have {}",
                            sp,
                            2.0 * sp.radius()
                        ),
                    ));
                }
            }
            let xc = style.x_column();
            let mut p = Vec2::new(num(t[xc], bl, "x")?, num(t[xc + 1], bl, "y")?) - h.origin;
            // wrapping a coordinate this far out would lose its digits (LAMMPS wraps any)
            if p.x.abs() > FAR * lx.max(ly) || p.y.abs() > FAR * ly {
                return Err(err(
                    bl,
                    format!(
                        "atom id {id}: ({}, {}) lies more than {FAR} box lengths outside the box, where wrapping loses its precision",
                        t[xc],
                        t[xc + 1]
                    ),
                ));
            }
            if t.len() == imaged {
                let im = |s: &str| {
                    s.parse::<i64>()
                        .map_err(|_| err(bl, format!("bad image flag `{s}`")))
                };
                let (ix, iy) = (im(t[xc + 3])? as f64, im(t[xc + 4])? as f64);
                p = Vec2::new(p.x + ix * lx + iy * xy, p.y + iy * ly);
            }
            types[id - 1] = ty;
            pos[id - 1] = Some(p);
            atom_line[id - 1] = bl;
        }
    }
    let pos: Vec<Vec2> = pos
        .into_iter()
        .enumerate()
        .map(|(i, p)| {
            p.ok_or_else(|| {
                err(
                    lines.len(),
                    format!("atom id {} is missing from Atoms", i + 1),
                )
            })
        })
        .collect::<Result<_>>()?;
    if has_velocities && style == AtomStyle::Sphere {
        if let Some(i) = vel.iter().position(Option::is_none) {
            return Err(err(
                lines.len(),
                format!("atom id {} is missing from Velocities", i + 1),
            ));
        }
    }
    let groups: Vec<(u32, Species)> = match style {
        AtomStyle::Atomic => types
            .iter()
            .map(|&t| (0, Species::from_lammps_type(t).expect("type 1 or 2")))
            .collect(),
        AtomStyle::Sphere => types.iter().map(|&t| sphere_group(t)).collect(),
    };
    // wall groups by id: mobile, then bottom wall, then top wall (the order the engine keeps)
    if let Some(i) = (1..natoms).find(|&i| groups[i].0 < groups[i - 1].0) {
        return Err(err(
            1,
            format!(
                "atom id {} (type {}) follows a type-{} disc: ids must run mobile (1/2), bottom wall (3/4), top wall (5/6)",
                i + 1,
                types[i],
                types[i - 1]
            ),
        ));
    }
    let count = |g: u32| groups.iter().filter(|x| x.0 == g).count();
    let species = groups.iter().map(|x| x.1).collect();
    let state = State::new(h.cell, pos, species).map_err(|e| err(h.box_line, e.to_string()))?;
    // two discs at one point have no overlap direction: the force loop would skip the pair
    let mut seen = std::collections::HashMap::with_capacity(natoms);
    for (i, &p) in state.pos.iter().enumerate() {
        let w = state.cell.wrap(p).0;
        let key = (w.x.to_bits(), w.y.to_bits());
        if let Some(j) = seen.insert(key, i) {
            return Err(err(
                atom_line[i],
                format!(
                    "atom id {} sits at exactly the position of atom id {} (line {}): coincident discs",
                    i + 1,
                    j + 1,
                    atom_line[j]
                ),
            ));
        }
    }
    let phi = state
        .species
        .iter()
        .map(|s| std::f64::consts::PI * s.radius() * s.radius())
        .sum::<f64>()
        / state.cell.area();
    if phi > MAX_PHI {
        return Err(err(
            h.box_line,
            format!(
                "{natoms} discs in a box of area {:.6} give a packing fraction phi = {phi:.3}, above the {MAX_PHI} that prepare accepts",
                state.cell.area()
            ),
        ));
    }
    Ok(MdData {
        state,
        vel: vel.into_iter().map(|v| v.unwrap_or(Vec2::ZERO)).collect(),
        has_velocities: has_velocities && style == AtomStyle::Sphere,
        n_mobile: count(0),
        n_bottom: count(1),
        n_top: count(2),
        tilted: h.tilted,
    })
}

/// How far outside the box (in box lengths) a raw coordinate may lie.
const FAR: f64 = 1000.0;

fn strip(l: &str) -> &str {
    l.split('#').next().unwrap_or("").trim()
}

fn is_number(t: &str) -> bool {
    t.parse::<f64>().is_ok()
}

fn atom_type(tok: &str, style: AtomStyle) -> std::result::Result<u32, String> {
    let ty = tok.parse::<u32>().ok();
    match (style, ty) {
        (_, Some(t)) if (1..=style.max_types()).contains(&t) => Ok(t),
        (AtomStyle::Atomic, None) => Err(format!("bad atom type `{tok}`")),
        (AtomStyle::Atomic, Some(t)) => {
            Err(format!("atom type {t}: only 1 (small) and 2 (large) exist"))
        }
        (AtomStyle::Sphere, _) => Err(format!(
            "atom type `{tok}`: 1/2 mobile, 3/4 bottom wall, 5/6 top wall (small/large)"
        )),
    }
}

fn parse_header(
    lines: &[&str],
    style: AtomStyle,
    err: &dyn Fn(usize, String) -> Error,
    num: &dyn Fn(&str, usize, &str) -> Result<f64>,
) -> Result<Header> {
    let (mut natoms, mut ntypes) = (None, None);
    let (mut x, mut y, mut xy, mut tilted) = (None, None, 0.0, false);
    let mut box_line = 1;
    let mut k = 1; // the first line is the title
    while k < lines.len() {
        let l = strip(lines[k]);
        let ln = k + 1;
        if l.is_empty() {
            k += 1;
            continue;
        }
        let t: Vec<&str> = l.split_whitespace().collect();
        let nnum = t.iter().take_while(|x| is_number(x)).count();
        if nnum == 0 {
            break; // a section keyword
        }
        let (v, kw) = (&t[..nnum], t[nnum..].join(" "));
        match (kw.as_str(), nnum) {
            ("atoms", 1) => {
                let c = num(v[0], ln, "the atom count")?;
                let min = style.min_atoms();
                if c.fract() != 0.0 || !(min as f64..=MAX_ATOMS as f64).contains(&c) {
                    return Err(err(
                        ln,
                        format!(
                            "the atom count must be a whole number in {min}..={MAX_ATOMS}, not {}",
                            v[0]
                        ),
                    ));
                }
                natoms = Some(c as usize);
            }
            ("atom types", 1) => ntypes = Some(num(v[0], ln, "the atom type count")? as usize),
            ("xlo xhi", 2) => {
                x = Some((num(v[0], ln, "xlo")?, num(v[1], ln, "xhi")?));
                box_line = ln;
            }
            ("ylo yhi", 2) => {
                y = Some((num(v[0], ln, "ylo")?, num(v[1], ln, "yhi")?));
                box_line = ln;
            }
            ("zlo zhi", 2) => {}
            ("xy xz yz", 3) => {
                xy = num(v[0], ln, "xy")?;
                tilted = true;
                box_line = ln;
                if num(v[1], ln, "xz")? != 0.0 || num(v[2], ln, "yz")? != 0.0 {
                    return Err(err(ln, "xz and yz tilts must be 0 in 2D".into()));
                }
            }
            // "0 bonds", "0 bond types" and the like
            (_, 1)
                if v[0] == "0"
                    && kw
                        .split(' ')
                        .all(|w| w.chars().all(|c| c.is_ascii_alphabetic())) => {}
            _ => return Err(err(ln, format!("unsupported header line `{l}`"))),
        }
        k += 1;
    }
    let natoms = natoms.ok_or_else(|| err(k + 1, "header has no `N atoms` line".into()))?;
    let max = style.max_types() as usize;
    let ntypes = ntypes.filter(|t| (1..=max).contains(t)).ok_or_else(|| {
        err(
            k + 1,
            match style {
                AtomStyle::Atomic => {
                    "need `1 atom types` or `2 atom types` in the header".to_string()
                }
                AtomStyle::Sphere => "need `1` to `6 atom types` in the header".to_string(),
            },
        )
    })?;
    let (xlo, xhi) = x.ok_or_else(|| err(k + 1, "header has no `xlo xhi` line".into()))?;
    let (ylo, yhi) = y.ok_or_else(|| err(k + 1, "header has no `ylo yhi` line".into()))?;
    let (lx, ly) = (xhi - xlo, yhi - ylo);
    let cell = Cell::new(lx, ly, xy / ly).map_err(|e| err(box_line, format!("box: {e}")))?;
    Ok(Header {
        natoms,
        ntypes,
        cell,
        origin: Vec2::new(xlo, ylo),
        tilted,
        end: k,
        box_line,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::prepare::random_state;
    use std::path::PathBuf;

    #[test]
    fn data_file_round_trips_bit_for_bit() {
        let mut s = random_state(50, 0.8, 2).unwrap();
        s.cell.tilt = 0.3;
        s.pos = s.wrapped_positions();
        let back = parse_data(&PathBuf::from("x.data"), &data_file_text(&s)).unwrap();
        assert_eq!(back.pos, s.pos);
        assert_eq!(back.species, s.species);
        assert_eq!(back.cell, s.cell);
    }

    #[test]
    fn malformed_lines_are_reported_with_their_number() {
        let s = random_state(10, 0.5, 2).unwrap();
        let text = data_file_text(&s);
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        let at = lines.iter().position(|l| l.starts_with("3 ")).unwrap();
        lines[at] = "3 1 abc 0.5 0".into();
        let e = parse_data(&PathBuf::from("bad.data"), &lines.join("\n")).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("bad.data:{}: cannot read x from `abc`", at + 1)
        );
        lines[at] = "3 7 1.0 0.5 0".into();
        let e = parse_data(&PathBuf::from("bad.data"), &lines.join("\n")).unwrap_err();
        assert!(e.to_string().contains("atom type 7"), "{e}");
        lines.truncate(at);
        let e = parse_data(&PathBuf::from("bad.data"), &lines.join("\n")).unwrap_err();
        assert!(e.to_string().contains("ends after"), "{e}");
    }
}

#[cfg(test)]
mod md_data_tests {
    use super::*;

    /// Six discs: two mobile, two in each wall, with velocities of every sign.
    fn small_md() -> MdData {
        let cell = Cell::new(6.0, 14.0, 0.0).unwrap();
        let pos = [
            (1.0, 5.0),
            (3.3, 6.1),
            (0.7, 1.0),
            (4.0, 1.2),
            (2.0, 9.0),
            (5.1, 9.3),
        ]
        .map(|(x, y)| Vec2::new(x, y))
        .to_vec();
        let species = [0, 1, 1, 0, 0, 1]
            .map(|s| {
                if s == 0 {
                    Species::Small
                } else {
                    Species::Large
                }
            })
            .to_vec();
        let mut vel = vec![Vec2::ZERO; 6];
        vel[0] = Vec2::new(-0.1 / 3.0, 1e-17);
        vel[1] = Vec2::new(0.25, -2.0f64.sqrt());
        MdData {
            state: State::new(cell, pos, species).unwrap(),
            vel,
            has_velocities: true,
            n_mobile: 2,
            n_bottom: 2,
            n_top: 2,
            tilted: false,
        }
    }

    fn md_data_file_text(d: &MdData) -> String {
        sphere_data_text(d, "test")
    }

    #[test]
    fn md_data_round_trips_bit_for_bit() {
        let md = small_md();
        let text = md_data_file_text(&md);
        let d = parse_md_data(Path::new("m.data"), &text).unwrap();
        assert_eq!(d, md);
        assert!(is_sphere_data(&text) && !is_sphere_data(&data_file_text(&md.state)));
        // read_any_data takes both styles
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.data");
        std::fs::write(&p, &text).unwrap();
        assert_eq!(read_any_data(&p).unwrap().pos, md.state.pos);
    }

    #[test]
    fn bad_md_data_is_named_with_its_line() {
        let text = md_data_file_text(&small_md());
        let e = |t: &str| {
            parse_md_data(Path::new("m.data"), t)
                .unwrap_err()
                .to_string()
        };
        // atom 1 as a top-wall disc before the others: roles out of id order
        let t = text.replacen("\n1 1 1 1 ", "\n1 5 1 1 ", 1);
        assert_ne!(t, text);
        assert!(e(&t).contains("ids must run mobile"), "{}", e(&t));
        let t = text.replacen("\n1 1 1 1 ", "\n1 7 1 1 ", 1);
        let m = e(&t);
        assert!(
            m.starts_with("m.data:") && m.contains("atom type `7`"),
            "{m}"
        );
        let t = text.replacen("\n2 2 1.4 1 ", "\n2 2 1 1 ", 1);
        assert_ne!(t, text);
        assert!(e(&t).contains("diameter 1 of a type-2 disc"), "{}", e(&t));
        let cut = &text[..text.rfind("\n6 ").unwrap()];
        assert!(
            e(cut).contains("Velocities ends after 5 of 6"),
            "{}",
            e(cut)
        );
    }
}
