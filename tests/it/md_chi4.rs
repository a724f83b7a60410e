//! `jamflow chi4` on a tiny real walled MD run directory (as `jamflow md` writes it: MD
//! `run.toml`, sphere `initial.data`, no events.csv): it runs, takes L = sqrt(L_x gap) of
//! the mobile region, leaves dgamma_avg unknown, and its chi4 at one window equals a direct
//! evaluation of paper Eqs. 6-7 from the snapshot files; figures 9 and 10 draw from it.

use crate::util::{ok, tmp};
use jamflow::io::npy::read_y as read_snapshot_y;
use jamflow::observables::chi4::overlap;
use jamflow::run::chi4::read_snapshot_index;
use std::fs;

/// 100 mobile discs in a gap of 10 d, 3000 steps at rate 1e-2 (strain 0.94), a snapshot
/// every 50 steps (strain 0.0157): about 0.5 s.
const SPEC: &str =
    "[system]\nn = 100\nphi = 0.9\nseed = 3\n[md]\nstrain_rate = 1e-2\nsteps = 3000\n\
[walls]\ngap = 10.0\nthickness = 2.0\n[output]\nsample_every = 100\nsnapshot_every = 50\n";

#[test]
fn chi4_of_a_walled_md_run() {
    let d = tmp();
    fs::write(d.path().join("md.toml"), SPEC).unwrap();
    ok(
        d.path(),
        &["md", "--spec", "md.toml", "--out", "run", "--quiet"],
    );
    let run = d.path().join("run");
    ok(
        d.path(),
        &[
            "chi4",
            "run",
            "--gamma-min",
            "0.0157",
            "--gamma-max",
            "0.2",
            "--ngamma",
            "6",
        ],
    );
    let r = jamflow::run::chi4::read(&run.join("chi4.json")).unwrap();
    assert_eq!(r.sums.n, 100, "chi4 counts the mobile discs only");
    assert_eq!(r.sums.dgamma_avg, None, "MD runs have no elastic branches");
    // L = sqrt(L_x gap): L_x from the run's own data file, gap = 10 from the spec
    let data = jamflow::io::lammps::read_md_data(&run.join("initial.data")).unwrap();
    let l = (data.state.cell.lx * 10.0).sqrt();
    let got = r.sums.box_length.expect("box length from initial.data");
    assert!((got - l).abs() < 1e-12 * l, "L = {got}, expected {l}");

    // direct Eqs. 6-7 at the longest window and a = 0.01 from the .npy files: same sums,
    // summed in the same order, so agreement to 1e-12 relative (a few roundings)
    let index = read_snapshot_index(&run).unwrap();
    let ys: Vec<Vec<f64>> = index
        .iter()
        .map(|(_, _, f)| read_snapshot_y(f).unwrap())
        .collect();
    let w = r.windows.last().unwrap();
    let k = r.nearest_a(0.01);
    let a = r.sums.a[k];
    let (mut s1, mut s2, mut m) = (0.0, 0.0, 0u64);
    for t in w.lag..ys.len() {
        let u2: Vec<f64> = ys[t]
            .iter()
            .zip(&ys[t - w.lag])
            .map(|(y1, y0)| (y1 - y0) * (y1 - y0))
            .collect();
        let q = overlap(&u2, a);
        s1 += q;
        s2 += q * q;
        m += 1;
    }
    assert_eq!(m, w.samples);
    let chi = 100.0 * (s2 / m as f64 - (s1 / m as f64).powi(2));
    assert!(
        (chi - w.chi4[k]).abs() <= 1e-12 * chi.abs().max(1e-300),
        "chi4 {} vs direct {chi}",
        w.chi4[k]
    );
    // sheared discs move: the overlap must have decayed below 1 at the longest window
    assert!(w.q_mean[k] < 0.99, "Q = {}", w.q_mean[k]);
    let slice = r.slice_at_a(0.01);
    assert_eq!(slice.len(), r.windows.len());
    assert!(r
        .chi_m_at_a(0.01)
        .is_some_and(|(_, c)| c.is_finite() && c > 0.0));

    // figures 9 and 10 from the run: its state point read from run.toml, chi_m the peak of
    // the a = 0.01 slice, PNG and SVG written; a directory without MD runs is an error
    use jamflow::figures::md::{draw_md, load_md};
    let pts = load_md(std::slice::from_ref(&run)).unwrap();
    assert_eq!(pts.len(), 1);
    assert_eq!((pts[0].n, pts[0].phi, pts[0].rate), (100, 0.9, 1e-2));
    assert_eq!(pts[0].chi_m(), r.chi_m_at_a(0.01));
    let figs = d.path().join("figs");
    let files = draw_md(&figs, &pts, &[]).unwrap();
    assert_eq!(files.len(), 4, "{files:?}");
    for f in &files {
        assert!(
            fs::metadata(f).unwrap().len() > 1000,
            "{} is empty",
            f.display()
        );
    }
    assert!(load_md(&[figs]).is_err());
}

