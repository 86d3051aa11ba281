//! Diagnostic: for every labelled episode, the terms a sweep compares when
//! the others sit in their true clusters.
//!
//! `diagnose_clusters DB OFFLINE [xy|arc]`; environment variables:
//! `SCALE=F` multiplies every sample's noise variance by F first,
//! `PAIR=L1,L2,...` prints each episode's log likelihood per output under
//! those samples, `DETAIL=I [SAMPLE=L]` prints episode I's distortions
//! against sample L's mean.
use archive_proc::Archive;
use archive_proc::cluster::{OfflineInputs, usable};
use dpmm::gibbs::{Clustering, GibbsConfig};
use dpmm::likelihood::LikelihoodTable;
use dynamics::{RepertoireId, Representation};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let archive = Archive::open_existing(std::path::Path::new(&args[1]))?;
    let inputs = OfflineInputs::load(std::path::Path::new(&args[2]))?;
    let repr = if args.get(3).map(String::as_str) == Some("arc") {
        Representation::Arc
    } else {
        Representation::Displacement
    };
    let (episodes, _) = usable(
        archive.episodes()?,
        RepertoireId::of(&inputs.kept),
        inputs.kept.len(),
    );
    let labels = archive.labels()?;
    let truth: Vec<String> = episodes.iter().map(|e| labels[&e.id].0.clone()).collect();
    let data = archive_proc::cluster::episode_data(&episodes, &inputs, repr)?;
    let mut samples = inputs.sample_params(repr);
    if let Ok(m) = std::env::var("SCALE") {
        let m: f64 = m.parse()?;
        for s in &mut samples {
            for p in s.iter_mut() {
                p.noise_variance *= m;
            }
        }
    }
    let table = LikelihoodTable::compute(&data, &samples, 2)?;
    let mut c = Clustering::new(&table, &data, &samples, GibbsConfig::default())?;
    for i in 0..episodes.len() {
        let same: Vec<usize> = (0..episodes.len())
            .filter(|&k| k != i && truth[k] == truth[i])
            .collect();
        let new = c.log_predictive_given(i, &[])?;
        let own = c.log_predictive_given(i, &same)? + (same.len() as f64).ln();
        let best_other = (0..episodes.len())
            .filter(|&k| truth[k] != truth[i])
            .map(|k| truth[k].clone())
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .map(|t| {
                let m: Vec<usize> = (0..episodes.len()).filter(|&k| truth[k] == t).collect();
                c.log_predictive_given(i, &m).unwrap() + (m.len() as f64).ln()
            })
            .fold(f64::NEG_INFINITY, f64::max);
        let row = table.row(i);
        let (bl, bv) = row
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .unwrap();
        println!(
            "{i:2} {:8} n={:2} new={new:8.2} own+ln(n)={own:8.2} other={best_other:8.2} best sample {bl:3} ({bv:8.2}) {}",
            truth[i],
            data[i].interactions,
            if own > new { "joins" } else { "SPLITS" }
        );
    }
    let names: Vec<String> = truth
        .iter()
        .cloned()
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let start: Vec<Option<usize>> = truth
        .iter()
        .map(|t| names.iter().position(|n| n == t))
        .collect();
    let at_truth = c.run_from(&start, 0)?;
    let from_truth = c.run_from(&start, 200)?;
    let mut fresh = Clustering::new(&table, &data, &samples, GibbsConfig::default())?;
    let found = fresh.run()?;
    println!(
        "log posterior: truth {:.2}; 200 sweeps from truth {:.2} ({} clusters); from singletons {:.2} ({} clusters)",
        at_truth.log_posterior,
        from_truth.log_posterior,
        from_truth.clusters(),
        found.log_posterior,
        found.clusters()
    );
    if let Ok(pair) = std::env::var("PAIR") {
        let ls: Vec<usize> = pair.split(',').map(|x| x.parse().unwrap()).collect();
        for (i, e) in data.iter().enumerate() {
            let mut line = format!("{i:2} {:6}", truth[i]);
            for &l in &ls {
                for (o, d) in e.datasets.iter().enumerate() {
                    let m = dpmm::observation::model(&samples[l][o])?;
                    line += &format!(" {:8.2}", m.log_marginal_likelihood(d)?);
                }
                line += " |";
            }
            println!("{line}");
        }
    }
    if let Ok(d) = std::env::var("DETAIL") {
        let i: usize = d.parse()?;
        let l: usize = std::env::var("SAMPLE")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(5);
        for (o, p) in samples[l].iter().enumerate() {
            println!(
                "sample {l} output {o}: w {:?} ls {:?} sf2 {:.4} sn2 {:.5}",
                p.weights, p.length_scales, p.signal_variance, p.noise_variance
            );
        }
        for (k, it) in episodes[i].interactions.iter().enumerate() {
            let g = it.gait as usize;
            let b = &inputs.baselines[g];
            let mut line = format!(
                "  {k:2} gait {g:3} spread ({:.3},{:.3})",
                b.spread[0], b.spread[1]
            );
            for (o, ds) in data[i].datasets.iter().enumerate() {
                let x = ds.inputs().row(k);
                let m: f64 = x
                    .iter()
                    .zip(&samples[l][o].weights)
                    .map(|(a, b)| a * b)
                    .sum();
                line += &format!(" | y{o} {:+.3} mean {:+.3}", ds.targets()[k], m);
            }
            println!("{line}");
        }
    }
    Ok(())
}
