//! The report of a clustering: cluster sizes, the cluster x true
//! environment table, the adjusted Rand index and the misclassified count
//! (the paper's sense, with the stricter unmatched count beside it:
//! [`dpmm::metrics`]) against the labels, the log posterior per sweep (CSV
//! and PNG); and Fig. 13, the episodes drawn by cluster.

use figure::Drawn as _;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Result;
use dynamics::EpisodeId;
use plotters::prelude::*;

use crate::Archive;
use crate::cluster::{ClusterOptions, ClusterOutcome, OfflineInputs};

/// What [`cluster_archive`] found.
#[derive(Clone, Debug)]
pub struct ArchiveClustering {
    /// The report, its last line `cluster: REPR E episodes, C clusters,
    /// misclassified M, ARI A`.
    pub text: String,
    /// Episodes clustered.
    pub episodes: usize,
    /// Clusters found.
    pub clusters: usize,
    /// The agreement with the episodes' labels, if they have any.
    pub agreement: Option<Agreement>,
}

impl ArchiveClustering {
    /// The report's last line.
    pub fn last_line(&self) -> &str {
        self.text.trim_end().lines().last().unwrap_or("")
    }
}

/// Where `archive-proc cluster` writes the report of a system saved to
/// `out` by default: `OUT.report`.
pub fn default_report_dir(out: &Path) -> PathBuf {
    let mut name = out.as_os_str().to_os_string();
    name.push(".report");
    PathBuf::from(name)
}

/// `archive-proc cluster`: clusters the archive `db` over the offline
/// directory `offline`, saves the system to `out` and the report into
/// `report_dir`.
pub fn cluster_archive(
    db: &Path,
    offline: &Path,
    options: &ClusterOptions,
    out: &Path,
    report_dir: &Path,
) -> Result<ArchiveClustering> {
    let archive = Archive::open_existing(db)?;
    let inputs = OfflineInputs::load(offline)?;
    let labels = label_names(&archive)?;
    cluster_open_archive(&archive, &inputs, &labels, options, out, report_dir)
}

/// [`cluster_archive`] on an archive already open, with the episodes'
/// environment names (`labels`, for the report only: episodes without one
/// are clustered but not judged).
pub fn cluster_open_archive(
    archive: &Archive,
    inputs: &OfflineInputs,
    labels: &HashMap<EpisodeId, String>,
    options: &ClusterOptions,
    out: &Path,
    report_dir: &Path,
) -> Result<ArchiveClustering> {
    let outcome = crate::cluster::cluster(archive, inputs, options)?;
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)?;
    }
    dynamics::artifact::save(&outcome.system, out)?;
    let (mut text, agreement) = write(&outcome, labels, report_dir)?;
    let (m, ari) = agreement
        .as_ref()
        .map_or(("-".to_string(), "-".to_string()), |a| {
            (a.misclassified.to_string(), format!("{:.3}", a.ari))
        });
    writeln!(
        text,
        "cluster: {} {} episodes, {} clusters, misclassified {m}, ARI {ari}",
        options.representation.short_name(),
        outcome.episodes.len(),
        outcome.system.clusters.len()
    )?;
    Ok(ArchiveClustering {
        text,
        episodes: outcome.episodes.len(),
        clusters: outcome.system.clusters.len(),
        agreement,
    })
}

/// Each labelled episode's environment name: all the report and Fig. 13
/// read of a label.
pub fn label_names(archive: &Archive) -> Result<HashMap<EpisodeId, String>> {
    Ok(archive
        .labels()?
        .into_iter()
        .map(|(id, (name, _))| (id, name))
        .collect())
}

/// `archive-proc fig13`: Fig. 13 of the archive `db`'s labelled episodes,
/// one panel per adaptation system of `systems`, written to `out`.
pub fn fig13_of(db: &Path, offline: &Path, systems: &[PathBuf], out: &Path) -> Result<()> {
    let archive = Archive::open_existing(db)?;
    let inputs = OfflineInputs::load(offline)?;
    let episodes = archive.episodes()?;
    let mut panels = Vec::new();
    for path in systems {
        let system: dynamics::AdaptationSystem = dynamics::artifact::load(path)?;
        let of: HashMap<_, _> = system.assignment.iter().copied().collect();
        let (mine, clusters): (Vec<_>, Vec<_>) = episodes
            .iter()
            .filter_map(|e| of.get(&e.id).map(|&c| (e.clone(), c as usize)))
            .unzip();
        panels.push((
            format!(
                "{} clustering: {} clusters (colour); environments (marker)",
                system.representation.short_name(),
                system.clusters.len()
            ),
            mine,
            clusters,
        ));
    }
    fig13(&inputs, &panels, &label_names(&archive)?, out)
}

/// Agreement with the labels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Agreement {
    /// Labelled episodes compared.
    pub labelled: usize,
    /// Episodes in a cluster whose majority environment is another (the
    /// paper's sense, [`dpmm::metrics::misclassified`]).
    pub misclassified: usize,
    /// Adjusted Rand index.
    pub ari: f64,
    /// Episodes outside the best one-to-one matching of clusters to
    /// environments ([`dpmm::metrics::unmatched`]).
    pub unmatched: usize,
}

