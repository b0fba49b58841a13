//! Encoder model: optional seeded Gaussian noise and quantisation.

use crate::scenario::SensorConfig;
use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Turns true angles into measured ones. ChaCha8 is reproducible across
/// platforms and rand versions for a given seed.
#[derive(Debug, Clone)]
pub struct SensorModel {
    config: SensorConfig,
    rng: ChaCha8Rng,
}

impl SensorModel {
    /// A sensor with its generator seeded from `config.seed`.
    pub fn new(config: SensorConfig) -> Self {
        Self {
            config,
            rng: ChaCha8Rng::seed_from_u64(config.seed),
        }
    }

    /// The measured angles for true angles `theta`, rad.
    pub fn measure(&mut self, theta: &Vector2<f64>) -> Vector2<f64> {
        let mut m = *theta;
        for i in 0..2 {
            if self.config.noise_std[i] > 0.0 {
                let n: f64 = StandardNormal.sample(&mut self.rng);
                m[i] += self.config.noise_std[i] * n;
            }
        }
        if self.config.counts_per_rev > 0 {
            let q = std::f64::consts::TAU / self.config.counts_per_rev as f64;
            m = m.map(|x| (x / q).round() * q);
        }
        m
    }
}
