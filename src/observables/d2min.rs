//! Plastic events made visible: per-disc non-affine displacement and the Falk-Langer D2min
//! over one strain step.
//!
//! For disc i with neighbors j (within `cutoff` of i in the reference configuration), with
//! separations d0_ij before and d1_ij after the step, Falk and Langer (PRE 57, 7192 (1998),
//! Eq. 2.11) define
//!
//! D2min_i = min_J sum_j |d1_ij - J d0_ij|^2,   J = X Y^-1,
//! X = sum_j d1_ij d0_ij^T,  Y = sum_j d0_ij d0_ij^T,
//!
//! the part of the local motion that no affine map J (strain plus rotation) explains. It is
//! an unnormalized sum over neighbors, in d^2. Discs with fewer than two neighbors, or with
//! collinear neighbors (Y singular), get 0: no affine map is determined there.
//!
//! Positions are unwrapped (see [`crate::state::State::unwrapped`]). The periodic images of
//! the unwrapped coordinates form the lattice a = (lx, 0), b = (s ly, ly), with s the total
//! box strain (tilt plus flips), which the affine step carries along; a pair keeps the same
//! integer image (m, n) across the step, chosen as the minimum image before it.

use crate::error::{Error, Result};
use crate::state::State;
use crate::vec2::Vec2;
use serde::{Deserialize, Serialize};

/// Settings of the per-event dump (`[event_dump]` in `run.toml`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EventDumpParams {
    /// Write `events.lammpstrj`: one frame per plastic event, with the non-affine
    /// displacement and D2min of every disc over the event step.
    pub enabled: bool,
    /// Neighbor cutoff of D2min, in d (center-to-center distance in the configuration
    /// before the step). 2.5 d holds the first two neighbor shells of the mixture.
    pub d2min_cutoff: f64,
}

impl Default for EventDumpParams {
    fn default() -> Self {
        EventDumpParams {
            enabled: true,
            d2min_cutoff: 2.5,
        }
    }
}

impl EventDumpParams {
    /// Checks ranges; `prefix` names the TOML table in errors.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        if !(self.d2min_cutoff.is_finite() && self.d2min_cutoff > 0.0) {
            return Err(Error::invalid(
                &format!("{prefix}d2min_cutoff"),
                self.d2min_cutoff,
                "must be positive",
            ));
        }
        Ok(())
    }
}

/// The image lattice of unwrapped positions: a = (lx, 0), b = (shear ly, ly), in d.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lattice {
    /// Box length along x, in d.
    pub lx: f64,
    /// Box length along y, in d.
    pub ly: f64,
    /// Total box strain s (tilt + flips) of the lattice vector b.
    pub shear: f64,
}

impl Lattice {
    /// The lattice of `state`'s unwrapped positions.
    pub fn of(state: &State) -> Lattice {
        Lattice {
            lx: state.cell.lx,
            ly: state.cell.ly,
            shear: state.cell.tilt + state.flips as f64,
        }
    }

    fn shift(&self, m: f64, n: f64) -> Vec2 {
        Vec2::new(m * self.lx + n * self.shear * self.ly, n * self.ly)
    }
}

/// Non-affine displacements u_i = r_i(after) - r_i(before) - dgamma y_i(before) x_hat over a
/// strain step dgamma of simple shear along x, from unwrapped positions, in d.
pub fn nonaffine_displacements(before: &[Vec2], after: &[Vec2], dgamma: f64) -> Vec<Vec2> {
    before
        .iter()
        .zip(after)
        .map(|(&b, &a)| crate::cell::nonaffine_displacement(b, a, dgamma))
        .collect()
}