/// The labelled episodes of `assigned` (each episode and its cluster): their
/// label indices (in order of first appearance), their clusters, and the
/// label names.
fn labelled(
    assigned: impl Iterator<Item = (EpisodeId, usize)>,
    labels: &HashMap<EpisodeId, String>,
) -> (Vec<usize>, Vec<usize>, Vec<String>) {
    let (mut truth, mut found, mut names) = (Vec::new(), Vec::new(), Vec::<String>::new());
    for (id, c) in assigned {
        if let Some(name) = labels.get(&id) {
            let k = names.iter().position(|n| n == name).unwrap_or_else(|| {
                names.push(name.clone());
                names.len() - 1
            });
            truth.push(k);
            found.push(c);
        }
    }
    (truth, found, names)
}

fn agreement_of(truth: &[usize], found: &[usize]) -> Option<Agreement> {
    (!truth.is_empty()).then(|| Agreement {
        labelled: truth.len(),
        misclassified: dpmm::metrics::misclassified(truth, found),
        ari: dpmm::metrics::adjusted_rand_index(truth, found),
        unmatched: dpmm::metrics::unmatched(truth, found),
    })
}

/// A saved system's agreement with `labels` over its clustered episodes
/// (`None` if none is labelled): what `archive-proc cluster`'s report says
/// of the same clustering.
pub fn system_agreement(
    system: &dynamics::AdaptationSystem,
    labels: &HashMap<EpisodeId, String>,
) -> Option<Agreement> {
    let (truth, found, _) = labelled(
        system
            .assignment
            .iter()
            .filter(|(_, c)| *c != u32::MAX)
            .map(|&(id, c)| (id, c as usize)),
        labels,
    );
    agreement_of(&truth, &found)
}

/// Writes the report into `dir` (`report.txt`, `assignment.csv`,
/// `trace.csv`, `trace.png`) and returns it with the agreement, if any
/// episode is labelled.
pub fn write(
    outcome: &ClusterOutcome,
    labels: &HashMap<EpisodeId, String>,
    dir: &Path,
) -> Result<(String, Option<Agreement>)> {
    std::fs::create_dir_all(dir)?;
    let run = &outcome.run;
    let sys = &outcome.system;
    let mut text = String::new();
    writeln!(
        text,
        "adaptation system v{} ({}): {} episodes, {} clusters, log posterior {:.3} (best of {} sweeps)",
        sys.version,
        sys.representation.short_name(),
        outcome.episodes.len(),
        sys.clusters.len(),
        run.log_posterior,
        run.trace.len()
    )?;
    writeln!(
        text,
        "likelihood table {:.3} s; sweeps {:.3} s ({:.4} s per sweep)",
        outcome.table_seconds,
        outcome.sweep_seconds,
        outcome.sweep_seconds / run.trace.len().max(1) as f64
    )?;
    for (j, c) in sys.clusters.iter().enumerate() {
        writeln!(
            text,
            "cluster {j}: {} episodes, {} interactions, {} (prior sample {})",
            c.episodes,
            c.interactions,
            if c.refitted {
                "refitted"
            } else {
                "prior sample's parameters"
            },
            c.prior_sample
        )?;
    }
    for s in &outcome.skipped {
        writeln!(text, "skipped {}: {}", s.id, s.reason)?;
    }
    let mut assignment_csv = String::from("episode,cluster,label\n");
    for (id, &c) in outcome.episodes.iter().zip(&run.assignment) {
        let label = labels.get(id).map_or("", String::as_str);
        writeln!(assignment_csv, "{id},{c},{label}")?;
    }
    let (truth, found, names) = labelled(
        outcome
            .episodes
            .iter()
            .copied()
            .zip(run.assignment.iter().copied()),
        labels,
    );
    let agreement = agreement_of(&truth, &found);
    if let Some(a) = &agreement {
        let mut order: Vec<usize> = (0..names.len()).collect();
        order.sort_by(|&x, &y| names[x].cmp(&names[y]));
        write!(text, "\ncluster \\ true")?;
        for &k in &order {
            write!(text, " | {}", names[k])?;
        }
        writeln!(text)?;
        for j in 0..sys.clusters.len() {
            write!(text, "cluster {j}")?;
            for &k in &order {
                let n = truth
                    .iter()
                    .zip(&found)
                    .filter(|&(&t, &f)| t == k && f == j)
                    .count();
                write!(text, " | {n}")?;
            }
            writeln!(text)?;
        }
        writeln!(
            text,
            "\nagainst the labels of {} episodes: misclassified {} (in a cluster of another environment's majority, the paper's sense), adjusted Rand index {:.4}, outside the best one-to-one matching of clusters to environments {}",
            a.labelled, a.misclassified, a.ari, a.unmatched
        )?;
    }
    std::fs::write(dir.join("report.txt"), &text)?;
    std::fs::write(dir.join("assignment.csv"), assignment_csv)?;
    let mut trace = String::from("sweep,log_posterior\n");
    for (k, v) in run.trace.iter().enumerate() {
        writeln!(trace, "{},{v}", k + 1)?;
    }
    std::fs::write(dir.join("trace.csv"), trace)?;
    if !run.trace.is_empty() {
        plot_trace(&run.trace, &dir.join("trace.png"))?;
    }
    Ok((text, agreement))
}

