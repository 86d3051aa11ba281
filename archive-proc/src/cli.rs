//! `archive-proc serve`'s command line, typed: a supervisor builds a
//! [`ServeArgs`] and spawns the archive with [`ServeArgs::to_args`].

use std::path::PathBuf;

use ipc_ports::argv::Argv;

/// A representation as the command line names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Repr {
    /// Displacement-based: dx, dy.
    Xy,
    /// Arc-based: v, omega, phi.
    Arc,
}

impl From<Repr> for dynamics::Representation {
    fn from(r: Repr) -> Self {
        match r {
            Repr::Xy => Self::Displacement,
            Repr::Arc => Self::Arc,
        }
    }
}

impl Repr {
    /// Its name on the command line (the representation's short name).
    pub fn name(self) -> &'static str {
        dynamics::Representation::from(self).short_name()
    }
}

impl From<dynamics::Representation> for Repr {
    fn from(r: dynamics::Representation) -> Self {
        match r {
            dynamics::Representation::Displacement => Self::Xy,
            dynamics::Representation::Arc => Self::Arc,
        }
    }
}

/// `archive-proc serve`: answer the robots' episode uploads, each after the
/// episode is durably stored, and (with `--offline`) re-cluster while
/// serving.
#[derive(clap::Args, Clone, Debug, PartialEq, Eq)]
pub struct ServeArgs {
    /// The archive (created if missing).
    #[arg(long, value_name = "FILE")]
    pub db: PathBuf,
    /// Bind the archive to this repertoire: episodes of another
    /// repertoire, or with gait indices outside it, are refused.
    #[arg(long, value_name = "FILE.rep")]
    pub repertoire: Option<PathBuf>,
    /// Service namespace (the pipeline's).
    #[arg(long, default_value = ipc_types::DEFAULT_NAMESPACE)]
    pub namespace: String,
    /// Re-cluster while serving, with this offline directory's kept
    /// repertoire, basis and priors, and publish every new adaptation
    /// system on the adaptation-system service (off the upload path).
    #[arg(long, value_name = "DIR")]
    pub offline: Option<PathBuf>,
    /// Where the systems are saved (default: DB with `.systems`
    /// appended); the latest is republished at start.
    #[arg(long, value_name = "DIR", requires = "offline")]
    pub systems: Option<PathBuf>,
    /// Representation of the systems: xy or arc.
    #[arg(long, value_enum, default_value_t = Repr::Xy)]
    pub representation: Repr,
    /// New interactions that make a new clustering due.
    #[arg(long, default_value_t = dpmm::gibbs::LARGE_THRESHOLD as u64)]
    pub recluster_every: u64,
    /// Sweeps of the first clustering.
    #[arg(long, default_value_t = dpmm::gibbs::SWEEPS)]
    pub sweeps: usize,
    /// Incremental sweeps of each later clustering (Fig. 17: 20).
    #[arg(long, default_value_t = dpmm::gibbs::UPDATE_SWEEPS)]
    pub sweeps_more: usize,
    /// Seed of the clusterings.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Nice value of the clustering (0 normal, 19 lowest): below the
    /// robots' control loops, so it takes the CPU they leave.
    #[arg(long, default_value_t = crate::recluster::CLUSTERING_NICE)]
    pub clustering_nice: i32,
    /// Split-merge proposals per incremental sweep of an update (Jain and
    /// Neal's moves, `dpmm::gibbs::split_merge`), so that a large cluster
    /// that should split can. Only an archive swept incrementally has them
    /// (one larger than 9 x its new episodes + 256; a smaller one is swept
    /// whole). Off by default: each proposal rescans both clusters'
    /// members, a few seconds per update at 100,000 episodes
    /// (`docs/method.md`, item 16).
    #[arg(long, default_value_t = 0)]
    pub split_merge: usize,
    /// Also serve robots on other hosts over zenoh, listening here
    /// (`tls/0.0.0.0:7447`; `tcp/...` only with --insecure);
    /// comma-separated for several addresses. Their uplinks upload to it
    /// and read the systems from it.
    #[arg(long, value_name = "ENDPOINT", value_delimiter = ',')]
    pub zenoh_listen: Vec<String>,
    /// The fleet's certificates (`colearn certs`): mutual TLS, and an
    /// access rule per robot of its manifest.
    #[arg(long, value_name = "DIR", requires = "zenoh_listen")]
    pub certs: Option<PathBuf>,
    /// Plain TCP without authentication, for tests on loopback.
    #[arg(long, requires = "zenoh_listen")]
    pub insecure: bool,
    /// The fleet's name, its keys' second segment (default: the
    /// certificates' fleet, or "colearn" when insecure).
    #[arg(long, requires = "zenoh_listen")]
    pub fleet: Option<String>,
    /// Fault injection for tests: drop the replies to the first N network
    /// uploads that store an episode, after the commit.
    #[arg(long, value_name = "N", default_value_t = 0, requires = "zenoh_listen")]
    pub fault_drop_replies: u32,
}