/// D2min of every disc (Falk-Langer, module docs) between unwrapped configurations
/// `before` (image lattice `lat0`) and `after` (lattice `lat1`), neighbors within `cutoff`
/// in `before`, in d^2. The cutoff must be below half the box width, so that every pair
/// has one minimum image.
pub fn d2min(
    before: &[Vec2],
    after: &[Vec2],
    lat0: Lattice,
    lat1: Lattice,
    cutoff: f64,
) -> Result<Vec<f64>> {
    if before.len() != after.len() {
        return Err(Error::invalid(
            "after",
            after.len(),
            "D2min needs the same discs before and after",
        ));
    }
    let half =
        0.5 * lat0.lx.min(lat0.ly) / (1.0 + (lat0.shear - lat0.shear.round()).powi(2)).sqrt();
    if !(cutoff > 0.0 && cutoff < half) {
        return Err(Error::invalid(
            "d2min_cutoff",
            cutoff,
            &format!("must be positive and below half the box width ({half:.3} d)"),
        ));
    }
    let n = before.len();
    let c2 = cutoff * cutoff;
    // per disc: Y (xx, xy, yy), X = sum w d0^T (xx, xy, yx, yy) and sum |w|^2
    let mut y = vec![[0.0f64; 3]; n];
    let mut x = vec![[0.0f64; 4]; n];
    let mut s1 = vec![0.0f64; n];
    let mut count = vec![0usize; n];
    for i in 0..n {
        for j in i + 1..n {
            let d = before[j] - before[i];
            let ny = (d.y / lat0.ly).round();
            let dx = d.x - ny * lat0.shear * lat0.ly;
            let mx = (dx / lat0.lx).round();
            let d0 = d - lat0.shift(mx, ny);
            if d0.norm2() >= c2 {
                continue;
            }
            // the change of the separation: min_J sum |d1 - J d0|^2 = min_E sum |w - E d0|^2
            // with w = d1 - d0 and E = J - 1, which keeps small D2min free of cancellation
            let w = after[j] - after[i] - lat1.shift(mx, ny) - d0;
            // the pair counts for both discs; (-d0, -w) gives the same products
            for k in [i, j] {
                y[k][0] += d0.x * d0.x;
                y[k][1] += d0.x * d0.y;
                y[k][2] += d0.y * d0.y;
                x[k][0] += w.x * d0.x;
                x[k][1] += w.x * d0.y;
                x[k][2] += w.y * d0.x;
                x[k][3] += w.y * d0.y;
                s1[k] += w.norm2();
                count[k] += 1;
            }
        }
    }
    Ok((0..n)
        .map(|i| {
            let [yxx, yxy, yyy] = y[i];
            let det = yxx * yyy - yxy * yxy;
            let scale = (yxx + yyy) * (yxx + yyy);
            if count[i] < 2 || det <= 1e-12 * scale {
                return 0.0;
            }
            // sum |w - E d0|^2 at the optimum E = X Y^-1 is sum |w|^2 - tr(X Y^-1 X^T)
            let inv = [yyy / det, -yxy / det, yxx / det];
            let [a, b, c, d] = x[i];
            let quad = |p: f64, q: f64| p * p * inv[0] + 2.0 * p * q * inv[1] + q * q * inv[2];
            (s1[i] - quad(a, b) - quad(c, d)).max(0.0)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::prepare::random_state;

    fn lat(l: f64, s: f64) -> Lattice {
        Lattice {
            lx: l,
            ly: l,
            shear: s,
        }
    }

    #[test]
    fn an_affine_deformation_has_zero_d2min_everywhere() {
        // Simple shear by 0.03 (lattice carried along) plus a uniform translation: every
        // separation maps by one J, across the periodic images too. D2min is a difference of
        // sums of order 10 d^2 per disc, so 1e-9 d^2 allows the rounding and nothing else.
        let s = random_state(64, 0.86, 3).unwrap();
        let before = s.unwrapped();
        let lat0 = Lattice::of(&s);
        let g = 0.03;
        let after: Vec<Vec2> = before
            .iter()
            .map(|p| Vec2::new(p.x + g * p.y + 0.1, p.y - 0.2))
            .collect();
        let lat1 = Lattice {
            shear: lat0.shear + g,
            ..lat0
        };
        let d = d2min(&before, &after, lat0, lat1, 2.5).unwrap();
        assert!(
            d.iter().all(|&v| v.abs() < 1e-9),
            "{:?}",
            d.iter().cloned().fold(0.0, f64::max)
        );
        let u = nonaffine_displacements(&before, &after, g);
        assert!(u
            .iter()
            .all(|v| (v.x - 0.1).abs() < 1e-12 && (v.y + 0.2).abs() < 1e-12));
    }

    #[test]
    fn one_displaced_disc_in_a_square_lattice() {
        // A 6x6 square lattice of spacing 1 (box 6, cutoff 1.5: 8 neighbors at 1 and sqrt 2,
        // whose separations sum to zero). Moving disc 0 by delta changes every d1_0j to
        // d0_0j - delta; then X = Y - delta (sum d0)^T = Y, J = 1 and D2min_0 = 8 |delta|^2.
        // A neighbor k sees one bond change, d1 = d0 + delta with d0 = r_0 - r_k; then
        // J = 1 + delta d0^T Y^-1 and D2min_k = |delta|^2 (1 - d0^T Y^-1 d0). Here
        // Y = sum d0 d0^T = 6 (identity) (2 from the axis bonds, 4 from the diagonals), so
        // D2min_k = |delta|^2 (1 - 1/6) for an axis neighbor.
        let l = 6.0;
        let before: Vec<Vec2> = (0..36)
            .map(|k| Vec2::new((k % 6) as f64, (k / 6) as f64))
            .collect();
        let delta = Vec2::new(0.01, 0.0);
        let mut after = before.clone();
        after[0] += delta;
        let d = d2min(&before, &after, lat(l, 0.0), lat(l, 0.0), 1.5).unwrap();
        let want0 = 8.0 * delta.norm2();
        assert!((d[0] - want0).abs() < 1e-15 * 8.0, "{} vs {want0}", d[0]);
        // disc 1 sits at +e_x of disc 0: its bond to 0 is d0 = -e_x, d1 = -e_x + delta
        let want1 = delta.norm2() * (1.0 - 1.0 / 6.0);
        assert!((d[1] - want1).abs() < 1e-15, "{} vs {want1}", d[1]);
        // disc 14 (at (2, 2)) has no bond to disc 0
        assert!(d[14].abs() < 1e-15);
    }

    #[test]
    fn a_cutoff_above_half_the_box_is_refused() {
        let p = vec![Vec2::ZERO; 2];
        let e = d2min(&p, &p, lat(4.0, 0.0), lat(4.0, 0.0), 2.5).unwrap_err();
        assert!(e.to_string().contains("d2min_cutoff"), "{e}");
    }
}
