//! The report of a fleet run (`colearn fleet`, `colearn demo`): per
//! sharing, environment and episode index the steps to the exit,
//! collisions and adaptation-system versions; the first and last thirds;
//! the gain of sharing; the CSV and the figure. It reads what
//! [`crate::run`] ran and runs nothing.

use figure::Drawn as _;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;
use sim_proc::world::EpisodeRecord;

use crate::runs::{RobotRun, WayRun};

/// Steps of an episode for the means: to the exit, or the whole budget.
fn steps(e: &EpisodeRecord, budget: usize) -> usize {
    e.steps_to_exit.unwrap_or(budget)
}

/// The mean of `v`; 0 where there is nothing to average (no robot had
/// that episode).
fn mean(v: &[f64]) -> f64 {
    dynamics::stats::mean(v).unwrap_or(0.0)
}

/// `on` or `off`, as the report and the CSV name a way.
pub fn on_off(share: bool) -> &'static str {
    if share { "on" } else { "off" }
}

/// The robots' environments, sorted, each once.
fn environments(robots: &[RobotRun]) -> Vec<&str> {
    let mut names: Vec<&str> = robots.iter().map(|r| r.environment.as_str()).collect();
    names.sort_unstable();
    names.dedup();
    names
}

/// The report: per sharing, environment and episode index, the steps,
/// collisions and versions; then the first and last thirds.
pub fn report(runs: &[WayRun], budget: usize) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "| sharing | environment | episode | robots | steps to exit (budget {budget} if not reached) | reached | collisions | system versions |\n|---|---|---|---|---|---|---|---|"
    );
    for WayRun { share, robots, .. } in runs {
        for name in environments(robots) {
            let mine: Vec<&RobotRun> = robots.iter().filter(|r| r.environment == name).collect();
            let count = mine.iter().map(|r| r.episodes.len()).max().unwrap_or(0);
            for k in 0..count {
                let at: Vec<(&EpisodeRecord, Option<u64>)> = mine
                    .iter()
                    .filter_map(|r| r.episodes.get(k).map(|e| (e, r.versions[k])))
                    .collect();
                let s: Vec<f64> = at.iter().map(|(e, _)| steps(e, budget) as f64).collect();
                let c: Vec<f64> = at.iter().map(|(e, _)| e.collisions() as f64).collect();
                let reached = at.iter().filter(|(e, _)| e.steps_to_exit.is_some()).count();
                let versions: Vec<String> = at
                    .iter()
                    .map(|(_, v)| v.map_or("rte".into(), |v| format!("v{v}")))
                    .collect();
                let _ = writeln!(
                    out,
                    "| {} | {name} | {} | {} | {:.1} | {reached}/{} | {:.1} | {} |",
                    on_off(*share),
                    k + 1,
                    at.len(),
                    mean(&s),
                    at.len(),
                    mean(&c),
                    versions.join(" ")
                );
            }
        }
    }
    out.push('\n');
    out.push_str(&thirds_text(&thirds(runs, budget)));
    out
}

/// One way's (sharing on or off) mean steps to the exit: of the robots'
/// first episodes, of the first third of their episodes and of the last.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thirds {
    /// Whether the robots shared one archive.
    pub share: bool,
    /// Mean over the robots of their first episode's steps.
    pub first_episode: f64,
    /// Mean over the first third of every robot's episodes.
    pub first_third: f64,
    /// Mean over the last third.
    pub last_third: f64,
}

/// Per way, its [`Thirds`]; an episode that did not reach the exit counts
/// the whole `budget`.
pub fn thirds(runs: &[WayRun], budget: usize) -> Vec<Thirds> {
    runs.iter()
        .map(|WayRun { share, robots, .. }| {
            let third = |pick: &dyn Fn(usize, usize) -> bool| {
                let v: Vec<f64> = robots
                    .iter()
                    .flat_map(|r| {
                        let n = r.episodes.len();
                        r.episodes
                            .iter()
                            .enumerate()
                            .filter(move |(k, _)| pick(*k, n))
                            .map(|(_, e)| steps(e, budget) as f64)
                    })
                    .collect();
                mean(&v)
            };
            let firsts: Vec<f64> = robots
                .iter()
                .filter_map(|r| r.episodes.first().map(|e| steps(e, budget) as f64))
                .collect();
            Thirds {
                share: *share,
                first_episode: mean(&firsts),
                first_third: third(&|k, n| k < n.div_ceil(3)),
                last_third: third(&|k, n| k >= n - n.div_ceil(3)),
            }
        })
        .collect()
}

/// One line per way.
pub fn thirds_text(thirds: &[Thirds]) -> String {
    let mut out = String::new();
    for t in thirds {
        let _ = writeln!(
            out,
            "sharing {}: mean steps, first episode {:.1}, first third {:.1}, last third {:.1}",
            on_off(t.share),
            t.first_episode,
            t.first_third,
            t.last_third
        );
    }
    out
}

