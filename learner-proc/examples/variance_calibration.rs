//! How well each learner's variances say how wrong its means are, on the
//! prior environments (offline data: `learner_proc::calibration`), and the
//! factor that calibrates them.
//!
//! `cargo run --release -p learner-proc --example variance_calibration --
//! OFFLINE_DIR [SYSTEM.sys ...]`
//!
//! RTE always; a mixture per adaptation system given (dpmm-xy or dpmm-arc
//! by its representation). Prints, per step of the prior environments'
//! episodes, the mean squared error of the executed gait's predicted (dx,
//! dy), the mean model variance and the execution scatter, then the factor.

use dynamics::{OfflinePaths, PriorSamples, Repertoire};
use learner_proc::calibration::{VarianceCalibration, calibrate};
use learner_proc::{MixtureContext, MixtureInputs, Model};

/// Steps shown of the per-step table (then every tenth).
const STEPS_SHOWN: usize = 10;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let dir = args
        .next()
        .ok_or("usage: variance_calibration OFFLINE_DIR [SYSTEM.sys ...]")?;
    let dir = std::path::Path::new(&dir);
    let paths = OfflinePaths::in_dir(dir);
    let kept = Repertoire::load(&paths.kept)?;
    let baselines = kept.baselines()?;
    let priors: PriorSamples = dynamics::artifact::load(&paths.priors)?;
    let longest = priors
        .samples
        .iter()
        .map(|s| s.interactions.len())
        .max()
        .unwrap_or(0);
    println!(
        "{} prior environments, up to {longest} interactions each",
        priors.samples.len()
    );
    let mut rte = Model::Rte.learner(&kept, longest)?;
    report(
        "rte",
        &calibrate(
            rte.as_mut(),
            priors.samples.iter().map(|s| s.interactions.as_slice()),
            &baselines,
        )?,
    );
    let systems: Vec<String> = args.collect();
    if systems.is_empty() {
        return Ok(());
    }
    let context = MixtureContext::load(dir)?;
    for system in systems {
        let system: dynamics::AdaptationSystem = dynamics::artifact::load(&system)?;
        let model = Model::mixture_of(system.representation);
        let inputs = MixtureInputs {
            system,
            context: context.clone(),
        };
        let mut learner = model.learner_with(&kept, longest, Some(&inputs))?;
        report(
            model.name(),
            &calibrate(
                learner.as_mut(),
                priors.samples.iter().map(|s| s.interactions.as_slice()),
                &baselines,
            )?,
        );
    }
    Ok(())
}

fn report(name: &str, c: &VarianceCalibration) {
    println!("\n{name}: {} predictions", c.residuals);
    println!("step | n | mean r^2 | mean v | mean s^2");
    for (step, s) in c.per_step.iter().enumerate() {
        if step < STEPS_SHOWN || step % 10 == 0 {
            println!(
                "{step} | {} | {:.4} | {:.4} | {:.4}",
                s.count, s.squared_error, s.variance, s.noise
            );
        }
    }
    println!(
        "{name}: mean r^2 / (v + s^2) = {:.3} uncalibrated; variance scale {:.4}",
        c.uncalibrated, c.scale
    );
}
