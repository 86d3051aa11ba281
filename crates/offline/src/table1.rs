//! The paper's clustering data set (Sec. V-D, Table I): episodes from four
//! environments, each interaction a random gait of the kept repertoire,
//! labelled with the environment that produced them (for evaluation only).

use dynamics::{
    EnvironmentLabel, Episode, EpisodeId, EpisodeInteraction, Repertoire, RepertoireId,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub use dynamics::table1::{FIRST_ROBOT, ScenarioEnvironment, TABLE_I, UNSEEN};

use crate::error::{OfflineError, Result};
use crate::execution;
use crate::seeds::{Stage, derive};

/// Table I's "+-0.01": each episode's friction and torque are drawn
/// uniformly within this of the nominal values.
pub const PARAMETER_SPREAD: f64 = 0.01;
/// Sec. V-D: "the length of each episode randomly fluctuates from 6 to 20"
/// (uniform, both ends included).
pub const EPISODE_LENGTHS: std::ops::RangeInclusive<usize> = 6..=20;

/// A generated episode and the environment that produced it.
#[derive(Clone, Debug, PartialEq)]
pub struct LabelledEpisode {
    /// The episode, as a robot would upload it.
    pub episode: Episode,
    /// Its environment's name in Table I.
    pub label: String,
    /// Its exact environment.
    pub environment: EnvironmentLabel,
}

/// Table I's episodes over `kept` (with baselines), seeded, executed on
/// `threads` threads; `progress(interactions done)`.
pub fn generate(
    kept: &Repertoire,
    environments: &[ScenarioEnvironment],
    seed: u64,
    threads: usize,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<LabelledEpisode>> {
    let longest = environments
        .iter()
        .map(|e| e.length.unwrap_or(*EPISODE_LENGTHS.end()))
        .max()
        .unwrap_or(0);
    if kept.len() < longest {
        return Err(OfflineError::Invalid(format!(
            "the repertoire has {} gaits; an episode draws up to {longest} distinct ones",
            kept.len(),
        )));
    }
    // Plan every episode: its environment, length and gaits.
    struct Plan {
        env: usize,
        stream: u64,
        sequence: u64,
        label: EnvironmentLabel,
        gaits: Vec<usize>,
    }
    let mut plans = Vec::new();
    for (k, e) in environments.iter().enumerate() {
        // Each environment's stream follows from its robot id, so an
        // environment drawn alone (Fig. 17's) gives what it gives in a list.
        let stream = u64::MAX - u64::from(e.robot.saturating_sub(FIRST_ROBOT));
        for n in 0..e.episodes {
            let mut rng = ChaCha8Rng::seed_from_u64(derive(
                seed,
                Stage::PriorEnvironments,
                &[stream, n as u64],
            ));
            let jitter =
                |rng: &mut ChaCha8Rng| rng.random_range(-PARAMETER_SPREAD..=PARAMETER_SPREAD);
            let label = EnvironmentLabel {
                damaged_leg: e.nominal.damaged_leg,
                friction: e.nominal.friction + jitter(&mut rng),
                torque_scale: e.nominal.torque_scale + jitter(&mut rng),
            };
            let length = e
                .length
                .unwrap_or_else(|| rng.random_range(EPISODE_LENGTHS));
            let gaits = rand::seq::index::sample(&mut rng, kept.len(), length).into_vec();
            plans.push(Plan {
                env: k,
                stream,
                sequence: n as u64,
                label,
                gaits,
            });
        }
    }
    let jobs: Vec<(usize, usize)> = plans
        .iter()
        .enumerate()
        .flat_map(|(p, plan)| (0..plan.gaits.len()).map(move |k| (p, k)))
        .collect();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let runs = parallel::map_ordered(
        &jobs,
        threads,
        || Ok(()),
        |(), _, &(p, k)| {
            let plan = &plans[p];
            let g = plan.gaits[k];
            let s = derive(
                seed,
                Stage::PriorExecutions,
                &[plan.stream, plan.sequence, k as u64],
            );
            let (o, _, yaw) = execution::run_with_yaw(&kept.gaits()[g], g, &plan.label, s)?;
            progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
            Ok::<_, OfflineError>(EpisodeInteraction {
                gait: g as u32,
                displacement: o.displacement,
                yaw_change: yaw,
                arc: o.arc,
                collided: false,
            })
        },
    )?;
    let repertoire = RepertoireId::of(kept);
    let mut runs = runs.into_iter();
    Ok(plans
        .iter()
        .map(|plan| {
            let robot = environments[plan.env].robot;
            LabelledEpisode {
                episode: Episode {
                    id: EpisodeId::new(robot, seed as u32, plan.sequence),
                    robot,
                    repertoire,
                    // Fixed times, so the same seed gives the same bytes.
                    recorded_at_ms: 1_000
                        * (u64::from(robot.saturating_sub(FIRST_ROBOT)) * 1_000
                            + plan.sequence
                            + 1),
                    interactions: runs.by_ref().take(plan.gaits.len()).collect(),
                },
                label: environments[plan.env].name.to_string(),
                environment: plan.label,
            }
        })
        .collect())
}
