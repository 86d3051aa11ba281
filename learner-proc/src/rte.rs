//! Reset-free Trial-and-Error's transformation model (Sec. III-A, V-E).

use dynamics::Repertoire;
use gp::{Kernel, KernelKind, MeanFunction, NoiseModel, OnlineConfig, OnlineGp, Points};

use crate::{Interaction, LearnError, Learner, PredictionTable, check_observation};

/// Sec. V-E: "we used Matern 1/2 with prior variance set to 4".
pub const RTE_SIGNAL_VARIANCE: f64 = 4.0;
/// Length scale in the input space, the gaits' simulated (x, y) displacement,
/// metres. The paper gives neither it nor the noise; both are chosen by a
/// rule that does not look at the maze: the largest log evidence
/// ([`RteConfig::log_evidence`]) of the prior environments' interactions
/// (128 environments x 64 interactions of the paper preset on the quick
/// repertoire; `learner-proc/examples/rte_evidence.rs`), over length scales
/// 0.25-32 m and noise variances 0.003-1 m^2: 16 m and 0.2 m^2 (log evidence
/// -17071, against -24095 at the values used before, 1 m and 0.01 m^2). So
/// long a length scale (the repertoire spans about 9 m) says a damage or
/// payload shifts every gait's outcome alike, far more than it varies
/// between neighbouring gaits.
pub const RTE_LENGTH_SCALE: f64 = 16.0;
/// Observation noise variance, m^2: see [`RTE_LENGTH_SCALE`] for the rule.
/// 0.2 m^2 is a standard deviation of 0.45 m, the order of the gaits'
/// measured execution scatter (end-point spreads of 0.03-1.2 m).
pub const RTE_NOISE_VARIANCE: f64 = 0.2;
/// Interactions one episode may hold by default.
pub const DEFAULT_CAPACITY: usize = 1024;

/// RTE's hyperparameters, the paper's and this crate's defaults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RteConfig {
    /// Kernel signal variance.
    pub signal_variance: f64,
    /// Kernel length scale, metres of simulated displacement.
    pub length_scale: f64,
    /// Observation noise variance.
    pub noise_variance: f64,
    /// Maximum interactions per episode.
    pub capacity: usize,
}

impl Default for RteConfig {
    fn default() -> Self {
        Self {
            signal_variance: RTE_SIGNAL_VARIANCE,
            length_scale: RTE_LENGTH_SCALE,
            noise_variance: RTE_NOISE_VARIANCE,
            capacity: DEFAULT_CAPACITY,
        }
    }
}

/// RTE: two GPs (dx, dy) sharing one Matern 1/2 kernel over the gaits'
/// simulated displacements (their deployment baselines), prior mean the
/// baseline outcome of each gait.
///
/// The path turn of the table is not part of RTE's model: an executed gait's
/// turn becomes the one last observed (so a planner does not repeat a gait
/// whose real path it has seen hit a wall), the others keep the simulated turn.
#[derive(Debug)]
pub struct RteLearner {
    gp: OnlineGp,
    table: PredictionTable,
    simulated_turn: Vec<f64>,
}

impl RteConfig {
    /// RTE's kernel: Matern 1/2 over the 2-D simulated displacement.
    fn kernel(&self) -> Result<Kernel, gp::GpError> {
        Kernel::isotropic(
            KernelKind::Matern12,
            2,
            self.length_scale,
            self.signal_variance,
        )
    }

    /// The log evidence of RTE's model with this configuration for groups
    /// of interactions, each one environment's `(gait, observed
    /// displacement)` over gaits of `baselines`: the sum over groups and
    /// both outputs of the log marginal likelihood of the displacements
    /// under RTE's prior (mean the gait's baseline, Matern 1/2 over the
    /// baselines' displacements). A rule for RTE's length scale and noise
    /// that does not look at the maze: the marginal likelihood is the
    /// product of each interaction's predictive density given the earlier
    /// ones, RTE's own use, in environments of the kind it meets (the prior
    /// environments'); `learner-proc/examples/rte_evidence.rs` evaluates it.
    pub fn log_evidence(
        &self,
        baselines: &[dynamics::Baseline],
        groups: &[Vec<(usize, [f64; 2])>],
    ) -> Result<f64, LearnError> {
        let model = gp::GpModel::new(
            self.kernel()?,
            MeanFunction::zero(),
            NoiseModel::new(self.noise_variance)?,
        )?;
        let mut total = 0.0;
        for group in groups.iter().filter(|g| !g.is_empty()) {
            if let Some(&(g, _)) = group.iter().find(|(g, _)| *g >= baselines.len()) {
                return Err(LearnError::UnknownGait {
                    gait: g,
                    gaits: baselines.len(),
                });
            }
            let rows: Vec<[f64; 2]> = group
                .iter()
                .map(|(g, _)| baselines[*g].displacement)
                .collect();
            for d in 0..2 {
                let targets = group
                    .iter()
                    .map(|(g, y)| y[d] - baselines[*g].displacement[d])
                    .collect();
                let data = gp::Dataset::new(Points::from_rows(&rows)?, targets)?;
                total += model.log_marginal_likelihood(&data)?;
            }
        }
        Ok(total)
    }
}