/// The subcommand of [`ServeArgs`].
pub const SERVE: &str = "serve";

impl ServeArgs {
    /// An archive serving `db` in `namespace` that does not re-cluster,
    /// with every other option at its default.
    pub fn storing(db: PathBuf, namespace: &str) -> Self {
        Self {
            db,
            repertoire: None,
            namespace: namespace.to_owned(),
            offline: None,
            systems: None,
            representation: Repr::Xy,
            recluster_every: dpmm::gibbs::LARGE_THRESHOLD as u64,
            sweeps: dpmm::gibbs::SWEEPS,
            sweeps_more: dpmm::gibbs::UPDATE_SWEEPS,
            seed: 1,
            clustering_nice: crate::recluster::CLUSTERING_NICE,
            split_merge: 0,
            zenoh_listen: Vec::new(),
            certs: None,
            insecure: false,
            fleet: None,
            fault_drop_replies: 0,
        }
    }

    /// The command line (`serve` and its flags) that parses back to `self`.
    pub fn to_args(&self) -> Vec<String> {
        Argv::new()
            .word(SERVE)
            .path("--db", &self.db)
            .option_path("--repertoire", self.repertoire.as_deref())
            .value("--namespace", &self.namespace)
            .option_path("--offline", self.offline.as_deref())
            .option_path("--systems", self.systems.as_deref())
            .value("--representation", self.representation.name())
            .value("--recluster-every", self.recluster_every)
            .value("--sweeps", self.sweeps)
            .value("--sweeps-more", self.sweeps_more)
            .value("--seed", self.seed)
            .value("--clustering-nice", self.clustering_nice)
            .value("--split-merge", self.split_merge)
            .list("--zenoh-listen", &self.zenoh_listen)
            .option_path("--certs", self.certs.as_deref())
            .switch("--insecure", self.insecure)
            .option("--fleet", self.fleet.as_ref())
            .option(
                "--fault-drop-replies",
                (self.fault_drop_replies > 0).then_some(self.fault_drop_replies),
            )
            .into_vec()
    }

    /// The network side it asks for (`None` without `--zenoh-listen`).
    pub fn net(&self) -> Result<Option<crate::net::NetConfig>, archive_link::LinkError> {
        if self.zenoh_listen.is_empty() {
            return Ok(None);
        }
        let resolved = archive_link::resolve(
            self.certs.as_deref(),
            self.insecure,
            self.fleet.as_deref(),
            archive_link::Side::Archive,
        )?;
        Ok(Some(crate::net::NetConfig {
            listen: self.zenoh_listen.clone(),
            security: resolved.security,
            keys: resolved.keys,
            robots: resolved.robots,
            drop_replies_after_commit: self.fault_drop_replies,
        }))
    }

    /// The re-clustering it asks for (`None` without `--offline`).
    pub fn recluster(&self) -> Option<crate::recluster::ReclusterConfig> {
        let offline = self.offline.clone()?;
        Some(crate::recluster::ReclusterConfig {
            offline,
            systems_dir: self
                .systems
                .clone()
                .unwrap_or_else(|| crate::recluster::default_systems_dir(&self.db)),
            representation: self.representation.into(),
            every_interactions: self.recluster_every,
            sweeps_first: self.sweeps,
            sweeps_more: self.sweeps_more,
            seed: self.seed,
            // One core for the clustering: the robots' control loops
            // need the others.
            threads: 1,
            nice: self.clustering_nice,
            split_merge: self.split_merge,
        })
    }
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    #[derive(Parser, Debug)]
    enum Probe {
        Serve(ServeArgs),
    }

    fn round_trip(args: &ServeArgs) {
        let argv = std::iter::once("archive-proc".to_owned()).chain(args.to_args());
        let Probe::Serve(parsed) = Probe::parse_from(argv);
        assert_eq!(&parsed, args);
    }

    #[test]
    fn the_command_line_parses_back_to_the_arguments() {
        let mut args = ServeArgs::storing("out/archive.db".into(), "ns");
        round_trip(&args);
        args.repertoire = Some("out/kept.rep".into());
        args.offline = Some("out/offline".into());
        args.systems = Some("out/systems".into());
        args.representation = Repr::Arc;
        args.recluster_every = 2;
        args.sweeps = 7;
        args.sweeps_more = 3;
        args.seed = 11;
        args.clustering_nice = 0;
        args.split_merge = 2;
        round_trip(&args);
        args.zenoh_listen = vec!["tcp/127.0.0.1:7447".into(), "tcp/10.0.0.1:7447".into()];
        args.insecure = true;
        args.fleet = Some("yard".into());
        args.fault_drop_replies = 2;
        round_trip(&args);
        args.insecure = false;
        args.certs = Some("out/certs".into());
        round_trip(&args);
    }
}
