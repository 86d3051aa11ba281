//! A sharing fleet over zenoh: where its archive listens, the run's
//! certificates, each robot's uplink and its spool, and with `--hosts
//! netns` each robot's host ([`crate::hosts`]).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use supervisor::live::{self, Managed};

use crate::hosts::Hosts;

/// A sharing fleet over zenoh: where its archive listens, how the link is
/// secured, and where each robot is.
#[derive(Debug)]
pub(crate) struct NetPlan {
    port: u16,
    /// The run's certificates (`None`: plain TCP, `--insecure`).
    pub(crate) certs: Option<PathBuf>,
    /// Each robot on a host of its own (`--hosts netns`); `None`: all on
    /// loopback.
    pub(crate) hosts: Option<Hosts>,
}

impl NetPlan {
    /// Certificates for `robots` in `dir` (unless `insecure`), naming
    /// every address the archive is reached at, and a free port.
    pub(crate) fn new(
        dir: &Path,
        robots: &[u32],
        insecure: bool,
        hosts: Option<Hosts>,
    ) -> Result<Self> {
        let certs = if insecure {
            None
        } else {
            let certs = dir.join("certs");
            let mut archive_hosts = vec!["127.0.0.1".to_owned()];
            if let Some(hosts) = &hosts {
                archive_hosts.extend(hosts.all().iter().map(|h| h.archive_ip.to_string()));
            }
            archive_link::FleetCerts::create(
                &certs,
                archive_link::FleetManifest {
                    fleet: archive_link::DEFAULT_FLEET.to_owned(),
                    robots: robots.to_vec(),
                    archive_hosts,
                },
            )?;
            Some(certs)
        };
        // A port nothing listens on now (the archive binds it next).
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .context("finding a free loopback port for the archive")?
            .port();
        Ok(Self { port, certs, hosts })
    }

    fn endpoint_at(&self, address: &str) -> String {
        let protocol = if self.certs.is_some() { "tls" } else { "tcp" };
        format!("{protocol}/{address}:{}", self.port)
    }

    /// Where the archive listens: loopback, or its end of each robot's
    /// link.
    pub(crate) fn listen(&self) -> Vec<String> {
        match &self.hosts {
            None => vec![self.endpoint_at("127.0.0.1")],
            Some(hosts) => hosts
                .all()
                .iter()
                .map(|h| self.endpoint_at(&h.archive_ip.to_string()))
                .collect(),
        }
    }

    /// Where robot `robot`'s uplink reaches the archive.
    fn archive_for(&self, robot: u32) -> String {
        match self.hosts.as_ref().and_then(|h| h.of(robot)) {
            Some(host) => self.endpoint_at(&host.archive_ip.to_string()),
            None => self.endpoint_at("127.0.0.1"),
        }
    }

    /// The network namespace robot `robot`'s processes run in, if it has
    /// a host of its own.
    pub(crate) fn network_of(&self, robot: u32) -> Option<PathBuf> {
        Some(self.hosts.as_ref()?.of(robot)?.netns_path())
    }

    /// Robot `robot`'s uplink in `namespace`, on the robot's host.
    pub(crate) fn uplink(&self, robot: u32, namespace: &str, dir: &Path) -> Result<Managed> {
        let args = uplink_proc::UplinkArgs {
            archive: self.archive_for(robot),
            robot,
            namespace: namespace.to_owned(),
            spool: uplink_spool(dir, robot),
            certs: self.certs.clone(),
            insecure: self.certs.is_none(),
            fleet: None,
        };
        Managed::spawn_in_network(
            "uplink",
            &live::binaries_dir()?.join("uplink-proc"),
            &args.to_args(),
            &dir.join(format!("uplink-{robot}.log")),
            &[],
            self.network_of(robot).as_deref(),
        )
    }
}

/// Robot `robot`'s uplink spool under `dir`.
fn uplink_spool(dir: &Path, robot: u32) -> PathBuf {
    dir.join(format!("uplink-spool-{robot}"))
}

/// Episodes still in the uplinks' spools (not yet held by the archive).
pub(crate) fn spooled(dir: &Path, robots: &[u32]) -> usize {
    robots
        .iter()
        .filter_map(|&r| std::fs::read_dir(uplink_spool(dir, r)).ok())
        .flat_map(|entries| entries.filter_map(|e| e.ok()))
        .filter(|e| e.path().extension().is_some_and(|x| x == "episode"))
        .count()
}
