//! The MD run in memory and its velocity Verlet step: walls or Lees-Edwards, contact and
//! damping forces from one fused pass, and the state a checkpoint holds.

use super::{Boundary, MdParams, Role};
use crate::contacts::contact_stats;
use crate::force::{evaluate_damped, Damping, Evaluation, PairSums};
use crate::neighbor::Neighbors;
use crate::pair::PairView;
use crate::potential::PairPotential;
use crate::protocol::walls::{WallParams, WalledState};
use crate::state::State;
use crate::vec2::Vec2;
use serde::{Deserialize, Serialize};

/// An MD run in memory.
#[derive(Clone, Debug)]
pub struct Md<P: PairPotential> {
    /// Positions, species, box, cumulative strain.
    pub state: State,
    /// Velocities (lab frame), in d sqrt(k/m).
    pub vel: Vec<Vec2>,
    /// The neighbor list.
    pub neighbors: Neighbors,
    /// The contact potential.
    pub potential: P,
    /// The latest evaluation: `forces` holds contact + damping forces.
    pub eval: Evaluation,
    /// The latest pair sums.
    pub sums: PairSums,
    /// Mobile discs (indices 0..n_mobile).
    pub n_mobile: usize,
    /// Bottom-wall discs (the next n_bottom indices); the rest are the top wall.
    pub n_bottom: usize,
    /// Unwrapped x of each top-wall disc at step 0 (it moves to x0 + V t, as LAMMPS `fix move`).
    pub wall_x0: Vec<f64>,
    /// Parameters (dt resolved).
    pub params: MdParams,
    /// Wall geometry (for V and the gap).
    pub walls: WallParams,
    /// Timesteps done.
    pub step: u64,
    /// Work done by the driving since step 0, sum P_inj dt, in k d^2.
    pub work_injected: f64,
    /// Energy dissipated since step 0, sum P_diss dt, in k d^2.
    pub work_dissipated: f64,
}

/// Everything a resumed MD run needs (taken between two output intervals).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MdSaved {
    state: State,
    vel: Vec<Vec2>,
    forces: Vec<Vec2>,
    neighbors: Neighbors,
    n_mobile: usize,
    n_bottom: usize,
    wall_x0: Vec<f64>,
    step: u64,
    work_injected: f64,
    work_dissipated: f64,
}

impl<P: PairPotential> Md<P> {
    /// A walled run from a [`WalledState`]: mobile discs start on the affine profile
    /// v_x = gamma_dot (y - thickness), the top wall at V. Evaluates the forces once.
    pub fn walled(
        ws: WalledState,
        potential: P,
        params: MdParams,
        walls: WallParams,
        skin: f64,
    ) -> Md<P> {
        let WalledState {
            mut state,
            n_mobile,
            n_bottom,
        } = ws;
        let v = params.strain_rate * walls.gap;
        let vel = (0..state.len())
            .map(|i| {
                if i < n_mobile {
                    Vec2::new(params.strain_rate * (state.pos[i].y - walls.thickness), 0.0)
                } else if i < n_mobile + n_bottom {
                    Vec2::ZERO
                } else {
                    Vec2::new(v, 0.0)
                }
            })
            .collect();
        let mut neighbors = Neighbors::new(crate::neighbor::NeighborParams {
            skin,
            ..Default::default()
        });
        neighbors.build(&mut state);
        let wall_x0 = state.unwrapped()[n_mobile + n_bottom..]
            .iter()
            .map(|p| p.x)
            .collect();
        let mut md = Md {
            state,
            vel,
            neighbors,
            potential,
            eval: Evaluation::default(),
            sums: PairSums::default(),
            n_mobile,
            n_bottom,
            wall_x0,
            params: MdParams {
                dt: Some(params.timestep(potential.contact_stiffness())),
                ..params
            },
            walls,
            step: 0,
            work_injected: 0.0,
            work_dissipated: 0.0,
        };
        md.compute_forces();
        md
    }

