//! How well a learner's variances say how wrong its means are, measured on
//! the prior environments (offline data, never a scenario), and the one
//! factor that makes them say it ([`VarianceCalibration`]); a learner whose
//! table carries its variances times that factor ([`ScaledVariance`]).
//!
//! Why: the risk planner (`planner-proc`, issue 30) prices each gait by the
//! table's variances, so their scale is part of its objective. RTE's are
//! the paper's prior variance (4 m^2, Sec. V-E) until it has learned: a
//! scale no data chose. The rule: the learner adapts through each prior
//! environment's interactions as through an episode; before each one, its
//! table predicts the executed gait's (dx, dy) with variance `v`; the
//! factor `c` is the one under which the squared errors `r^2` have the
//! variance the model then claims, `c v + s^2`, on average:
//! `mean(r^2 / (c v + s^2)) = 1`, with `s^2` the gait's execution scatter
//! in the default environment (its baseline's spread, the part of the
//! error no model can remove). The means are not touched.

use dynamics::{Baseline, PriorInteraction};

use crate::{Interaction, LearnError, Learner, Model, PredictionTable};

/// The risk planner's factor on each model's variances (`docs/method.md`
/// item 20), chosen on a validation maze in held-out prior environments by
/// a rule stated before the run: the fewest collisions among the factors
/// that keep the mean planner's steps (within 5%) and reached. dpmm-xy x2;
/// for rte no factor met the constraints, so it keeps x1 (item 15 as it
/// is); dpmm-arc was not tested and keeps x1. Applied to the risk
/// planner's learners, in process (`experiments::table2`) and live (the
/// supervisor's `--variance-scale` to `learner-proc`).
pub const RISK_VARIANCE_FACTORS: [(Model, f64); 1] = [(Model::DpmmXy, 2.0)];

/// `model`'s factor in [`RISK_VARIANCE_FACTORS`] (1 if it has none).
pub fn risk_variance_factor(model: Model) -> f64 {
    RISK_VARIANCE_FACTORS
        .iter()
        .find(|(m, _)| *m == model)
        .map_or(1.0, |&(_, f)| f)
}

/// `learner` with its variances times `scale` ([`ScaledVariance`]), or
/// as it is for a scale of 1.
pub fn with_variance_scale(
    learner: Box<dyn Learner + Send>,
    scale: f64,
) -> Result<Box<dyn Learner + Send>, LearnError> {
    if scale == 1.0 {
        return Ok(learner);
    }
    Ok(Box::new(ScaledVariance::new(learner, scale)?))
}

/// The factor's search range: ten orders of magnitude either way.
const SCALE_RANGE: (f64, f64) = (1e-10, 1e10);
/// Bisection steps on log c (the range's width / 2^200: exact in f64).
const BISECTION_STEPS: usize = 200;

/// What the calibration measured.
#[derive(Clone, Debug, PartialEq)]
pub struct VarianceCalibration {
    /// The factor `c`: `mean(r^2 / (c v + s^2)) = 1`, within
    /// [`SCALE_RANGE`].
    pub scale: f64,
    /// Predictions compared (interactions x 2 outputs).
    pub residuals: usize,
    /// `mean(r^2 / (v + s^2))` before calibration: 1 for a calibrated
    /// model, above 1 for an overconfident one, below for a timid one.
    pub uncalibrated: f64,
    /// Per step of an episode (0: before the first interaction): the mean
    /// squared error and the mean model variance there (m^2), the shape the
    /// single factor summarises.
    pub per_step: Vec<StepResiduals>,
}

/// The residuals at one step of the episodes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepResiduals {
    /// Predictions compared.
    pub count: usize,
    /// Mean `r^2`, m^2.
    pub squared_error: f64,
    /// Mean model variance `v`, m^2.
    pub variance: f64,
    /// Mean execution scatter `s^2`, m^2.
    pub noise: f64,
}

/// One prediction's residual: `r^2`, `v`, `s^2`.
type Residual = (f64, f64, f64);