/// A Lees-Edwards twin of the walled run (same N, phi, rate and steps): chi4 counts all its
/// discs, takes L = sqrt(area) of its box, and figures keep the two boundaries apart, and
/// two dampings apart (drawing the paper's b only); a second seed joins its state point, whose
/// chi_m is then the mean of the two runs' peaks, and the same run twice is refused.
#[test]
fn a_lees_edwards_md_run_is_not_merged_with_its_walled_twin() {
    let d = tmp();
    let le = SPEC.replace("[md]\n", "[md]\nboundary = \"lees-edwards\"\n");
    let le_b3 = le.replace("[md]\n", "[md]\ndamping = 3\n");
    let le_s4 = le.replace("seed = 3\n", "seed = 4\n");
    fs::write(d.path().join("walls.toml"), SPEC).unwrap();
    fs::write(d.path().join("le.toml"), le).unwrap();
    fs::write(d.path().join("le_b3.toml"), le_b3).unwrap();
    fs::write(d.path().join("le_s4.toml"), le_s4).unwrap();
    for (spec, out) in [
        ("walls.toml", "walls"),
        ("le.toml", "le"),
        ("le_b3.toml", "le_b3"),
        ("le_s4.toml", "le_s4"),
    ] {
        ok(d.path(), &["md", "--spec", spec, "--out", out, "--quiet"]);
        ok(
            d.path(),
            &["chi4", out, "--gamma-min", "0.0157", "--ngamma", "4"],
        );
    }
    let r = jamflow::run::chi4::read(&d.path().join("le/chi4.json")).unwrap();
    assert_eq!(r.sums.n, 100, "every disc of a Lees-Edwards box is mobile");
    let data = jamflow::io::lammps::read_any_data(&d.path().join("le/initial.data")).unwrap();
    let l = data.cell.area().sqrt();
    assert!((r.sums.box_length.unwrap() - l).abs() < 1e-12 * l);
    use jamflow::figures::md::{load_md, paper_damping};
    use jamflow::protocol::md::Boundary;
    let pts = load_md(&[d.path().join("le"), d.path().join("walls")]).unwrap();
    let got: Vec<(Boundary, usize)> = pts.iter().map(|p| (p.boundary, p.dirs.len())).collect();
    assert_eq!(got, [(Boundary::Walls, 1), (Boundary::LeesEdwards, 1)]);
    let pts = load_md(&[d.path().join("le_b3"), d.path().join("le")]).unwrap();
    let got: Vec<(f64, usize)> = pts.iter().map(|p| (p.damping, p.dirs.len())).collect();
    assert_eq!(got, [(1.0, 1), (3.0, 1)], "two dampings are two points");
    let drawn: Vec<f64> = paper_damping(&pts).iter().map(|p| p.damping).collect();
    assert_eq!(drawn, [1.0]);
    let (le, le_s4) = (d.path().join("le"), d.path().join("le_s4"));
    let pts = load_md(&[le.clone(), le_s4.clone()]).unwrap();
    assert_eq!(pts.len(), 1);
    assert_eq!(pts[0].seeds, [3, 4]);
    let one = |dir: &std::path::Path| load_md(&[dir.to_path_buf()]).unwrap()[0].chi_m().unwrap();
    let (a, b, m) = (one(&le), one(&le_s4), pts[0].chi_m().unwrap());
    assert_ne!(a.1, b.1);
    assert!((m.1 - (a.1 + b.1) / 2.0).abs() <= 1e-12 * m.1);
    assert!((m.0 - (a.0 + b.0) / 2.0).abs() <= 1e-12 * m.0);
    let e = load_md(&[le.clone(), le]).unwrap_err().to_string();
    assert!(e.contains("again") && e.contains("seed 3"), "{e}");
}