    /// A Lees-Edwards run: every disc mobile, starting on the affine profile
    /// v_x = gamma_dot (y - L_y/2). Evaluates the forces once.
    pub fn lees_edwards(mut state: State, potential: P, params: MdParams, skin: f64) -> Md<P> {
        let ly = state.cell.ly;
        let vel = state
            .pos
            .iter()
            .map(|p| Vec2::new(params.strain_rate * (p.y - 0.5 * ly), 0.0))
            .collect();
        let mut neighbors = Neighbors::new(crate::neighbor::NeighborParams {
            skin,
            ..Default::default()
        });
        neighbors.build(&mut state);
        let n = state.len();
        let mut md = Md {
            state,
            vel,
            neighbors,
            potential,
            eval: Evaluation::default(),
            sums: PairSums::default(),
            n_mobile: n,
            n_bottom: 0,
            wall_x0: Vec::new(),
            params: MdParams {
                boundary: Boundary::LeesEdwards,
                dt: Some(params.timestep(potential.contact_stiffness())),
                ..params
            },
            walls: WallParams::default(),
            step: 0,
            work_injected: 0.0,
            work_dissipated: 0.0,
        };
        md.compute_forces();
        md
    }

    /// Role of disc `i`.
    pub fn role(&self, i: usize) -> Role {
        if i < self.n_mobile {
            Role::Mobile
        } else if i < self.n_mobile + self.n_bottom {
            Role::BottomWall
        } else {
            Role::TopWall
        }
    }

    /// The timestep.
    pub fn dt(&self) -> f64 {
        self.params.timestep(self.potential.contact_stiffness())
    }

    /// Top-wall velocity V = gamma_dot gap (walls), in d sqrt(k/m).
    pub fn wall_speed(&self) -> f64 {
        self.params.strain_rate * self.walls.gap
    }

    /// Rebuilds the list if stale (shifting the x velocity of discs wrapped through a
    /// Lees-Edwards y boundary), then evaluates the contact forces and the damping forces of
    /// eq. (2) from the current (half-step) velocities in one pass ([`evaluate_damped`]).
    pub fn compute_forces(&mut self) {
        let le = self.params.boundary == Boundary::LeesEdwards;
        if self.neighbors.is_stale(&self.state) {
            let before: Vec<i64> = if le {
                self.state.image.iter().map(|im| im[1]).collect()
            } else {
                Vec::new()
            };
            self.neighbors.build(&mut self.state);
            if le {
                let bdot = self.params.strain_rate * self.state.cell.ly;
                for ((v, im), n0) in self.vel.iter_mut().zip(&self.state.image).zip(before) {
                    v.x -= (im[1] - n0) as f64 * bdot;
                }
            }
        }
        let st = &self.state;
        let bdot = if le {
            self.params.strain_rate * st.cell.ly
        } else {
            0.0
        };
        let damping = Damping {
            vel: &self.vel,
            b: self.params.damping,
            n_mobile: self.n_mobile,
            bdot,
        };
        self.sums = evaluate_damped(
            &PairView::of(st, &self.neighbors),
            &self.potential,
            &damping,
            &mut self.eval,
        );
    }

    /// One velocity-Verlet step in LAMMPS `fix nve` order (see the module docs).
    pub fn advance(&mut self) {
        let dt = self.dt();
        let h = 0.5 * dt / self.params.mass;
        let nm = self.n_mobile;
        for ((v, p), f) in self.vel[..nm]
            .iter_mut()
            .zip(&mut self.state.pos[..nm])
            .zip(&self.eval.forces[..nm])
        {
            *v += *f * h;
            *p += *v * dt;
        }
        self.step += 1;
        let rate = self.params.strain_rate;
        match self.params.boundary {
            Boundary::Walls => {
                let t = self.step as f64 * dt;
                self.state.strain = rate * t;
                let (v, lx) = (self.wall_speed(), self.state.cell.lx);
                let first = nm + self.n_bottom;
                for (k, x0) in self.wall_x0.iter().enumerate() {
                    let i = first + k;
                    self.state.pos[i].x = x0 + v * t - self.state.image[i][0] as f64 * lx;
                }
            }
            Boundary::LeesEdwards => {
                let dg = rate * dt;
                self.state.strain += dg;
                self.state.flips += self.state.cell.shear(dg);
            }
        }
        self.compute_forces();
        for (v, f) in self.vel[..nm].iter_mut().zip(&self.eval.forces[..nm]) {
            *v += *f * h;
        }
        let (pi, pd) = (self.power_injected(), self.sums.dissipated);
        self.work_injected += pi * dt;
        self.work_dissipated += pd * dt;
    }

