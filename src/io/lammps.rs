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

/// Appends one LAMMPS dump frame (id type x y z radius; z = 0) of `state` to `out`, with
/// the bounding-box bounds LAMMPS writes for a triclinic box. `timestep` is the AQS step.
pub fn dump_frame(out: &mut String, timestep: u64, state: &State) {
    let c = &state.cell;
    let xy = c.tilt_length();
    let _ = write!(
        out,
        "ITEM: TIMESTEP\n{timestep}\nITEM: NUMBER OF ATOMS\n{}\nITEM: BOX BOUNDS xy xz yz pp pp pp\n{} {} {}\n0 {} 0\n-0.5 0.5 0\nITEM: ATOMS id type x y z radius\n",
        state.len(),
        xy.min(0.0),
        c.lx + xy.max(0.0),
        xy,
        c.ly
    );
    for (i, p) in state.wrapped_positions().iter().enumerate() {
        let _ = writeln!(
            out,
            "{} {} {} {} 0 {}",
            i + 1,
            state.species[i].lammps_type(),
            p.x,
            p.y,
            state.radius[i]
        );
    }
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
