//! LAMMPS data files and dump frames: the one place where LAMMPS conventions meet jamflow's.
//!
//! | jamflow | LAMMPS |
//! |---|---|
//! | box `[0, lx) x [0, ly)`, tilt *strain* `tilt` | `xlo xhi`, `ylo yhi`, tilt *length* `xy = tilt * ly` |
//! | species Small / Large | atom types 1 / 2 |
//! | disc i (sorted for locality in large AQS runs) | atom id `state.id[i]`; files list atoms in id order |
//! | shear stress sigma | `-pxy` |
//! | MD wall group 0 / 1 / 2 (mobile, bottom, top) | types 1-2 / 3-4 / 5-6 |

mod data;
mod dump;

pub use data::{
    data_file_text, is_sphere_data, parse_data, parse_md_data, read_any_data, read_data,
    read_md_data, sphere_data_text, sphere_type, write_data, AtomStyle, MdData,
};
pub use dump::{dump_frame, dump_frame_with_columns};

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
