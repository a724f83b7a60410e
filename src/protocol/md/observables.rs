//! What an MD run records: the per-step observables, their means over an output interval
//! ([`MdSample`], one row of `observables.csv`) and the binned velocity profile.

use super::{Boundary, Md};
use crate::potential::PairPotential;
use serde::{Deserialize, Serialize};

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
}
