//! A plastic event located below the strain step (`aqs.locate_events`).
//!
//! An event step goes from the minimum at gamma_{k-1} to one at gamma_k = gamma_{k-1} +
//! Delta gamma. The elastic branch of the first minimum ends at an instability gamma* inside
//! the step: a saddle-node, where the lowest eigenvalue goes to zero as sqrt(gamma* - gamma),
//! or a contact change that leaves the network unstable (the harmonic stiffness of a pair
//! drops from 2k to 0 as its overlap closes), where it need not soften; the eigenvalues in
//! the row tell the two apart (`analysis::located` counts the branches that soften). The
//! bisection shears a copy of the branch's latest minimum to the middle of the bracket and
//! minimizes it: a substep that dissipates more than eps_D / 2 ([`TRIAL_THRESHOLD`]) has
//! left the branch, so the bracket's upper end moves there; otherwise the copy is the
//! branch's new latest minimum. It stops when the bracket
//! [gamma_-, gamma_+] is narrower than `RESOLUTION` Delta gamma; when the trial that left
//! the branch at gamma_+ started below gamma_-, it is repeated from gamma_- (and should the
//! branch hold there, bisection goes on above gamma_+), so the row's avalanche and D are
//! those of the substep gamma_- -> gamma_+. The state at gamma_- is the
//! last stable minimum, the paper's state "just before the instability"; the one at gamma_+
//! is the avalanche's end at (almost) the same strain, so sigma(gamma_-) - sigma(gamma_+) is
//! the drop without the elastic loading g (gamma_k - gamma*) + g (gamma* - gamma_{k-1}) = g
//! Delta gamma that the stepped drop sigma_{k-1} - sigma_k subtracts from it.
//!
//! When no midpoint leaves the branch and the branch also holds to gamma_k from the last one,
//! the step crossed no instability, and the row says so: either the rule counted an elastic
//! step (its trapezoid error above eps_D), or the step's affine jump carried the discs out of a
//! basin that still exists at gamma_k, so the minimizer found a rearrangement that smaller
//! steps would not have made (the events table's displacements tell the two apart).
//!
//! Every trial runs on a copy, with a fresh minimizer: the run's own trajectory is the same
//! bits with location on or off, and the location is a pure function of the step's start.

use crate::minimize::{MinimizeParams, Minimizer, Start};
use crate::observables::events::{EventRule, Instability, Point, UNJAMMED_PRESSURE};
use crate::potential::PairPotential;
use crate::system::System;

/// The bracket of the instability is narrowed to this fraction of Delta gamma (10
/// bisections), as issue 14 asks: finer than any elastic-branch feature the analysis uses.
pub const RESOLUTION: f64 = 1e-3;

/// A trial substep has left the branch when it dissipates more than this fraction of the
/// run's eps_D. A substep spans at most Delta gamma / 2, so its elastic trapezoid error is
/// an eighth of a full step's on a smooth branch (~Delta gamma^3) and about 1/2.8 of it next
/// to a fold, where sigma bends as (gamma* - gamma)^1/2 (~Delta gamma^3/2); and an event
/// the rule counts dissipated more than eps_D, so its avalanche, less its own step's
/// trapezoid error, dissipates more than half of it. Rearrangements below eps_D / 2 inside
/// the step stay part of the branch, as the run's own resolution treats them (a threshold
/// scaled down with the substep, as the trapezoid error is, stops instead at rattlers that
/// shift by 1e-11 k d^2 long before the event).
pub const TRIAL_THRESHOLD: f64 = 0.5;

/// The minimum `sys` is at.
fn point_of<P: PairPotential>(sys: &System<P>) -> Point {
    Point {
        strain: sys.state.strain,
        stress: sys.stress().shear_stress,
        energy: sys.eval.energy,
    }
}