impl RteLearner {
    /// RTE over `repertoire`.
    pub fn new(repertoire: &Repertoire, config: RteConfig) -> Result<Self, LearnError> {
        if repertoire.is_empty() {
            return Err(LearnError::Repertoire("it has no gaits".into()));
        }
        let prior = PredictionTable {
            model_variance: true,
            ..PredictionTable::from_repertoire(repertoire)?
        };
        let candidates = Points::from_rows(&prior.mean)?;
        let column = |d: usize| prior.mean.iter().map(|m| m[d]).collect::<Vec<_>>();
        let online = OnlineConfig::shared(
            config.kernel()?,
            NoiseModel::new(config.noise_variance)?,
            vec![
                MeanFunction::table(column(0)),
                MeanFunction::table(column(1)),
            ],
            config.capacity,
        );
        let gp = OnlineGp::new(online, candidates)?;
        let mut learner = Self {
            gp,
            simulated_turn: prior.turn.clone(),
            table: prior,
        };
        learner.refresh()?;
        Ok(learner)
    }

    /// The running log marginal likelihood of the observed (dx, dy), summed
    /// over both outputs (0 before any interaction): the new-situation term
    /// of the mixture (Eq. 53).
    pub fn log_marginal_likelihood(&self) -> f64 {
        self.gp.total_log_marginal_likelihood()
    }

    fn refresh(&mut self) -> Result<(), LearnError> {
        let (mx, my, var) = (self.gp.mean(0)?, self.gp.mean(1)?, self.gp.variance());
        for (i, entry) in self.table.mean.iter_mut().enumerate() {
            *entry = [mx[i], my[i]];
        }
        for (entry, &v) in self.table.variance.iter_mut().zip(var) {
            *entry = [v, v];
        }
        Ok(())
    }
}

