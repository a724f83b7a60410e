//! The per-step elastic response: what one factorization at a minimum reports.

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
