//! CMA-ES, the covariance matrix adaptation evolution strategy (Hansen,
//! "The CMA Evolution Strategy: A Tutorial", arXiv:1604.00772, 2016), in
//! its ask-and-tell form with the tutorial's default parameters (its
//! Table 1) and its reference code `purecma.py` as the model.
//!
//! Written here rather than taken from a crate because `testbed tune`
//! checkpoints every generation and resumes from the checkpoint: the whole
//! state is this plain, serialisable struct, and each generation's samples
//! are drawn from a generator seeded by (seed, generation), so a resumed
//! search continues exactly as the uninterrupted one would.

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// The strategy's state between generations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cmaes {
    /// Distribution mean m.
    pub mean: Vec<f64>,
    /// Step size σ.
    pub sigma: f64,
    /// Covariance matrix C, row-major n × n.
    pub cov: Vec<f64>,
    /// Evolution path of C, p_c.
    pub pc: Vec<f64>,
    /// Evolution path of σ, p_σ.
    pub ps: Vec<f64>,
    /// Generations told so far.
    pub generation: u64,
    /// The seed every generation's draw is derived from.
    pub seed: u64,
}

/// The tutorial's default strategy parameters for dimension `n`.
struct Params {
    lambda: usize,
    weights: Vec<f64>,
    mueff: f64,
    cc: f64,
    cs: f64,
    c1: f64,
    cmu: f64,
    damps: f64,
    chi_n: f64,
}

impl Params {
    fn of(n: usize) -> Self {
        let nf = n as f64;
        let lambda = 4 + (3.0 * nf.ln()).floor() as usize;
        let mu = lambda / 2;
        let raw: Vec<f64> = (1..=mu)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - (i as f64).ln())
            .collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mueff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let cc = (4.0 + mueff / nf) / (nf + 4.0 + 2.0 * mueff / nf);
        let cs = (mueff + 2.0) / (nf + mueff + 5.0);
        let c1 = 2.0 / ((nf + 1.3).powi(2) + mueff);
        let cmu = (1.0 - c1).min(2.0 * (mueff - 2.0 + 1.0 / mueff) / ((nf + 2.0).powi(2) + mueff));
        let damps = 1.0 + 2.0 * (((mueff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + cs;
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        Self {
            lambda,
            weights,
            mueff,
            cc,
            cs,
            c1,
            cmu,
            damps,
            chi_n,
        }
    }
}

impl Cmaes {
    /// A search from `mean` with step size `sigma` (C = I), its draws
    /// derived from `seed`.
    pub fn new(mean: Vec<f64>, sigma: f64, seed: u64) -> Self {
        let n = mean.len();
        Self {
            cov: DMatrix::<f64>::identity(n, n).as_slice().to_vec(),
            pc: vec![0.0; n],
            ps: vec![0.0; n],
            mean,
            sigma,
            generation: 0,
            seed,
        }
    }

    /// The dimension n.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// The population size λ = 4 + ⌊3 ln n⌋.
    pub fn lambda(&self) -> usize {
        Params::of(self.dim()).lambda
    }

    fn cov_matrix(&self) -> DMatrix<f64> {
        let n = self.dim();
        DMatrix::from_row_slice(n, n, &self.cov)
    }

    /// The λ candidates of the current generation, x_k = m + σ B D z_k
    /// (C = B D² Bᵀ): the same for the same state, drawn from
    /// (seed, generation).
    pub fn ask(&self) -> Vec<Vec<f64>> {
        let n = self.dim();
        let eig = SymmetricEigen::new(self.cov_matrix());
        let d = eig.eigenvalues.map(|v| v.max(0.0).sqrt());
        let bd = &eig.eigenvectors * DMatrix::from_diagonal(&d);
        let mut rng = ChaCha8Rng::seed_from_u64(
            self.seed ^ self.generation.wrapping_mul(0x9E37_79B9_7F4A_7C15),
        );
        let m = DVector::from_column_slice(&self.mean);
        (0..self.lambda())
            .map(|_| {
                let z = DVector::from_fn(n, |_, _| StandardNormal.sample(&mut rng));
                (&m + self.sigma * (&bd * z)).as_slice().to_vec()
            })
            .collect()
    }

    /// Tells the generation's candidates `xs` (from [`Cmaes::ask`]) with
    /// their costs `fs` (lower is better): the tutorial's update of m, the
    /// paths, C and σ (its eq. 41-47).
    pub fn tell(&mut self, xs: &[Vec<f64>], fs: &[f64]) {
        let n = self.dim();
        let p = Params::of(n);
        let mut order: Vec<usize> = (0..xs.len()).collect();
        order.sort_by(|&a, &b| fs[a].total_cmp(&fs[b]));
        let old = DVector::from_column_slice(&self.mean);
        let ys: Vec<DVector<f64>> = order
            .iter()
            .take(p.weights.len())
            .map(|&k| (DVector::from_column_slice(&xs[k]) - &old) / self.sigma)
            .collect();
        let y_w = ys
            .iter()
            .zip(&p.weights)
            .fold(DVector::zeros(n), |acc, (y, w)| acc + y * *w);
        let mean = &old + self.sigma * &y_w;
        // C^(-1/2) y_w, from C = B D² Bᵀ.
        let c = self.cov_matrix();
        let eig = SymmetricEigen::new(c.clone());
        let inv_d = eig.eigenvalues.map(|v| 1.0 / v.max(1e-300).sqrt());
        let inv_sqrt =
            &eig.eigenvectors * DMatrix::from_diagonal(&inv_d) * eig.eigenvectors.transpose();
        let ps = DVector::from_column_slice(&self.ps) * (1.0 - p.cs)
            + (&inv_sqrt * &y_w) * (p.cs * (2.0 - p.cs) * p.mueff).sqrt();
        let g = (self.generation + 1) as f64;
        let ps_norm = ps.norm();
        let hsig = ps_norm / (1.0 - (1.0 - p.cs).powf(2.0 * g)).sqrt() / p.chi_n
            < 1.4 + 2.0 / (n as f64 + 1.0);
        let hsig = if hsig { 1.0 } else { 0.0 };
        let pc = DVector::from_column_slice(&self.pc) * (1.0 - p.cc)
            + &y_w * (hsig * (p.cc * (2.0 - p.cc) * p.mueff).sqrt());
        let rank_mu = ys
            .iter()
            .zip(&p.weights)
            .fold(DMatrix::zeros(n, n), |acc, (y, w)| {
                acc + (y * y.transpose()) * *w
            });
        let delta = (1.0 - hsig) * p.cc * (2.0 - p.cc);
        let mut c = &c * (1.0 - p.c1 - p.cmu)
            + (&pc * pc.transpose() + &c * delta) * p.c1
            + rank_mu * p.cmu;
        // Symmetric to the last bit, as the decomposition wants it.
        c = (&c + c.transpose()) * 0.5;
        self.sigma *= ((p.cs / p.damps) * (ps_norm / p.chi_n - 1.0)).exp();
        self.mean = mean.as_slice().to_vec();
        self.ps = ps.as_slice().to_vec();
        self.pc = pc.as_slice().to_vec();
        self.cov = c.transpose().as_slice().to_vec();
        self.generation += 1;
    }
}