/// Calibrates the learner `learner` on `episodes`, each the interactions
/// of one prior environment (`PriorSample::interactions`) in their stored
/// order (the learner is reset before each); `baselines` give each gait's
/// execution scatter. An error if the learner refuses an interaction, or
/// if no prediction could be compared.
pub fn calibrate<'a>(
    learner: &mut dyn Learner,
    episodes: impl IntoIterator<Item = &'a [PriorInteraction]>,
    baselines: &[Baseline],
) -> Result<VarianceCalibration, LearnError> {
    let mut residuals: Vec<Residual> = Vec::new();
    let mut per_step: Vec<StepResiduals> = Vec::new();
    for episode in episodes {
        learner.reset();
        for (step, x) in episode.iter().enumerate() {
            let gait = x.gait as usize;
            let baseline = baselines.get(gait).ok_or(LearnError::UnknownGait {
                gait,
                gaits: baselines.len(),
            })?;
            let table = learner.predictions();
            if !table.model_variance {
                return Err(LearnError::Repertoire(format!(
                    "{} has no model variance to calibrate",
                    learner.name()
                )));
            }
            if per_step.len() <= step {
                per_step.resize(step + 1, StepResiduals::default());
            }
            for d in 0..2 {
                let r = x.displacement[d] - table.mean[gait][d];
                let one = (r * r, table.variance[gait][d], baseline.spread[d].powi(2));
                residuals.push(one);
                per_step[step].add(one);
            }
            learner.observe(&Interaction::with_arc(gait, x.displacement, x.arc))?;
        }
    }
    if residuals.is_empty() {
        return Err(LearnError::Repertoire(
            "no prior interaction to calibrate the variances on".into(),
        ));
    }
    for s in &mut per_step {
        s.finish();
    }
    if let Some(&(r2, v, s2)) = residuals
        .iter()
        .find(|(r2, v, s2)| !(r2.is_finite() && v.is_finite() && s2.is_finite()))
    {
        return Err(LearnError::Repertoire(format!(
            "{}: a residual is not finite (r^2 {r2}, v {v}, s^2 {s2})",
            learner.name()
        )));
    }
    if residuals
        .iter()
        .any(|&(r2, v, s2)| v + s2 <= 0.0 && r2 > 0.0)
    {
        return Err(LearnError::Repertoire(format!(
            "{}: a prediction with no variance and no scatter missed: no factor explains it",
            learner.name()
        )));
    }
    let scale = solve_scale(&residuals).ok_or_else(|| {
        LearnError::Repertoire(format!(
            "{}: the factor is outside {:e}..{:e} (mean r^2 / (v + s^2) {:.3e})",
            learner.name(),
            SCALE_RANGE.0,
            SCALE_RANGE.1,
            mean_standardised(&residuals, 1.0)
        ))
    })?;
    Ok(VarianceCalibration {
        scale,
        residuals: residuals.len(),
        uncalibrated: mean_standardised(&residuals, 1.0),
        per_step,
    })
}

impl Default for StepResiduals {
    fn default() -> Self {
        Self {
            count: 0,
            squared_error: 0.0,
            variance: 0.0,
            noise: 0.0,
        }
    }
}

impl StepResiduals {
    fn add(&mut self, (r2, v, s2): Residual) {
        self.count += 1;
        self.squared_error += r2;
        self.variance += v;
        self.noise += s2;
    }

    fn finish(&mut self) {
        let n = self.count.max(1) as f64;
        self.squared_error /= n;
        self.variance /= n;
        self.noise /= n;
    }
}

/// `mean(r^2 / (c v + s^2))`; a residual with `c v + s^2 = 0` counts 0
/// (the caller has refused those that missed: `r^2 > 0`).
fn mean_standardised(residuals: &[Residual], c: f64) -> f64 {
    residuals
        .iter()
        .map(|&(r2, v, s2)| {
            let d = c * v + s2;
            if d > 0.0 { r2 / d } else { 0.0 }
        })
        .sum::<f64>()
        / residuals.len() as f64
}

