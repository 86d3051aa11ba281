//! The adaptation system of a clustering (Eq. 51): each cluster's size and
//! one parameter set per output. A large cluster's parameters are refitted
//! to its episodes by maximum likelihood, starting from its best prior
//! sample's kernel and GLS weights (the posterior-convergence estimate); a
//! small one keeps its most likely prior sample's.
//!
//! At a fleet's scale two project rules keep the refits bounded
//! ([`Refit`]): a cluster of more than [`MLE_EPISODES`] episodes fits its
//! kernel and noise on a seeded sample of that many of them and its mean
//! weights by GLS over all of them (Eq. 47: for a given kernel the weights'
//! maximum likelihood is the GLS solution, so only the kernel comes from
//! the sample); and a cluster that the previous system already refitted,
//! whose episodes have changed by at most [`KEEP_KERNEL_FRACTION`] since its
//! kernel was last fitted (the caller counts that drift across updates),
//! keeps that kernel and noise and refits only its weights; one that
//! changed by more, and is refitted on a sample, starts its fit from the
//! previous system's kernel ([`Refit::warm`]) instead of its best sample's
//! with random restarts.

use dynamics::{ClusterModel, GpParams};
use gp::MleConfig;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::likelihood::{EpisodeData, LikelihoodTable};
use crate::observation::{self, params_of};
use crate::{Result, gp_error};

/// A refit's kernel and noise come from at most this many of the cluster's
/// episodes (a project choice: 64 episodes are about 830 interactions, 13
/// times the 64 a prior sample's kernel is fitted to (Sec. V-D); Table I's
/// clusters have 5-20 episodes and a fleet's archive of a hundred episodes
/// few more, so they are refitted whole).
pub const MLE_EPISODES: usize = 64;

/// A cluster that differs from a previous system's refitted cluster by at
/// most this share of its episodes keeps that cluster's kernel and noise (a
/// project choice: at a fleet's scale an update adds a fraction of a
/// percent to a cluster; a refit from its start on 5% more data moves the
/// kernel by less than its own sampling error).
pub const KEEP_KERNEL_FRACTION: f64 = 0.05;

/// How the large clusters are refitted.
#[derive(Clone, Debug)]
pub struct Refit<'a> {
    /// The maximum-likelihood fit's settings.
    pub mle: &'a MleConfig,
    /// The factor the samples' noise variances were calibrated by
    /// (`offline::calibration`): a refit's noise is fitted with the
    /// uncalibrated sample's as its lower bound and then calibrated the
    /// same way, so that a large cluster is no more confident than its
    /// sample.
    pub noise_factor: f64,
    /// Kernel and noise from at most this many episodes.
    pub max_episodes: usize,
    /// Per cluster label, the parameters (calibrated, as systems hold
    /// them) of the previous system's cluster it continues, if the caller
    /// matched one whose kernel was refitted by episodes of which at most
    /// [`KEEP_KERNEL_FRACTION`] have joined or left since
    /// ([`keeps_kernel`]).
    pub kept: Vec<Option<Vec<GpParams>>>,
    /// Per cluster label, the parameters (calibrated) of the previous
    /// system's refitted cluster it continues, where it does not keep them
    /// (`kept`). Used only where the cluster's kernel is fitted on a sample
    /// (more than `max_episodes` episodes; a smaller one is fitted whole
    /// from its best sample, as before): its fit starts there, without
    /// restarts. A project choice: that
    /// kernel is the maximum of the likelihood of the cluster's data before
    /// the update, so it is the best known start, and the restarts exist
    /// for a start far from the maximum (a prior sample's kernel fitted to
    /// another environment's 64 interactions). Table I's clusters and a
    /// small fleet's never reach the size.
    pub warm: Vec<Option<Vec<GpParams>>>,
    /// Threads over clusters (the result does not depend on it).
    pub threads: usize,
    /// The refit's lower bound on the noise.
    pub noise_floor: RefitNoiseFloor,
}

/// The lower bound of a large cluster's refitted noise (`docs/method.md`
/// item 5).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RefitNoiseFloor {
    /// The best prior sample's uncalibrated noise, so that a large cluster
    /// is no more confident than its sample (the method's).
    #[default]
    Sample,
    /// The MLE box's lower bound: the noise fitted freely. Only for the
    /// offline evidence that decides between the two
    /// (`offline`'s `refit_floor_evidence` example).
    Box,
}

