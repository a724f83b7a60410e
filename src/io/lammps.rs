//! LAMMPS data files and dump frames: the one place where LAMMPS conventions meet jamflow's.
//!
//! | jamflow | LAMMPS |
//! |---|---|
//! | box `[0, lx) x [0, ly)`, tilt *strain* `tilt` | `xlo xhi`, `ylo yhi`, tilt *length* `xy = tilt * ly` |
//! | species Small / Large | atom types 1 / 2 |
//! | disc i | atom id i + 1 |
//! | shear stress sigma | `-pxy` |

use crate::cell::Cell;
use crate::error::{Error, Result};
use crate::state::{Species, State};
use crate::vec2::Vec2;
use std::fmt::Write as _;
use std::path::Path;

/// Largest atom count a data file may declare (beyond it, memory would run out first).
pub const MAX_ATOMS: usize = 100_000_000;

/// Converts jamflow's shear stress to LAMMPS's `pxy` (and back: the map is its own inverse).
pub fn pxy_from_shear_stress(sigma: f64) -> f64 {
    -sigma
}

/// jamflow's affine shear modulus G_Born = (1/A) d^2E/dgamma^2 (simple shear x -> x + gamma y,
/// in k) from LAMMPS's `compute born/matrix` element C66 (xy-xy, a derivative with respect to
/// the Lagrangian strain, in energy units), the area A and the virial P_yy.
///
/// Simple shear has Lagrangian strain eta_xy = gamma/2 and eta_yy = gamma^2/2, so
/// d^2E/dgamma^2 = C_xyxy + dE/deta_yy with dE/deta_yy = -A P_yy: G_Born = C66/A - P_yy.
pub fn born_modulus_from_c66(c66: f64, area: f64, pyy: f64) -> f64 {
    c66 / area - pyy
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
    for (i, (p, sp)) in state
        .wrapped_positions()
        .iter()
        .zip(&state.species)
        .enumerate()
    {
        let _ = writeln!(s, "{} {} {} {} 0", i + 1, sp.lammps_type(), p.x, p.y);
    }
    s
}

/// Writes `state` as a LAMMPS data file, atomically.
pub fn write_data(path: &Path, state: &State) -> Result<()> {
    super::write_atomic(path, data_file_text(state).as_bytes())
}

/// Reads a LAMMPS data file (atom_style atomic; types 1 and 2; optional image flags, which
/// are applied). The box origin is moved to (0, 0). Errors name the file and line.
pub fn read_data(path: &Path) -> Result<State> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_data(path, &text)
}

