//! The mixture learner's step (issue 14's sizes: 10 clusters, 753 gaits, 20
//! interactions; 2 outputs for dpmm-xy, 3 for dpmm-arc) against refitting
//! every cluster's GPs from scratch after each interaction, in the same run.
//!
//! `cargo run --release -p learner-proc --example mixture_step [-- REPEATS]`
//!
//! A synthetic adaptation system over a synthetic repertoire (753 gaits at
//! the grid's cell centres, 5-D coordinates), once per representation. The
//! step is `MixtureLearner::observe`: every cluster's online GPs conditioned
//! on the new point (O(n^2 + P n)), the new situation's (RTE or the arc
//! RTE), the weights (Eq. 53) and the mixed table (Eq. 58, arcs turned into
//! displacements by Eq. 37). The batch refit conditions every cluster's GPs
//! on all n points afresh and predicts the P gaits (O(n^3 + P n^2)).
//! Medians over the repeats, per interaction count n.

use std::time::Instant;

use dpmm::observation::{self, NoiseScales, Observed, outputs_of};
use dynamics::{
    AdaptationSystem, ArcParams, Baseline, ClusterModel, DistortionBasis, Gait, GpParams, Grid,
    NoiseEpsilons, OutputCoordinates, Repertoire, RepertoireId, Representation,
    RepresentationBasis, content_id,
};
use gp::Points;
use learner_proc::{Interaction, Learner, MixtureContext, MixtureInputs, MixtureLearner};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const GAITS: usize = 753;
const CLUSTERS: usize = 10;
const STEPS: usize = 20;
const DIMS: usize = 5;

fn setup(rng: &mut ChaCha8Rng, representation: Representation) -> (Repertoire, MixtureInputs) {
    let grid = Grid::default();
    let size = grid.cell_size();
    let gaits: Vec<Gait> = (0..GAITS)
        .map(|i| {
            let (cx, cy) = (i % 32, i / 32);
            let d = [
                grid.min[0] + size[0] * (cx as f64 + 0.5),
                grid.min[1] + size[1] * (cy as f64 + 0.5),
            ];
            let baseline = Baseline {
                spread: [rng.random_range(0.02..0.4), rng.random_range(0.02..0.4)],
                evaluations: 8,
                ..Baseline::single(d, ArcParams::new(0.5, 0.01, 0.0), 0.0)
            };
            Gait {
                genes: [0.5; 24],
                cell: grid.cell_of(d).expect("a cell centre"),
                fitness: 1.0,
                displacement: d,
                yaw_change: 0.0,
                arc: ArcParams::new(0.5, 0.01, 0.0),
                arc_fit_loss: 0.0,
                lifespan_steps: 400,
                electrical_cost: 1.0,
                baseline: Some(baseline),
            }
        })
        .collect();
    let repertoire = Repertoire::new(grid, gaits).expect("distinct cells");
    let mut coords = |name: &str| OutputCoordinates {
        output: name.into(),
        dims: DIMS,
        values: (0..GAITS * DIMS)
            .map(|_| rng.random_range(-2.0..2.0))
            .collect(),
    };
    let displacement = vec![coords("dx"), coords("dy")];
    let arc = vec![coords("v"), coords("omega"), coords("phi")];
    let repr = |representation, coordinates| RepresentationBasis {
        representation,
        size: DIMS,
        error_all: vec![],
        error_kept: vec![],
        size_all: DIMS,
        refinement_loss: vec![],
        coordinates,
    };
    let basis = DistortionBasis {
        repertoire: RepertoireId(1),
        distortions: 2,
        kept_repertoire: RepertoireId::of(&repertoire),
        kept: (0..GAITS as u32).collect(),
        gaits: GAITS as u32,
        error_threshold: 3.0,
        displacement: repr(Representation::Displacement, displacement),
        arc: repr(Representation::Arc, arc),
    };
    let clusters = (0..CLUSTERS)
        .map(|_| ClusterModel {
            episodes: rng.random_range(1..20),
            interactions: 100,
            refitted: true,
            prior_sample: 0,
            params: outputs_of(representation)
                .map(|_| GpParams {
                    weights: (0..DIMS).map(|_| rng.random_range(-0.5..0.5)).collect(),
                    length_scales: (0..DIMS).map(|_| rng.random_range(0.5..3.0)).collect(),
                    signal_variance: 0.1,
                    noise_variance: 0.05,
                })
                .collect(),
        })
        .collect();
    let system = AdaptationSystem {
        version: 1,
        representation,
        alpha: 1.0,
        kept_repertoire: RepertoireId::of(&repertoire),
        basis: content_id(&basis),
        priors: 0,
        large_threshold: 30,
        clusters,
        assignment: vec![],
        log_posterior: 0.0,
        sweeps: 0,
        seed: 0,
    };
    let context = MixtureContext {
        basis,
        priors: 0,
        noise_epsilons: NoiseEpsilons::default(),
        arc_distortion_variance: [0.01, 0.01, 0.1],
        noise_calibration: [1.0, 1.0],
    };
    (repertoire, MixtureInputs { system, context })
}