/// The `c` of `mean(r^2 / (c v + s^2)) = 1`, by bisection on log c: the
/// mean falls as c grows, so the root is unique where it exists; `None`
/// where it is outside [`SCALE_RANGE`] (the scatter alone explains the
/// errors, or no variance could).
fn solve_scale(residuals: &[Residual]) -> Option<f64> {
    if mean_standardised(residuals, SCALE_RANGE.0) <= 1.0
        || mean_standardised(residuals, SCALE_RANGE.1) >= 1.0
    {
        return None;
    }
    let (mut lo, mut hi) = (SCALE_RANGE.0.ln(), SCALE_RANGE.1.ln());
    for _ in 0..BISECTION_STEPS {
        let mid = 0.5 * (lo + hi);
        if mean_standardised(residuals, mid.exp()) > 1.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some((0.5 * (lo + hi)).exp())
}

/// A learner whose table's variances are its inner learner's times a
/// calibrated factor ([`calibrate`]); its means, turns and weights are the
/// inner learner's.
pub struct ScaledVariance {
    inner: Box<dyn Learner + Send>,
    scale: f64,
    table: PredictionTable,
}

impl std::fmt::Debug for ScaledVariance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ScaledVariance")
            .field("inner", &self.inner.name())
            .field("scale", &self.scale)
            .finish_non_exhaustive()
    }
}

impl ScaledVariance {
    /// `inner` with its variances times `scale` (positive and finite).
    pub fn new(inner: Box<dyn Learner + Send>, scale: f64) -> Result<Self, LearnError> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(LearnError::Repertoire(format!(
                "a variance scale must be positive and finite, not {scale}"
            )));
        }
        let mut learner = Self {
            table: inner.predictions().clone(),
            inner,
            scale,
        };
        learner.refresh();
        Ok(learner)
    }

    fn refresh(&mut self) {
        self.table.clone_from(self.inner.predictions());
        for v in &mut self.table.variance {
            v[0] *= self.scale;
            v[1] *= self.scale;
        }
    }
}

