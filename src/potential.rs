//! Pair potentials. One generic trait, used statically in the force loop.

use serde::{Deserialize, Serialize};

/// A contact pair potential V(r; r_c) that vanishes for r >= r_c, with r_c = r_i + r_j.
pub trait PairPotential: Copy + Send + Sync {
    /// Energy V(r), in k d^2, for a pair at distance `r` with contact distance `rc` (r < rc).
    fn energy(&self, r: f64, rc: f64) -> f64;
    /// Magnitude of the repulsive force -dV/dr, in k d, at distance `r < rc`.
    fn force(&self, r: f64, rc: f64) -> f64;
    /// Stiffness d^2V/dr^2, in k, at distance `r < rc` (for the Hessian).
    fn stiffness(&self, r: f64, rc: f64) -> f64;
    /// A typical contact stiffness d^2V/dr^2, in k, for preconditioners and the MD time step:
    /// the stiffness at the reference overlap r_c - r = [`REFERENCE_OVERLAP`] (2k for the
    /// harmonic potential, at any overlap).
    fn contact_stiffness(&self) -> f64 {
        self.stiffness(1.0 - REFERENCE_OVERLAP, 1.0)
    }
    /// An upper bound on the summed force magnitudes sum_c f_c, in k d, of any `contacts`
    /// contacts whose energies sum to `energy` (in k d^2): Holder's inequality on the
    /// power law. It bounds the pressure of every configuration of energy at most `energy`
    /// ([`crate::system::System::pressure_bound`]).
    fn force_sum_bound(&self, energy: f64, contacts: f64) -> f64;
}

/// The reference overlap h_ref = r_c - r = 0.01 d of [`PairPotential::contact_stiffness`].
///
/// A Hertzian contact has zero stiffness at contact (V'' ~ h^(1/2)), so a typical stiffness
/// needs a typical overlap. 0.01 d is the upper end of the overlaps of the paper's states
/// (mean overlaps of a few 1e-3 d at phi = 0.9, less towards jamming), so the stiffness is not
/// underestimated: the Hertzian contact time grows as h^(-1/4) when the overlap shrinks, and
/// a time step t_c(h_ref) / 50 still resolves a contact ten times deeper (t_c / 28 there).
pub const REFERENCE_OVERLAP: f64 = 0.01;

/// The paper's eq. (1): V(r) = k (r - r_c)^2 for r < r_c (LAMMPS `pair_style harmonic/cut`).
///
/// ```
/// use jamflow::potential::{Harmonic, PairPotential};
/// let h = Harmonic::default();
/// assert_eq!(h.energy(0.75, 1.0), 0.0625); // k (r - r_c)^2 = (1/4)^2
/// assert_eq!(h.force(0.75, 1.0), 0.5); // 2 k (r_c - r)
/// assert_eq!(h.stiffness(0.75, 1.0), 2.0);
/// assert_eq!(h.contact_stiffness(), 2.0);
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Harmonic {
    /// Spring constant k, in k d^2 / d^2 (1 in reduced units).
    pub k: f64,
}

impl Default for Harmonic {
    fn default() -> Self {
        Harmonic { k: 1.0 }
    }
}

impl PairPotential for Harmonic {
    #[inline(always)]
    fn energy(&self, r: f64, rc: f64) -> f64 {
        let h = rc - r;
        self.k * h * h
    }

    #[inline(always)]
    fn force(&self, r: f64, rc: f64) -> f64 {
        2.0 * self.k * (rc - r)
    }

    #[inline(always)]
    fn stiffness(&self, _r: f64, _rc: f64) -> f64 {
        2.0 * self.k
    }

    fn contact_stiffness(&self) -> f64 {
        2.0 * self.k
    }

    /// sum 2 k h <= 2 k sqrt(n sum h^2) = 2 sqrt(n k E) (Cauchy-Schwarz).
    fn force_sum_bound(&self, energy: f64, contacts: f64) -> f64 {
        2.0 * (contacts * self.k * energy.max(0.0)).sqrt()
    }
}

