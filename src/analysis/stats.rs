//! Means with blocked standard errors, and the two-sample Kolmogorov-Smirnov test.

use serde::Serialize;

/// A mean with its standard error from Flyvbjerg-Petersen blocking.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BlockedMean {
    /// Sample mean.
    pub mean: f64,
    /// Standard error of the mean at the chosen block size.
    pub stderr: f64,
    /// Block size (in samples) at which the error was read off.
    pub block: usize,
    /// Number of samples.
    pub n: usize,
    /// False if the error had not reached a plateau before fewer than 16 blocks were left:
    /// the series is too short for its correlation time and `stderr` is a lower bound.
    pub converged: bool,
}

/// Mean and standard error of a correlated series by Flyvbjerg-Petersen blocking
/// (J. Chem. Phys. 91, 461 (1989)): average neighbouring pairs repeatedly; the naive error of
/// the blocked series grows until the blocks are longer than the correlation time, then
/// stays flat. The block size chosen is the first at which the error no longer grows by more
/// than its own statistical uncertainty, 1/sqrt(2 (n_blocks - 1)), over the next two levels.
pub fn blocked_mean(x: &[f64]) -> BlockedMean {
    let n = x.len();
    let mean = x.iter().sum::<f64>() / n.max(1) as f64;
    let mut levels: Vec<(usize, f64, f64)> = Vec::new(); // (block, stderr, its relative error)
    let mut cur: Vec<f64> = x.to_vec();
    let mut block = 1;
    while cur.len() >= 16 {
        let m = cur.len();
        let mu = cur.iter().sum::<f64>() / m as f64;
        let var = cur.iter().map(|v| (v - mu) * (v - mu)).sum::<f64>() / (m - 1) as f64;
        levels.push((
            block,
            (var / m as f64).sqrt(),
            1.0 / (2.0 * (m - 1) as f64).sqrt(),
        ));
        cur = cur.chunks_exact(2).map(|p| 0.5 * (p[0] + p[1])).collect();
        block *= 2;
    }
    for k in 0..levels.len() {
        let (b, se, rel) = levels[k];
        let flat = levels[k + 1..levels.len().min(k + 3)]
            .iter()
            .all(|&(_, se2, _)| se2 <= se * (1.0 + 2.0 * rel));
        if flat && k + 2 < levels.len() {
            return BlockedMean {
                mean,
                stderr: se,
                block: b,
                n,
                converged: true,
            };
        }
    }
    let (block, stderr) = levels
        .iter()
        .map(|&(b, se, _)| (b, se))
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((1, f64::NAN));
    BlockedMean {
        mean,
        stderr,
        block,
        n,
        converged: false,
    }
}

/// Two-sample Kolmogorov-Smirnov test: the statistic D and its asymptotic p-value.
pub fn ks_two_sample(a: &[f64], b: &[f64]) -> (f64, f64) {
    let mut a = a.to_vec();
    let mut b = b.to_vec();
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    let (na, nb) = (a.len() as f64, b.len() as f64);
    let (mut i, mut j, mut d) = (0, 0, 0.0f64);
    while i < a.len() && j < b.len() {
        let x = a[i].min(b[j]);
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
        d = d.max((i as f64 / na - j as f64 / nb).abs());
    }
    let ne = na * nb / (na + nb);
    // Stephens' small-sample correction of the Kolmogorov distribution
    let lambda = (ne.sqrt() + 0.12 + 0.11 / ne.sqrt()) * d;
    (d, kolmogorov_q(lambda))
}

/// Q_KS(lambda) = 2 sum_k (-1)^(k-1) exp(-2 k^2 lambda^2), the Kolmogorov tail probability.
fn kolmogorov_q(lambda: f64) -> f64 {
    if lambda < 0.2 {
        return 1.0;
    }
    let mut sum = 0.0;
    for k in 1..=100 {
        let kf = k as f64;
        let term = 2.0 * (-1f64).powi(k - 1) * (-2.0 * kf * kf * lambda * lambda).exp();
        sum += term;
        if term.abs() < 1e-12 {
            break;
        }
    }
    sum.clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn blocking_recovers_the_error_of_a_correlated_series() {
        // AR(1) with correlation rho: the true error of the mean is
        // sigma / sqrt(n) * sqrt((1 + rho) / (1 - rho))
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (rho, n) = (0.9, 1 << 16);
        let mut x = vec![0.0; n];
        for k in 1..n {
            let g: f64 = (0..12).map(|_| rng.random::<f64>()).sum::<f64>() - 6.0;
            x[k] = rho * x[k - 1] + g;
        }
        let b = blocked_mean(&x);
        let sigma = (1.0 / (1.0 - rho * rho)).sqrt();
        let want = sigma / (n as f64).sqrt() * ((1.0 + rho) / (1.0 - rho)).sqrt();
        assert!(b.converged);
        // the estimate itself fluctuates by ~1/sqrt(2 n_blocks) ~ 10% at the chosen level
        assert!(
            (b.stderr / want - 1.0).abs() < 0.3,
            "{} vs {want}",
            b.stderr
        );
        let naive = sigma / (n as f64).sqrt();
        assert!(b.stderr > 3.0 * naive);
    }

    #[test]
    fn ks_accepts_same_and_rejects_shifted_distributions() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let a: Vec<f64> = (0..500).map(|_| rng.random::<f64>()).collect();
        let b: Vec<f64> = (0..400).map(|_| rng.random::<f64>()).collect();
        let c: Vec<f64> = (0..400).map(|_| rng.random::<f64>() + 0.2).collect();
        assert!(ks_two_sample(&a, &b).1 > 0.01);
        assert!(ks_two_sample(&a, &c).1 < 1e-6);
    }
}
