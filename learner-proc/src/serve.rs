//! The learner process's pump: it moves states and interactions from
//! iceoryx2 into a [`LearnerNode`] and, when the node says a table is due,
//! writes the learner's predictions straight into shared memory. Every rule
//! (which interaction is learned when, what an episode boundary does) is the
//! node's.

use anyhow::Result;
use ipc_ports::spin::{DueMessage, PollPolicy};
use ipc_ports::{
    Heartbeat, INTERACTION_HISTORY, Inbox, Ports, TimingLog, WAKE_TIMEOUT, connect_late_joiners,
    hand_over, sleep_until_woken,
};
use ipc_types::{
    GaitPrediction, Interaction as InteractionMessage, MessageHeader, MixtureWeightsHeader,
    PredictionTableHeader, ProcessRole, RobotState, TableVariance, Topic, ValidationError,
    monotonic_now_ns,
};

use crate::node::{Learned, LearnerNode};
use crate::switch::SystemSwitch;
use crate::weights_log::{StepWeights, WeightsLog};
use crate::{Learner, MixtureInputs, Model};

/// What a mixture learner is rebuilt from when a newer adaptation system
/// arrives on the adaptation-system service.
#[derive(Clone, Debug)]
pub struct SystemSource {
    /// The mixture model (dpmm-xy or dpmm-arc): it takes systems of its
    /// representation only.
    pub model: Model,
    /// The (kept) repertoire the systems belong to.
    pub repertoire: dynamics::Repertoire,
    /// What the offline directory gives every system.
    pub context: crate::MixtureContext,
    /// Most interactions of an episode.
    pub capacity: usize,
    /// The version the learner starts with (0: none, the mixture is RTE).
    pub initial_version: u64,
    /// The factor on every rebuilt learner's variances (1: none;
    /// [`crate::calibration::with_variance_scale`]).
    pub variance_scale: f64,
}

/// Takes every adaptation system of `model`'s representation the service
/// holds into `switch` (decoded and checked; a bad one is logged and
/// dropped, one of the other representation skipped).
fn receive_systems(
    subscriber: &ipc_ports::SystemSubscriber,
    switch: &mut SystemSwitch<dynamics::AdaptationSystem>,
    model: Model,
) -> Result<()> {
    let from = std::path::Path::new("the adaptation-system service");
    while let Some(sample) = subscriber.receive()? {
        match dynamics::artifact::decode::<dynamics::AdaptationSystem>(sample.payload(), from) {
            Ok(system) if model.representation() != Some(system.representation) => {
                tracing::debug!(
                    "skipping adaptation system v{} of another representation",
                    system.version
                );
            }
            Ok(system) => {
                let version = system.version;
                if switch.offer(version, system) {
                    tracing::info!(
                        "adaptation system v{version} received: taken at the next episode"
                    );
                }
            }
            Err(e) => tracing::warn!("ignoring an adaptation system: {e}"),
        }
    }
    Ok(())
}

/// Sends the mixture `weights` behind the table of `header` (nothing for a
/// table without weights).
fn publish_weights(
    publisher: &ipc_ports::WeightsPublisher,
    weights: &[f64],
    header: MessageHeader,
    system_version: u64,
) -> Result<()> {
    if weights.is_empty() {
        return Ok(());
    }
    let sample = publisher.loan_slice_uninit(weights.len())?;
    let mut sample = sample.write_from_fn(|i| weights[i]);
    *sample.user_header_mut() = MixtureWeightsHeader {
        header,
        system_version,
    };
    sample.send()?;
    Ok(())
}

/// At an episode's start: the mixture rebuilt over the waiting system, if
/// there is one and it fits the repertoire and basis.
fn take_system(
    switch: &mut SystemSwitch<dynamics::AdaptationSystem>,
    source: &SystemSource,
    learner: &mut Box<dyn Learner + Send>,
) -> bool {
    let previous = switch.current();
    let Some((version, system)) = switch.take() else {
        return false;
    };
    let clusters = system.clusters.len();
    let inputs = MixtureInputs {
        system,
        context: source.context.clone(),
    };
    match source
        .model
        .learner_with(&source.repertoire, source.capacity, Some(&inputs))
        .and_then(|m| crate::calibration::with_variance_scale(m, source.variance_scale))
    {
        Ok(m) => {
            *learner = m;
            tracing::info!(
                "using adaptation system v{version} ({clusters} clusters) from this episode"
            );
            true
        }
        Err(e) => {
            tracing::warn!("adaptation system v{version} refused, keeping v{previous}: {e}");
            switch.rejected(previous);
            false
        }
    }
}

