//! What `cargo xtask paper` runs: the AQS set (the scaling runs, the runs near phi_c, the
//! strain-step study, the event-rule audit) and the MD set (walls and Lees-Edwards), for
//! `--quick`, `--full` and the hidden `--tiny`.

use std::fmt::Write as _;

/// What a run is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Group {
    /// The scaling set (jammed, outside the intermittent regime).
    Main,
    /// Near phi_c: figure 1's intermittent curve and the jamming-event count.
    NearPhiC,
    /// The strain-step study (same N, phi and strain, three dgamma).
    Convergence,
    /// Scaling-set state points rerun with their events located (the same trajectory, bit
    /// for bit): the rule's false events counted directly, as steps whose branch held.
    Audit,
}

/// One AQS run of the paper set: `jamflow aqs` at N discs, packing fraction phi and seed, for
/// `steps` strain steps of `dgamma`.
#[derive(Clone, Debug)]
pub struct AqsRun {
    pub n: usize,
    pub phi: f64,
    pub seed: u64,
    pub steps: u64,
    pub dgamma: f64,
    pub group: Group,
}

impl AqsRun {
    /// Whether the run locates its events below the strain step (`--locate-events`): the
    /// strain-step study does, to show what the step does to the statistics, and the audit.
    pub fn locate(&self) -> bool {
        matches!(self.group, Group::Convergence | Group::Audit)
    }

    /// Whether its export keeps the stress trace (`stress_strain.csv`): figure 1 draws the
    /// run nearest phi = 0.847 and the lowest phi, near phi_c; other runs' traces stay out of
    /// the committed results (a strain-1 trace is 0.9 MB).
    pub fn traced(&self) -> bool {
        self.group == Group::NearPhiC || (self.group == Group::Main && self.phi == 0.847)
    }

    /// The run directory's name.
    pub fn name(&self) -> String {
        format!(
            "N{}_phi{}_dg{:e}_steps{}_seed{}{}",
            self.n,
            self.phi,
            self.dgamma,
            self.steps,
            self.seed,
            if self.locate() { "_located" } else { "" }
        )
    }
}

/// Whether run `r` waits for the rest of its size's runs near phi_c (one of them is among
/// `pending`): a partial grid puts the rate's maximum between the runs that are in, so a
/// size counts for phi_c(L) only once its grid near phi_c is whole.
pub fn held_back(r: &AqsRun, pending: &[AqsRun]) -> bool {
    r.group == Group::NearPhiC
        && pending
            .iter()
            .any(|p| p.group == Group::NearPhiC && p.n == r.n)
}

/// The scaling set's packing fractions in `--full` (the paper's).
const FULL_PHI: [f64; 5] = [0.846, 0.848, 0.85, 0.86, 0.9];

