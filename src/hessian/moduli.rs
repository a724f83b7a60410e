//! What the Hessian gives at a minimum: the affine force field Xi, the Born modulus, the
//! shear modulus G = G_Born - Xi^T H^+ Xi / A and the linear response.

use super::assemble::for_each_contact;
use super::*;
use crate::cell::Cell;
use crate::neighbor::Neighbors;
use crate::pair::PairView;
use crate::potential::PairPotential;
use crate::vec2::Vec2;

/// The affine force field Xi_i = dF_i/dgamma |_affine, in k d per unit strain: the rate of
/// change of the force F_i = -dE/dx_i on disc `i` when the configuration is sheared affinely
/// (x += dgamma y, tilt += dgamma) without relaxing. Equivalently Xi = -d^2E/(dx dgamma) in
/// Maloney & Lemaitre's affine coordinates. After an affine step dgamma from a minimum the
/// forces are Xi dgamma + O(dgamma^2), and the non-affine relaxation u solves
/// H u = Xi dgamma (the linear response dx/dgamma = (y, 0) + H^+ Xi).
///
/// Per contact, F_j = -V'(r) n and F_i = -F_j depend on r_ij only, and
/// d r_ij/dgamma = (y_ij, 0), so dF_j/dgamma = -K (y_ij, 0) = -y_ij (K_xx, K_xy) and
/// dF_i/dgamma = +y_ij (K_xx, K_xy). Over the contacts between active discs (see
/// [`assemble`]); inactive discs get 0, the pinned disc gets its value. O(contacts).
pub fn affine_force<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    active: &[bool],
) -> Vec<Vec2> {
    let mut xi = vec![Vec2::ZERO; pos.len()];
    let view = PairView::new(pos, radius, cell, neighbors);
    for_each_contact(&view, potential, active, |i, j, d, k| {
        let f = Vec2::new(k[0], k[1]) * d.y;
        xi[j] -= f;
        xi[i] += f;
    });
    xi
}

/// The Born (affine) shear modulus G_Born = (1/A) d^2E/dgamma^2 |_affine, in k, of the
/// contacts between active discs.
///
/// Per contact, r(gamma) = |(x + gamma y, y)| with (x, y) = r_ij, so dr/dgamma = x y / r and
/// d^2r/dgamma^2 = (y^2 - (x y / r)^2) / r, hence
/// d^2V/dgamma^2 = V'' (x y / r)^2 + (V'/r) (y^2 - (x y / r)^2) = y^2 K_xx. O(contacts).
pub fn born_modulus<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    active: &[bool],
) -> f64 {
    let mut b = 0.0;
    let view = PairView::new(pos, radius, cell, neighbors);
    for_each_contact(&view, potential, active, |_, _, d, k| {
        b += d.y * d.y * k[0];
    });
    b / cell.area()
}

/// The shear modulus of a minimum and its two parts, in k (2D stress per unit strain).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ShearModulus {
    /// Born (affine) term G_Born = (1/A) d^2E/dgamma^2 |_affine, in k.
    pub born: f64,
    /// Non-affine relaxation Xi^T H^+ Xi / A >= 0, in k.
    pub relaxation: f64,
    /// G = born - relaxation, in k: d sigma / d gamma along the elastic branch.
    pub g: f64,
}

/// The shear modulus G = G_Born - Xi^T H^+ Xi / A, in k, of the minimum `pos` (Maloney &
/// Lemaitre 2006), over the contacts between active discs (`active[i]` false for rattlers).
///
/// G is d sigma / d gamma along the elastic branch, with sigma = (1/A) dE/dgamma = -P_xy:
/// the slope of the stress-strain curve of AQS at this minimum, as long as no contact opens or
/// closes. Along the branch dx/dgamma = (y, 0) + v with H v = Xi, and
/// d(A sigma)/dx_i = -Xi_i - F_i,x e_y, so A dsigma/dgamma = A G_Born - Xi . v - sum F_x v_y:
/// the last term vanishes at force balance, which is where this G holds. Xi^T H^+ Xi is computed as Xi . u with H u = Xi solved on the
/// pinned Hessian: u is H^+ Xi up to a translation, which Xi (summing to zero) does not see.
///
/// Assembles and factorizes H in `solver` (reusing its symbolic analysis when the contact
/// network is unchanged; on return `solver` holds this factorization, ready for
/// [`lowest_eigenvalue`]). Fails if the pinned Hessian is not positive definite: the
/// configuration is not a strict minimum of the active network (saddle, floppy modes,
/// undetected rattler clusters). Cost: one assembly, one factorization, one solve.
pub fn shear_modulus<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    active: &[bool],
    solver: &mut FactorCache,
) -> Result<ShearModulus, NotPositiveDefinite> {
    shear_response(pos, radius, cell, neighbors, potential, active, solver).map(|(m, _)| m)
}

/// [`shear_modulus`] and the non-affine velocity v = H^+ Xi (in d per unit strain, 0 on
/// inactive discs, up to a rigid translation): along the elastic branch
/// dx/dgamma = (y, 0) + v, so after an affine step dgamma the linear-response predictor of
/// the next minimum is x + (dgamma y, 0) + v dgamma.
pub fn shear_response<P: PairPotential>(
    pos: &[Vec2],
    radius: &[f64],
    cell: &Cell,
    neighbors: &Neighbors,
    potential: &P,
    active: &[bool],
    solver: &mut FactorCache,
) -> Result<(ShearModulus, Vec<Vec2>), NotPositiveDefinite> {
    let h = assemble(pos, radius, cell, neighbors, potential, active);
    solver.factorize(&h)?;
    let xi = affine_force(pos, radius, cell, neighbors, potential, active);
    let u = solver.solve(&xi);
    let a = cell.area();
    let born = born_modulus(pos, radius, cell, neighbors, potential, active);
    let relaxation = crate::vec2::field_dot(&xi, &u) / a;
    Ok((
        ShearModulus {
            born,
            relaxation,
            g: born - relaxation,
        },
        u,
    ))
}

/// The per-step elastic response reported in `observables.csv` and by `jamflow eval`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Response {
    /// G_Born = (1/A) d^2E/dgamma^2 at fixed affine map, in k (NaN if not computed).
    pub born_modulus: f64,
    /// G = G_Born - Xi^T H^+ Xi / A, in k: the slope g of the elastic branch (NaN if the
    /// Hessian is not positive definite, or not computed).
    pub shear_modulus: f64,
    /// Lowest non-trivial eigenvalue of the rattler-free Hessian, in k (NaN if not computed).
    pub lowest_eigenvalue: f64,
}

impl Response {
    /// Nothing computed.
    pub const UNDEFINED: Response = Response {
        born_modulus: f64::NAN,
        shear_modulus: f64::NAN,
        lowest_eigenvalue: f64::NAN,
    };
}