impl<'a> Refit<'a> {
    /// The warm start of cluster `j`, of `episodes` episodes: its
    /// [`Self::warm`] entry where its kernel is fitted on a sample (more
    /// than [`Self::max_episodes`]), else none (fitted whole, cold).
    pub fn warm_start(&self, j: usize, episodes: usize) -> Option<&[GpParams]> {
        self.warm
            .get(j)
            .and_then(Option::as_deref)
            .filter(|_| episodes > self.max_episodes)
    }

    /// Every large cluster refitted, whole up to [`MLE_EPISODES`].
    pub fn new(mle: &'a MleConfig, noise_factor: f64) -> Self {
        Self {
            mle,
            noise_factor,
            max_episodes: MLE_EPISODES,
            kept: Vec::new(),
            warm: Vec::new(),
            threads: 1,
            noise_floor: RefitNoiseFloor::Sample,
        }
    }
}

/// Whether a cluster of `members` episodes, `changed` of which joined or
/// left it since its kernel was last refitted, keeps that kernel: at most
/// [`KEEP_KERNEL_FRACTION`] of the cluster.
pub fn keeps_kernel(members: usize, changed: usize) -> bool {
    members > 0 && changed as f64 <= KEEP_KERNEL_FRACTION * members as f64
}

/// The clusters of `assignment` (labels 0..C): sizes and parameters.
/// `large_threshold` interactions make a cluster large.
pub fn cluster_models(
    assignment: &[usize],
    table: &LikelihoodTable,
    episodes: &[EpisodeData],
    samples: &[Vec<GpParams>],
    large_threshold: usize,
    refit: &Refit,
) -> Result<Vec<ClusterModel>> {
    let clusters = assignment.iter().copied().max().map_or(0, |m| m + 1);
    let mut members: Vec<Vec<usize>> = vec![Vec::new(); clusters];
    for (i, &c) in assignment.iter().enumerate() {
        members[c].push(i);
    }
    let labelled: Vec<(usize, Vec<usize>)> = members.into_iter().enumerate().collect();
    parallel::map_ordered(
        &labelled,
        refit.threads,
        || Ok(()),
        |(), _, (j, members)| {
            cluster_model(
                *j,
                members,
                table,
                episodes,
                samples,
                large_threshold,
                refit,
            )
        },
    )
}