impl Learner for RteLearner {
    fn name(&self) -> &'static str {
        "rte"
    }

    fn reset(&mut self) {
        self.gp.reset();
        self.table.turn.clone_from(&self.simulated_turn);
        self.refresh()
            .expect("the GP was built with two outputs, so both means exist");
    }

    fn observe(&mut self, interaction: &Interaction) -> Result<(), LearnError> {
        check_observation(interaction, self.table.len())?;
        if self.gp.len() == self.gp.capacity() {
            return Err(LearnError::Full(self.gp.capacity()));
        }
        self.gp
            .observe(interaction.gait, &interaction.displacement)?;
        self.table.turn[interaction.gait] = interaction.turn;
        self.refresh()
    }

    fn predictions(&self) -> &PredictionTable {
        &self.table
    }

    fn observations(&self) -> usize {
        self.gp.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dynamics::{ArcParams, Gait, Grid};

    /// A repertoire of gaits on a line of simulated outcomes.
    fn line_repertoire(n: u16) -> Repertoire {
        let grid = Grid::default();
        let gaits = (0..n)
            .map(|i| {
                let displacement = [-4.0 + 0.3 * f64::from(i), 0.5];
                Gait {
                    genes: [0.5; 24],
                    cell: grid.cell_of(displacement).unwrap(),
                    fitness: 1.0,
                    displacement,
                    yaw_change: 0.0,
                    arc: ArcParams {
                        v: 0.5,
                        omega: 0.01,
                        phi: 0.0,
                    },
                    arc_fit_loss: 0.0,
                    lifespan_steps: 400,
                    electrical_cost: 1.0,
                    baseline: Some(dynamics::Baseline::single(
                        displacement,
                        ArcParams::new(0.5, 0.01, 0.0),
                        0.0,
                    )),
                }
            })
            .collect();
        Repertoire::new(grid, gaits).unwrap()
    }

    #[test]
    fn an_observed_gait_moves_toward_its_outcome_and_its_neighbours_follow() {
        let repertoire = line_repertoire(20);
        // A short length scale and little noise, so locality shows (the
        // defaults' 16 m moves every gait of this line alike).
        let config = RteConfig {
            length_scale: 1.0,
            noise_variance: 0.01,
            ..RteConfig::default()
        };
        let mut rte = RteLearner::new(&repertoire, config).unwrap();
        let prior = rte.predictions().clone();
        let observed = [prior.mean[10][0] * 0.5, prior.mean[10][1] - 1.0];
        rte.observe(&Interaction {
            turn: 0.7,
            ..Interaction::displacement_only(10, observed)
        })
        .unwrap();
        let after = rte.predictions();
        let err = |p: [f64; 2]| (p[0] - observed[0]).hypot(p[1] - observed[1]);
        assert!(err(after.mean[10]) < 0.2 * err(prior.mean[10]));
        assert!(after.variance[10][0] < 0.1 * prior.variance[10][0]);
        // A neighbour in simulated outcome shifts the same way, a far gait barely.
        let shift = |i: usize| after.mean[i][1] - prior.mean[i][1];
        assert!(shift(11) < -0.5 && shift(11) > -1.0);
        assert!(shift(0).abs() < 0.05);
        assert_eq!(rte.observations(), 1);
        assert_eq!(after.turn[10], 0.7);
        assert_eq!(after.turn[11], prior.turn[11]);
        rte.reset();
        assert_eq!(rte.predictions(), &prior);
        assert_eq!(prior.variance[3], [RTE_SIGNAL_VARIANCE; 2]);
        // The variances are the model's (a risk planner plans with them);
        // the repertoire's own table has none.
        assert!(prior.model_variance);
        let none = crate::Model::None
            .learner_with_rte(&repertoire, None, config)
            .unwrap();
        assert!(!none.predictions().model_variance);
    }

    #[test]
    fn bad_observations_are_refused_and_change_nothing() {
        let repertoire = line_repertoire(5);
        let mut rte = RteLearner::new(&repertoire, RteConfig::default()).unwrap();
        let before = rte.predictions().clone();
        assert!(matches!(
            rte.observe(&Interaction::displacement_only(5, [0.0, 0.0])),
            Err(LearnError::UnknownGait { gait: 5, gaits: 5 })
        ));
        assert!(matches!(
            rte.observe(&Interaction::displacement_only(1, [f64::NAN, 0.0])),
            Err(LearnError::NotFinite(..))
        ));
        let nan_turn = Interaction {
            turn: f64::NAN,
            ..Interaction::displacement_only(1, [0.0, 0.0])
        };
        assert!(rte.observe(&nan_turn).is_err());
        assert_eq!(rte.predictions(), &before);
        let mut small = RteLearner::new(
            &repertoire,
            RteConfig {
                capacity: 2,
                ..RteConfig::default()
            },
        )
        .unwrap();
        small
            .observe(&Interaction::displacement_only(0, [0.0, 0.0]))
            .unwrap();
        small
            .observe(&Interaction::displacement_only(0, [0.1, 0.0]))
            .unwrap();
        assert!(matches!(
            small.observe(&Interaction::displacement_only(0, [0.0, 0.0])),
            Err(LearnError::Full(2))
        ));
    }

    #[test]
    fn no_learning_always_predicts_the_simulation() {
        let repertoire = line_repertoire(5);
        let mut none = crate::NoLearning::new(&repertoire).unwrap();
        let before = none.predictions().clone();
        none.observe(&Interaction::displacement_only(2, [3.0, 3.0]))
            .unwrap();
        assert_eq!(none.predictions(), &before);
        assert_eq!(
            Some(before.mean[2]),
            repertoire.gaits()[2].baseline.map(|b| b.displacement)
        );
        assert!(
            none.observe(&Interaction::displacement_only(9, [0.0, 0.0]))
                .is_err()
        );
    }

    #[test]
    fn the_evidence_prefers_the_length_scale_the_data_have() {
        let repertoire = line_repertoire(20);
        let baselines = repertoire.baselines().unwrap();
        let at = |l: f64, groups: &[Vec<(usize, [f64; 2])>]| {
            RteConfig {
                length_scale: l,
                noise_variance: 0.01,
                ..RteConfig::default()
            }
            .log_evidence(&baselines, groups)
            .unwrap()
        };
        // Each environment shifts every gait alike: a long length scale.
        let shifted: Vec<Vec<(usize, [f64; 2])>> = [0.8, -1.1, 0.4]
            .iter()
            .map(|&c| {
                (0..20)
                    .step_by(3)
                    .map(|g| {
                        let b = baselines[g].displacement;
                        (g, [b[0] + c, b[1] - c])
                    })
                    .collect()
            })
            .collect();
        assert!(at(16.0, &shifted) > at(0.5, &shifted));
        // Neighbours that disagree (alternating signs): a short one.
        let alternating: Vec<Vec<(usize, [f64; 2])>> = vec![
            (0..20)
                .map(|g| {
                    let b = baselines[g].displacement;
                    let c = if g % 2 == 0 { 1.0 } else { -1.0 };
                    (g, [b[0] + c, b[1]])
                })
                .collect(),
        ];
        assert!(at(0.1, &alternating) > at(16.0, &alternating));
        // A gait outside the repertoire is an error, not a panic.
        assert!(
            RteConfig::default()
                .log_evidence(&baselines, &[vec![(99, [0.0, 0.0])]])
                .is_err()
        );
    }
}