fn plot_trace(trace: &[f64], out: &Path) -> Result<()> {
    figure::init();
    let (lo, hi) = trace
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    let pad = ((hi - lo) * 0.05).max(1.0);
    let root = BitMapBackend::new(out, (900, 500)).into_drawing_area();
    root.fill(&WHITE).drawn()?;
    let mut chart = figure::Frame {
        caption: "log posterior (Eq. 16) per Gibbs sweep",
        x_label_area: 40,
        y_label_area: 80,
        label_size: 14,
        x_desc: "sweep",
        y_desc: "log posterior",
        ..figure::Frame::default()
    }
    .chart(
        &root,
        1.0..trace.len().max(2) as f64,
        (lo - pad)..(hi + pad),
    )?;
    chart
        .draw_series(LineSeries::new(
            trace.iter().enumerate().map(|(k, &v)| ((k + 1) as f64, v)),
            figure::series_color(0).stroke_width(2),
        ))
        .drawn()?;
    root.present().drawn()?;
    Ok(())
}

/// One clustering to draw: a title, the episodes and each one's cluster.
pub type Panel = (String, Vec<dynamics::Episode>, Vec<usize>);

/// Fig. 13: every labelled episode's interactions as their displacement
/// distortion (observed minus baseline final position), one panel per
/// clustering, coloured by cluster and shaped by true environment.
pub fn fig13(
    inputs: &OfflineInputs,
    panels: &[Panel],
    labels: &HashMap<EpisodeId, String>,
    out: &Path,
) -> Result<()> {
    figure::init();
    let mut names: Vec<&String> = labels.values().collect();
    names.sort();
    names.dedup();
    let root = BitMapBackend::new(out, (700 * panels.len().max(1) as u32, 720)).into_drawing_area();
    root.fill(&WHITE).drawn()?;
    let areas = root.split_evenly((1, panels.len().max(1)));
    for ((title, episodes, assignment), area) in panels.iter().zip(&areas) {
        let points: Vec<(f64, f64, usize, usize)> = episodes
            .iter()
            .zip(assignment)
            .filter_map(|(e, &c)| {
                let name = labels.get(&e.id)?;
                let env = names.iter().position(|n| *n == name)?;
                Some(e.interactions.iter().map(move |i| (i, c, env)))
            })
            .flatten()
            .map(|(i, c, env)| {
                let b = inputs.baselines[i.gait as usize].displacement;
                (i.displacement[0] - b[0], i.displacement[1] - b[1], c, env)
            })
            .collect();
        let extent = points
            .iter()
            .fold(0.5_f64, |m, p| m.max(p.0.abs()).max(p.1.abs()))
            * 1.05;
        let mut chart = figure::Frame {
            caption: title,
            caption_size: 18,
            x_label_area: 40,
            y_label_area: 50,
            label_size: 13,
            x_desc: "distortion dx (m)",
            y_desc: "distortion dy (m)",
            ..figure::Frame::default()
        }
        .chart(area, -extent..extent, -extent..extent)?;
        for (env, name) in names.iter().enumerate() {
            let style = |c: usize| figure::series_color(c).filled();
            let mine: Vec<_> = points.iter().filter(|p| p.3 == env).collect();
            let label = format!(
                "{name} (marker {})",
                ["circle", "square", "triangle", "cross"][env % 4]
            );
            let drawn = match env % 4 {
                0 => chart
                    .draw_series(mine.iter().map(|p| {
                        EmptyElement::at((p.0, p.1)) + Circle::new((0, 0), 4, style(p.2))
                    })),
                1 => chart.draw_series(mine.iter().map(|p| {
                    EmptyElement::at((p.0, p.1)) + Rectangle::new([(-4, -4), (4, 4)], style(p.2))
                })),
                2 => chart.draw_series(mine.iter().map(|p| {
                    EmptyElement::at((p.0, p.1)) + TriangleMarker::new((0, 0), 5, style(p.2))
                })),
                _ => chart.draw_series(
                    mine.iter()
                        .map(|p| EmptyElement::at((p.0, p.1)) + Cross::new((0, 0), 5, style(p.2))),
                ),
            }
            .drawn()?;
            drawn
                .label(label)
                .legend(|(x, y)| Circle::new((x, y), 4, BLACK.filled()));
        }
        figure::Legend {
            font_size: 13,
            ..figure::Legend::default()
        }
        .draw(&mut chart)?;
    }
    root.present().drawn()?;
    Ok(())
}