/// Serves `learner` on `ports` until `keep_going` says stop (checked after
/// every wake-up or timeout). Returns the per-step timestamps (interaction
/// received, table sent) of the steps learned one at a time.
///
/// With `systems` (a mixture learner), it also follows the
/// adaptation-system service: a newer system is taken where the next
/// episode starts ([`SystemSwitch`]), every table says which version
/// produced it, and the mixture's weights behind every table go out on the
/// mixture-weights service with the table's header.
///
/// With `poll`, the learner polls for the next interaction from shortly
/// before it is predicted to arrive (one gait execution after its table,
/// [`DueMessage`]) instead of being woken: for a learner on a CPU of
/// its own, where a wake-up costs more than the whole hop.
pub fn serve(
    ports: &Ports,
    learner: &mut Box<dyn Learner + Send>,
    systems: Option<&SystemSource>,
    poll: Option<PollPolicy>,
    mut weights_log: Option<WeightsLog>,
    mut keep_going: impl FnMut() -> bool,
) -> Result<TimingLog> {
    let mut timings = TimingLog::default();
    let robot = ports.names().robot_id();
    let gaits = learner.predictions().len();
    let gait_count = u32::try_from(gaits)?;
    let mut node = LearnerNode::new(robot, gait_count, INTERACTION_HISTORY);
    let states = ports.subscriber::<RobotState>(Topic::RobotState)?;
    let interactions = ports.subscriber::<InteractionMessage>(Topic::Interaction)?;
    let tables = ports.table_publisher(gaits)?;
    let weights = systems.map(|_| ports.weights_publisher()).transpose()?;
    let wake_planner = ports.waker(Inbox::Planner)?;
    let inbox = ports.inbox(Inbox::Learner)?;
    // A heartbeat after every table: how far this learner has caught up
    // (a supervisor swapping learners waits for it).
    let mut health = Heartbeat::new(ports, ProcessRole::Learner)?;
    let mut sequence = 0u64;
    let mut switch = SystemSwitch::new(systems.map_or(0, |s| s.initial_version));
    let system_subscriber = systems.map(|_| ports.system_subscriber()).transpose()?;

    let mut publish =
        |learner: &dyn Learner, version: u64, episode: u64, step: u32| -> Result<MessageHeader> {
            let table = learner.predictions();
            let sample = tables.loan_slice_uninit(gaits)?;
            let mut sample = sample.write_from_fn(|i| GaitPrediction {
                mean_dx: table.mean[i][0],
                mean_dy: table.mean[i][1],
                var_dx: table.variance[i][0],
                var_dy: table.variance[i][1],
                turn: table.turn[i],
            });
            let header = sample.user_header_mut();
            *header = PredictionTableHeader {
                header: MessageHeader::new(robot, episode, step, sequence),
                gait_count,
                mixture_weight_count: u32::try_from(table.weights.len()).unwrap_or(u32::MAX),
                system_version: version,
                variance: if table.model_variance {
                    TableVariance::Model
                } else {
                    TableVariance::Absent
                } as u32,
                reserved: 0,
            };
            sequence += 1;
            header.header.stamp_now();
            let stamped = header.header;
            sample.send()?;
            Ok(stamped)
        };

    // The next interaction, due one gait execution after each table.
    let mut next_interaction = DueMessage::new(poll);

    while keep_going() {
        let woken = next_interaction.wait(&inbox, || Ok(interactions.has_samples()?))?;
        if !woken && !sleep_until_woken(&inbox, WAKE_TIMEOUT)? {
            connect_late_joiners(&[&tables, health.publisher()])?;
            if let Some(w) = &weights {
                connect_late_joiners(&[w])?;
            }
        }
        if let (Some(subscriber), Some(source)) = (&system_subscriber, systems) {
            receive_systems(subscriber, &mut switch, source.model)?;
        }
        while let Some(sample) = states.receive()? {
            match node.on_state(sample.payload(), learner.as_mut()) {
                Ok(true) => {
                    if let Some(source) = systems
                        && take_system(&mut switch, source, learner)
                    {
                        node.learner_replaced();
                    }
                }
                Ok(false) | Err(ValidationError::Stale { .. }) => {}
                Err(e) => tracing::warn!("ignoring a state: {e}"),
            }
        }
        while let Some(sample) = interactions.receive()? {
            node.on_interaction(sample.payload(), monotonic_now_ns());
        }
        // The table is published once per wake-up, for the latest step: a
        // (re)started learner replays the episode from the interaction
        // service's history and publishes only where it caught up to.
        let Some(due) = node.step(learner.as_mut()) else {
            continue;
        };
        let stamped = publish(learner.as_ref(), switch.current(), due.episode, due.step)?;
        let sent = stamped.timestamp_ns;
        // The planner first; the simulator is not woken: it takes the
        // table (for its prediction error) when the command wakes it.
        hand_over(&wake_planner)?;
        // Then the weights, off the planner's path; they are for readers
        // that watch the mixture, so a failure is logged, not fatal.
        if let Some(publisher) = &weights
            && let Err(e) = publish_weights(
                publisher,
                &learner.predictions().weights,
                stamped,
                switch.current(),
            )
        {
            tracing::warn!("could not publish the mixture weights: {e}");
        }
        if let Some(log) = &mut weights_log {
            let weights = &learner.predictions().weights;
            if !weights.is_empty()
                && let Err(e) = log.record(&StepWeights {
                    episode: due.episode,
                    step: due.step,
                    system_version: switch.current(),
                    weights: weights.clone(),
                })
            {
                // The table went out; only the log lacks it. Logged, and
                // no second time (a full disk would repeat it every step).
                tracing::warn!("could not log the mixture weights (logging stops): {e}");
                weights_log = None;
            }
        }
        // Latency only for steps learned one at a time (not replays).
        match due.learned {
            [
                Learned {
                    episode,
                    step,
                    received_ns,
                },
            ] => {
                timings.record(*episode, *step, *received_ns, sent);
                next_interaction.arrived(*received_ns);
            }
            [] => {}
            // A replay: its intervals are not a gait's.
            _ => next_interaction.reset(),
        }
        next_interaction.sent(sent);
        health.beat(due.episode, due.step)?;
    }
    Ok(timings)
}
