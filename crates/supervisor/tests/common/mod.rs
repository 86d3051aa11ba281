//! What the supervisor's integration tests share.

use sim_proc::map_elites::{self, MapElitesConfig, Preset, RunOptions};

/// A small repertoire (48 random gaits, seed 5), quick to build.
pub fn tiny_repertoire() -> dynamics::Repertoire {
    let config = MapElitesConfig {
        initial_population: 48,
        iterations: 0,
        ..MapElitesConfig::preset(Preset::Quick, 5)
    };
    map_elites::run(&config, &RunOptions::default(), |_| {})
        .unwrap()
        .repertoire
}
