//! `learner-proc`: the online learner of one robot in the live pipeline.

use anyhow::{Context, Result};
use clap::Parser;
use dynamics::Repertoire;
use ipc_ports::Ports;
use ipc_types::ServiceNames;
use learner_proc::Model;
use learner_proc::calibration::with_variance_scale;
use learner_proc::cli::LearnerArgs;

fn main() -> Result<()> {
    let cli = LearnerArgs::parse();
    ipc_ports::log::init("info");
    let _span = ipc_ports::log::process_span("learner", cli.robot).entered();
    let repertoire = Repertoire::load(&cli.repertoire)?;
    if cli.variance_scale != 1.0 {
        tracing::info!("the table's variances times {}", cli.variance_scale);
    }
    let (mut learner, source) = match cli.model {
        Model::DpmmXy | Model::DpmmArc => {
            let dir = cli.offline.as_ref().ok_or_else(|| {
                anyhow::anyhow!(
                    "{} needs --offline DIR (the basis and priors its systems use)",
                    cli.model.name()
                )
            })?;
            let context = learner_proc::MixtureContext::load(dir)?;
            let system: Option<dynamics::AdaptationSystem> = cli
                .system
                .as_ref()
                .map(dynamics::artifact::load)
                .transpose()?;
            let initial_version = system.as_ref().map_or(0, |s| s.version);
            let learner: Box<dyn learner_proc::Learner + Send> = match system {
                Some(system) => cli.model.learner_with(
                    &repertoire,
                    cli.capacity,
                    Some(&learner_proc::MixtureInputs {
                        system,
                        context: context.clone(),
                    }),
                )?,
                None => {
                    // (For dpmm-arc too: RTE, not the arc RTE, which is a
                    // density of arcs only for the clusters' comparison.)
                    tracing::info!("no adaptation system yet: RTE until the archive publishes one");
                    Model::Rte.learner(&repertoire, cli.capacity)?
                }
            };
            let learner = with_variance_scale(learner, cli.variance_scale)?;
            tracing::info!("starting with adaptation system v{initial_version}");
            let source = learner_proc::serve::SystemSource {
                model: cli.model,
                repertoire: repertoire.clone(),
                context,
                capacity: cli.capacity,
                initial_version,
                variance_scale: cli.variance_scale,
            };
            (learner, Some(source))
        }
        model => (
            with_variance_scale(
                model.learner(&repertoire, cli.capacity)?,
                cli.variance_scale,
            )?,
            None,
        ),
    };
    let ports = Ports::new(ServiceNames::new(&cli.namespace, cli.robot))?;
    // Runs until asked to stop (SIGTERM or SIGINT).
    let weights_log = match &cli.weights_log {
        Some(path) => Some(
            learner_proc::weights_log::WeightsLog::append(path)
                .with_context(|| format!("opening {}", path.display()))?,
        ),
        None => None,
    };
    let timings = learner_proc::serve::serve(
        &ports,
        &mut learner,
        source.as_ref(),
        cli.poll.then(ipc_ports::spin::PollPolicy::default),
        weights_log,
        || !ports.stop_requested(),
    )?;
    if let Some(dir) = &cli.timings {
        let path = dir.join(format!("learner-{}.csv", std::process::id()));
        timings.write(&path, ["interaction_received_ns", "table_sent_ns"])?;
    }
    Ok(())
}