/// Locates the instability of the event step `step` that started from the minimum `start`
/// and sheared it by `dgamma` (the run's minimizer settings `params`, event rule `rule`).
pub fn locate<P: PairPotential>(
    start: &System<P>,
    step: u64,
    dgamma: f64,
    params: MinimizeParams,
    rule: &EventRule,
) -> Instability {
    let trial_rule = EventRule {
        threshold: TRIAL_THRESHOLD * rule.threshold,
        ..*rule
    };
    let mut minimizer = Minimizer::new(params);
    let mut evals = 0;
    let mut trials = 0;
    let end = start.state.strain + dgamma;
    let mut lo = start.clone();
    let mut lo_point = point_of(&lo);
    let mut hi: Option<(Point, f64)> = None;
    let mut hi_strain = end;
    // one trial: the branch's latest minimum sheared to `strain` and minimized, with the D of
    // that substep; Err: it left the branch
    let mut trial = |lo: &System<P>, lo_point: Point, strain: f64| {
        let mut s = lo.clone();
        let dg = strain - lo_point.strain;
        s.state.shear_affine(dg);
        // the path of the run's own steps from such a minimum (unjammed, fragile, jammed)
        minimizer.start = Start::of_pressure(lo.stress().pressure, UNJAMMED_PRESSURE);
        let out = minimizer.minimize(&mut s);
        evals += out.force_evals;
        trials += 1;
        let p = point_of(&s);
        let c = trial_rule.classify(dg, lo_point.stress, lo_point.energy, p.stress, p.energy);
        if c.event {
            Err((p, c.dissipation))
        } else {
            Ok((s, p, c.dissipation))
        }
    };
    loop {
        // whether the branch moved on after the trial that set `hi`
        let mut moved = false;
        while hi_strain - lo_point.strain > RESOLUTION * dgamma {
            let mid = 0.5 * (lo_point.strain + hi_strain);
            match trial(&lo, lo_point, mid) {
                Ok((s, p, _)) => {
                    (lo, lo_point) = (s, p);
                    moved = true;
                }
                Err(left) => {
                    (hi, hi_strain) = (Some(left), mid);
                    moved = false;
                }
            }
        }
        if hi.is_none() || !moved {
            break;
        }
        // `hi` left the branch from an earlier minimum: the avalanche and its D from
        // gamma_- itself, the substep gamma_- -> gamma_+ the row reports
        match trial(&lo, lo_point, hi_strain) {
            Err(left) => {
                hi = Some(left);
                break;
            }
            // the branch holds past it (that trial's larger affine jump left the branch
            // early): bisect on over the rest of the step
            Ok((s, p, _)) => {
                (lo, lo_point) = (s, p);
                (hi, hi_strain) = (None, end);
            }
        }
    }
    // no midpoint left the branch: does it hold to gamma_k too?
    let mut held = None;
    if hi.is_none() {
        match trial(&lo, lo_point, end) {
            Ok((_, p, d)) => held = Some((p, d)),
            Err(left) => hi = Some(left),
        }
    }
    let eigenvalue = |s: &System<P>| {
        let m = &params.newton;
        let mut cache = crate::hessian::FactorCache::with_ordering(m.factorization, m.ordering);
        s.elastic_response(&mut cache, true).0.lowest_eigenvalue
    };
    let (located, (after, dissipation)) = match (hi, held) {
        (Some(h), _) => (true, h),
        (None, Some(h)) => (false, h),
        (None, None) => unreachable!("the last trial either left the branch or held"),
    };
    Instability {
        step,
        located,
        before: lo_point,
        after,
        dissipation,
        eigenvalue_start: eigenvalue(start),
        eigenvalue_before: eigenvalue(&lo),
        trials,
        force_evals: evals,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::neighbor::NeighborParams;
    use crate::potential::Harmonic;
    use crate::protocol::aqs::{Aqs, AqsParams};
    use crate::protocol::prepare::random_state;

    const DGAMMA: f64 = 5e-5;

    fn run(locate: bool) -> Aqs<Harmonic> {
        let st = random_state(100, 0.86, 1).unwrap();
        let sys = System::new(st, Harmonic::default(), NeighborParams::default());
        let params = AqsParams {
            dgamma: DGAMMA,
            locate_events: locate,
            ..Default::default()
        };
        Aqs::start(sys, Minimizer::new(MinimizeParams::default()), params)
    }

    /// The first event the bisection locates, the minimum its step started from, and the
    /// step's strain.
    fn first_located() -> (Instability, System<Harmonic>, f64) {
        let mut aqs = run(true);
        for _ in 0..4000 {
            let start = aqs.sys.clone();
            aqs.advance();
            if let Some(i) = aqs.located.filter(|i| i.located) {
                return (i, start, aqs.sys.state.strain);
            }
        }
        panic!("no located event in 4000 steps");
    }

    #[test]
    fn a_located_event_is_where_fine_steps_find_it() {
        let (i, start, end) = first_located();
        let begin = start.state.strain;
        let width = i.after.strain - i.before.strain;
        // the bracket: narrower than RESOLUTION dgamma (plus the rounding of the strain sums)
        assert!(
            width > 0.0 && width <= RESOLUTION * DGAMMA * (1.0 + 1e-9),
            "{width:e}"
        );
        assert!(begin <= i.before.strain && i.after.strain <= end + 1e-15);
        let rule = EventRule::new(start.state.cell.area(), 100, DGAMMA, None);
        // the row's D is that of its own substep gamma_- -> gamma_+ (to the rounding of the
        // strain difference, 1 ulp of a 1e-8 substep: relative 1e-10 is loose)
        let d = crate::observables::events::dissipation(
            rule.area,
            width,
            i.before.stress,
            i.before.energy,
            i.after.stress,
            i.after.energy,
        );
        assert!(
            (d - i.dissipation).abs() <= 1e-10 * i.dissipation.abs(),
            "D of gamma_- -> gamma_+ {d:e}, row {:e}",
            i.dissipation
        );
        // an independent location: 64 sequential substeps from the same start, each minimized
        // from the last; the first that dissipates more than eps_D / 2 holds gamma_- (to the
        // bisection's own bracket)
        let fine = DGAMMA / 64.0;
        let mut m = Minimizer::new(MinimizeParams::default());
        let mut s = start.clone();
        let mut prev = point_of(&s);
        let mut found = None;
        for _ in 0..64 {
            s.state.shear_affine(fine);
            m.minimize(&mut s);
            let p = point_of(&s);
            let d = crate::observables::events::dissipation(
                rule.area,
                fine,
                prev.stress,
                prev.energy,
                p.stress,
                p.energy,
            );
            if d > TRIAL_THRESHOLD * rule.threshold {
                found = Some((prev.strain, p.strain));
                break;
            }
            prev = p;
        }
        let (a, b) = found.expect("the fine steps cross the event");
        let tol = RESOLUTION * DGAMMA;
        assert!(
            a - tol <= i.before.strain && i.before.strain <= b + tol,
            "bisection gamma_- = {:e}, fine steps [{a:e}, {b:e}] (from {begin:e})",
            i.before.strain
        );
    }

    #[test]
    fn an_elastic_step_crosses_no_instability_and_ends_where_the_run_does() {
        let mut aqs = run(false);
        let rule = aqs.rule;
        let before = aqs.sys.state.pos.clone();
        // the start minimum of this run sits on a branch that holds over the first step
        let i = locate(&aqs.sys, 1, DGAMMA, MinimizeParams::default(), &rule);
        assert!(!i.located, "{i:?}");
        assert_eq!(i.trials, 11, "ten bisections and the last check to gamma_k");
        assert_eq!(aqs.sys.state.pos, before, "the location works on copies");
        // `after` is the branch at gamma_k: the minimum the run's own step reaches, to the
        // energy resolution of a minimum (the floor of the event rule, 1e-14 k d^2 per disc)
        let (s, event) = aqs.advance();
        assert!(event.is_none());
        assert!((i.after.strain - s.strain).abs() < 1e-15);
        assert!(
            (i.after.energy - s.energy).abs() < 1e-14 * 100.0,
            "{i:?} {s:?}"
        );
        assert!(i.before.strain < i.after.strain && i.dissipation.abs() < rule.threshold);
    }

    #[test]
    fn location_changes_no_bit_of_the_run() {
        let (mut on, mut off) = (run(true), run(false));
        let mut events = 0;
        for _ in 0..400 {
            let (a, ea) = on.advance();
            let (b, eb) = off.advance();
            let bits = |s: &crate::protocol::aqs::Sample| {
                (s.energy.to_bits(), s.shear_stress.to_bits(), s.force_evals)
            };
            assert_eq!(bits(&a), bits(&b), "step {}", a.step);
            assert_eq!(ea.map(|e| e.step), eb.map(|e| e.step));
            assert_eq!(on.located.map(|i| i.step), ea.map(|e| e.step));
            assert!(off.located.is_none());
            events += usize::from(ea.is_some());
        }
        assert!(events > 0, "the test crosses events");
    }
}