/// The AQS set of `--quick`, `--full` or `--tiny`: seed 1, and in `--full` (and `--tiny`)
/// further seeds of the scaling set, run last.
pub fn plan(full: bool, tiny: bool) -> Vec<AqsRun> {
    let mut v = Vec::new();
    let mut add = |n, phi, steps, dgamma, group| {
        v.push(AqsRun {
            n,
            phi,
            seed: 1,
            steps,
            dgamma,
            group,
        })
    };
    if tiny {
        for phi in [0.86, 0.9] {
            add(64, phi, 500, 2e-4, Group::Main);
        }
        add(64, 0.84, 300, 2e-4, Group::NearPhiC);
        for (dg, steps) in [(1e-4, 600), (2e-4, 300), (4e-4, 150)] {
            add(64, 0.9, steps, dg, Group::Convergence);
        }
        add(64, 0.86, 500, 2e-4, Group::Audit);
        v.push(AqsRun {
            seed: 2,
            ..v[1].clone()
        });
    } else if full {
        // strain 1.0 at 5e-5 per run; phi 0.847 for figure 1. The sweeps run in this order,
        // so the scaling set of every N comes first.
        for n in [900, 1600, 2500] {
            for phi in FULL_PHI {
                add(n, phi, 20_000, 5e-5, Group::Main);
            }
        }
        add(900, 0.847, 20_000, 5e-5, Group::Main);
        // the strain-step study: the same strain 0.5 at N = 900, phi = 0.86, events located
        // (minutes: before the runs near phi_c, which take hours)
        for (dg, steps) in [(2.5e-5, 20_000), (5e-5, 10_000), (1e-4, 5_000)] {
            add(900, 0.86, steps, dg, Group::Convergence);
        }
        // with the study's phi = 0.86: the rule's false events at both ends of the set
        for phi in [0.846, 0.9] {
            add(900, phi, 10_000, 5e-5, Group::Audit);
        }
        // strain 0.25 near phi_c: unjammed steps minimize a floppy landscape to |F| = 1e-12
        // (Levenberg-Marquardt, tens of factorizations each: the slowest steps of the
        // plan). N = 400, below the paper's sizes, first: it is cheap and gives phi_c(L) a
        // second size soonest; it has no scaling set, so its grid reaches 0.846 to bracket
        // the maximum of the jamming rate.
        for n in [400, 900, 1600, 2500] {
            let top: &[f64] = if n == 400 { &[0.846] } else { &[] };
            for &phi in [0.838, 0.84, 0.842, 0.844].iter().chain(top) {
                add(n, phi, 5_000, 5e-5, Group::NearPhiC);
            }
        }
        // seeds 2 and 3 of the scaling set, last (the first results need seed 1 only): over
        // strain 1 a run's blocked errors do not converge (the stress decorrelates too
        // slowly for 64 blocks), so a state point's error is the spread of its seeds
        for n in [900, 1600, 2500] {
            for seed in [2, 3] {
                for phi in FULL_PHI {
                    v.push(AqsRun {
                        n,
                        phi,
                        seed,
                        steps: 20_000,
                        dgamma: 5e-5,
                        group: Group::Main,
                    });
                }
            }
        }
    } else {
        for phi in [0.846, 0.85, 0.86, 0.9] {
            add(400, phi, 4000, 5e-5, Group::Main);
            add(900, phi, 3000, 5e-5, Group::Main);
        }
        add(400, 0.843, 4000, 5e-5, Group::NearPhiC);
        // the strain-step study: the same strain 0.2 at N = 400, phi = 0.86, events located
        for (dg, steps) in [(2.5e-5, 8000), (5e-5, 4000), (1e-4, 2000)] {
            add(400, 0.86, steps, dg, Group::Convergence);
        }
        for phi in [0.846, 0.9] {
            add(400, phi, 4000, 5e-5, Group::Audit);
        }
    }
    v
}

/// The boundaries of an MD run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MdBoundary {
    /// Rough walls of frozen discs `gap` d apart, each `thickness` d thick, periodic in x
    /// (the paper's MD).
    Walls { gap: f64, thickness: f64 },
    /// A square Lees-Edwards box of the same N and phi (the AQS boundaries): every disc is
    /// mobile.
    LeesEdwards,
}

/// The paper's wall thickness, in d.
pub const WALL_THICKNESS: f64 = 4.2;

impl MdBoundary {
    /// Walls of the paper's thickness whose gap makes the whole box square for `n` mobile
    /// discs at phi ([`square_gap`]): the paper's 61 x 61 d at N = 2500, phi = 0.9.
    pub fn square_walls(n: usize, phi: f64) -> MdBoundary {
        MdBoundary::Walls {
            gap: square_gap(n, phi, WALL_THICKNESS),
            thickness: WALL_THICKNESS,
        }
    }

    /// The run name's tag: `walls52.8` (the gap to 0.1 d) or `le`.
    fn tag(&self) -> String {
        match self {
            MdBoundary::Walls { gap, .. } => format!("walls{gap:.1}"),
            MdBoundary::LeesEdwards => "le".into(),
        }
    }
}