/// The Hertzian contact V(r) = k (r_c - r)^(5/2) for r < r_c.
///
/// The same unnormalized form as [`Harmonic`] with the other standard exponent. O'Hern et
/// al. (PRE 68, 011306, 2003) write V = (eps/alpha) (1 - r/sigma)^alpha with alpha = 5/2;
/// that is this form with k = eps / (alpha sigma^alpha), a factor that differs per pair type
/// (sigma = r_c). LAMMPS: `pair_style lepton` with `k*(rc-r)^2.5` per pair type.
///
/// ```
/// use jamflow::potential::{Hertzian, PairPotential};
/// let h = Hertzian::default();
/// assert_eq!(h.energy(0.75, 1.0), 0.03125); // k (r_c - r)^(5/2) = (1/4)^(5/2) = 1/32
/// assert_eq!(h.force(0.75, 1.0), 0.3125); // (5/2) k (r_c - r)^(3/2) = 5/16
/// assert_eq!(h.stiffness(0.75, 1.0), 1.875); // (15/4) k (r_c - r)^(1/2)
/// assert!((h.contact_stiffness() - 0.375).abs() < 1e-15); // (15/4) k sqrt(0.01)
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Hertzian {
    /// Prefactor k, in k d^2 / d^(5/2) (1 in reduced units).
    pub k: f64,
}

impl Default for Hertzian {
    fn default() -> Self {
        Hertzian { k: 1.0 }
    }
}

impl PairPotential for Hertzian {
    #[inline(always)]
    fn energy(&self, r: f64, rc: f64) -> f64 {
        let h = rc - r;
        self.k * h * h * h.sqrt()
    }

    #[inline(always)]
    fn force(&self, r: f64, rc: f64) -> f64 {
        let h = rc - r;
        2.5 * self.k * h * h.sqrt()
    }

    #[inline(always)]
    fn stiffness(&self, r: f64, rc: f64) -> f64 {
        3.75 * self.k * (rc - r).sqrt()
    }

    /// sum (5/2) k h^(3/2) <= (5/2) k n^(2/5) (sum h^(5/2))^(3/5) = (5/2) k n^(2/5) (E/k)^(3/5)
    /// (Holder with exponents 5/3 and 5/2).
    fn force_sum_bound(&self, energy: f64, contacts: f64) -> f64 {
        2.5 * self.k * contacts.powf(0.4) * (energy.max(0.0) / self.k).powf(0.6)
    }
}

/// The pair potentials a run can use (the `kind` of a spec's `[potential]` table).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum PotentialKind {
    /// [`Harmonic`], the paper's eq. (1).
    #[default]
    Harmonic,
    /// [`Hertzian`].
    Hertzian,
}

impl PotentialKind {
    /// The name in specs and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            PotentialKind::Harmonic => "harmonic",
            PotentialKind::Hertzian => "hertzian",
        }
    }
}

/// The `[potential]` table of a run spec: `kind = "harmonic"` (the default) or
/// `"hertzian"`, and the prefactor `k` (default 1). A spec without the table is harmonic
/// with k = 1, so old specs and run directories read as before.
///
/// Dispatched once, at the start of a run, into the static generic code with
/// [`with_potential!`](crate::with_potential).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "PotentialTable", into = "PotentialTable")]
pub enum PotentialSpec {
    /// V = k (r_c - r)^2.
    Harmonic(Harmonic),
    /// V = k (r_c - r)^(5/2).
    Hertzian(Hertzian),
}

impl Default for PotentialSpec {
    fn default() -> Self {
        PotentialSpec::Harmonic(Harmonic::default())
    }
}

/// The TOML form of [`PotentialSpec`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct PotentialTable {
    #[serde(default)]
    kind: PotentialKind,
    #[serde(default = "unit_k")]
    k: f64,
}

fn unit_k() -> f64 {
    1.0
}

impl From<PotentialTable> for PotentialSpec {
    fn from(t: PotentialTable) -> Self {
        PotentialSpec::new(t.kind, t.k)
    }
}

impl From<PotentialSpec> for PotentialTable {
    fn from(p: PotentialSpec) -> Self {
        PotentialTable {
            kind: p.kind(),
            k: p.k(),
        }
    }
}

