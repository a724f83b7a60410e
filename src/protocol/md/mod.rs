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

mod integrator;
mod observables;
mod params;

pub use crate::force::{damping_force, PairSums};
pub use integrator::{Md, MdSaved};
pub use observables::{Accumulator, MdSample, ProfileBin};
pub use params::{contact_time, default_timestep, Boundary, MdOutputParams, MdParams, Role};

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cell::Cell;
    use crate::minimize::MinimizeParams;
    use crate::potential::Harmonic;
    use crate::protocol::walls::WallParams;
    use crate::state::{Species, State};
    use crate::vec2::Vec2;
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
