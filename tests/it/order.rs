//! The locality sort of the discs: at its safe points it changes no physics, every output
//! stays in atom-id order, and a resumed run and any thread count give the same bits.

use crate::util::parallel_at_small_n;
use jamflow::contacts::rattlers;
use jamflow::io::lammps::{data_file_text, read_data};
use jamflow::minimize::{MinimizeParams, Minimizer};
use jamflow::neighbor::{Neighbors, SortSchedule};
use jamflow::potential::Harmonic;
use jamflow::protocol::aqs::{Aqs, AqsParams, Sample};
use jamflow::protocol::prepare::prepare;
use jamflow::state::State;
use jamflow::system::System;
use jamflow::vec2::Vec2;

fn start(n: usize, sort: SortSchedule) -> Aqs<Harmonic> {
    start_at(n, sort, 1e-12)
}

fn start_at(n: usize, sort: SortSchedule, ftol: f64) -> Aqs<Harmonic> {
    let params = MinimizeParams {
        ftol,
        ..Default::default()
    };
    let (state, _) = prepare(n, 0.86, 3, params).unwrap();
    // the parallel force loop from N ~ 6000 (the sorted-run test runs at 7000)
    let sys = System::new(state, Harmonic::default(), parallel_at_small_n());
    Aqs::start(
        sys,
        Minimizer::new(params),
        AqsParams {
            steps: 8,
            sort,
            ..Default::default()
        },
    )
}

const EVERY_THIRD: SortSchedule = SortSchedule {
    every: 3,
    min_discs: 0,
};

fn bits(s: &Sample) -> [u64; 4] {
    [
        s.energy.to_bits(),
        s.shear_stress.to_bits(),
        s.pressure.to_bits(),
        s.residual_force.to_bits(),
    ]
}

fn run(aqs: &mut Aqs<Harmonic>, steps: u64) -> Vec<[u64; 4]> {
    (0..steps).map(|_| bits(&aqs.advance().0)).collect()
}

#[test]
fn sorting_moves_the_discs_in_memory_but_not_in_space_or_in_the_outputs() {
    let (mut plain, mut sorted) = (start(400, SortSchedule::NEVER), start(400, EVERY_THIRD));
    assert_ne!(sorted.sys.state.id, plain.sys.state.id, "sorted at step 0");
    let ids: Vec<u32> = (1..=400).collect();
    assert_eq!(plain.sys.state.id, ids);
    for step in 1..=7 {
        let (a, b) = (plain.advance().0, sorted.advance().0);
        // elastic steps of the same minimum: the sums run in another order, so not the bits
        assert!(
            (a.energy - b.energy).abs() <= 1e-12 * a.energy,
            "step {step}: {} vs {}",
            a.energy,
            b.energy
        );
        assert!((a.shear_stress - b.shear_stress).abs() <= 1e-10);
        // (not the contact count: a rattler touching at r = r_c - 1e-13 may count or not)
        let (pa, pb) = (&plain.sys.state, &sorted.sys.state);
        let (ua, ub) = (pa.unwrapped(), pb.in_id_order(&pb.unwrapped()));
        // rattlers feel no force and sit wherever the minimizer's path left them, and a
        // minimum is one up to a translation (the Newton path pins its first non-rattler,
        // another disc in the other order)
        let rattler = rattlers(pa.len(), &plain.sys.contacts());
        let jammed: Vec<usize> = (0..pa.len()).filter(|&i| !rattler[i]).collect();
        let shift = jammed.iter().fold(Vec2::ZERO, |s, &i| s + (ub[i] - ua[i]))
            * (1.0 / jammed.len() as f64);
        let far = jammed
            .iter()
            .map(|&i| (ua[i] + shift - ub[i]).norm())
            .fold(0.0, f64::max);
        assert!(
            far < 1e-9,
            "step {step}: a disc is {far} d away from its unsorted self"
        );
    }
    // a data file is written in id order and reads back as the unsorted configuration
    let st = &sorted.sys.state;
    let path = std::env::temp_dir().join(format!("jamflow_order_{}.data", std::process::id()));
    std::fs::write(&path, data_file_text(st)).unwrap();
    let back = read_data(&path).unwrap();
    std::fs::remove_file(&path).ok();
    assert_eq!(back.id, ids);
    let want: Vec<Vec2> = st.in_id_order(&st.wrapped_positions());
    let far = back
        .pos
        .iter()
        .zip(&want)
        .map(|(x, y)| (*x - *y).norm())
        .fold(0.0, f64::max);
    assert!(far < 1e-12, "{far}");
    assert_eq!(back.species, st.in_id_order(&st.species));
}

#[test]
fn a_sorted_run_resumed_from_its_checkpointed_parts_gives_the_same_bits() {
    // the checkpoint holds the state and the list (postcard, as io::checkpoint writes them)
    // and the minimizer's line step; the factor is recomputed from the state
    let mut whole = start(300, EVERY_THIRD);
    let want = run(&mut whole, 8);
    for cut in [2u64, 3, 4] {
        let mut first = start(300, EVERY_THIRD);
        let mut got = run(&mut first, cut);
        let state: State =
            postcard::from_bytes(&postcard::to_stdvec(&first.sys.state).unwrap()).unwrap();
        let neighbors: Neighbors =
            postcard::from_bytes(&postcard::to_stdvec(&first.sys.neighbors).unwrap()).unwrap();
        let mut minimizer = Minimizer::new(MinimizeParams::default());
        minimizer.set_line_step(first.minimizer.line_step());
        let sys = System::from_parts(state, neighbors, Harmonic::default());
        let mut resumed = Aqs::resumed(sys, minimizer, first.params, first.last);
        got.extend(run(&mut resumed, 8 - cut));
        assert_eq!(got, want, "killed after step {cut}");
        assert_eq!(
            resumed.sys.state, whole.sys.state,
            "killed after step {cut}"
        );
    }
}

#[test]
fn a_sorted_run_gives_the_same_bits_on_one_and_two_threads() {
    // large enough for the parallel force loop (blocks of the sorted list)
    let go = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                // a loose ftol: the quench of 7000 discs to 1e-12 would take minutes
                let mut aqs = start_at(7000, EVERY_THIRD, 1e-6);
                assert_eq!(aqs.sys.neighbors.layout.blocks.len() > 1, threads > 1);
                (run(&mut aqs, 3), aqs.sys.state)
            })
    };
    let (a, b) = (go(1), go(2));
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1);
}