/// One MD run of the MD part (figures 9 and 10, and the walls against Lees-Edwards test).
#[derive(Clone, Debug)]
pub struct MdRun {
    pub n: usize,
    pub phi: f64,
    pub rate: f64,
    /// Total strain gamma_dot t.
    pub strain: f64,
    pub boundary: MdBoundary,
    /// Strain between snapshots (and samples).
    pub snap_strain: f64,
    /// Contact damping b of eq. (2), in sqrt(m k): [`PAPER_DAMPING`] but in the damping scan.
    pub damping: f64,
    /// The seed of the start packing (`[system] seed`): 1 but in the repeats of a state point.
    pub seed: u64,
}

/// The paper's contact damping b = 1 (jamflow md's default): a contact's damping ratio is
/// b / (2 sqrt(k_c m / 2)) = b / 2 at k_c = 2k, m = 1, so its contacts are underdamped.
pub const PAPER_DAMPING: f64 = 1.0;

/// The wall gap, in d, that makes the whole walled box square (L_x = gap + 2 thickness, the
/// paper's 61 x 61 d) for `n_mobile` discs at packing fraction phi: L_x = N a / (phi gap)
/// ([`jamflow::protocol::walls::WallParams::box_length_x`]), so
/// gap = -t + sqrt(t^2 + N a / phi). At N = 2500, phi = 0.9 and t = 4.2 it is the paper's
/// 52.8.
pub fn square_gap(n_mobile: usize, phi: f64, thickness: f64) -> f64 {
    -thickness
        + (thickness * thickness + n_mobile as f64 * jamflow::state::MEAN_DISC_AREA / phi).sqrt()
}

/// The default MD timestep t_c / 50 = (pi/2) sqrt(m/k) / 50 at m = k = 1 (README).
const MD_DT: f64 = std::f64::consts::PI / 100.0;

/// The largest lambda dt of the damping scan's runs, lambda = b / (m/2) the rate at which a
/// contact's damping relaxes the relative velocity: 0.2 resolves that decay (the paper's
/// b = 1 has 0.063 at t_c / 50; b = 3 has 0.19).
const MAX_DAMPING_DT: f64 = 0.2;

/// Snapshot spacing of MD runs in strain: the AQS runs' frame spacing (10 steps of 5e-5), so
/// chi4 windows start at one snapshot and, at low rates, fall on the AQS grid, whose peak at
/// a = 0.01 lies at gamma = 1.5-2e-3 (N = 1600, 900): the third and fourth window. At 1e-3 with
/// windows from two snapshots the peak sat at the first window. N = 2500 snapshots are
/// 40 KB, 80 MB a run of strain 1.
pub const MD_SNAP_STRAIN: f64 = 5e-4;