/// The gain of sharing in one environment: the mean steps of its robots'
/// first episodes with sharing and without.
#[derive(Clone, Debug, PartialEq)]
pub struct Gain {
    /// The environment's name.
    pub environment: String,
    /// Whether a leg is damaged there.
    pub damaged: bool,
    /// Its robots (of the sharing way).
    pub robots: usize,
    /// Mean steps of their first episodes with sharing.
    pub with_sharing: f64,
    /// ... and alone.
    pub alone: f64,
}

impl Gain {
    /// How many fewer steps with sharing, in percent of alone's.
    pub fn fewer_percent(&self) -> f64 {
        100.0 * (1.0 - self.with_sharing / self.alone.max(f64::MIN_POSITIVE))
    }
}

/// Per environment, the [`Gain`] of sharing; empty unless `runs` holds both
/// ways.
pub fn gain(runs: &[WayRun], budget: usize) -> Vec<Gain> {
    let way = |share: bool| runs.iter().find(|w| w.share == share).map(|w| &w.robots);
    let (Some(on), Some(off)) = (way(true), way(false)) else {
        return Vec::new();
    };
    let first = |robots: &[RobotRun], name: &str| {
        let v: Vec<f64> = robots
            .iter()
            .filter(|r| r.environment == name)
            .filter_map(|r| r.episodes.first().map(|e| steps(e, budget) as f64))
            .collect();
        (mean(&v), v.len())
    };
    environments(on)
        .into_iter()
        .map(|name| {
            let ((with_sharing, robots), (alone, _)) = (first(on, name), first(off, name));
            Gain {
                environment: name.to_string(),
                damaged: on.iter().any(|r| r.environment == name && r.damaged),
                robots,
                with_sharing,
                alone,
            }
        })
        .collect()
}

/// The gain over the robots of `gains` (each environment's weighted by
/// its robots), named `name`; `None` without robots.
pub fn pooled(gains: &[&Gain], name: &str) -> Option<Gain> {
    let robots: usize = gains.iter().map(|g| g.robots).sum();
    let weighted = |f: &dyn Fn(&Gain) -> f64| {
        gains.iter().map(|g| f(g) * g.robots as f64).sum::<f64>() / robots as f64
    };
    (robots > 0).then(|| Gain {
        environment: name.to_owned(),
        damaged: gains.iter().all(|g| g.damaged),
        robots,
        with_sharing: weighted(&|g| g.with_sharing),
        alone: weighted(&|g| g.alone),
    })
}

/// The gains as a markdown table, with the pooled gain over all
/// environments and over the damaged ones; empty when there are none.
pub fn gain_table(gains: &[Gain]) -> String {
    if gains.is_empty() {
        return String::new();
    }
    let mut out = String::from(
        "| environment | robots | first episode's steps, sharing on | sharing off | fewer steps with sharing |\n|---|---|---|---|---|\n",
    );
    let all: Vec<&Gain> = gains.iter().collect();
    let damaged: Vec<&Gain> = gains.iter().filter(|g| g.damaged).collect();
    let totals = [
        pooled(&all, "all environments"),
        pooled(&damaged, "damaged environments"),
    ];
    for g in gains.iter().chain(totals.iter().flatten()) {
        let _ = writeln!(
            out,
            "| {} | {} | {:.1} | {:.1} | {:.1}% |",
            g.environment,
            g.robots,
            g.with_sharing,
            g.alone,
            g.fewer_percent()
        );
    }
    out
}

/// One row per robot and episode: sharing, robot, environment, episode (from
/// 1), steps to the exit (empty if not reached), collisions, the
/// adaptation-system version behind it (empty: none yet, RTE), and the
/// fleet run's seed.
pub fn csv(runs: &[WayRun]) -> String {
    let mut out = String::from(
        "sharing,robot,environment,episode,steps_to_exit,collisions,system_version,seed\n",
    );
    for WayRun { share, robots, .. } in runs {
        for r in robots {
            for (k, e) in r.episodes.iter().enumerate() {
                let _ = writeln!(
                    out,
                    "{},{},{},{},{},{},{},{}",
                    on_off(*share),
                    r.robot,
                    r.environment,
                    k + 1,
                    e.steps_to_exit.map_or(String::new(), |s| s.to_string()),
                    e.collisions(),
                    r.versions[k].map_or(String::new(), |v| v.to_string()),
                    r.seed
                );
            }
        }
    }
    out
}