/// Every cluster's GPs conditioned on `seen` from scratch, predicting every
/// gait: what a learner without the online update would do per step.
fn batch_refit(
    repertoire: &Repertoire,
    inputs: &MixtureInputs,
    seen: &[Interaction],
) -> Result<f64, Box<dyn std::error::Error>> {
    let baselines: Vec<Baseline> = repertoire
        .gaits()
        .iter()
        .filter_map(|g| g.baseline)
        .collect();
    let representation = inputs.system.representation;
    let basis = &inputs.context.basis;
    let scales = NoiseScales::new(&baselines, &inputs.context.noise_epsilons);
    let observed: Vec<Observed> = seen
        .iter()
        .map(|i| Observed {
            gait: i.gait,
            displacement: i.displacement,
            arc: i.arc.unwrap_or(ArcParams::new(0.0, 0.0, 0.0)),
        })
        .collect();
    let mut checksum = 0.0;
    for (k, output) in outputs_of(representation).enumerate() {
        let coords = &basis.of(representation).coordinates[k];
        let all: Vec<&[f64]> = (0..GAITS).map(|g| coords.row(g)).collect();
        let candidates = Points::from_rows(&all)?;
        let data = observation::dataset_with(basis, &baselines, &scales, &observed, output)?;
        for c in &inputs.system.clusters {
            let model = observation::model(&c.params[k])?;
            checksum += model.log_marginal_likelihood(&data)?;
            let prediction = model.condition(&data)?.predict(&candidates, None)?;
            checksum += prediction.mean[0] + prediction.variance[0];
        }
    }
    Ok(checksum)
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let repeats: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse())
        .transpose()?
        .unwrap_or(30);
    for representation in [Representation::Displacement, Representation::Arc] {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (repertoire, inputs) = setup(&mut rng, representation);
        let mut learner = MixtureLearner::new(&repertoire, &inputs, STEPS)?;
        let mut online = vec![Vec::new(); STEPS];
        let mut batch = vec![Vec::new(); STEPS];
        let mut checksum = 0.0;
        for _ in 0..repeats {
            learner.reset();
            let mut seen = Vec::new();
            for n in 0..STEPS {
                let g = rng.random_range(0..GAITS);
                let b = repertoire.gaits()[g].baseline.expect("measured");
                let arc = ArcParams::new(
                    b.arc.v + rng.random_range(-0.1..0.1),
                    b.arc.omega + rng.random_range(-0.1..0.1),
                    b.arc.phi + rng.random_range(-0.3..0.3),
                );
                let d = [
                    b.displacement[0] + rng.random_range(-0.5..0.5),
                    b.displacement[1] + rng.random_range(-0.5..0.5),
                ];
                let i = Interaction::with_arc(g, d, arc);
                let t = Instant::now();
                learner.observe(&i)?;
                online[n].push(t.elapsed().as_secs_f64() * 1e6);
                checksum += learner.predictions().mean[0][0];
                seen.push(i);
                let t = Instant::now();
                checksum += batch_refit(&repertoire, &inputs, &seen)?;
                batch[n].push(t.elapsed().as_secs_f64() * 1e6);
            }
        }
        println!(
            "{}: {CLUSTERS} clusters x {} outputs, {GAITS} gaits, {repeats} repeats; medians in us (checksum {checksum:.3})",
            learner.name(),
            outputs_of(representation).len()
        );
        println!("n | online step | batch refit | batch / online");
        for n in [1, 5, 10, 15, 20] {
            let (o, b) = (median(&mut online[n - 1]), median(&mut batch[n - 1]));
            println!("{n} | {o:.0} | {b:.0} | {:.1}", b / o);
        }
    }
    Ok(())
}
