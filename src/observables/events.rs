//! Segmentation of a stress-strain curve into elastic branches and plastic events.
//!
//! A step k (the transition from minimum k-1 to minimum k) is a plastic event when the shear
//! stress falls by more than a tolerance *and* the energy falls (see
//! [`crate::protocol::aqs::AqsParams::stress_drop_tol`] for why the energy condition
//! separates the softening step before an instability from an event). Every other step is
//! elastic. An elastic branch is a maximal run of elastic steps.

use serde::Serialize;

/// True if the step from (sigma_prev, e_prev) to (sigma, e) is a plastic event.
pub fn is_event(sigma_prev: f64, e_prev: f64, sigma: f64, e: f64, stress_drop_tol: f64) -> bool {
    sigma_prev - sigma > stress_drop_tol && e_prev - e > 0.0
}

/// The elastic branches and plastic events of a recorded curve.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Segmentation {
    /// Indices k (into the series) of the minima reached by a plastic event, ascending.
    pub events: Vec<usize>,
}

impl Segmentation {
    /// Segments the series `stress[k]`, `energy[k]` (one entry per minimum, in strain order).
    pub fn new(stress: &[f64], energy: &[f64], stress_drop_tol: f64) -> Segmentation {
        let events = (1..stress.len().min(energy.len()))
            .filter(|&k| {
                is_event(
                    stress[k - 1],
                    energy[k - 1],
                    stress[k],
                    energy[k],
                    stress_drop_tol,
                )
            })
            .collect();
        Segmentation { events }
    }

    /// Local slopes g = (sigma_k - sigma_{k-1}) / (gamma_k - gamma_{k-1}) of every elastic step
    /// k >= `from` (the paper's nonlinear modulus on elastic branches), in k.
    pub fn elastic_slopes(&self, strain: &[f64], stress: &[f64], from: usize) -> Vec<f64> {
        let mut ev = self.events.iter().peekable();
        let mut out = Vec::new();
        for k in from.max(1)..stress.len() {
            while ev.next_if(|&&e| e < k).is_some() {}
            if ev.peek() == Some(&&k) {
                continue;
            }
            out.push((stress[k] - stress[k - 1]) / (strain[k] - strain[k - 1]));
        }
        out
    }

    /// Lengths (in strain) of complete elastic branches that start at or after index `from`:
    /// the strain between consecutive events.
    pub fn branch_lengths(&self, strain: &[f64], from: usize) -> Vec<f64> {
        self.events
            .windows(2)
            .filter(|w| w[0] >= from)
            .map(|w| strain[w[1] - 1] - strain[w[0]])
            .collect()
    }

    /// Stress drops sigma_{k-1} - sigma_k (> 0) of events at index >= `from`, in k.
    pub fn stress_drops(&self, stress: &[f64], from: usize) -> Vec<f64> {
        self.events
            .iter()
            .filter(|&&k| k >= from)
            .map(|&k| stress[k - 1] - stress[k])
            .collect()
    }

    /// Energy drops E_{k-1} - E_k (> 0) of events at index >= `from`, in k d^2.
    pub fn energy_drops(&self, energy: &[f64], from: usize) -> Vec<f64> {
        self.events
            .iter()
            .filter(|&&k| k >= from)
            .map(|&k| energy[k - 1] - energy[k])
            .collect()
    }

    /// Stress at the top of each branch (just before each event at index >= `from`): the
    /// samples of the paper's yield stress sigma_y.
    pub fn yield_stresses(&self, stress: &[f64], from: usize) -> Vec<f64> {
        self.events
            .iter()
            .filter(|&&k| k >= from)
            .map(|&k| stress[k - 1])
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sawtooth_segments_into_its_teeth() {
        // three teeth of slope 2 with drops of 0.5 at k = 4 and 8; a soft step at k = 7
        // lowers sigma but raises E (not an event)
        let strain: Vec<f64> = (0..11).map(|k| k as f64 * 0.1).collect();
        let stress = [0.0, 0.2, 0.4, 0.6, 0.1, 0.3, 0.5, 0.49, 0.0, 0.2, 0.4];
        let mut energy = vec![0.0; 11];
        for k in 1..11 {
            // elastic: dE = A sigma dgamma > 0; events release energy
            energy[k] = energy[k - 1] + if k == 4 || k == 8 { -1.0 } else { 0.05 };
        }
        let s = Segmentation::new(&stress, &energy, 1e-9);
        assert_eq!(s.events, vec![4, 8]);
        let g = s.elastic_slopes(&strain, &stress, 0);
        assert_eq!(g.len(), 8);
        assert!((g[0] - 2.0).abs() < 1e-12 && (g[5] + 0.1).abs() < 1e-9);
        assert_eq!(s.stress_drops(&stress, 0), vec![0.5, 0.49]);
        let l = s.branch_lengths(&strain, 0);
        assert_eq!(l.len(), 1);
        assert!((l[0] - 0.3).abs() < 1e-12); // from the minimum after event 4 to the one before 8
        assert_eq!(s.yield_stresses(&stress, 5), vec![0.49]);
    }
}
