//! Rough walls as the paper builds them: quench a liquid at phi, then freeze the discs in a
//! band of thickness 4.2 d at each y-end (gap 52.8 d between the inner edges, box 61.2 d).
//!
//! **How the y direction stops being periodic without touching AQS.** The quench runs in a
//! periodic box `lx x h` (h = gap + 2 thickness). The MD box is then made taller,
//! `ly = h + Y_MARGIN`, and stays periodic in the cell, neighbor list and force loop exactly
//! as for AQS: the top and bottom walls sit `Y_MARGIN` = 4 d apart through the y boundary,
//! more than the neighbor cutoff (1.4 + skin), so no pair ever crosses it, and the mobile
//! discs are held between the walls by the frozen wall discs. LAMMPS runs the same tall
//! periodic box, so both engines see the same pairs.

use crate::cell::Cell;
use crate::error::{Error, Result};
use crate::minimize::{MinimizeParams, Minimizer};
use crate::neighbor::NeighborParams;
use crate::potential::{Harmonic, PairPotential};
use crate::state::{Species, State};
use crate::system::System;
use crate::vec2::Vec2;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};

/// Extra height of the MD box above the walls, in d: the empty layer that keeps the periodic
/// y boundary from coupling the two walls (it exceeds 1.4 + any skin up to 2.6).
pub const Y_MARGIN: f64 = 4.0;

/// Wall geometry (the paper's: gap 52.8 d between the inner edges, walls 4.2 d thick).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WallParams {
    /// Distance between the walls' inner edges, in d.
    pub gap: f64,
    /// Thickness of each wall band, in d.
    pub thickness: f64,
}

impl Default for WallParams {
    fn default() -> Self {
        WallParams {
            gap: 52.8,
            thickness: 4.2,
        }
    }
}

impl WallParams {
    /// Box height h = gap + 2 thickness (61.2 d by default), in d.
    pub fn height(&self) -> f64 {
        self.gap + 2.0 * self.thickness
    }

    /// Checks ranges; `prefix` names the TOML table in errors.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        if !(self.gap.is_finite() && self.gap >= 5.0) {
            return Err(Error::invalid(
                &format!("{prefix}gap"),
                self.gap,
                "the gap between the walls must be at least 5 d",
            ));
        }
        if !(self.thickness.is_finite() && self.thickness >= 1.5) {
            return Err(Error::invalid(
                &format!("{prefix}thickness"),
                self.thickness,
                "a wall thinner than 1.5 d (one large disc) lets discs through",
            ));
        }
        Ok(())
    }

    /// Total number of discs N_tot = N h / gap (rounded to even) of a box whose mobile discs
    /// number `n_mobile`; the (N_tot - N) frozen discs split equally between the walls.
    pub fn total_discs(&self, n_mobile: usize) -> usize {
        let t = (n_mobile as f64 * self.height() / self.gap / 2.0).round() as usize * 2;
        t.max(n_mobile + 2)
    }

    /// Box length in x, L_x = N_tot a_mean / (phi h): phi is taken over the whole box,
    /// walls included, with N_tot set by the mobile N (see [`WallParams::total_discs`]).
    pub fn box_length_x(&self, n_mobile: usize, phi: f64) -> f64 {
        self.total_discs(n_mobile) as f64 * crate::state::MEAN_DISC_AREA / (phi * self.height())
    }
}

/// A configuration with rough walls: discs `0..n_mobile` are mobile, the next `n_bottom` the
/// bottom wall, the rest the top wall.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WalledState {
    /// Positions (the box is `lx x (h + Y_MARGIN)`, tilt 0).
    pub state: State,
    /// Mobile discs N (the N of chi4).
    pub n_mobile: usize,
    /// Discs in the bottom wall.
    pub n_bottom: usize,
}

/// Quenches N_tot random discs at `phi` in a periodic `lx x h` box (ChaCha8 stream `seed`)
/// with `minimize`, then freezes the lowest and the highest (N_tot - N)/2 discs as the walls,
/// so that exactly `n_mobile` discs move. On average each frozen band is `thickness` thick;
/// the mobile discs keep the quench's random mixture of species. Harmonic contacts; see
/// [`build_walls_with`] for another potential.
pub fn build_walls(
    n_mobile: usize,
    phi: f64,
    seed: u64,
    walls: WallParams,
    minimize: MinimizeParams,
) -> Result<WalledState> {
    build_walls_with(n_mobile, phi, seed, walls, minimize, Harmonic::default())
}