impl Learner for ScaledVariance {
    fn name(&self) -> &'static str {
        self.inner.name()
    }

    fn reset(&mut self) {
        self.inner.reset();
        self.refresh();
    }

    fn observe(&mut self, interaction: &Interaction) -> Result<(), LearnError> {
        let result = self.inner.observe(interaction);
        self.refresh();
        result
    }

    fn predictions(&self) -> &PredictionTable {
        &self.table
    }

    fn observations(&self) -> usize {
        self.inner.observations()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_factor_is_the_one_that_makes_the_standardised_errors_average_one() {
        // r^2 = 4 v + s^2 everywhere: the factor is 4.
        let residuals: Vec<Residual> = (1..50)
            .map(|i| {
                let v = 0.01 * f64::from(i);
                let s2 = 0.02;
                (4.0 * v + s2, v, s2)
            })
            .collect();
        let c = solve_scale(&residuals).unwrap();
        assert!((c - 4.0).abs() < 1e-9, "{c}");
        assert!((mean_standardised(&residuals, c) - 1.0).abs() < 1e-12);
    }

    /// Predicts (0, 0) with variance 1 for every gait, whatever it sees.
    struct Unit(PredictionTable);

    impl Learner for Unit {
        fn name(&self) -> &'static str {
            "unit"
        }
        fn reset(&mut self) {}
        fn observe(&mut self, _: &Interaction) -> Result<(), LearnError> {
            Ok(())
        }
        fn predictions(&self) -> &PredictionTable {
            &self.0
        }
        fn observations(&self) -> usize {
            0
        }
    }

    fn unit(gaits: usize) -> Unit {
        Unit(PredictionTable {
            mean: vec![[0.0; 2]; gaits],
            variance: vec![[1.0; 2]; gaits],
            model_variance: true,
            turn: vec![0.0; gaits],
            weights: Vec::new(),
        })
    }

    fn interaction(gait: u32, displacement: [f64; 2]) -> PriorInteraction {
        PriorInteraction {
            gait,
            displacement,
            arc: dynamics::ArcParams::new(0.1, 0.0, 0.0),
        }
    }

    #[test]
    fn a_model_whose_errors_are_twice_its_deviation_is_scaled_by_four_less_the_scatter() {
        // Every error is 2 m in each output (r^2 = 4) against a variance of
        // 1 and a scatter of 0.5^2: c + 0.25 = 4.
        let baselines =
            vec![Baseline::single([0.0; 2], dynamics::ArcParams::new(0.1, 0.0, 0.0), 0.0); 3];
        let baselines: Vec<Baseline> = baselines
            .into_iter()
            .map(|b| Baseline {
                spread: [0.5, 0.5],
                ..b
            })
            .collect();
        let episodes = [
            vec![interaction(0, [2.0, -2.0]), interaction(1, [-2.0, 2.0])],
            vec![interaction(2, [2.0, 2.0])],
        ];
        let c = calibrate(&mut unit(3), episodes.iter().map(Vec::as_slice), &baselines).unwrap();
        assert_eq!(c.residuals, 6);
        assert!((c.scale - 3.75).abs() < 1e-9, "{}", c.scale);
        assert!((c.uncalibrated - 4.0 / 1.25).abs() < 1e-12);
        assert_eq!(c.per_step.len(), 2);
        assert_eq!(c.per_step[0].count, 4);
        assert!((c.per_step[1].squared_error - 4.0).abs() < 1e-12);
    }

    /// One gait's baseline, at the origin.
    fn one_gait_baselines() -> Vec<Baseline> {
        vec![Baseline::single(
            [0.0; 2],
            dynamics::ArcParams::new(0.1, 0.0, 0.0),
            0.0,
        )]
    }

    #[test]
    fn a_learner_without_variances_or_an_unknown_gait_is_refused() {
        let baselines = one_gait_baselines();
        let mut none = unit(1);
        none.0.model_variance = false;
        let one = [vec![interaction(0, [1.0, 0.0])]];
        assert!(calibrate(&mut none, one.iter().map(Vec::as_slice), &baselines).is_err());
        let unknown = [vec![interaction(5, [1.0, 0.0])]];
        assert!(matches!(
            calibrate(&mut unit(1), unknown.iter().map(Vec::as_slice), &baselines),
            Err(LearnError::UnknownGait { gait: 5, .. })
        ));
        let empty: [Vec<PriorInteraction>; 0] = [];
        assert!(calibrate(&mut unit(1), empty.iter().map(Vec::as_slice), &baselines).is_err());
    }

    #[test]
    fn the_scaled_learner_scales_only_the_variances() {
        let mut scaled = ScaledVariance::new(Box::new(unit(2)), 2.5).unwrap();
        assert_eq!(scaled.predictions().variance, vec![[2.5; 2]; 2]);
        assert_eq!(scaled.predictions().mean, vec![[0.0; 2]; 2]);
        scaled
            .observe(&Interaction::displacement_only(0, [1.0, 0.0]))
            .unwrap();
        assert_eq!(scaled.predictions().variance, vec![[2.5; 2]; 2]);
        assert_eq!(scaled.name(), "unit");
        assert!(ScaledVariance::new(Box::new(unit(2)), 0.0).is_err());
        assert!(with_variance_scale(Box::new(unit(2)), f64::NAN).is_err());
        // A scale of 1 leaves the learner as it is.
        let same = with_variance_scale(Box::new(unit(2)), 1.0).unwrap();
        assert_eq!(same.predictions(), unit(2).predictions());
        assert!(ScaledVariance::new(Box::new(unit(2)), f64::NAN).is_err());
    }

    #[test]
    fn errors_the_scatter_alone_explains_have_no_factor() {
        let residuals = vec![(0.01, 1.0, 0.5), (0.02, 2.0, 0.5)];
        assert_eq!(solve_scale(&residuals), None);
    }

    #[test]
    fn a_nan_or_a_certain_miss_is_refused_not_turned_into_a_factor() {
        let baselines = one_gait_baselines();
        let one = [vec![interaction(0, [f64::NAN, 0.0])]];
        let e = calibrate(&mut unit(1), one.iter().map(Vec::as_slice), &baselines).unwrap_err();
        assert!(e.to_string().contains("not finite"), "{e}");
        let mut certain = unit(1);
        certain.0.variance = vec![[0.0; 2]];
        let miss = [vec![interaction(0, [1.0, 0.0])]];
        let e = calibrate(&mut certain, miss.iter().map(Vec::as_slice), &baselines).unwrap_err();
        assert!(e.to_string().contains("no variance"), "{e}");
    }
}