/// Parses the text of a LAMMPS data file; `path` is only used in error messages.
pub fn parse_data(path: &Path, text: &str) -> Result<State> {
    let err = |line: usize, msg: String| Error::Parse {
        path: path.to_path_buf(),
        line,
        msg,
    };
    let lines: Vec<&str> = text.lines().collect();
    let strip = |l: &str| l.split('#').next().unwrap_or("").trim().to_string();
    let num = |tok: &str, line: usize, what: &str| -> Result<f64> {
        tok.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| err(line, format!("cannot read {what} from `{tok}`")))
    };
    let (mut natoms, mut ntypes) = (None, None);
    let (mut x, mut y, mut xy) = (None, None, 0.0);
    let mut k = 1; // the first line is the title
                   // header
    while k < lines.len() {
        let l = strip(lines[k]);
        let ln = k + 1;
        if l.is_empty() {
            k += 1;
            continue;
        }
        let t: Vec<&str> = l.split_whitespace().collect();
        let nnum = t.iter().take_while(|x| x.parse::<f64>().is_ok()).count();
        if nnum == 0 {
            break; // a section keyword
        }
        let (v, kw) = (&t[..nnum], t[nnum..].join(" "));
        match (kw.as_str(), nnum) {
            ("atoms", 1) => {
                let c = num(v[0], ln, "the atom count")?;
                if c.fract() != 0.0 || !(1.0..=MAX_ATOMS as f64).contains(&c) {
                    return Err(err(
                        ln,
                        format!(
                            "the atom count must be a whole number in 1..={MAX_ATOMS}, not {}",
                            v[0]
                        ),
                    ));
                }
                natoms = Some(c as usize);
            }
            ("atom types", 1) => ntypes = Some(num(v[0], ln, "the atom type count")? as usize),
            ("xlo xhi", 2) => x = Some((num(v[0], ln, "xlo")?, num(v[1], ln, "xhi")?)),
            ("ylo yhi", 2) => y = Some((num(v[0], ln, "ylo")?, num(v[1], ln, "yhi")?)),
            ("zlo zhi", 2) => {}
            ("xy xz yz", 3) => {
                xy = num(v[0], ln, "xy")?;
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
    if ntypes.is_none_or(|t| !(1..=2).contains(&t)) {
        return Err(err(
            k + 1,
            "need `1 atom types` or `2 atom types` in the header".into(),
        ));
    }
    let (xlo, xhi) = x.ok_or_else(|| err(k + 1, "header has no `xlo xhi` line".into()))?;
    let (ylo, yhi) = y.ok_or_else(|| err(k + 1, "header has no `ylo yhi` line".into()))?;
    let (lx, ly) = (xhi - xlo, yhi - ylo);
    let cell = Cell::new(lx, ly, xy / ly).map_err(|e| err(1, format!("box: {e}")))?;
    let mut pos = vec![None; natoms];
    let mut species = vec![Species::Small; natoms];
    // sections
    while k < lines.len() {
        let l = strip(lines[k]);
        let ln = k + 1;
        k += 1;
        if l.is_empty() {
            continue;
        }
        let section = lines[k - 1].trim();
        let count = match l.as_str() {
            "Masses" => ntypes.unwrap_or(2),
            "Velocities" => natoms,
            "Atoms" => {
                if let Some(style) = section.split('#').nth(1) {
                    let style = style.trim();
                    if !style.is_empty() && style != "atomic" {
                        return Err(err(
                            ln,
                            format!("atom style `{style}` is not supported; use atomic"),
                        ));
                    }
                }
                natoms
            }
            other => return Err(err(ln, format!("unsupported section `{other}`"))),
        };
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
            if l != "Atoms" {
                continue;
            }
            let t: Vec<&str> = body.split_whitespace().collect();
            if t.len() != 5 && t.len() != 8 {
                return Err(err(
                    bl,
                    format!(
                        "atomic style wants `id type x y z [ix iy iz]`, got {} columns",
                        t.len()
                    ),
                ));
            }
            let id: usize = t[0]
                .parse()
                .map_err(|_| err(bl, format!("bad atom id `{}`", t[0])))?;
            if id == 0 || id > natoms {
                return Err(err(bl, format!("atom id {id} outside 1..={natoms}")));
            }
            if pos[id - 1].is_some() {
                return Err(err(bl, format!("atom id {id} appears twice")));
            }
            let ty: u32 = t[1]
                .parse()
                .map_err(|_| err(bl, format!("bad atom type `{}`", t[1])))?;
            species[id - 1] = Species::from_lammps_type(ty).ok_or_else(|| {
                err(
                    bl,
                    format!("atom type {ty}: only 1 (small) and 2 (large) exist"),
                )
            })?;
            let mut p = Vec2::new(num(t[2], bl, "x")? - xlo, num(t[3], bl, "y")? - ylo);
            if t.len() == 8 {
                let im = |s: &str| {
                    s.parse::<i64>()
                        .map_err(|_| err(bl, format!("bad image flag `{s}`")))
                };
                let (ix, iy) = (im(t[5])? as f64, im(t[6])? as f64);
                p = Vec2::new(p.x + ix * lx + iy * xy, p.y + iy * ly);
            }
            pos[id - 1] = Some(p);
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
    State::new(cell, pos, species).map_err(|e| err(1, e.to_string()))
}

/// LAMMPS atom type of a disc in an MD data file: 1/2 mobile small/large, 3/4 bottom-wall
/// small/large, 5/6 top-wall small/large (`lammps-inputs/md.in` groups the walls by type).
pub fn md_atom_type(species: Species, role: crate::protocol::md::Role) -> u32 {
    use crate::protocol::md::Role;
    let base = match role {
        Role::Mobile => 0,
        Role::BottomWall => 2,
        Role::TopWall => 4,
    };
    base + species.lammps_type()
}

/// Text of a LAMMPS data file (atom_style sphere: `id type diameter density x y z`, then a
/// `Velocities` section `id vx vy vz wx wy wz`) of an MD run, six atom types (see
/// [`md_atom_type`]). The density column is 1; the deck sets the masses explicitly, since
/// LAMMPS would take them from a 3D sphere volume. Positions are wrapped into the box
/// (unchanged bits for a disc inside it), velocities are lab-frame.
pub fn md_data_file_text<P: crate::potential::PairPotential>(
    md: &crate::protocol::md::Md<P>,
) -> String {
    let state = &md.state;
    let c = &state.cell;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "LAMMPS data file written by jamflow {} md (step {}, strain {}, mobile {}, bottom wall {}, top wall {})\n",
        env!("CARGO_PKG_VERSION"),
        md.step,
        state.strain,
        md.n_mobile,
        md.n_bottom,
        state.len() - md.n_mobile - md.n_bottom
    );
    let _ = writeln!(s, "{} atoms\n6 atom types\n", state.len());
    let _ = writeln!(s, "0 {} xlo xhi", c.lx);
    let _ = writeln!(s, "0 {} ylo yhi", c.ly);
    let _ = writeln!(s, "-0.5 0.5 zlo zhi");
    // walled boxes stay orthogonal (LAMMPS bins chunks in box units only then)
    if md.params.boundary == crate::protocol::md::Boundary::LeesEdwards {
        let _ = writeln!(s, "{} 0 0 xy xz yz", c.tilt_length());
    }
    let _ = writeln!(s, "\nAtoms # sphere\n");
    for (i, p) in state.wrapped_positions().iter().enumerate() {
        let t = md_atom_type(state.species[i], md.role(i));
        let _ = writeln!(
            s,
            "{} {} {} 1 {} {} 0",
            i + 1,
            t,
            2.0 * state.radius[i],
            p.x,
            p.y
        );
    }
    let _ = writeln!(s, "\nVelocities\n");
    for (i, v) in md.vel.iter().enumerate() {
        let _ = writeln!(s, "{} {} {} 0 0 0 0", i + 1, v.x, v.y);
    }
    s
}

/// Writes an MD data file ([`md_data_file_text`]), atomically.
pub fn write_md_data<P: crate::potential::PairPotential>(
    path: &Path,
    md: &crate::protocol::md::Md<P>,
) -> Result<()> {
    super::write_atomic(path, md_data_file_text(md).as_bytes())
}

/// An MD data file read back ([`read_md_data`]): the discs in atom-id order, which is role
/// order (mobile, bottom wall, top wall), as [`md_data_file_text`] writes them.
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

/// Reads an MD data file (atom_style sphere, types 1-6; see [`md_data_file_text`]).
/// Errors name the file and line.
pub fn read_md_data(path: &Path) -> Result<MdData> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_md_data(path, &text)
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
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    if is_sphere_data(&text) {
        Ok(parse_md_data(path, &text)?.state)
    } else {
        parse_data(path, &text)
    }
}

/// Parses the text of an MD data file; `path` is only used in error messages.
pub fn parse_md_data(path: &Path, text: &str) -> Result<MdData> {
    let err = |line: usize, msg: String| Error::Parse {
        path: path.to_path_buf(),
        line,
        msg,
    };
    let lines: Vec<&str> = text.lines().collect();
    let strip = |l: &str| l.split('#').next().unwrap_or("").trim().to_string();
    let num = |tok: &str, line: usize, what: &str| -> Result<f64> {
        tok.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| err(line, format!("cannot read {what} from `{tok}`")))
    };
    let (mut natoms, mut ntypes) = (None, None);
    let (mut x, mut y, mut xy, mut tilted) = (None, None, 0.0, false);
    let mut k = 1; // the first line is the title
    while k < lines.len() {
        let l = strip(lines[k]);
        let ln = k + 1;
        if l.is_empty() {
            k += 1;
            continue;
        }
        let t: Vec<&str> = l.split_whitespace().collect();
        let nnum = t.iter().take_while(|x| x.parse::<f64>().is_ok()).count();
        if nnum == 0 {
            break;
        }
        let (v, kw) = (&t[..nnum], t[nnum..].join(" "));
        match (kw.as_str(), nnum) {
            ("atoms", 1) => {
                let c = num(v[0], ln, "the atom count")?;
                if c.fract() != 0.0 || !(2.0..=MAX_ATOMS as f64).contains(&c) {
                    return Err(err(
                        ln,
                        format!("the atom count must be a whole number in 2..={MAX_ATOMS}"),
                    ));
                }
                natoms = Some(c as usize);
            }
            ("atom types", 1) => ntypes = Some(num(v[0], ln, "the atom type count")? as usize),
            ("xlo xhi", 2) => x = Some((num(v[0], ln, "xlo")?, num(v[1], ln, "xhi")?)),
            ("ylo yhi", 2) => y = Some((num(v[0], ln, "ylo")?, num(v[1], ln, "yhi")?)),
            ("zlo zhi", 2) => {}
            ("xy xz yz", 3) => {
                xy = num(v[0], ln, "xy")?;
                tilted = true;
                if num(v[1], ln, "xz")? != 0.0 || num(v[2], ln, "yz")? != 0.0 {
                    return Err(err(ln, "xz and yz tilts must be 0 in 2D".into()));
                }
            }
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
    let ntypes = ntypes
        .filter(|t| (1..=6).contains(t))
        .ok_or_else(|| err(k + 1, "need `1` to `6 atom types` in the header".into()))?;
    let (xlo, xhi) = x.ok_or_else(|| err(k + 1, "header has no `xlo xhi` line".into()))?;
    let (ylo, yhi) = y.ok_or_else(|| err(k + 1, "header has no `ylo yhi` line".into()))?;
    let (lx, ly) = (xhi - xlo, yhi - ylo);
    let cell = Cell::new(lx, ly, xy / ly).map_err(|e| err(1, format!("box: {e}")))?;
    let mut pos = vec![None; natoms];
    let mut types = vec![0u32; natoms];
    let mut vel = vec![None; natoms];
    let mut has_velocities = false;
    while k < lines.len() {
        let l = strip(lines[k]);
        let ln = k + 1;
        k += 1;
        if l.is_empty() {
            continue;
        }
        let count = match l.as_str() {
            "Masses" => ntypes,
            "Velocities" => {
                has_velocities = true;
                natoms
            }
            "Atoms" => {
                let style = lines[k - 1].split('#').nth(1).map(str::trim);
                if style.is_some_and(|s| !s.is_empty() && s != "sphere") {
                    return Err(err(
                        ln,
                        format!(
                            "atom style `{}`: an MD data file is atom_style sphere",
                            style.unwrap_or("")
                        ),
                    ));
                }
                natoms
            }
            other => return Err(err(ln, format!("unsupported section `{other}`"))),
        };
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
            if l == "Masses" {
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
            if t.len() != 7 && t.len() != 10 {
                return Err(err(
                    bl,
                    format!(
                        "sphere style wants `id type diameter density x y z [ix iy iz]`, got {} columns",
                        t.len()
                    ),
                ));
            }
            if pos[id - 1].is_some() {
                return Err(err(bl, format!("atom id {id} appears twice")));
            }
            let ty: u32 = t[1]
                .parse()
                .ok()
                .filter(|t| (1..=6).contains(t))
                .ok_or_else(|| {
                    err(
                        bl,
                        format!(
                            "atom type `{}`: 1/2 mobile, 3/4 bottom wall, 5/6 top wall (small/large)",
                            t[1]
                        ),
                    )
                })?;
            let sp = Species::from_lammps_type((ty - 1) % 2 + 1).expect("type 1 or 2");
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
            let mut p = Vec2::new(num(t[4], bl, "x")? - xlo, num(t[5], bl, "y")? - ylo);
            if t.len() == 10 {
                let im = |s: &str| {
                    s.parse::<i64>()
                        .map_err(|_| err(bl, format!("bad image flag `{s}`")))
                };
                let (ix, iy) = (im(t[7])? as f64, im(t[8])? as f64);
                p = Vec2::new(p.x + ix * lx + iy * xy, p.y + iy * ly);
            }
            types[id - 1] = ty;
            pos[id - 1] = Some(p);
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
    if has_velocities {
        if let Some(i) = vel.iter().position(Option::is_none) {
            return Err(err(
                lines.len(),
                format!("atom id {} is missing from Velocities", i + 1),
            ));
        }
    }
    // roles by id: mobile, then bottom wall, then top wall (the order the engine keeps)
    let role = |t: u32| (t - 1) / 2;
    if let Some(i) = (1..natoms).find(|&i| role(types[i]) < role(types[i - 1])) {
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
    let count = |r: u32| types.iter().filter(|&&t| role(t) == r).count();
    let species = types
        .iter()
        .map(|&t| Species::from_lammps_type((t - 1) % 2 + 1).expect("type 1 or 2"))
        .collect();
    let state = State::new(cell, pos, species).map_err(|e| err(1, e.to_string()))?;
    Ok(MdData {
        state,
        vel: vel.into_iter().map(|v| v.unwrap_or(Vec2::ZERO)).collect(),
        has_velocities,
        n_mobile: count(0),
        n_bottom: count(1),
        n_top: count(2),
        tilted,
    })
}

/// Appends one LAMMPS dump frame (id type x y z radius; z = 0) of `state` to `out`, with
/// the bounding-box bounds LAMMPS writes for a triclinic box. `timestep` is the AQS step.
pub fn dump_frame(out: &mut String, timestep: u64, state: &State) {
    dump_frame_with_columns(out, timestep, state, &[]);
}

/// [`dump_frame`] with extra per-atom columns after `radius`: each a name (a LAMMPS/OVITO
/// property name, no spaces) and one value per disc, in atom order. OVITO reads unknown
/// columns as custom particle properties (for color coding).
pub fn dump_frame_with_columns(
    out: &mut String,
    timestep: u64,
    state: &State,
    columns: &[(&str, &[f64])],
) {
    let c = &state.cell;
    let xy = c.tilt_length();
    let names: String = columns.iter().map(|(n, _)| format!(" {n}")).collect();
    let _ = write!(
        out,
        "ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ATOMS\n{}\nITEM: BOX BOUNDS xy xz yz pp pp pp\n{} {} {}\n0 {} 0\n-0.5 0.5 0\nITEM: ATOMS id type x y z radius{names}\n",
        state.len(),
        xy.min(0.0),
        c.lx + xy.max(0.0),
        xy,
        c.ly
    );
    for (i, p) in state.wrapped_positions().iter().enumerate() {
        let _ = write!(
            out,
            "{} {} {} {} 0 {}",
            i + 1,
            state.species[i].lammps_type(),
            p.x,
            p.y,
            state.radius[i]
        );
        for (_, v) in columns {
            let _ = write!(out, " {}", v[i]);
        }
        out.push('\n');
    }
}

/// The decks an exported LAMMPS job runs (copies of `lammps-inputs/`).
const EXPORT_DECKS: [(&str, &str); 4] = [
    ("aqs.in", include_str!("../../lammps-inputs/aqs.in")),
    ("aqsrow.in", include_str!("../../lammps-inputs/aqsrow.in")),
    ("common.in", include_str!("../../lammps-inputs/common.in")),
    (
        "minstats.in",
        include_str!("../../lammps-inputs/minstats.in"),
    ),
];

/// Files of an exported LAMMPS job directory.
pub mod export_files {
    /// The starting configuration (not minimized: the deck's first row minimizes it).
    pub const START: &str = "start.data";
    /// The top deck: `lmp -in job.in` from the directory.
    pub const DECK: &str = "job.in";
    /// LAMMPS's per-step CSV (aqs.in's columns).
    pub const CSV: &str = "aqs.csv";
    /// LAMMPS's final configuration.
    pub const FINAL: &str = "final.data";
}

/// Writes a LAMMPS job directory `out` for the AQS run of `spec`: the starting
/// configuration (`spec.config`, or the random one of `spec.system`, both not minimized),
/// the decks of `lammps-inputs/`, `job.in` with the run's parameters as `index` variables
/// (a `-var` on the command line still wins), and `run.toml` (the spec, `config` pointing
/// at start.data), which [`import_lammps_run`] reads back. Run it with
/// `mpirun -np K lmp -in job.in` from `out`.
pub fn export_aqs_job(spec: &crate::io::spec::AqsSpec, out: &Path, force: bool) -> Result<()> {
    spec.validate()?;
    let state = match &spec.config {
        Some(p) => read_data(p)?,
        None => crate::protocol::prepare::random_state(
            spec.system.n,
            spec.system.phi,
            spec.system.seed,
        )?,
    };
    crate::io::rundir::create_run_dir(out, force)?;
    write_data(&out.join(export_files::START), &state)?;
    for (name, text) in EXPORT_DECKS {
        super::write_atomic(&out.join(name), text.as_bytes())?;
    }
    let style = match spec.minimize.minimizer {
        crate::minimize::MinimizerKind::Cg => "cg",
        crate::minimize::MinimizerKind::Fire => "fire",
        // LAMMPS has no Hessian-preconditioned minimizer: its CG finds the same minima
        crate::minimize::MinimizerKind::Newton => "cg",
    };
    let origin = match &spec.config {
        Some(p) => format!("from {}", p.display()),
        None => format!(
            "N = {}, phi = {}, seed = {}",
            spec.system.n, spec.system.phi, spec.system.seed
        ),
    };
    let deck = format!(
        "# job.in -- written by jamflow {} export-lammps: AQS {origin}.\n\
         # Run from this directory: lmp -in job.in   or   mpirun -np 4 lmp -in job.in\n\
         # Output: {csv} (one row per step, aqs.in's columns), {fin}; jamflow reads them back\n\
         # with jamflow::io::lammps::import_lammps_run (observables.csv, events.csv).\n\
         # index variables: a -var on the command line wins over these.\n\
         variable        deckdir    index .\n\
         variable        data       index {start}\n\
         variable        steps      index {steps}\n\
         variable        dgamma     index {dgamma:e}\n\
         variable        style      index {style}\n\
         variable        ftol       index {ftol:e}\n\
         variable        maxiter    index {maxiter}\n\
         variable        maxeval    index {maxeval}\n\
         variable        dt         index {dt}\n\
         variable        out        index {csv}\n\
         variable        write_data index {fin}\n\
         include         ${{deckdir}}/aqs.in\n",
        env!("CARGO_PKG_VERSION"),
        start = export_files::START,
        csv = export_files::CSV,
        fin = export_files::FINAL,
        steps = spec.aqs.steps,
        dgamma = spec.aqs.dgamma,
        ftol = spec.minimize.ftol,
        maxiter = spec.minimize.max_iterations,
        maxeval = spec.minimize.max_evaluations,
        dt = spec.minimize.fire.dt,
    );
    super::write_atomic(&out.join(export_files::DECK), deck.as_bytes())?;
    let mut rs = spec.clone();
    let start = out.join(export_files::START);
    rs.config = Some(std::path::absolute(&start).unwrap_or(start));
    super::write_atomic(&out.join("run.toml"), rs.to_toml().as_bytes())
}

/// What [`import_lammps_run`] wrote.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ImportSummary {
    /// Rows of observables.csv (step 0 included).
    pub rows: usize,
    /// Plastic events found.
    pub events: usize,
}

/// Converts the output of a LAMMPS AQS run made by an exported deck ([`export_aqs_job`])
/// into jamflow's run-directory files in `dir`: `observables.csv` (jamflow's columns and
/// signs: shear stress sigma = -pxy, the cumulative strain step * dgamma, never the tilt,
/// which flips; converged = LAMMPS stopped on the force tolerance) and `events.csv` (jamflow's
/// event rule with run.toml's `aqs.stress_drop_tol`). LAMMPS writes no per-step positions,
/// so the events' `moved` column is empty.
pub fn import_lammps_run(dir: &Path) -> Result<ImportSummary> {
    use super::fmt_f64;
    use crate::protocol::aqs::{EVENTS_HEADER, OBSERVABLES_HEADER};
    let spec = crate::io::spec::AqsSpec::read(&dir.join("run.toml"))?;
    let path = dir.join(export_files::CSV);
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    let err = |line: usize, msg: String| Error::Parse {
        path: path.clone(),
        line,
        msg,
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| err(1, "empty file".into()))?
        .split(',')
        .collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| err(1, format!("no `{name}` column (not aqs.in's CSV?)")))
    };
    let c = [
        "step",
        "strain",
        "energy",
        "pxx",
        "pyy",
        "pxy",
        "contacts",
        "z",
        "z_nr",
        "rattlers",
        "iterations",
        "force_evals",
        "fnorm",
        "stop",
    ]
    .map(col);
    let mut idx = [0usize; 14];
    for (i, r) in c.into_iter().enumerate() {
        idx[i] = r?;
    }
    let [step, strain, energy, pxx, pyy, pxy, contacts, z, z_nr, rattlers, iterations, force_evals, fnorm, stop] =
        idx;
    let mut obs = format!("{OBSERVABLES_HEADER}\n");
    let mut ev = format!("{EVENTS_HEADER}\n");
    let (mut rows, mut events) = (0, 0);
    let mut prev: Option<(f64, f64)> = None;
    for (k, l) in lines.enumerate() {
        let ln = k + 2;
        if l.trim().is_empty() {
            continue;
        }
        let t: Vec<&str> = l.split(',').collect();
        if t.len() != header.len() {
            return Err(err(
                ln,
                format!("{} fields, the header has {}", t.len(), header.len()),
            ));
        }
        let f = |i: usize| -> Result<f64> {
            t[i].trim()
                .parse::<f64>()
                .map_err(|_| err(ln, format!("cannot read `{}` as {}", t[i], header[i])))
        };
        let u = |i: usize| -> Result<u64> {
            let v = f(i)?;
            if v < 0.0 || v.fract() != 0.0 {
                return Err(err(
                    ln,
                    format!("`{}` is not a count ({})", t[i], header[i]),
                ));
            }
            Ok(v as u64)
        };
        let (e, x, y) = (f(energy)?, f(pxx)?, f(pyy)?);
        let sigma = pxy_from_shear_stress(f(pxy)?); // the map is its own inverse
        let g = f(strain)?;
        obs.push_str(&format!(
            // LAMMPS gives no Hessian response: born_modulus, shear_modulus, lowest_eigenvalue
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},NaN,NaN,NaN\n",
            u(step)?,
            fmt_f64(g),
            fmt_f64(e),
            fmt_f64(0.5 * (x + y)),
            fmt_f64(sigma),
            fmt_f64(x),
            fmt_f64(y),
            u(contacts)?,
            fmt_f64(f(z)?),
            fmt_f64(f(z_nr)?),
            u(rattlers)?,
            u(iterations)?,
            u(force_evals)?,
            fmt_f64(f(fnorm)?),
            u8::from(t[stop].trim() == "force tolerance")
        ));
        if let Some((s0, e0)) = prev {
            if crate::analysis::branches::is_event(s0, e0, sigma, e, spec.aqs.stress_drop_tol) {
                ev.push_str(&format!(
                    "{},{},{},{},\n",
                    u(step)?,
                    fmt_f64(g),
                    fmt_f64(s0 - sigma),
                    fmt_f64(e0 - e)
                ));
                events += 1;
            }
        }
        prev = Some((sigma, e));
        rows += 1;
    }
    super::write_atomic(
        &dir.join(crate::protocol::aqs::files::OBSERVABLES),
        obs.as_bytes(),
    )?;
    super::write_atomic(
        &dir.join(crate::protocol::aqs::files::EVENTS),
        ev.as_bytes(),
    )?;
    Ok(ImportSummary { rows, events })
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

    #[test]
    fn lammps_csv_imports_with_jamflow_signs_and_names_bad_lines() {
        let d = tempfile::tempdir().unwrap();
        let spec = crate::io::spec::AqsSpec::default();
        std::fs::write(d.path().join("run.toml"), spec.to_toml()).unwrap();
        let head = "step,strain,energy,pressure,shear_stress,pxx,pyy,iterations,force_evals,fnorm,pxy,xy,stop,contacts,z,z_nr,rattlers";
        // step 2 drops sigma by 1e-3 and E: an event; step 1 is elastic
        let rows = [
            "0,0,1.0,0.1,0.002,0.1,0.1,10,20,1e-13,-0.002,0,force tolerance,100,3.125,3.125,0",
            "1,5.0000000000000002e-05,1.1,0.1,0.003,0.1,0.1,10,20,1e-13,-0.003,0.4,force tolerance,100,3.125,3.125,0",
            "2,0.0001,1.05,0.1,0.002,0.1,0.1,10,20,2e-12,-0.002,0.4,max iterations,100,3.125,3.125,0",
        ];
        let csv = format!("{head}\n{}\n", rows.join("\n"));
        std::fs::write(d.path().join(export_files::CSV), &csv).unwrap();
        let r = import_lammps_run(d.path()).unwrap();
        assert_eq!(r, ImportSummary { rows: 3, events: 1 });
        let obs = std::fs::read_to_string(d.path().join("observables.csv")).unwrap();
        let l: Vec<&str> = obs.lines().collect();
        assert_eq!(l[0], crate::protocol::aqs::OBSERVABLES_HEADER);
        assert_eq!(
            l[2],
            "1,5e-5,1.1,0.1,0.003,0.1,0.1,100,3.125,3.125,0,10,20,1e-13,1,NaN,NaN,NaN"
        );
        assert!(l[3].ends_with(",2e-12,0,NaN,NaN,NaN"), "{}", l[3]);
        let ev = std::fs::read_to_string(d.path().join("events.csv")).unwrap();
        assert_eq!(
            ev.lines().nth(1),
            Some("2,0.0001,0.001,0.050000000000000044,")
        );
        std::fs::write(
            d.path().join(export_files::CSV),
            csv.replace(",1.05,", ",x,"),
        )
        .unwrap();
        let e = import_lammps_run(d.path()).unwrap_err().to_string();
        assert!(e.contains("aqs.csv:4") && e.contains("energy"), "{e}");
    }
}

#[cfg(test)]
mod md_data_tests {
    use super::*;
    use crate::potential::Harmonic;
    use crate::protocol::md::{Md, MdParams};
    use crate::protocol::walls::{WallParams, WalledState};

    /// Six discs: two mobile, two in each wall, with velocities of every sign.
    fn small_md() -> Md<Harmonic> {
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
        let ws = WalledState {
            state: State::new(cell, pos, species).unwrap(),
            n_mobile: 2,
            n_bottom: 2,
        };
        let w = WallParams {
            gap: 6.0,
            thickness: 2.0,
        };
        let mut md = Md::walled(ws, Harmonic::default(), MdParams::default(), w, 0.3);
        md.vel[0] = Vec2::new(-0.1 / 3.0, 1e-17);
        md.vel[1] = Vec2::new(0.25, -2.0f64.sqrt());
        md
    }

    #[test]
    fn md_data_round_trips_bit_for_bit() {
        let md = small_md();
        let text = md_data_file_text(&md);
        let d = parse_md_data(Path::new("m.data"), &text).unwrap();
        assert_eq!((d.n_mobile, d.n_bottom, d.n_top), (2, 2, 2));
        assert!(d.has_velocities && !d.tilted);
        assert_eq!(d.state.pos, md.state.pos);
        assert_eq!(d.state.species, md.state.species);
        assert_eq!(d.vel, md.vel);
        assert_eq!(d.state.cell, md.state.cell);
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
