//! Dissipative molecular dynamics at a finite strain rate, on the AQS engine's state, cell,
//! neighbor list and force kernel, between rough walls (the paper) or in a Lees-Edwards box.
//!
//! **Forces.** The contact forces of the run's pair potential (eq. (1) for the harmonic
//! one) plus the dissipative pair force of eq. (2), F_ij = -b [(v_i - v_j) . r_hat_ij]
//! r_hat_ij, for every pair in contact ([`damping_force`]), in the same pass over the pairs
//! ([`crate::force::evaluate_damped`]).
//!
//! **Integrator.** Velocity Verlet in the order of LAMMPS `fix nve`: half kick
//! v += (dt/2) F/m, drift x += dt v, forces from the new positions *and the half-step
//! velocities*, half kick. Since the damping force switches on when a contact forms and is
//! evaluated from half-step velocities, the scheme is first order in dt (not second): the
//! damping force lags the velocity by dt/2 at every step, and jumps from 0 to b v_n at an
//! unresolved instant inside a step whenever a contact forms.
//!
//! **Timestep.** A binary contact of two discs of mass m is a spring 2k on the reduced mass
//! m/2: it lasts t_c = pi / omega_0 with omega_0 = sqrt(4k/m), t_c = (pi/2) sqrt(m/k) (1.571
//! at m = k = 1). For another potential the spring is its
//! [`crate::potential::PairPotential::contact_stiffness`]. The default dt is t_c / 50
//! ([`default_timestep`]).
//!
//! **Driving.** With walls, the top wall moves at V = gamma_dot * gap in x, the bottom wall
//! is fixed, and the nominal strain is gamma = gamma_dot t. In a Lees-Edwards box the tilt
//! advances by gamma_dot dt each step and an image n boxes up moves at n gamma_dot L_y
//! relative to its original (velocities are lab-frame; a disc wrapped through the y boundary
//! has its x velocity shifted by the same amount).

use crate::contacts::contact_stats;
use crate::error::{Error, Result};
use crate::force::{evaluate_damped, Damping, Evaluation};
use crate::neighbor::Neighbors;
use crate::pair::PairView;
use crate::potential::PairPotential;
use crate::protocol::walls::{WallParams, WalledState};
use crate::state::State;
use crate::vec2::Vec2;
use serde::{Deserialize, Serialize};

/// Boundary conditions of an MD run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Boundary {
    /// Rough walls of frozen discs at both y-ends, periodic in x (the paper's MD).
    Walls,
    /// Lees-Edwards periodic box with the tilt advanced at gamma_dot (the AQS boundaries).
    LeesEdwards,
}

/// What a disc does in a walled run; its index is the LAMMPS wall group
/// ([`crate::io::lammps::sphere_type`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Role {
    /// Integrated with velocity Verlet.
    Mobile,
    /// Frozen, at rest.
    BottomWall,
    /// Frozen, moving at V in x.
    TopWall,
}

/// The MD protocol's parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MdParams {
    /// Walls (the paper) or Lees-Edwards.
    pub boundary: Boundary,
    /// Nominal strain rate gamma_dot, in 1/time (time unit sqrt(m/k)); V = gamma_dot * gap.
    pub strain_rate: f64,
    /// Number of timesteps.
    pub steps: u64,
    /// Timestep, in sqrt(m/k); unset means [`default_timestep`] (t_c / 50).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt: Option<f64>,
    /// Damping coefficient b of eq. (2), in sqrt(m k) (the paper: 1).
    pub damping: f64,
    /// Mass of every disc, in m (1 by default, both species).
    pub mass: f64,
}

impl Default for MdParams {
    fn default() -> Self {
        MdParams {
            boundary: Boundary::Walls,
            strain_rate: 1e-3,
            steps: 10_000,
            dt: None,
            damping: 1.0,
            mass: 1.0,
        }
    }
}

/// Contact time t_c = pi sqrt(m / (2 k_c)) of two discs of mass `mass` joined by a contact
/// of stiffness `stiffness` = k_c = V'' (on the reduced mass m/2), in sqrt(m/k): half a
/// period of the linearized contact. For the harmonic potential k_c = 2k, so
/// t_c = (pi/2) sqrt(m/k); for a nonlinear one k_c is
/// [`PairPotential::contact_stiffness`], the stiffness at the reference overlap.
pub fn contact_time(mass: f64, stiffness: f64) -> f64 {
    std::f64::consts::PI * (mass / (2.0 * stiffness)).sqrt()
}

