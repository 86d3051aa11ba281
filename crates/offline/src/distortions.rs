//! Every gait's outcome in every basis environment (Sec. V-C), one
//! environment at a time, saved after each so a stopped run resumes.

use std::path::Path;

use dynamics::{DistortionData, EnvironmentLabel, Repertoire, RepertoireId};

use crate::error::{OfflineError, Result};
use crate::execution;
use crate::seeds::{Stage, derive};

/// Evaluates every gait of `repertoire` in `environments`, continuing the
/// data at `out` when it was made of the same repertoire, seed and
/// environments, and saving it there after each environment.
/// `progress(environments done, gaits done in the current one)`.
pub fn evaluate(
    repertoire: &Repertoire,
    environments: &[EnvironmentLabel],
    seed: u64,
    threads: usize,
    out: &Path,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<DistortionData> {
    let id = RepertoireId::of(repertoire);
    let fresh = DistortionData {
        repertoire: id,
        gaits: repertoire.len() as u32,
        seed,
        environments: environments.to_vec(),
        outcomes: Vec::new(),
    };
    let mut data = match dynamics::artifact::load::<DistortionData>(out) {
        Ok(old)
            if old.repertoire == id
                && old.seed == seed
                && old.environments == fresh.environments =>
        {
            old
        }
        _ => fresh,
    };
    let indices: Vec<usize> = (0..repertoire.len()).collect();
    while !data.is_complete() {
        let e = data.outcomes.len();
        let label = data.environments[e];
        progress(e, 0);
        let done = std::sync::atomic::AtomicUsize::new(0);
        let outcomes = parallel::map_ordered(
            &indices,
            threads,
            || Ok(()),
            |(), _, &g| {
                let s = derive(seed, Stage::Distortions, &[e as u64, g as u64]);
                let (outcome, _) = execution::run(&repertoire.gaits()[g], g, &label, s)?;
                progress(
                    e,
                    done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1,
                );
                Ok::<_, OfflineError>(outcome)
            },
        )?;
        data.outcomes.push(outcomes);
        dynamics::artifact::save(&data, out)?;
    }
    progress(data.environments.len(), 0);
    Ok(data)
}
