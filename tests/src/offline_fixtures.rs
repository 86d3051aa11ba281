//! A tiny offline directory and Table I episodes over it: enough to
//! cluster and to run the mixture learners with, in seconds.

use archive_proc::Archive;
use dynamics::OfflinePaths;
use offline::basis::BasisSettings;
use offline::{OfflineSettings, Preset, chain};

/// A tiny offline directory over the tiny repertoire: a handful of
/// environments and prior samples, enough to cluster with.
pub fn tiny_offline(dir: &std::path::Path) -> OfflinePaths {
    let p = OfflinePaths::in_dir(dir);
    crate::tiny_repertoire().save(&p.repertoire).unwrap();
    let mut s = OfflineSettings::preset(Preset::Quick, 3, 2);
    s.basis_environments_per_damage = 1;
    s.basis = BasisSettings {
        max_size: 4,
        refine_iterations: 20,
        threads: 2,
        ..BasisSettings::default()
    };
    s.prior_environments = 6;
    s.prior_interactions = 16;
    let measured = dynamics::Repertoire::load(&p.repertoire).unwrap();
    let mut stages = progress::Stages::unrecorded("tiny offline", 3);
    let data = chain::distortions_stage(&mut stages, &measured, &p.distortions, &s).unwrap();
    let (basis, kept) =
        chain::basis_stage(&mut stages, &measured, &data, &p.basis, &p.kept, &s).unwrap();
    chain::priors_stage(&mut stages, &kept, &basis, &p.priors, &s).unwrap();
    p
}

/// Two episodes of each of two Table I environments over the kept
/// repertoire, stored in a new archive at `db` as the robots' uploads would
/// be.
pub fn two_environments_stored(
    paths: &OfflinePaths,
    db: &std::path::Path,
) -> (Archive, Vec<offline::table1::LabelledEpisode>) {
    let kept = dynamics::Repertoire::load(&paths.kept).unwrap();
    let envs = [
        offline::table1::TABLE_I[0].clone(),
        offline::table1::TABLE_I[2].clone(),
    ]
    .map(|mut e| {
        e.episodes = 2;
        e
    });
    let episodes = offline::table1::generate(&kept, &envs, 4, 2, &|_| {}).unwrap();
    let mut archive = Archive::open(db).unwrap();
    for e in &episodes {
        archive.store(&e.episode).unwrap();
    }
    (archive, episodes)
}

/// An adaptation system of [`two_environments_stored`]'s archive in `dir`
/// (5 sweeps), clustered in process in `representation`.
pub fn tiny_system(
    dir: &std::path::Path,
    archive: &Archive,
    representation: dynamics::Representation,
) -> dynamics::AdaptationSystem {
    let inputs = archive_proc::cluster::OfflineInputs::load(dir).unwrap();
    let options = archive_proc::cluster::ClusterOptions {
        representation,
        gibbs: dpmm::gibbs::GibbsConfig {
            sweeps: 5,
            ..Default::default()
        },
        threads: 2,
        export_likelihoods: None,
        likelihood_rows: None,
        from: None,
        cancel: None,
        visits: dpmm::Visits::All,
    };
    archive_proc::cluster::cluster(archive, &inputs, &options)
        .unwrap()
        .system
}