/// The default timestep t_c / 50 (0.0314 for harmonic contacts at m = k = 1).
pub fn default_timestep(mass: f64, stiffness: f64) -> f64 {
    contact_time(mass, stiffness) / 50.0
}

impl MdParams {
    /// The timestep in use, for contacts of stiffness `stiffness`
    /// ([`PairPotential::contact_stiffness`]).
    pub fn timestep(&self, stiffness: f64) -> f64 {
        self.dt
            .unwrap_or_else(|| default_timestep(self.mass, stiffness))
    }

    /// Checks ranges, the timestep against the contact time of contacts of stiffness
    /// `stiffness`; `prefix` names the TOML table in errors.
    pub fn validate(&self, prefix: &str, stiffness: f64) -> Result<()> {
        let f = |k: &str| format!("{prefix}{k}");
        if !(self.strain_rate.is_finite() && self.strain_rate >= 0.0 && self.strain_rate <= 0.1) {
            return Err(Error::invalid(
                &f("strain_rate"),
                self.strain_rate,
                "the strain rate must lie in [0, 0.1] (the paper: 1e-5 to 1e-2)",
            ));
        }
        if !(self.mass.is_finite() && self.mass > 0.0) {
            return Err(Error::invalid(&f("mass"), self.mass, "must be positive"));
        }
        if !(self.damping.is_finite() && self.damping >= 0.0) {
            return Err(Error::invalid(&f("damping"), self.damping, "must be >= 0"));
        }
        if let Some(dt) = self.dt {
            let tc = contact_time(self.mass, stiffness);
            if !(dt.is_finite() && dt > 0.0 && dt <= tc / 10.0) {
                return Err(Error::invalid(
                    &f("dt"),
                    dt,
                    &format!(
                        "the timestep must be positive and resolve a contact (<= t_c/10 = {:.4})",
                        tc / 10.0
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// Output intervals of an MD run, in timesteps.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MdOutputParams {
    /// Steps averaged into one row of observables.csv and profile.csv.
    pub sample_every: u64,
    /// Steps between position snapshots (0: never).
    pub snapshot_every: u64,
    /// Steps between checkpoints (a multiple of `sample_every`; 0: only at the end).
    pub checkpoint_every: u64,
    /// Bins of the velocity profile v_x(y) across the gap (walls) or the box (Lees-Edwards).
    pub profile_bins: usize,
}

impl Default for MdOutputParams {
    fn default() -> Self {
        MdOutputParams {
            sample_every: 100,
            snapshot_every: 1000,
            checkpoint_every: 10_000,
            profile_bins: 24,
        }
    }
}

impl MdOutputParams {
    /// Checks ranges; `prefix` names the TOML table in errors.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        if self.sample_every == 0 {
            return Err(Error::invalid(
                &format!("{prefix}sample_every"),
                0,
                "must be >= 1",
            ));
        }
        if !self.checkpoint_every.is_multiple_of(self.sample_every) {
            return Err(Error::invalid(
                &format!("{prefix}checkpoint_every"),
                self.checkpoint_every,
                "must be a multiple of sample_every (checkpoints fall between averaging windows)",
            ));
        }
        if !(1..=10_000).contains(&self.profile_bins) {
            return Err(Error::invalid(
                &format!("{prefix}profile_bins"),
                self.profile_bins,
                "must lie in 1..=10000",
            ));
        }
        Ok(())
    }
}

pub use crate::force::{damping_force, PairSums};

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

/// Instantaneous observables of one step (averaged into an [`MdSample`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct StepObs {
    sigma_wall: f64,
    sigma_bottom: f64,
    normal_wall: f64,
    sigma_virial: f64,
    pressure: f64,
    pxx: f64,
    pyy: f64,
    contacts: f64,
    ends: f64,
    p_inj: f64,
    p_diss: f64,
}

/// One row of `observables.csv`: means over the steps of the output interval (kinetic and
/// potential energy and the cumulative works are taken at its last step).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MdSample {
    /// Timestep at the end of the interval.
    pub step: u64,
    /// Time t = step dt, in sqrt(m/k).
    pub time: f64,
    /// Nominal strain gamma_dot t (walls) or the cumulative tilt strain (Lees-Edwards).
    pub strain: f64,
    /// Shear stress from the force on the top wall, -F_x / L_x, in k (NaN for Lees-Edwards).
    pub shear_stress_wall: f64,
    /// Shear stress from the force on the bottom wall, F_x / L_x, in k (NaN for Lees-Edwards).
    pub shear_stress_bottom: f64,
    /// Normal stress on the top wall, F_y / L_x, in k (NaN for Lees-Edwards).
    pub normal_stress_wall: f64,
    /// Shear stress from the virial of the mobile discs, -W_xy / A, in k (a pair with a wall
    /// disc counts half); A is L_x gap (walls) or the box area (Lees-Edwards). Kinetic
    /// stress not included.
    pub shear_stress_virial: f64,
    /// Pressure (W_xx + W_yy) / 2A from the same virial, in k.
    pub pressure: f64,
    /// W_xx / A, in k.
    pub pxx: f64,
    /// W_yy / A, in k.
    pub pyy: f64,
    /// Kinetic energy of the mobile discs, sum m v^2 / 2 (lab frame), in k d^2.
    pub kinetic_energy: f64,
    /// Potential energy of all contacts, walls included, in k d^2.
    pub potential_energy: f64,
    /// Mean number of contacts that involve a mobile disc.
    pub contacts: f64,
    /// z = (2 mobile-mobile + mobile-wall contacts) / N_mobile, interval mean (contact ends
    /// on mobile discs per mobile disc).
    pub z: f64,
    /// Power injected by the driving (V times the force the driver exerts on the top wall,
    /// or the Lees-Edwards boundary power), in k d^2 / time.
    pub power_injected: f64,
    /// Power dissipated by eq. (2), sum b v_n^2, in k d^2 / time.
    pub power_dissipated: f64,
    /// Cumulative injected work since step 0, in k d^2.
    pub work_injected: f64,
    /// Cumulative dissipated energy since step 0, in k d^2.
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

/// The mean x velocity in one y bin over an output interval: one row of `profile.csv`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProfileBin {
    /// Timestep at the end of the interval.
    pub step: u64,
    /// Strain at the end of the interval.
    pub strain: f64,
    /// Bin index, from the bottom.
    pub bin: usize,
    /// Bin centre y, in d.
    pub y: f64,
    /// Mean v_x of the discs in the bin, in d sqrt(k/m) (NaN when empty).
    pub vx: f64,
    /// Disc-steps averaged.
    pub samples: u64,
}

/// Running sums over one output interval (always empty at a checkpoint).
#[derive(Clone, Debug, Default)]
pub struct Accumulator {
    steps: u64,
    sum: StepObs,
    profile_vx: Vec<f64>,
    profile_n: Vec<u64>,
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
        let mut neighbors = Neighbors::new(crate::neighbor::NeighborParams { skin });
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
        let mut neighbors = Neighbors::new(crate::neighbor::NeighborParams { skin });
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

    fn step_obs(&self) -> StepObs {
        let a = self.stress_area();
        let s = &self.sums;
        let walls = self.params.boundary == Boundary::Walls;
        let (ft, fb) = self.wall_forces();
        let lx = self.state.cell.lx;
        let nan = f64::NAN;
        StepObs {
            sigma_wall: if walls { -ft.x / lx } else { nan },
            sigma_bottom: if walls { fb.x / lx } else { nan },
            normal_wall: if walls { ft.y / lx } else { nan },
            sigma_virial: -s.wxy / a,
            pressure: 0.5 * (s.wxx + s.wyy) / a,
            pxx: s.wxx / a,
            pyy: s.wyy / a,
            contacts: s.contacts as f64,
            ends: s.mobile_ends as f64,
            p_inj: self.power_injected(),
            p_diss: s.dissipated,
        }
    }

    /// Profile bin range (lo, hi) in y: the gap (walls) or the box (Lees-Edwards), in d.
    pub fn profile_range(&self) -> (f64, f64) {
        match self.params.boundary {
            Boundary::Walls => (self.walls.thickness, self.walls.thickness + self.walls.gap),
            Boundary::LeesEdwards => (0.0, self.state.cell.ly),
        }
    }

    /// Adds the current step's observables and velocity profile (`bins` bins) to `acc`.
    pub fn accumulate(&self, acc: &mut Accumulator, bins: usize) {
        let o = self.step_obs();
        let s = &mut acc.sum;
        s.sigma_wall += o.sigma_wall;
        s.sigma_bottom += o.sigma_bottom;
        s.normal_wall += o.normal_wall;
        s.sigma_virial += o.sigma_virial;
        s.pressure += o.pressure;
        s.pxx += o.pxx;
        s.pyy += o.pyy;
        s.contacts += o.contacts;
        s.ends += o.ends;
        s.p_inj += o.p_inj;
        s.p_diss += o.p_diss;
        acc.steps += 1;
        acc.profile_vx.resize(bins, 0.0);
        acc.profile_n.resize(bins, 0);
        let (lo, hi) = self.profile_range();
        let le = self.params.boundary == Boundary::LeesEdwards;
        let (ly, bdot) = (
            self.state.cell.ly,
            self.params.strain_rate * self.state.cell.ly,
        );
        for (p, v) in self.state.pos[..self.n_mobile].iter().zip(&self.vel) {
            let (mut y, mut vx) = (p.y, v.x);
            if le {
                let n = (y / ly).floor();
                y -= n * ly;
                vx -= n * bdot;
            }
            let k = ((y - lo) / (hi - lo) * bins as f64).floor();
            if k >= 0.0 && k < bins as f64 {
                acc.profile_vx[k as usize] += vx;
                acc.profile_n[k as usize] += 1;
            }
        }
    }

    /// The output row of the interval summed in `acc`.
    pub fn sample(&self, acc: &Accumulator) -> MdSample {
        let n = acc.steps.max(1) as f64;
        let s = &acc.sum;
        let contacts = s.contacts / n;
        MdSample {
            step: self.step,
            time: self.step as f64 * self.dt(),
            strain: self.state.strain,
            shear_stress_wall: s.sigma_wall / n,
            shear_stress_bottom: s.sigma_bottom / n,
            normal_stress_wall: s.normal_wall / n,
            shear_stress_virial: s.sigma_virial / n,
            pressure: s.pressure / n,
            pxx: s.pxx / n,
            pyy: s.pyy / n,
            kinetic_energy: self.kinetic_energy(),
            potential_energy: self.eval.energy,
            contacts,
            z: s.ends / n / self.n_mobile as f64,
            power_injected: s.p_inj / n,
            power_dissipated: s.p_diss / n,
            work_injected: self.work_injected,
            work_dissipated: self.work_dissipated,
        }
    }

    /// The velocity profile of the interval summed in `acc`: one bin per `bins` slab of
    /// [`Md::profile_range`], bottom first.
    pub fn profile(&self, acc: &Accumulator, bins: usize) -> Vec<ProfileBin> {
        let (lo, hi) = self.profile_range();
        (0..bins)
            .map(|k| {
                let n = acc.profile_n.get(k).copied().unwrap_or(0);
                ProfileBin {
                    step: self.step,
                    strain: self.state.strain,
                    bin: k,
                    y: lo + (k as f64 + 0.5) * (hi - lo) / bins as f64,
                    vx: if n > 0 {
                        acc.profile_vx[k] / n as f64
                    } else {
                        f64::NAN
                    },
                    samples: n,
                }
            })
            .collect()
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cell::Cell;
    use crate::minimize::MinimizeParams;
    use crate::potential::Harmonic;
    use crate::state::Species;
    use rand::{RngExt, SeedableRng};

    fn two_discs(gap: f64, speed: f64, b: f64, dt: f64) -> Md<Harmonic> {
        let cell = Cell::new(20.0, 20.0, 0.0).unwrap();
        let pos = vec![
            Vec2::new(10.0 - gap / 2.0, 10.0),
            Vec2::new(10.0 + gap / 2.0, 10.0),
        ];
        let st = State::new(cell, pos, vec![Species::Small, Species::Small]).unwrap();
        let params = MdParams {
            boundary: Boundary::LeesEdwards,
            strain_rate: 0.0,
            dt: Some(dt),
            damping: b,
            ..Default::default()
        };
        let mut md = Md::lees_edwards(st, Harmonic::default(), params, 0.3);
        md.vel = vec![Vec2::new(speed / 2.0, 0.0), Vec2::new(-speed / 2.0, 0.0)];
        md.compute_forces();
        md
    }

    #[test]
    fn two_discs_feel_two_k_delta_minus_b_vn() {
        // overlap delta = 0.1, closing at v_n = -1.5 (and a tangential part, undamped)
        let mut md = two_discs(0.9, 1.5, 0.7, 1e-3);
        md.vel[1].y = 0.4;
        md.compute_forces();
        // on disc 1 (the right one): 2 k delta + b |v_n| = 0.2 + 0.7 * 1.5 along +x
        let f = md.eval.forces[1];
        assert!(
            (f.x - (0.2 + 0.7 * 1.5)).abs() < 1e-14 && f.y == 0.0,
            "{f:?}"
        );
        assert_eq!(md.eval.forces[0], -f);
        assert!((md.sums.dissipated - 0.7 * 1.5 * 1.5).abs() < 1e-14);
        // apart: no force at all
        let md = two_discs(1.01, 1.5, 0.7, 1e-3);
        assert_eq!(md.eval.forces[1], Vec2::ZERO);
    }

    #[test]
    fn a_head_on_collision_has_the_damped_oscillator_restitution() {
        // relative overlap: (m/2) d'' = -2k d - b d', so d'' + 2 d' + 4 d = 0 at m = k = b = 1:
        // gamma = 1, omega_d = sqrt(3); contact lasts pi/sqrt(3), e = exp(-pi/sqrt(3)).
        let dt = 1e-4;
        let mut md = two_discs(1.05, 1.0, 1.0, dt);
        let (mut t_in, mut t_out) = (None, None);
        for _ in 0..40_000 {
            md.advance();
            let r = (md.state.pos[1] - md.state.pos[0]).norm();
            let t = md.step as f64 * dt;
            if r < 1.0 && t_in.is_none() {
                t_in = Some(t);
            }
            if r >= 1.0 && t_in.is_some() && t_out.is_none() {
                t_out = Some(t);
            }
        }
        let e = (md.vel[1].x - md.vel[0].x) / 1.0;
        let want = (-std::f64::consts::PI / 3f64.sqrt()).exp();
        // first-order scheme: errors ~ dt, so 1e-3 is 10 dt
        assert!((e - want).abs() < 1e-3, "restitution {e} vs {want}");
        let tc = t_out.unwrap() - t_in.unwrap();
        assert!(
            (tc - std::f64::consts::PI / 3f64.sqrt()).abs() < 1e-3,
            "{tc}"
        );
    }

    /// A quenched N = 100 packing at phi = 0.9, given random velocities (contacts open and
    /// close), with rate 0.
    fn kicked(dt: f64, b: f64, v0: f64) -> Md<Harmonic> {
        let mp = MinimizeParams {
            ftol: 1e-10,
            ..Default::default()
        };
        let (st, _) = crate::protocol::prepare::prepare(100, 0.9, 5, mp).unwrap();
        let params = MdParams {
            boundary: Boundary::LeesEdwards,
            strain_rate: 0.0,
            dt: Some(dt),
            damping: b,
            ..Default::default()
        };
        let mut md = Md::lees_edwards(st, Harmonic::default(), params, 0.3);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for v in &mut md.vel {
            *v = Vec2::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5) * v0;
        }
        // pair forces conserve momentum: remove it, or its kinetic energy never decays
        let mean = md.vel.iter().fold(Vec2::ZERO, |a, &v| a + v) * (1.0 / 100.0);
        for v in &mut md.vel {
            *v -= mean;
        }
        md.compute_forces();
        md
    }

    fn energy(md: &Md<Harmonic>) -> f64 {
        md.kinetic_energy() + md.eval.energy
    }

    #[test]
    fn without_driving_the_energy_decays_to_rest_at_the_default_timestep() {
        let dt = default_timestep(1.0, 2.0);
        let mut md = kicked(dt, 1.0, 0.5);
        let e0 = energy(&md);
        let u_min = md.eval.energy;
        let mut prev = e0;
        let mut worst_rise: f64 = 0.0;
        for _ in 0..4000 {
            md.advance();
            let e = energy(&md);
            worst_rise = worst_rise.max(e - prev);
            prev = e;
        }
        // Verlet's energy error oscillates with amplitude ~ (omega dt)^2 E_kin / 8 ~ 1e-3
        // of the kinetic energy; a step never gains more than that (no instability)
        let k0 = e0 - u_min;
        assert!(worst_rise < 2e-3 * k0, "rise {worst_rise:e} of {k0:e}");
        // the network comes to rest within a few hundred t_c; rattlers in their cages lose
        // a fixed fraction (1 - e^2) per collision, with collisions ever rarer as they slow
        // (Haff's law: KE ~ 1/t^2), so after 80 t_c the kinetic energy is 1e-4 of its start
        assert!(
            md.kinetic_energy() < 1e-4 * k0,
            "KE {:e}",
            md.kinetic_energy()
        );
        // and without damping the same dt conserves energy to O(dt^2)
        let mut md = kicked(dt, 0.0, 0.5);
        let e0 = energy(&md);
        let mut worst: f64 = 0.0;
        for _ in 0..2000 {
            md.advance();
            worst = worst.max((energy(&md) - e0).abs());
        }
        assert!(worst < 5e-3 * (e0 - u_min), "b = 0 drift {worst:e}");
    }

    fn end_positions(dt: f64, b: f64) -> Vec<Vec2> {
        let mut md = kicked(dt, b, 0.5);
        let steps = (2.0 / dt).round() as u64;
        for _ in 0..steps {
            md.advance();
        }
        md.state.unwrapped()
    }

    fn order(b: f64) -> f64 {
        let x: Vec<Vec<Vec2>> = [0.02, 0.01, 0.005]
            .iter()
            .map(|&dt| end_positions(dt, b))
            .collect();
        let diff = |a: &[Vec2], c: &[Vec2]| {
            a.iter()
                .zip(c)
                .map(|(p, q)| (*p - *q).norm())
                .fold(0.0, f64::max)
        };
        (diff(&x[0], &x[1]) / diff(&x[1], &x[2])).log2()
    }

    /// Halving dt changes a short trajectory at first order with damping: the damping
    /// force is evaluated from half-step velocities (an O(dt) lag every step) and switches
    /// on at an unresolved instant when a contact forms. Without damping the same scheme is
    /// second order (the harmonic force is continuous at contact).
    #[test]
    fn halving_dt_converges_at_first_order_with_damping_and_second_without() {
        let p1 = order(1.0);
        assert!((0.7..1.4).contains(&p1), "order with damping {p1}");
        let p2 = order(0.0);
        assert!(p2 > 1.7, "order without damping {p2}");
    }

    fn walled_small(rate: f64, dt: f64) -> Md<Harmonic> {
        let mp = MinimizeParams {
            ftol: 1e-10,
            ..Default::default()
        };
        let w = WallParams {
            gap: 12.0,
            thickness: 3.0,
        };
        let ws = crate::protocol::walls::build_walls(120, 0.9, 2, w, mp).unwrap();
        let params = MdParams {
            strain_rate: rate,
            dt: Some(dt),
            ..Default::default()
        };
        Md::walled(ws, Harmonic::default(), params, w, 0.3)
    }

    #[test]
    fn injected_power_balances_dissipation_plus_the_energy_change() {
        // d(K + U)/dt = P_inj - P_diss holds exactly in continuous time; the discrete sums
        // carry the scheme's O(dt) error, so the mismatch must shrink about 2x when dt halves
        let mismatch = |dt: f64| {
            let mut md = walled_small(1e-2, dt);
            let e0 = energy(&md);
            let steps = (40.0 / dt).round() as u64;
            for _ in 0..steps {
                md.advance();
            }
            let de = energy(&md) - e0;
            let net = md.work_injected - md.work_dissipated;
            assert!(md.work_dissipated > 0.0 && md.work_injected > 0.0);
            ((de - net) / md.work_dissipated, md.work_dissipated)
        };
        let (m1, w1) = mismatch(0.02);
        let (m2, _) = mismatch(0.01);
        assert!(m1.abs() < 0.02, "mismatch {m1:e} of W_diss {w1:e}");
        let ratio = m1 / m2;
        assert!(
            (1.5..3.0).contains(&ratio),
            "first-order mismatch: ratio {ratio}"
        );
    }

    #[test]
    fn walls_move_rigidly_and_mobile_discs_stay_between_them() {
        let mut md = walled_small(1e-2, 0.02);
        let top0 = md.state.unwrapped();
        for _ in 0..500 {
            md.advance();
        }
        let u = md.state.unwrapped();
        let t = md.step as f64 * md.dt();
        let first = md.n_mobile + md.n_bottom;
        for i in md.n_mobile..u.len() {
            let want = if i >= first { md.wall_speed() * t } else { 0.0 };
            assert!((u[i].x - top0[i].x - want).abs() < 1e-12 && u[i].y == top0[i].y);
        }
        assert!(u[..md.n_mobile].iter().all(|p| p.y > 0.0 && p.y < 18.0));
    }

    fn le_pair(rate: f64) -> Md<Harmonic> {
        // disc 1 sits just above the top of the box, disc 0 just above the bottom: they touch
        // through the y boundary (disc 0's image one box up is at y = 10.4)
        let cell = Cell::new(10.0, 10.0, 0.0).unwrap();
        let pos = vec![Vec2::new(5.3, 0.4), Vec2::new(5.0, 9.6)];
        let st = State::new(cell, pos, vec![Species::Small, Species::Small]).unwrap();
        let params = MdParams {
            boundary: Boundary::LeesEdwards,
            strain_rate: rate,
            dt: Some(1e-3),
            ..Default::default()
        };
        let mut md = Md::lees_edwards(st, Harmonic::default(), params, 0.3);
        md.vel = vec![Vec2::ZERO; 2];
        md.compute_forces();
        md
    }

    #[test]
    fn lees_edwards_images_move_at_gamma_dot_ly() {
        // at rest in the lab frame, the image of disc 0 above disc 1 moves at +gamma_dot L_y:
        // disc 1 feels the damping of that relative velocity, plus the same contact force
        let rate = 1e-2;
        let (md, md0) = (le_pair(rate), le_pair(0.0));
        let d = Vec2::new(0.3, 0.8); // r_0(image) - r_1
        let want = damping_force(d, Vec2::new(rate * 10.0, 0.0), 1.0);
        let f_damp = md.eval.forces[1] - md0.eval.forces[1];
        // the pair is stored as (0, 1): disc 1 is j, so its image shift is n = -1 relative
        // to disc 0, and the force on disc 1 is minus the force on the image of disc 0
        assert!((f_damp + want).norm() < 1e-15, "{f_damp:?} vs {want:?}");
        // with both discs at rest, d(K + U)/dt = dU/dt = bdot f_c,x (f_c the contact force on
        // the image-side disc), so the boundary power is that plus the dissipation b v_n^2
        let bdot = rate * 10.0;
        let du = bdot * md0.eval.forces[1].x;
        let p = md.sums.boundary_power;
        assert!(md.sums.dissipated > 0.0);
        assert!(
            (p - (du + md.sums.dissipated)).abs() < 1e-15,
            "{p} vs {du} + dissipation"
        );
    }

    #[test]
    fn a_disc_wrapped_through_the_top_changes_its_lab_velocity_by_gamma_dot_ly() {
        let rate = 1e-2;
        let mut md = le_pair(rate);
        md.vel[1] = Vec2::new(0.0, 1.0);
        md.state.pos[1].y = 10.2; // past the top: the next build wraps it to the bottom
        md.state.pos[1].x += 0.5; // and stale (moved more than skin/2)
        md.compute_forces();
        assert!(md.state.pos[1].y < 1.0);
        assert_eq!(md.state.image[1][1], 1);
        assert!((md.vel[1].x + rate * 10.0).abs() < 1e-15, "{:?}", md.vel[1]);
    }
}
