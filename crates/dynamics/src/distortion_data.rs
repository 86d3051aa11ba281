//! Every gait's outcome in every basis environment (Sec. V-C): the raw
//! material of the distortion basis, stored so the basis can be recomputed
//! (another size, another filter) without simulating again.

use serde::{Deserialize, Serialize};

use crate::arc::ArcParams;
use crate::artifact::{Artifact, ArtifactKind};
use crate::environment::EnvironmentLabel;
use crate::episode::RepertoireId;

/// One execution's outcome in both representations.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// Final displacement (dx, dy) in the start frame, metres.
    pub displacement: [f64; 2],
    /// The arc fitted to the trajectory (Eq. 32-35).
    pub arc: ArcParams,
}

impl Outcome {
    fn check(&self) -> Result<(), String> {
        let values = [
            self.displacement[0],
            self.displacement[1],
            self.arc.v,
            self.arc.omega,
            self.arc.phi,
        ];
        if values.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(format!("non-finite outcome {self:?}"))
        }
    }
}

/// The outcomes of every gait of one repertoire in a list of environments.
/// Environments are filled in order; a run that stopped keeps the ones it
/// finished (`outcomes.len()` of them) and resumes with the next.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DistortionData {
    /// The repertoire evaluated (with its baselines).
    pub repertoire: RepertoireId,
    /// Gaits in that repertoire.
    pub gaits: u32,
    /// Seed of the environments and of the executions.
    pub seed: u64,
    /// The basis environments, in evaluation order.
    pub environments: Vec<EnvironmentLabel>,
    /// `outcomes[e][i]`: gait `i` in environment `e`, for the environments
    /// finished so far.
    pub outcomes: Vec<Vec<Outcome>>,
}

impl DistortionData {
    /// Whether every environment has been evaluated.
    pub fn is_complete(&self) -> bool {
        self.outcomes.len() == self.environments.len()
    }
}

impl Artifact for DistortionData {
    const KIND: ArtifactKind = ArtifactKind::DistortionData;
    /// Version 1: the fields of [`DistortionData`] in order.
    const FORMAT_VERSION: u32 = 1;

    fn validate(&self) -> Result<(), String> {
        if self.outcomes.len() > self.environments.len() {
            return Err(format!(
                "{} outcome sets for {} environments",
                self.outcomes.len(),
                self.environments.len()
            ));
        }
        for (e, set) in self.outcomes.iter().enumerate() {
            if set.len() != self.gaits as usize {
                return Err(format!(
                    "environment {e} has {} outcomes for {} gaits",
                    set.len(),
                    self.gaits
                ));
            }
            for (i, o) in set.iter().enumerate() {
                o.check()
                    .map_err(|r| format!("environment {e}, gait {i}: {r}"))?;
            }
        }
        Ok(())
    }
}