impl PotentialSpec {
    /// The potential of `kind` with prefactor `k`.
    pub fn new(kind: PotentialKind, k: f64) -> PotentialSpec {
        match kind {
            PotentialKind::Harmonic => PotentialSpec::Harmonic(Harmonic { k }),
            PotentialKind::Hertzian => PotentialSpec::Hertzian(Hertzian { k }),
        }
    }

    /// Its kind.
    pub fn kind(&self) -> PotentialKind {
        match self {
            PotentialSpec::Harmonic(_) => PotentialKind::Harmonic,
            PotentialSpec::Hertzian(_) => PotentialKind::Hertzian,
        }
    }

    /// Its prefactor k.
    pub fn k(&self) -> f64 {
        match self {
            PotentialSpec::Harmonic(p) => p.k,
            PotentialSpec::Hertzian(p) => p.k,
        }
    }

    /// True for the default (harmonic, k = 1).
    pub fn is_default(&self) -> bool {
        *self == PotentialSpec::default()
    }

    /// [`PairPotential::contact_stiffness`] of the potential, in k.
    pub fn contact_stiffness(&self) -> f64 {
        crate::with_potential!(*self, |p| p.contact_stiffness())
    }

    /// Checks that k is positive; `prefix` names the TOML table in errors.
    pub fn validate(&self, prefix: &str) -> crate::Result<()> {
        let k = self.k();
        if !(k.is_finite() && k > 0.0) {
            return Err(crate::Error::invalid(
                &format!("{prefix}k"),
                k,
                "the potential's prefactor must be positive",
            ));
        }
        if k > MAX_PREFACTOR {
            return Err(crate::Error::invalid(
                &format!("{prefix}k"),
                format!("{k:e}"),
                "must be at most 1e150: beyond it |F|^2 = sum (k overlap)^2 overflows and no minimizer can converge (k only sets the energy unit; results scale with it)",
            ));
        }
        Ok(())
    }
}

/// The largest prefactor k accepted, in energy units: |F|^2 sums N terms of up to
/// (k r_c)^2, so k = 1e150 leaves a margin of 1e6 discs below f64's 1.8e308.
pub const MAX_PREFACTOR: f64 = 1e150;