    /// Force on the top and the bottom wall (sums over their discs; the walls' internal
    /// forces cancel), in k d.
    pub fn wall_forces(&self) -> (Vec2, Vec2) {
        let f = &self.eval.forces;
        let b = self.n_mobile + self.n_bottom;
        let sum = |s: &[Vec2]| s.iter().fold(Vec2::ZERO, |a, &x| a + x);
        (sum(&f[b..]), sum(&f[self.n_mobile..b]))
    }

    /// Power injected by the driving at the latest evaluation: -V F_top,x (the driver holds
    /// the wall against the discs' drag), or the Lees-Edwards boundary power.
    pub fn power_injected(&self) -> f64 {
        match self.params.boundary {
            Boundary::Walls => -self.wall_speed() * self.wall_forces().0.x,
            Boundary::LeesEdwards => self.sums.boundary_power,
        }
    }

    /// Area over which the virial stress is averaged: L_x gap (walls) or the box (LE).
    pub fn stress_area(&self) -> f64 {
        match self.params.boundary {
            Boundary::Walls => self.state.cell.lx * self.walls.gap,
            Boundary::LeesEdwards => self.state.cell.area(),
        }
    }

    /// Kinetic energy of the mobile discs, in k d^2.
    pub fn kinetic_energy(&self) -> f64 {
        0.5 * self.params.mass
            * self.vel[..self.n_mobile]
                .iter()
                .map(|v| v.norm2())
                .sum::<f64>()
    }

    /// Profile bin range (lo, hi) in y: the gap (walls) or the box (Lees-Edwards), in d.
    pub fn profile_range(&self) -> (f64, f64) {
        match self.params.boundary {
            Boundary::Walls => (self.walls.thickness, self.walls.thickness + self.walls.gap),
            Boundary::LeesEdwards => (0.0, self.state.cell.ly),
        }
    }

    /// The state a checkpoint holds (taken between two output intervals).
    pub fn save(&self) -> MdSaved {
        MdSaved {
            state: self.state.clone(),
            vel: self.vel.clone(),
            forces: self.eval.forces.clone(),
            neighbors: self.neighbors.clone(),
            n_mobile: self.n_mobile,
            n_bottom: self.n_bottom,
            wall_x0: self.wall_x0.clone(),
            step: self.step,
            work_injected: self.work_injected,
            work_dissipated: self.work_dissipated,
        }
    }

    /// The run [`Md::save`] saved, continued with `potential`, `params` and `walls` (the
    /// spec's), to the same bits.
    pub fn restore(ck: MdSaved, potential: P, params: MdParams, walls: WallParams) -> Md<P> {
        let mut eval = Evaluation::default();
        eval.forces = ck.forces;
        let mut md = Md {
            state: ck.state,
            vel: ck.vel,
            neighbors: ck.neighbors,
            potential,
            eval,
            sums: PairSums::default(),
            n_mobile: ck.n_mobile,
            n_bottom: ck.n_bottom,
            wall_x0: ck.wall_x0,
            params,
            walls,
            step: ck.step,
            work_injected: ck.work_injected,
            work_dissipated: ck.work_dissipated,
        };
        md.params.dt = Some(md.dt());
        md
    }

    /// Contact statistics (z, z_nr, rattlers) of all discs of the current configuration.
    pub fn contact_stats(&self) -> crate::contacts::ContactStats {
        let c = crate::force::contact_pairs(
            &self.state.pos,
            &self.state.radius,
            &self.state.cell,
            &self.neighbors,
        );
        contact_stats(self.state.len(), &c)
    }
}
