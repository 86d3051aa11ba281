//! The mixture learner on hand-made systems.

use super::*;
use dynamics::{
    ArcParams, Baseline, ClusterModel, Gait, GpParams, Grid, OutputCoordinates, Repertoire,
    RepresentationBasis,
};

const GAITS: usize = 30;

/// The 1-D coordinate of gait `g` in every output.
fn coordinate(g: usize) -> f64 {
    g as f64 / 10.0 - 2.0
}

/// One output's parameters: mean weight `w`, unit length scale.
fn output(w: f64) -> GpParams {
    GpParams {
        weights: vec![w],
        length_scales: vec![1.0],
        signal_variance: 0.01,
        noise_variance: 0.01,
    }
}

/// Gaits on a line; their 1-D coordinate is their index, scaled. Two
/// clusters (3 and 6 episodes) whose first output's distortion is +0.5 and
/// -0.5 times the coordinate, in the displacement representation.
fn setup() -> (Repertoire, MixtureInputs) {
    let grid = Grid::default();
    let gaits = (0..GAITS)
        .map(|i| {
            let d = [-4.4 + 0.3 * i as f64, 0.5];
            Gait {
                genes: [0.5; 24],
                cell: grid.cell_of(d).unwrap(),
                fitness: 1.0,
                displacement: d,
                yaw_change: 0.0,
                arc: ArcParams::new(0.5, 0.01, 0.0),
                arc_fit_loss: 0.0,
                lifespan_steps: 400,
                electrical_cost: 1.0,
                baseline: Some(Baseline {
                    spread: [0.1, 0.1],
                    evaluations: 8,
                    ..Baseline::single(d, ArcParams::new(0.5, 0.01, 0.0), 0.0)
                }),
            }
        })
        .collect();
    let repertoire = Repertoire::new(grid, gaits).unwrap();
    let coords = |name: &str| OutputCoordinates {
        output: name.into(),
        dims: 1,
        values: (0..GAITS).map(coordinate).collect(),
    };
    let repr = |representation, names: &[&str]| RepresentationBasis {
        representation,
        size: 1,
        error_all: vec![],
        error_kept: vec![],
        size_all: 1,
        refinement_loss: vec![],
        coordinates: names.iter().map(|n| coords(n)).collect(),
    };
    let basis = DistortionBasis {
        repertoire: RepertoireId(1),
        distortions: 2,
        kept_repertoire: RepertoireId::of(&repertoire),
        kept: (0..GAITS as u32).collect(),
        gaits: GAITS as u32,
        error_threshold: 3.0,
        displacement: repr(Representation::Displacement, &["dx", "dy"]),
        arc: repr(Representation::Arc, &["v", "omega", "phi"]),
    };
    let cluster = |episodes, w: f64| ClusterModel {
        episodes,
        interactions: 30,
        refitted: true,
        prior_sample: 0,
        params: vec![output(w), output(0.0)],
    };
    let system = AdaptationSystem {
        version: 1,
        representation: Representation::Displacement,
        alpha: 1.0,
        kept_repertoire: RepertoireId::of(&repertoire),
        basis: content_id(&basis),
        priors: 0,
        large_threshold: 30,
        clusters: vec![cluster(3, 0.5), cluster(6, -0.5)],
        assignment: vec![],
        log_posterior: 0.0,
        sweeps: 0,
        seed: 0,
    };
    let inputs = MixtureInputs {
        system,
        context: MixtureContext {
            basis,
            priors: 0,
            noise_epsilons: dynamics::NoiseEpsilons::default(),
            arc_distortion_variance: [0.01, 0.01, 0.01],
            noise_calibration: [1.0, 1.0],
        },
    };
    (repertoire, inputs)
}

/// [`setup`] for arcs: the clusters' first output is v.
fn arc_setup() -> (Repertoire, MixtureInputs) {
    let (repertoire, mut inputs) = setup();
    inputs.system.representation = Representation::Arc;
    for (c, w) in inputs.system.clusters.iter_mut().zip([0.2, -0.2]) {
        c.params = vec![output(w), output(0.0), output(0.0)];
        // As sharp as the arc RTE's noise (the execution scatter's).
        for p in &mut c.params {
            p.noise_variance = 1e-4;
        }
    }
    (repertoire, inputs)
}

#[test]
fn the_weights_start_at_the_crp_prior_and_follow_the_evidence() {
    let (repertoire, inputs) = setup();
    let mut m = MixtureLearner::new(&repertoire, &inputs, 32).unwrap();
    // Eq. 48: n_j / (n + alpha) and alpha / (n + alpha).
    let w = m.weights().to_vec();
    for (got, want) in w.iter().zip([0.3, 0.6, 0.1]) {
        assert!((got - want).abs() < 1e-12, "{w:?}");
    }
    // The robot is in cluster 0's situation.
    for g in [2, 7, 12, 17, 22, 28] {
        let x = coordinate(g);
        let b = repertoire.gaits()[g].baseline.unwrap().displacement;
        m.observe(&Interaction::displacement_only(g, [b[0] + 0.5 * x, b[1]]))
            .unwrap();
    }
    let w = m.weights();
    assert!(w[0] > 0.95, "{w:?}");
    assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    // An unseen gait is predicted with cluster 0's distortion.
    let g = 5;
    let x = coordinate(g);
    let b = repertoire.gaits()[g].baseline.unwrap().displacement;
    let p = m.predictions().mean[g];
    assert!(
        (p[0] - (b[0] + 0.5 * x)).abs() < 0.1,
        "{p:?} vs {}",
        b[0] + 0.5 * x
    );
    // Reset: back to the prior.
    m.reset();
    assert!((m.weights()[1] - 0.6).abs() < 1e-12);
}