/// Steps to exit against episode index, sharing on and off: the mean over
/// robots with a band of one standard deviation.
pub fn plot(runs: &[WayRun], budget: usize, out: &Path) -> Result<()> {
    use plotters::prelude::*;
    figure::init();
    let count = runs
        .iter()
        .flat_map(|w| w.robots.iter().map(|r| r.episodes.len()))
        .max()
        .unwrap_or(1);
    let root = BitMapBackend::new(out, (900, 560)).into_drawing_area();
    root.fill(&WHITE).drawn()?;
    let mut chart = figure::Frame {
        caption: "Steps to the exit against episode, sharing the archive or not",
        x_label_area: 40,
        label_size: 14,
        x_desc: "episode",
        y_desc: "steps to the exit",
        x_labels: Some(count.max(2)),
        x_label_formatter: Some(&|x| format!("{}", x.round() as i64 + 1)),
        ..figure::Frame::default()
    }
    .chart(
        &root,
        -0.2..(count.max(2) - 1) as f64 + 0.2,
        0.0..budget as f64 * 1.05,
    )?;
    for (i, WayRun { share, robots, .. }) in runs.iter().enumerate() {
        let stats: Vec<(f64, f64)> = (0..count)
            .map(|k| {
                let v: Vec<f64> = robots
                    .iter()
                    .filter_map(|r| r.episodes.get(k).map(|e| steps(e, budget) as f64))
                    .collect();
                let m = mean(&v);
                (m, dynamics::stats::variance(&v).map_or(0.0, f64::sqrt))
            })
            .collect();
        figure::draw_mean_band(
            &mut chart,
            &stats,
            figure::series_color(i),
            if *share { "sharing on" } else { "sharing off" },
            Some(0.0),
        )
        .drawn()?;
    }
    figure::Legend {
        background: 0.9,
        ..figure::Legend::default()
    }
    .draw(&mut chart)?;
    root.present().drawn()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use sim_proc::world::EpisodeRecord;

    fn robot(environment: &'static str, steps: &[Option<usize>]) -> RobotRun {
        RobotRun {
            dir: "out".into(),
            robot: 201,
            seed: 1,
            environment: environment.to_string(),
            // Table I's env 1 is the intact one.
            damaged: environment != "env 1",
            episodes: steps
                .iter()
                .map(|&s| EpisodeRecord {
                    start: maze::Pose {
                        x: 0.0,
                        y: 0.0,
                        theta: 0.0,
                    },
                    steps: Vec::new(),
                    steps_to_exit: s,
                })
                .collect(),
            versions: vec![None; steps.len()],
            restarts: Vec::new(),
        }
    }

    fn way(share: bool, robots: Vec<RobotRun>) -> WayRun {
        WayRun {
            share,
            robots,
            archives: Vec::new(),
        }
    }

    #[test]
    fn the_gain_compares_first_episodes_per_environment_and_a_miss_counts_the_budget() {
        let runs = [
            way(
                true,
                vec![
                    robot("env 2", &[Some(20), Some(10)]),
                    robot("env 2", &[Some(30), Some(9)]),
                ],
            ),
            way(
                false,
                vec![
                    robot("env 2", &[None, Some(40)]),
                    robot("env 2", &[Some(50), Some(30)]),
                ],
            ),
        ];
        let gains = gain(&runs, 100);
        assert_eq!(gains.len(), 1);
        let g = &gains[0];
        assert_eq!((g.environment.as_str(), g.robots), ("env 2", 2));
        assert_eq!(g.with_sharing, 25.0);
        assert_eq!(g.alone, 75.0); // the miss counts 100
        assert!((g.fewer_percent() - 100.0 * (1.0 - 25.0 / 75.0)).abs() < 1e-12);
        assert!(gain(&runs[..1], 100).is_empty(), "one way has no gain");
    }

    #[test]
    fn the_table_pools_all_environments_and_the_damaged_ones_by_their_robots() {
        let runs = [
            way(
                true,
                vec![
                    robot("env 1", &[Some(10)]),
                    robot("env 2", &[Some(20)]),
                    robot("env 2", &[Some(30)]),
                ],
            ),
            way(
                false,
                vec![
                    robot("env 1", &[Some(10)]),
                    robot("env 2", &[Some(50)]),
                    robot("env 2", &[Some(70)]),
                ],
            ),
        ];
        let gains = gain(&runs, 100);
        let all = pooled(&gains.iter().collect::<Vec<_>>(), "all").unwrap();
        assert_eq!(
            (all.robots, all.with_sharing, all.alone),
            (3, 20.0, 130.0 / 3.0)
        );
        let table = gain_table(&gains);
        assert!(
            table.contains("| all environments | 3 | 20.0 | 43.3 |"),
            "{table}"
        );
        assert!(
            table.contains("| damaged environments | 2 | 25.0 | 60.0 | 58.3% |"),
            "{table}"
        );
        assert!(pooled(&[], "none").is_none());
    }

    #[test]
    fn the_thirds_split_each_robots_episodes() {
        // Six episodes: the first third is episodes 1-2, the last 5-6.
        let runs = [way(
            true,
            vec![robot(
                "env 3",
                &[Some(60), Some(40), Some(30), Some(20), Some(12), Some(8)],
            )],
        )];
        let t = thirds(&runs, 100);
        assert_eq!(
            t,
            [Thirds {
                share: true,
                first_episode: 60.0,
                first_third: 50.0,
                last_third: 10.0,
            }]
        );
    }
}
