//! What `cargo xtask paper` runs: the AQS set (the scaling runs, the runs near phi_c, the
//! strain-step study) and the walled MD set, for `--quick`, `--full` and the hidden `--tiny`.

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
    /// The run directory's name.
    pub fn name(&self) -> String {
        format!(
            "N{}_phi{}_dg{:e}_steps{}_seed{}",
            self.n, self.phi, self.dgamma, self.steps, self.seed
        )
    }
}

/// The AQS set of `--quick`, `--full` or `--tiny` (seed 1 throughout).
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
    } else if full {
        // strain 1.0 at 5e-5 per run; phi 0.847 for figure 1. The sweeps run in this order,
        // so the scaling set of every N comes first.
        for n in [900, 1600, 2500] {
            for phi in [0.846, 0.848, 0.85, 0.86, 0.9] {
                add(n, phi, 20_000, 5e-5, Group::Main);
            }
        }
        add(900, 0.847, 20_000, 5e-5, Group::Main);
        // strain 0.25 near phi_c: unjammed steps minimize a floppy landscape to |F| = 1e-12,
        // thousands of evaluations each (about 0.3 s a step at N = 900, phi = 0.838)
        for n in [900, 1600, 2500] {
            for phi in [0.838, 0.84, 0.842, 0.844] {
                add(n, phi, 5_000, 5e-5, Group::NearPhiC);
            }
        }
        // the strain-step study: the same strain 0.5 at N = 900, phi = 0.86
        for (dg, steps) in [(2.5e-5, 20_000), (5e-5, 10_000), (1e-4, 5_000)] {
            add(900, 0.86, steps, dg, Group::Convergence);
        }
    } else {
        for phi in [0.846, 0.85, 0.86, 0.9] {
            add(400, phi, 4000, 5e-5, Group::Main);
            add(900, phi, 3000, 5e-5, Group::Main);
        }
        add(400, 0.843, 4000, 5e-5, Group::NearPhiC);
    }
    v
}

/// One walled MD run of the MD part (figures 9 and 10).
#[derive(Clone, Debug)]
pub struct MdRun {
    pub n: usize,
    pub phi: f64,
    pub rate: f64,
    /// Total strain gamma_dot t.
    pub strain: f64,
    /// Wall gap and thickness in d (None: the paper's 52.8 and 4.2).
    pub walls: Option<(f64, f64)>,
    /// Strain between snapshots (and samples).
    pub snap_strain: f64,
}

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

/// Snapshot spacing of MD runs in strain: windows from 2e-3 up (chi4 grid below).
pub const MD_SNAP_STRAIN: f64 = 1e-3;

impl MdRun {
    /// MD steps for the strain at the default timestep.
    pub fn steps(&self) -> u64 {
        (self.strain / (self.rate * MD_DT)).round() as u64
    }
    /// Steps between snapshots (and samples).
    pub fn snapshot_every(&self) -> u64 {
        ((self.snap_strain / (self.rate * MD_DT)).round() as u64).max(1)
    }
    /// About a tenth of the run, at least 1000 steps, a multiple of the sample interval.
    pub fn checkpoint_every(&self) -> u64 {
        let k = self.snapshot_every();
        ((self.steps() / 10).max(1000)).div_ceil(k) * k
    }
    /// The run directory's name.
    pub fn name(&self) -> String {
        format!(
            "md_N{}_phi{}_rate{:e}_strain{}",
            self.n, self.phi, self.rate, self.strain
        )
    }
    /// The spec `jamflow md --spec` reads (seed 1; samples every ~strain 1e-3).
    pub fn spec(&self) -> String {
        let mut s = format!(
            "[system]\nn = {}\nphi = {}\nseed = 1\n[md]\nboundary = \"walls\"\nstrain_rate = {}\nsteps = {}\n\
             [output]\nsample_every = {}\nsnapshot_every = {}\ncheckpoint_every = {}\n",
            self.n,
            self.phi,
            self.rate,
            self.steps(),
            self.snapshot_every(),
            self.snapshot_every(),
            self.checkpoint_every()
        );
        if let Some((gap, th)) = self.walls {
            let _ = write!(s, "[walls]\ngap = {gap}\nthickness = {th}\n");
        }
        s
    }
}

/// The MD set. Sizing, measured on the loaded 2-core machine: a walled step at N = 400
/// (phi = 0.9, L_x ~ 10) costs ~35 us, so `--quick` (four runs, 455k steps) costs about 20 s
/// of MD plus chi4, well under its 4 min budget.
pub fn md_plan(full: bool, tiny: bool) -> Vec<MdRun> {
    let run = |n, phi, rate, strain| MdRun {
        n,
        phi,
        rate,
        strain,
        walls: None,
        snap_strain: MD_SNAP_STRAIN,
    };
    if tiny {
        let t = |phi, rate| MdRun {
            walls: Some((10.0, 2.0)),
            snap_strain: 5e-3,
            ..run(64, phi, rate, 0.5)
        };
        vec![t(0.9, 1e-2), t(0.9, 3e-3), t(0.85, 1e-2)]
    } else if full {
        // the paper's square box at every N and phi (N = 2500, phi = 0.9: its 52.8 d gap);
        // a step costs ~140 us at N = 2500, so strain 1 at 1e-5 is ~7.5 min
        let square = |n, phi, rate, strain| MdRun {
            walls: Some((square_gap(n, phi, 4.2), 4.2)),
            ..run(n, phi, rate, strain)
        };
        let mut v = Vec::new();
        for n in [900, 1600, 2500] {
            for rate in [1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5] {
                v.push(square(n, 0.9, rate, 1.0));
            }
        }
        for phi in [0.85, 0.87, 0.95, 1.0] {
            v.push(square(2500, phi, 1e-4, 1.0));
        }
        v
    } else {
        // 1e-4 too: a step costs ~35 us at N = 400, so a third rate for the saturation
        // question adds ~12 s
        vec![
            run(400, 0.9, 1e-2, 3.0),
            run(400, 0.9, 1e-3, 2.0),
            run(400, 0.9, 1e-4, 1.0),
            run(400, 0.85, 1e-3, 2.0),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use jamflow::protocol::walls::WallParams;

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
}