#[test]
fn a_system_of_another_repertoire_is_refused() {
    let (repertoire, mut inputs) = setup();
    inputs.system.kept_repertoire = RepertoireId(99);
    let err = MixtureLearner::new(&repertoire, &inputs, 8).unwrap_err();
    assert!(err.to_string().contains("belongs to repertoire"), "{err}");
}

#[test]
fn the_weights_are_eq_53_evaluated_by_brute_force() {
    let (repertoire, inputs) = setup();
    let mut m = MixtureLearner::new(&repertoire, &inputs, 8).unwrap();
    let baselines = repertoire.baselines().unwrap();
    let gaits = [3, 11, 19, 26];
    let observed: Vec<[f64; 2]> = gaits
        .iter()
        .map(|&g| {
            let b = baselines[g].displacement;
            [b[0] + 0.3 * coordinate(g), b[1] - 0.05]
        })
        .collect();
    for (&g, &d) in gaits.iter().zip(&observed) {
        m.observe(&Interaction::displacement_only(g, d)).unwrap();
    }
    // Each term from a batch GP over all four interactions at once.
    let batch = |model: gp::GpModel, x: Vec<Vec<f64>>, y: Vec<f64>| {
        let data = gp::Dataset::new(Points::from_rows(&x).unwrap(), y).unwrap();
        model.log_marginal_likelihood(&data).unwrap()
    };
    let mut log_w: Vec<f64> = inputs
        .system
        .clusters
        .iter()
        .map(|c| {
            let x: Vec<Vec<f64>> = gaits.iter().map(|&g| vec![coordinate(g)]).collect();
            let lml: f64 = (0..2)
                .map(|d| {
                    let y = gaits
                        .iter()
                        .zip(&observed)
                        .map(|(&g, o)| o[d] - baselines[g].displacement[d])
                        .collect();
                    batch(observation::model(&c.params[d]).unwrap(), x.clone(), y)
                })
                .sum();
            f64::from(c.episodes).ln() + lml
        })
        .collect();
    // The new situation: RTE's evidence of the same interactions, a batch GP
    // (prior mean the baseline, input the baseline).
    let group: Vec<(usize, [f64; 2])> = gaits
        .iter()
        .copied()
        .zip(observed.iter().copied())
        .collect();
    let lml_new = crate::RteConfig::default()
        .log_evidence(&baselines, &[group])
        .unwrap();
    log_w.push(inputs.system.alpha.ln() + lml_new);
    let top = log_w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let total: f64 = log_w.iter().map(|l| (l - top).exp()).sum();
    let want: Vec<f64> = log_w.iter().map(|l| (l - top).exp() / total).collect();
    let got = m.weights();
    assert!((got.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{got:?}");
    for (g, w) in got.iter().zip(&want) {
        assert!((g - w).abs() < 1e-9, "{got:?} vs {want:?}");
    }
}

#[test]
fn the_arc_mixture_finds_its_cluster_and_predicts_through_the_arc() {
    let (repertoire, inputs) = arc_setup();
    let mut m = MixtureLearner::new(&repertoire, &inputs, 32).unwrap();
    assert_eq!(m.name(), "dpmm-arc");
    let w = m.weights().to_vec();
    for (got, want) in w.iter().zip([0.3, 0.6, 0.1]) {
        assert!((got - want).abs() < 1e-12, "{w:?}");
    }
    // The robot is in cluster 0's situation: v faster by 0.2 x.
    let b = |g: usize| repertoire.gaits()[g].baseline.unwrap();
    let arc_of = |g: usize| {
        let a = b(g).arc;
        ArcParams::new(a.v + 0.2 * coordinate(g), a.omega, a.phi)
    };
    for g in [2, 7, 12, 17, 22, 28] {
        let arc = arc_of(g);
        m.observe(&Interaction::with_arc(g, arc.endpoint(), arc))
            .unwrap();
    }
    let w = m.weights();
    assert!(w[0] > 0.95, "{w:?}");
    assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    // An unseen gait: the baseline moved by the change of the arc's end.
    let g = 5;
    let want = {
        let (new, old) = (arc_of(g).endpoint(), b(g).arc.endpoint());
        [
            b(g).displacement[0] + new[0] - old[0],
            b(g).displacement[1] + new[1] - old[1],
        ]
    };
    let p = m.predictions().mean[g];
    assert!(
        (p[0] - want[0]).abs() < 0.05 && (p[1] - want[1]).abs() < 0.05,
        "{p:?} vs {want:?}"
    );
    // The turn is the mixture's omega (here the baseline's).
    let turn = m.predictions().turn[g];
    assert!((turn - b(g).arc.omega * dynamics::EXECUTION_DURATION).abs() < 1e-3);
}

#[test]
fn the_arc_mixture_refuses_an_interaction_without_an_arc_and_keeps_its_state() {
    let (repertoire, inputs) = arc_setup();
    let mut m = MixtureLearner::new(&repertoire, &inputs, 4).unwrap();
    let before = m.predictions().clone();
    let err = m
        .observe(&Interaction::displacement_only(3, [0.1, 0.2]))
        .unwrap_err();
    assert!(matches!(err, LearnError::NoArc(_)), "{err}");
    assert_eq!(m.predictions(), &before);
    assert_eq!(m.observations(), 0);
    // And an arc that is not finite.
    let bad = ArcParams::new(f64::NAN, 0.0, 0.0);
    assert!(
        m.observe(&Interaction::with_arc(3, [0.1, 0.2], bad))
            .is_err()
    );
    assert_eq!(m.predictions(), &before);
}

#[test]
fn a_model_of_the_other_representation_is_refused() {
    let (repertoire, inputs) = arc_setup();
    let err = crate::Model::DpmmXy
        .learner_with(&repertoire, 4, Some(&inputs))
        .err()
        .unwrap();
    assert!(
        err.to_string()
            .contains("dpmm-xy needs a displacement adaptation system; this one is arc"),
        "{err}"
    );
    assert!(
        crate::Model::DpmmArc
            .learner_with(&repertoire, 4, Some(&inputs))
            .is_ok()
    );
}

#[test]
fn a_failed_observation_leaves_every_gp_where_it_was() {
    let (repertoire, inputs) = setup();
    let mut m = MixtureLearner::new(&repertoire, &inputs, 4).unwrap();
    let before = m.predictions().clone();
    // Cluster 1's first GP is full: the interaction conditions cluster 0's
    // GPs, then fails there.
    for _ in 0..4 {
        m.clusters[1][0].observe_scaled(0, &[0.0], 1.0).unwrap();
    }
    let b = repertoire.gaits()[3].baseline.unwrap().displacement;
    assert!(m.observe(&Interaction::displacement_only(3, b)).is_err());
    for gp in m.clusters.iter().flatten() {
        assert_eq!(gp.len(), 0);
    }
    assert_eq!(m.observations(), 0);
    assert_eq!(m.predictions(), &before);
    // And it learns the next one normally.
    m.observe(&Interaction::displacement_only(3, b)).unwrap();
    assert!(m.clusters.iter().flatten().all(|gp| gp.len() == 1));
}

#[test]
fn a_system_clustered_over_other_priors_is_refused() {
    let (repertoire, mut inputs) = setup();
    inputs.context.priors = 7;
    let err = MixtureLearner::new(&repertoire, &inputs, 8).unwrap_err();
    assert!(err.to_string().contains("other prior samples"), "{err}");
}

#[test]
fn the_clusters_use_the_fitted_noise_not_the_clusterings_calibrated_one() {
    let (repertoire, fitted) = setup();
    let mut calibrated = fitted.clone();
    const FACTOR: f64 = 8.0;
    for p in calibrated
        .system
        .clusters
        .iter_mut()
        .flat_map(|c| &mut c.params)
    {
        p.noise_variance *= FACTOR;
    }
    let mut uncorrected = calibrated.clone();
    calibrated.context.noise_calibration = [FACTOR, 1.0];
    let weights_after = |inputs: &MixtureInputs| {
        let mut m = MixtureLearner::new(&repertoire, inputs, 8).unwrap();
        for g in [4, 13, 21] {
            let b = repertoire.gaits()[g].baseline.unwrap().displacement;
            m.observe(&Interaction::displacement_only(
                g,
                [b[0] + 0.4 * coordinate(g), b[1]],
            ))
            .unwrap();
        }
        m.weights().to_vec()
    };
    let want = weights_after(&fitted);
    let got = weights_after(&calibrated);
    for (g, w) in got.iter().zip(&want) {
        assert!((g - w).abs() < 1e-12, "{got:?} vs {want:?}");
    }
    // Left calibrated, the noise is 8 times larger and the evidence weaker.
    uncorrected.context.noise_calibration = [1.0, 1.0];
    let broad = weights_after(&uncorrected);
    assert!(
        broad[0] < want[0] && broad[1] > 1e3 * want[1],
        "{broad:?} vs {want:?}"
    );
    // A calibration that is not a positive number is refused.
    calibrated.context.noise_calibration = [0.0, 1.0];
    let err = MixtureLearner::new(&repertoire, &calibrated, 8).unwrap_err();
    assert!(err.to_string().contains("not positive"), "{err}");
}
