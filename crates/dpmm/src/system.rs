//! The adaptation system of a clustering (Eq. 51): each cluster's size and
//! one parameter set per output. A large cluster's parameters are refitted
//! to its episodes by maximum likelihood, starting from its best prior
//! sample's kernel and GLS weights (the posterior-convergence estimate); a
//! small one keeps its most likely prior sample's.

use dynamics::{ClusterModel, GpParams};
use gp::MleConfig;

use crate::likelihood::{EpisodeData, LikelihoodTable};
use crate::observation::{self, params_of};
use crate::{Result, gp_error};

/// The clusters of `assignment` (labels 0..C): sizes and parameters.
/// `large_threshold` interactions make a cluster large. The samples' noise
/// variances were calibrated by `noise_factor` (`offline::calibration`): a
/// refit's noise is fitted with the uncalibrated sample's as its lower
/// bound and then calibrated the same way, so that a large cluster is no
/// more confident than its sample.
pub fn cluster_models(
    assignment: &[usize],
    table: &LikelihoodTable,
    episodes: &[EpisodeData],
    samples: &[Vec<GpParams>],
    large_threshold: usize,
    mle: &MleConfig,
    noise_factor: f64,
) -> Result<Vec<ClusterModel>> {
    let clusters = assignment.iter().copied().max().map_or(0, |m| m + 1);
    (0..clusters)
        .map(|j| {
            let members: Vec<usize> = (0..assignment.len())
                .filter(|&i| assignment[i] == j)
                .collect();
            let mut sum = vec![0.0; table.samples()];
            for &i in &members {
                for (s, v) in sum.iter_mut().zip(table.row(i)) {
                    *s += v;
                }
            }
            let best = (0..sum.len())
                .max_by(|&a, &b| sum[a].total_cmp(&sum[b]))
                .unwrap_or(0);
            let interactions: usize = members.iter().map(|&i| episodes[i].interactions).sum();
            let refitted = interactions >= large_threshold;
            let params = if refitted {
                (0..samples[best].len())
                    .map(|d| {
                        let data: Vec<gp::Dataset> = members
                            .iter()
                            .map(|&i| episodes[i].datasets[d].clone())
                            .collect();
                        let start = observation::model(&samples[best][d])?;
                        let weights = gp::gls_weights(&start, &data)
                            .map_err(gp_error(format!("GLS weights of cluster {j}")))?;
                        let mut start = start;
                        start.mean.weights = Some(weights);
                        let floor = samples[best][d].noise_variance / noise_factor;
                        start.noise = gp::NoiseModel::new(floor)
                            .map_err(gp_error(format!("the noise of cluster {j}")))?;
                        let mut config = mle.clone();
                        config.noise_variance_bounds.0 = floor;
                        config.noise_variance_bounds.1 = config.noise_variance_bounds.1.max(floor);
                        let fit = gp::fit_mle(&start, &data, &config)
                            .map_err(gp_error(format!("refitting cluster {j}")))?;
                        let mut params = params_of(&fit.model);
                        params.noise_variance *= noise_factor;
                        Ok(params)
                    })
                    .collect::<Result<Vec<_>>>()?
            } else {
                samples[best].clone()
            };
            Ok(ClusterModel {
                episodes: members.len() as u32,
                interactions: interactions as u32,
                refitted,
                prior_sample: best as u32,
                params,
            })
        })
        .collect()
}