impl MdRun {
    /// The timestep: the default t_c / 50, or shorter where the damping needs it
    /// ([`MAX_DAMPING_DT`]; m = 1, so lambda = 2 b).
    pub fn dt(&self) -> f64 {
        MD_DT.min(MAX_DAMPING_DT / (2.0 * self.damping))
    }
    /// MD steps for the strain at [`MdRun::dt`].
    pub fn steps(&self) -> u64 {
        (self.strain / (self.rate * self.dt())).round() as u64
    }
    /// Steps between snapshots (and samples).
    pub fn snapshot_every(&self) -> u64 {
        ((self.snap_strain / (self.rate * self.dt())).round() as u64).max(1)
    }
    /// The strain between snapshots: [`MdRun::snapshot_every`] steps at the rate.
    pub fn frame_strain(&self) -> f64 {
        self.snapshot_every() as f64 * self.rate * self.dt()
    }
    /// About a tenth of the run, at least 1000 steps, a multiple of the sample interval.
    pub fn checkpoint_every(&self) -> u64 {
        let k = self.snapshot_every();
        ((self.steps() / 10).max(1000)).div_ceil(k) * k
    }
    /// Bins of the velocity profile: 2.2 d wide across the gap (walls) or the box
    /// (Lees-Edwards), the width of jamflow's default 24 across the paper's 52.8 d gap; finer
    /// bins resolve the discs' layers rather than the flow.
    pub fn profile_bins(&self) -> usize {
        let span = match self.boundary {
            MdBoundary::Walls { gap, .. } => gap,
            MdBoundary::LeesEdwards => {
                (self.n as f64 * jamflow::state::MEAN_DISC_AREA / self.phi).sqrt()
            }
        };
        ((span / 2.2).round() as usize).max(4)
    }
    /// The run directory's name (the boundary included: walls and Lees-Edwards runs share
    /// N, phi, rate and strain; a damping other than the paper's ends it, `_b3`, then a seed
    /// other than 1, `_seed2`).
    pub fn name(&self) -> String {
        let mut s = format!(
            "md_N{}_phi{}_rate{:e}_strain{}_{}",
            self.n,
            self.phi,
            self.rate,
            self.strain,
            self.boundary.tag()
        );
        if self.damping != PAPER_DAMPING {
            let _ = write!(s, "_b{}", self.damping);
        }
        if self.seed != 1 {
            let _ = write!(s, "_seed{}", self.seed);
        }
        s
    }
    /// The spec `jamflow md --spec` reads (a sample with every snapshot); damping
    /// and dt only where they are not jamflow md's defaults, so the paper's runs keep their
    /// specs.
    pub fn spec(&self) -> String {
        let boundary = match self.boundary {
            MdBoundary::Walls { .. } => "walls",
            MdBoundary::LeesEdwards => "lees-edwards",
        };
        let mut md = format!(
            "boundary = \"{boundary}\"\nstrain_rate = {}\nsteps = {}\n",
            self.rate,
            self.steps()
        );
        if self.damping != PAPER_DAMPING {
            let _ = writeln!(md, "damping = {}", self.damping);
        }
        if self.dt() != MD_DT {
            let _ = writeln!(md, "dt = {}", self.dt());
        }
        let mut s = format!(
            "[system]\nn = {}\nphi = {}\nseed = {}\n[md]\n{md}\
             [output]\nsample_every = {}\nsnapshot_every = {}\ncheckpoint_every = {}\n\
             profile_bins = {}\n",
            self.n,
            self.phi,
            self.seed,
            self.snapshot_every(),
            self.snapshot_every(),
            self.checkpoint_every(),
            self.profile_bins()
        );
        if let MdBoundary::Walls { gap, thickness } = self.boundary {
            let _ = write!(s, "[walls]\ngap = {gap}\nthickness = {thickness}\n");
        }
        s
    }
}

