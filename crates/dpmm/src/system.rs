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
/// `large_threshold` interactions make a cluster large.
pub fn cluster_models(
    assignment: &[usize],
    table: &LikelihoodTable,
    episodes: &[EpisodeData],
    samples: &[Vec<GpParams>],
    large_threshold: usize,
    mle: &MleConfig,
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
                        let fit = gp::fit_mle(&start, &data, mle)
                            .map_err(gp_error(format!("refitting cluster {j}")))?;
                        Ok(params_of(&fit.model))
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