/// [`build_walls`], quenched with the pair potential `potential`.
pub fn build_walls_with<P: PairPotential>(
    n_mobile: usize,
    phi: f64,
    seed: u64,
    walls: WallParams,
    minimize: MinimizeParams,
    potential: P,
) -> Result<WalledState> {
    walls.validate("walls.")?;
    crate::protocol::prepare::SystemParams {
        n: n_mobile,
        phi,
        seed,
    }
    .validate("system.")?;
    let nt = walls.total_discs(n_mobile);
    let h = walls.height();
    let lx = walls.box_length_x(n_mobile, phi);
    let cell = Cell::new(lx, h, 0.0)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let pos: Vec<Vec2> = (0..nt)
        .map(|_| {
            let x = rng.random::<f64>() * lx;
            let y = rng.random::<f64>() * h;
            Vec2::new(x, y)
        })
        .collect();
    let species: Vec<Species> = (0..nt)
        .map(|i| {
            if i < nt / 2 {
                Species::Small
            } else {
                Species::Large
            }
        })
        .collect();
    let state = State::new(cell, pos, species)?;
    let mut sys = System::new(state, potential, NeighborParams::default());
    Minimizer::new(minimize.for_quench()).minimize(&mut sys);
    let quenched = sys.state.wrapped_positions();
    let mut order: Vec<usize> = (0..nt).collect();
    order.sort_by(|&a, &b| quenched[a].y.total_cmp(&quenched[b].y).then(a.cmp(&b)));
    let nw = (nt - n_mobile) / 2;
    let (bottom, rest) = order.split_at(nw);
    let (mobile, top) = rest.split_at(n_mobile);
    let mut mobile = mobile.to_vec();
    mobile.sort_unstable();
    let mut bottom = bottom.to_vec();
    bottom.sort_unstable();
    let mut top = top.to_vec();
    top.sort_unstable();
    let idx: Vec<usize> = mobile.into_iter().chain(bottom).chain(top).collect();
    let cell = Cell::new(lx, h + Y_MARGIN, 0.0)?;
    let state = State::new(
        cell,
        idx.iter().map(|&i| quenched[i]).collect(),
        idx.iter().map(|&i| sys.state.species[i]).collect(),
    )?;
    Ok(WalledState {
        state,
        n_mobile,
        n_bottom: nw,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geometry_follows_the_paper() {
        let w = WallParams::default();
        assert!((w.height() - 61.2).abs() < 1e-12);
        // N = 900 mobile: N_tot = 900 * 61.2 / 52.8 = 1043.2 -> 1044
        assert_eq!(w.total_discs(900), 1044);
        let lx = w.box_length_x(900, 0.9);
        let phi = 1044.0 * crate::state::MEAN_DISC_AREA / (lx * 61.2);
        assert!((phi - 0.9).abs() < 1e-12);
    }

    #[test]
    fn walls_hold_the_extreme_discs_and_exactly_n_move() {
        let mp = MinimizeParams {
            ftol: 1e-8,
            ..Default::default()
        };
        let w = WallParams {
            gap: 12.0,
            thickness: 3.0,
        };
        let ws = build_walls(100, 0.9, 3, w, mp).unwrap();
        assert_eq!(ws.n_mobile, 100);
        let n = ws.state.len();
        assert_eq!(n, w.total_discs(100));
        let y = |i: usize| ws.state.pos[i].y;
        let ymax_bottom = (100..100 + ws.n_bottom).map(y).fold(f64::MIN, f64::max);
        let ymin_top = (100 + ws.n_bottom..n).map(y).fold(f64::MAX, f64::min);
        assert!((0..100).all(|i| y(i) >= ymax_bottom && y(i) <= ymin_top));
        assert!((ws.state.cell.ly - (w.height() + Y_MARGIN)).abs() < 1e-12);
    }
}