fn cluster_model(
    j: usize,
    members: &[usize],
    table: &LikelihoodTable,
    episodes: &[EpisodeData],
    samples: &[Vec<GpParams>],
    large_threshold: usize,
    refit: &Refit,
) -> Result<ClusterModel> {
    let mut sum = vec![0.0; table.samples()];
    for &i in members {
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
        let kept = refit.kept.get(j).and_then(Option::as_ref);
        let warm = refit.warm_start(j, members.len());
        (0..samples[best].len())
            .map(|d| {
                let data: Vec<gp::Dataset> = members
                    .iter()
                    .map(|&i| episodes[i].datasets[d].clone())
                    .collect();
                match kept.and_then(|k| k.get(d)) {
                    Some(previous) => reweighted(j, previous, &data, refit.noise_factor),
                    None => refitted_output(
                        j,
                        &samples[best][d],
                        warm.and_then(|w| w.get(d)),
                        &data,
                        refit,
                    ),
                }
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
}

/// A previous refit's kernel and noise with the weights refitted by GLS
/// over `data` (its noise uncalibrated for the GLS, as it was fitted).
fn reweighted(
    j: usize,
    previous: &GpParams,
    data: &[gp::Dataset],
    noise_factor: f64,
) -> Result<GpParams> {
    let mut fitted = previous.clone();
    fitted.noise_variance /= noise_factor;
    let model = observation::model(&fitted)?;
    fitted.weights =
        gp::gls_weights(&model, data).map_err(gp_error(format!("GLS weights of cluster {j}")))?;
    fitted.noise_variance = previous.noise_variance;
    Ok(fitted)
}

/// One output's refit (Eq. 46-47, then MLE) on its fit sample: from its
/// best sample `start` (its GLS weights on the sample, the noise at the
/// floor, with the configured restarts), or from `warm` (a previous refit's
/// calibrated parameters, [`Refit::warm_start`]; no restarts). Either way the noise is at least the sample's
/// uncalibrated noise and the weights are then GLS over all of `data`.
fn refitted_output(
    j: usize,
    start: &GpParams,
    warm: Option<&GpParams>,
    data: &[gp::Dataset],
    refit: &Refit,
) -> Result<GpParams> {
    // The fit starts at the sample's uncalibrated noise; with the sample's
    // floor that is also the bound.
    let sample_noise = start.noise_variance / refit.noise_factor;
    let floor = match refit.noise_floor {
        RefitNoiseFloor::Sample => sample_noise,
        RefitNoiseFloor::Box => refit.mle.noise_variance_bounds.0.min(sample_noise),
    };
    // The kernel's fit on a seeded sample of a very large cluster.
    let fit_on = fit_sample(j, data, refit);
    let mut config = refit.mle.clone();
    config.noise_variance_bounds.0 = floor;
    config.noise_variance_bounds.1 = config.noise_variance_bounds.1.max(floor);
    let model = match warm {
        Some(previous) => {
            let mut from = previous.clone();
            from.noise_variance = (from.noise_variance / refit.noise_factor).max(floor);
            config.restarts = 0;
            observation::model(&from)?
        }
        None => {
            let mut model = observation::model(start)?;
            let weights = gp::gls_weights(&model, &fit_on)
                .map_err(gp_error(format!("GLS weights of cluster {j}")))?;
            model.mean.weights = Some(weights);
            model.noise = gp::NoiseModel::new(sample_noise)
                .map_err(gp_error(format!("the noise of cluster {j}")))?;
            model
        }
    };
    let fit = gp::fit_mle(&model, &fit_on, &config)
        .map_err(gp_error(format!("refitting cluster {j}")))?;
    let mut params = params_of(&fit.model);
    if fit_on.len() < data.len() {
        // The weights' maximum likelihood given the kernel: GLS over all.
        params.weights = gp::gls_weights(&fit.model, data)
            .map_err(gp_error(format!("GLS weights of cluster {j}")))?;
    }
    params.noise_variance *= refit.noise_factor;
    Ok(params)
}

/// One output of cluster `j` refitted cold from its best prior sample
/// `start` (calibrated, as samples are stored) on its episodes' `data`, as
/// [`cluster_models`] refits a large cluster that continues no previous
/// one: the parameters, calibrated.
pub fn refit_output(
    j: usize,
    start: &GpParams,
    data: &[gp::Dataset],
    refit: &Refit,
) -> Result<GpParams> {
    refitted_output(j, start, None, data, refit)
}

/// The log marginal likelihood, summed over the seeded sample of `data` that
/// cluster `j`'s kernel is fitted on, under `params` (calibrated, as systems
/// hold them): the objective a refit maximises, to compare two refits; and
/// the sample's interactions.
pub fn refit_objective(
    j: usize,
    params: &GpParams,
    data: &[gp::Dataset],
    refit: &Refit,
) -> Result<(f64, usize)> {
    let mut uncalibrated = params.clone();
    uncalibrated.noise_variance /= refit.noise_factor;
    let model = observation::model(&uncalibrated)?;
    let sample = fit_sample(j, data, refit);
    let objective = sample
        .iter()
        .map(|d| {
            model
                .log_marginal_likelihood(d)
                .map_err(gp_error(format!("the likelihood of cluster {j}")))
        })
        .sum::<Result<f64>>()?;
    Ok((objective, sample.iter().map(gp::Dataset::len).sum()))
}

/// The seeded sample of `data` a large cluster's kernel is fitted on.
fn fit_sample(j: usize, data: &[gp::Dataset], refit: &Refit) -> Vec<gp::Dataset> {
    if data.len() > refit.max_episodes {
        let mut rng = ChaCha8Rng::seed_from_u64(refit.mle.seed ^ j as u64);
        let mut pick =
            rand::seq::index::sample(&mut rng, data.len(), refit.max_episodes).into_vec();
        pick.sort_unstable();
        pick.into_iter().map(|k| data[k].clone()).collect()
    } else {
        data.to_vec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_cluster_keeps_its_kernel_only_while_it_changed_by_at_most_five_percent() {
        // 20 joined and 20 left of 1000: 4%.
        assert!(keeps_kernel(1000, 40));
        // 30 and 30: 6%.
        assert!(!keeps_kernel(1000, 60));
        // Grown by 50 of 1050.
        assert!(keeps_kernel(1050, 50));
        assert!(!keeps_kernel(0, 0));
    }
}