/// Runs `body` with `p` bound to the concrete potential of a [`PotentialSpec`]: the one
/// dispatch from the spec's enum to the static generic code (each arm is monomorphized, so
/// the force loop never sees the enum).
///
/// ```
/// use jamflow::potential::{PairPotential, PotentialKind, PotentialSpec};
/// let spec = PotentialSpec::new(PotentialKind::Hertzian, 2.0);
/// let e = jamflow::with_potential!(spec, |p| p.energy(0.75, 1.0));
/// assert_eq!(e, 0.0625); // 2 (1/4)^(5/2)
/// ```
#[macro_export]
macro_rules! with_potential {
    ($spec:expr, |$p:ident| $body:expr) => {
        match $spec {
            $crate::potential::PotentialSpec::Harmonic($p) => $body,
            $crate::potential::PotentialSpec::Hertzian($p) => $body,
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Holder's bound on sum f over n contacts of total energy E is attained when every
    /// overlap is equal, and holds for unequal ones: both power laws, overlaps 1e-6 to 1e-2 d.
    #[test]
    fn the_force_sum_bound_is_attained_at_equal_overlaps_and_holds_otherwise() {
        fn check<P: PairPotential>(p: P) {
            let rc = 1.2;
            let sum = |hs: &[f64]| {
                let e: f64 = hs.iter().map(|&h| p.energy(rc - h, rc)).sum();
                let f: f64 = hs.iter().map(|&h| p.force(rc - h, rc)).sum();
                (e, f)
            };
            let (e, f) = sum(&[3e-4; 5]);
            let b = p.force_sum_bound(e, 5.0);
            // equal overlaps: Holder's equality case, to rounding
            assert!((b - f).abs() < 1e-12 * f, "{b:e} vs {f:e}");
            let hs: Vec<f64> = (0..40)
                .map(|k| 1e-6 * 10f64.powf(k as f64 / 10.0))
                .collect();
            let (e, f) = sum(&hs);
            assert!(f <= p.force_sum_bound(e, hs.len() as f64));
            assert_eq!(p.force_sum_bound(0.0, 7.0), 0.0);
        }
        check(Harmonic { k: 1.7 });
        check(Hertzian { k: 0.6 });
    }

    #[test]
    fn force_and_stiffness_are_derivatives_of_the_energy() {
        let h = Harmonic { k: 1.7 };
        let (rc, h_fd) = (1.2, 1e-6);
        for r in [0.6, 0.9, 1.1, 1.19] {
            let f_fd = -(h.energy(r + h_fd, rc) - h.energy(r - h_fd, rc)) / (2.0 * h_fd);
            // central difference of a quadratic is exact up to rounding ~ eps * V / h
            assert!((f_fd - h.force(r, rc)).abs() < 1e-9);
            let k_fd = -(h.force(r + h_fd, rc) - h.force(r - h_fd, rc)) / (2.0 * h_fd);
            assert!((k_fd - h.stiffness(r, rc)).abs() < 1e-8);
        }
        assert_eq!(h.contact_stiffness(), h.stiffness(1.0, 1.0));
    }

    #[test]
    fn hertzian_force_and_stiffness_are_derivatives_of_the_energy() {
        let p = Hertzian { k: 1.7 };
        let (rc, d) = (1.2, 1e-6);
        for r in [0.6, 0.9, 1.1, 1.19] {
            // central differences: truncation (d^2/6) V''' ~ 1e-12 plus rounding eps V / d
            let f_fd = -(p.energy(r + d, rc) - p.energy(r - d, rc)) / (2.0 * d);
            let f = p.force(r, rc);
            assert!((f_fd - f).abs() < 1e-9, "r = {r}: {f_fd} vs {f}");
            let k_fd = -(p.force(r + d, rc) - p.force(r - d, rc)) / (2.0 * d);
            let k = p.stiffness(r, rc);
            assert!((k_fd - k).abs() < 1e-8, "r = {r}: {k_fd} vs {k}");
        }
        // the closed forms (rc - r)^(5/2), (5/2) (rc - r)^(3/2), (15/4) (rc - r)^(1/2)
        let h: f64 = 1.2 - 0.9;
        assert!((p.energy(0.9, rc) - 1.7 * h.powf(2.5)).abs() < 1e-15);
        assert!((p.force(0.9, rc) - 1.7 * 2.5 * h.powf(1.5)).abs() < 1e-15);
        assert!((p.stiffness(0.9, rc) - 1.7 * 3.75 * h.sqrt()).abs() < 1e-15);
        // energy, force and stiffness all vanish at contact
        assert_eq!(p.energy(rc, rc), 0.0);
        assert_eq!(p.force(rc, rc), 0.0);
        assert_eq!(p.stiffness(rc, rc), 0.0);
        let kc = p.contact_stiffness();
        assert!((kc - 1.7 * 3.75 * 0.1).abs() < 1e-14, "{kc}");
    }

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Spec {
        #[serde(default)]
        potential: PotentialSpec,
    }

    #[test]
    fn the_potential_table_reads_defaults_round_trips_and_names_bad_keys() {
        let read = |t: &str| toml::from_str::<Spec>(t);
        assert_eq!(read("").unwrap().potential, PotentialSpec::default());
        assert!(read("").unwrap().potential.is_default());
        let h = read("[potential]\nkind = \"hertzian\"\n")
            .unwrap()
            .potential;
        assert_eq!(h, PotentialSpec::Hertzian(Hertzian { k: 1.0 }));
        let h = read("[potential]\nkind = \"hertzian\"\nk = 2.5\n").unwrap();
        assert_eq!(h.potential, PotentialSpec::Hertzian(Hertzian { k: 2.5 }));
        assert_eq!(read(&toml::to_string(&h).unwrap()).unwrap(), h);
        let e = read("[potential]\nkind = \"hertz\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("hertz") && e.contains("line 2"), "{e}");
        let e = read("[potential]\nkx = 1.0\n").unwrap_err().to_string();
        assert!(e.contains("kx"), "{e}");
        let bad = PotentialSpec::new(PotentialKind::Hertzian, -1.0);
        let e = bad.validate("potential.").unwrap_err().to_string();
        assert!(e.contains("potential.k"), "{e}");
    }
}
