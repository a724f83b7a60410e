//! LAMMPS dump frames (text), as OVITO and ASE read them: `ITEM: BOX BOUNDS xy xz yz` with the
//! bounding-box bounds of a triclinic box, and always an `x y z` triple (z = 0).

use crate::state::State;
use std::fmt::Write as _;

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
    let wrapped = state.wrapped_positions();
    for i in state.by_id() {
        let p = wrapped[i];
        let _ = write!(
            out,
            "{} {} {} {} 0 {}",
            state.id[i],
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