/// The MD set: walled runs in square boxes (the paper's geometry at N = 2500) and
/// Lees-Edwards runs of the same N, phi, rates and strains. Sizing, measured on the loaded
/// 2-core machine: `--quick` (seven runs at N = 400) took 173 s of MD and chi4 with one job,
/// the runs at 1e-2 40 s each (a snapshot every two steps), those at 1e-4 15 s; 230 MB.
pub fn md_plan(full: bool, tiny: bool) -> Vec<MdRun> {
    let run = |n, phi, rate, strain, boundary| MdRun {
        n,
        phi,
        rate,
        strain,
        boundary,
        snap_strain: MD_SNAP_STRAIN,
        damping: PAPER_DAMPING,
        seed: 1,
    };
    let walls = |n, phi, rate, strain| run(n, phi, rate, strain, MdBoundary::square_walls(n, phi));
    let le = |n, phi, rate, strain| run(n, phi, rate, strain, MdBoundary::LeesEdwards);
    if tiny {
        let t = |phi, rate, boundary| MdRun {
            snap_strain: 5e-3,
            ..run(64, phi, rate, 0.5, boundary)
        };
        let w = MdBoundary::Walls {
            gap: 10.0,
            thickness: 2.0,
        };
        vec![
            t(0.9, 1e-2, w),
            t(0.9, 3e-3, w),
            t(0.85, 1e-2, w),
            t(0.9, 1e-2, MdBoundary::LeesEdwards),
        ]
    } else if full {
        // measured on the loaded machine at N = 2500: 132 us a walled step, 125 us a
        // Lees-Edwards one, so strain 1 at 1e-5 (3.18M steps) is ~7 min, at 3e-6 ~23 min;
        // its 2001 snapshots take 80 MB. These rate scans: ~3.1 GB, about two and a half
        // hours with one job. 3e-6: at N = 1600 and 2500 chi_m still rose from 3e-5 to 1e-5
        let mut v = Vec::new();
        for n in [900, 1600, 2500] {
            for rate in [1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6] {
                v.push(walls(n, 0.9, rate, 1.0));
                v.push(le(n, 0.9, rate, 1.0));
            }
        }
        for phi in [0.85, 0.87, 0.95, 1.0] {
            v.push(walls(2500, phi, 1e-4, 1.0));
        }
        // Lees-Edwards at N = 1600 still rose from 1e-5 to 3e-6, to above AQS: one rate lower
        // (31.8M steps, ~45 min at ~80 us a step), and its walled twin, which tests whether
        // the walls' plateau (3e-6 to 1e-5) holds there
        v.push(walls(1600, 0.9, 1e-6, 1.0));
        v.push(le(1600, 0.9, 1e-6, 1.0));
        // N = 2500 had no plateau down to 3e-6 (chi_m rose from 1e-5 to 3e-6 for both
        // boundaries): one rate lower too (~2.3 h each with another job on the machine)
        v.push(walls(2500, 0.9, 1e-6, 1.0));
        v.push(le(2500, 0.9, 1e-6, 1.0));
        // the damping scan: is inertia why Lees-Edwards chi_m at N = 1600 lies above AQS
        // (its plateau at 3e-6 and 1e-6)? b = 3 triples every mode's damping (a contact's
        // damping ratio 1.5), at the plateau's two rates, since a slower event could move the
        // crossover; ~18 and ~55 min
        for rate in [3e-6, 1e-6] {
            v.push(MdRun {
                damping: 3.0,
                ..le(1600, 0.9, rate, 1.0)
            });
        }
        // its answer was undecided on one run per rate and damping (the b = 3 plateau agreed
        // with both b = 1 and AQS): a second seed of each of its four runs, the slow rate
        // first (~55 min each at 1e-6, ~18 at 3e-6)
        for rate in [1e-6, 3e-6] {
            for damping in [PAPER_DAMPING, 3.0] {
                v.push(MdRun {
                    damping,
                    seed: 2,
                    ..le(1600, 0.9, rate, 1.0)
                });
            }
        }
        v
    } else {
        // 1e-4 too: a step costs ~35 us at N = 400, so a third rate for the saturation
        // question adds ~12 s
        let mut v = Vec::new();
        for (rate, strain) in [(1e-2, 3.0), (1e-3, 2.0), (1e-4, 1.0)] {
            v.push(walls(400, 0.9, rate, strain));
            v.push(le(400, 0.9, rate, strain));
        }
        v.push(walls(400, 0.85, 1e-3, 2.0));
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use jamflow::protocol::walls::WallParams;

    #[test]
    fn a_size_near_phi_c_waits_for_its_whole_grid() {
        let full = plan(true, false);
        let near = |n: usize| -> Vec<AqsRun> {
            full.iter()
                .filter(|r| r.group == Group::NearPhiC && r.n == n)
                .cloned()
                .collect()
        };
        let (n1600, n2500) = (near(1600), near(2500));
        // two of N = 1600's four are in: both wait; N = 2500's pending runs hold no other size
        let pending: Vec<AqsRun> = n1600[2..].iter().chain(&n2500).cloned().collect();
        assert!(held_back(&n1600[0], &pending) && held_back(&n1600[1], &pending));
        assert!(!held_back(&near(900)[0], &pending));
        assert!(!held_back(&n1600[0], &n2500), "its grid is whole");
        let main = full
            .iter()
            .find(|r| r.group == Group::Main && r.n == 1600)
            .unwrap();
        assert!(!held_back(main, &pending), "only runs near phi_c wait");
    }

    /// `--full` has three seeds of every scaling point, the extra seeds after every other
    /// run (the report's first results need seed 1 only), and no two runs share a name.
    #[test]
    fn full_scaling_points_have_three_seeds_the_extra_ones_last() {
        let v = plan(true, false);
        let mut names: Vec<String> = v.iter().map(AqsRun::name).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), v.len());
        let first_extra = v.iter().position(|r| r.seed != 1).unwrap();
        assert!(v[first_extra..]
            .iter()
            .all(|r| r.seed != 1 && r.group == Group::Main));
        for n in [900, 1600, 2500] {
            for phi in FULL_PHI {
                let seeds: Vec<u64> = v
                    .iter()
                    .filter(|r| r.group == Group::Main && r.n == n && r.phi == phi)
                    .map(|r| r.seed)
                    .collect();
                assert_eq!(seeds, [1, 2, 3], "N = {n}, phi = {phi}");
            }
        }
        assert!(plan(true, true).iter().any(|r| r.seed == 2));
    }

    /// Every size with runs near phi_c has a phi grid (with its scaling set) from 0.838,
    /// unjammed, to 0.846, jammed, so that phi_c(L), the maximum of the jamming rate, can
    /// fall inside it.
    #[test]
    fn each_size_near_phi_c_brackets_the_jamming_maximum() {
        let v = plan(true, false);
        for n in [400, 900, 1600, 2500] {
            let phis: Vec<f64> = v
                .iter()
                .filter(|r| r.n == n && matches!(r.group, Group::NearPhiC | Group::Main))
                .map(|r| r.phi)
                .collect();
            assert!(
                phis.contains(&0.838) && phis.contains(&0.846),
                "N = {n}: {phis:?}"
            );
        }
    }

    /// The paper's geometry: N = 2500 mobile discs at phi = 0.9 between walls 4.2 d thick
    /// fill a square box of 61.2 d with a gap of 52.8 d (to the paper's one decimal).
    #[test]
    fn the_square_gap_is_the_papers_at_its_size() {
        let gap = square_gap(2500, 0.9, 4.2);
        assert!((gap - 52.8).abs() < 0.05, "gap {gap}");
        let w = WallParams {
            gap,
            thickness: 4.2,
        };
        for (n, phi) in [(900, 0.9), (2500, 0.85), (1600, 1.0)] {
            let w = WallParams {
                gap: square_gap(n, phi, 4.2),
                ..w
            };
            let (lx, h) = (w.box_length_x(n, phi), w.height());
            // total_discs rounds N h / gap to an even count: L_x is square to that rounding
            assert!(
                (lx / h - 1.0).abs() < 2e-3,
                "N = {n}, phi = {phi}: {lx} x {h}"
            );
        }
    }

    /// Walled and Lees-Edwards runs share N, phi, rate and strain, so names carry the
    /// boundary; every Lees-Edwards run has its walled twin; every spec is one jamflow md
    /// accepts, with its boundary.
    #[test]
    fn md_runs_are_named_apart_and_each_lees_edwards_run_has_a_walled_twin() {
        use jamflow::protocol::md::Boundary;
        use jamflow::run::spec::MdSpec;
        for (full, tiny) in [(false, false), (true, false), (false, true), (true, true)] {
            let v = md_plan(full, tiny);
            let names: std::collections::HashSet<String> = v.iter().map(|r| r.name()).collect();
            assert_eq!(names.len(), v.len(), "full {full}, tiny {tiny}");
            let le: Vec<&MdRun> = v
                .iter()
                .filter(|r| r.boundary == MdBoundary::LeesEdwards)
                .collect();
            assert!(
                !le.is_empty(),
                "full {full}, tiny {tiny}: no Lees-Edwards run"
            );
            for r in le {
                assert!(
                    v.iter()
                        .any(|w| matches!(w.boundary, MdBoundary::Walls { .. })
                            && (w.n, w.phi, w.rate, w.strain) == (r.n, r.phi, r.rate, r.strain)),
                    "{} has no walled twin",
                    r.name()
                );
            }
            for r in &v {
                let s = MdSpec::parse(std::path::Path::new("plan"), &r.spec()).unwrap();
                s.validate().unwrap();
                let want = match r.boundary {
                    MdBoundary::Walls { .. } => Boundary::Walls,
                    MdBoundary::LeesEdwards => Boundary::LeesEdwards,
                };
                assert_eq!((s.md.boundary, s.system.n), (want, r.n), "{}", r.name());
            }
        }
        // the full plan's test of the conjecture: both boundaries at N = 900, 1600, 2500,
        // phi = 0.9, at the eight rates, and at N = 1600 and 2500 a ninth, 1e-6
        let full = md_plan(true, false);
        for (n, rates) in [(900, 8), (1600, 9), (2500, 9)] {
            let le = full
                .iter()
                .filter(|r| r.n == n && r.phi == 0.9 && r.boundary == MdBoundary::LeesEdwards)
                .filter(|r| r.damping == PAPER_DAMPING && r.seed == 1)
                .count();
            assert_eq!(le, rates, "N = {n}");
        }
        // the damping scan: each run has its paper-damping twin, its own name, and a spec
        // that sets b and (at b = 10) a timestep that resolves the damping; the paper's runs
        // set neither, so their specs (and names) are those of the runs already made
        let scan: Vec<&MdRun> = full.iter().filter(|r| r.damping != PAPER_DAMPING).collect();
        assert_eq!(scan.len(), 4);
        for r in scan {
            let twin = MdRun {
                damping: PAPER_DAMPING,
                ..r.clone()
            };
            assert!(full.iter().any(|w| w.name() == twin.name()), "{}", r.name());
            let tail = if r.seed == 1 {
                String::new()
            } else {
                format!("_seed{}", r.seed)
            };
            let first = MdRun {
                seed: 1,
                ..twin.clone()
            };
            assert_eq!(r.name(), format!("{}_b{}{tail}", first.name(), r.damping));
            let s = MdSpec::parse(std::path::Path::new("plan"), &r.spec()).unwrap();
            s.validate().unwrap();
            let lambda_dt = 2.0 * r.damping * s.md.dt.unwrap_or(MD_DT);
            assert_eq!(s.md.damping, r.damping);
            assert!(lambda_dt <= MAX_DAMPING_DT * (1.0 + 1e-12), "{lambda_dt}");
            // snapshots on the AQS frames' spacing, to within a step
            assert!((r.frame_strain() - MD_SNAP_STRAIN).abs() <= r.rate * r.dt());
            assert_eq!(
                PAPER_DAMPING,
                jamflow::protocol::md::MdParams::default().damping
            );
            let t = twin.spec();
            assert!(!t.contains("damping") && !t.contains("dt ="), "{t}");
            assert_eq!(r.dt(), MD_DT, "b = 3 keeps t_c / 50 (lambda dt = 0.19)");
            // b = 10 would need lambda dt = 0.63: its spec sets dt = 0.2 / 20
            let hard = MdRun {
                damping: 10.0,
                ..r.clone()
            };
            let s = MdSpec::parse(std::path::Path::new("plan"), &hard.spec()).unwrap();
            assert_eq!(s.md.dt, Some(0.01));
            assert_eq!(hard.steps(), (r.strain / (r.rate * 0.01)).round() as u64);
        }
        // repeats: each has its seed-1 run, and only the seed tells their specs apart
        let repeats: Vec<&MdRun> = full.iter().filter(|r| r.seed != 1).collect();
        assert_eq!(repeats.len(), 4);
        for r in repeats {
            // the plan's own seed-1 run, found by name
            let first = MdRun {
                seed: 1,
                ..r.clone()
            }
            .name();
            let w = full.iter().find(|w| w.name() == first).unwrap();
            assert_eq!(r.name(), format!("{first}_seed{}", r.seed));
            let s = MdSpec::parse(std::path::Path::new("plan"), &r.spec()).unwrap();
            let mut f = MdSpec::parse(std::path::Path::new("plan"), &w.spec()).unwrap();
            assert_eq!((s.system.seed, f.system.seed), (r.seed, 1));
            f.system.seed = r.seed;
            assert_eq!(s, f);
        }
    }
}
