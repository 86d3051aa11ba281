//! `uplink-proc serve`'s command line, typed: `colearn fleet --transport
//! zenoh` builds an [`UplinkArgs`] and spawns the uplink with
//! [`UplinkArgs::to_args`].

use std::path::PathBuf;

use ipc_ports::argv::Argv;

use crate::link::LinkConfig;
use crate::serve::UplinkConfig;

/// `uplink-proc serve`: offer the archive's services to one robot's
/// processes and forward them to an archive on another host over zenoh.
#[derive(clap::Args, Clone, Debug, PartialEq, Eq)]
pub struct UplinkArgs {
    /// The archive's endpoint (`tls/HOST:7447`; `tcp/...` with --insecure).
    #[arg(long, value_name = "ENDPOINT")]
    pub archive: String,
    /// The robot whose episodes this uplink carries (its certificate is
    /// `robot-ID` of --certs).
    #[arg(long)]
    pub robot: u32,
    /// The robot's iceoryx2 namespace.
    #[arg(long, default_value = ipc_types::DEFAULT_NAMESPACE)]
    pub namespace: String,
    /// The spool: episodes answered locally and not yet held by the
    /// archive (created if missing; an earlier uplink's are sent first).
    #[arg(long, value_name = "DIR")]
    pub spool: PathBuf,
    /// The fleet's certificates (`colearn certs`): mutual TLS as robot-ID.
    #[arg(long, value_name = "DIR")]
    pub certs: Option<PathBuf>,
    /// Plain TCP without authentication, for tests on loopback.
    #[arg(long)]
    pub insecure: bool,
    /// The fleet's name (default: the certificates' fleet, or "colearn"
    /// when insecure).
    #[arg(long)]
    pub fleet: Option<String>,
}

/// The subcommand of [`UplinkArgs`].
pub const SERVE: &str = "serve";

impl UplinkArgs {
    /// The command line (`serve` and its flags) that parses back to `self`.
    pub fn to_args(&self) -> Vec<String> {
        Argv::new()
            .word(SERVE)
            .value("--archive", &self.archive)
            .value("--robot", self.robot)
            .value("--namespace", &self.namespace)
            .path("--spool", &self.spool)
            .option_path("--certs", self.certs.as_deref())
            .switch("--insecure", self.insecure)
            .option("--fleet", self.fleet.as_ref())
            .into_vec()
    }

    /// What it asks for.
    pub fn config(&self) -> Result<UplinkConfig, archive_link::LinkError> {
        let resolved = archive_link::resolve(
            self.certs.as_deref(),
            self.insecure,
            self.fleet.as_deref(),
            archive_link::Side::Robot(self.robot),
        )?;
        Ok(UplinkConfig {
            names: ipc_types::ServiceNames::new(&self.namespace, self.robot),
            spool: self.spool.clone(),
            link: LinkConfig {
                endpoint: self.archive.clone(),
                security: resolved.security,
                keys: resolved.keys,
                robot: self.robot,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use clap::Parser;

    use super::*;

    #[derive(Parser, Debug)]
    enum Probe {
        Serve(UplinkArgs),
    }

    #[test]
    fn the_command_line_parses_back_to_the_arguments() {
        let mut args = UplinkArgs {
            archive: "tcp/127.0.0.1:7447".into(),
            robot: 201,
            namespace: "ns".into(),
            spool: "out/uplink".into(),
            certs: None,
            insecure: true,
            fleet: Some("yard".into()),
        };
        for _ in 0..2 {
            let argv = std::iter::once("uplink-proc".to_owned()).chain(args.to_args());
            let Probe::Serve(parsed) = Probe::parse_from(argv);
            assert_eq!(parsed, args);
            args.insecure = false;
            args.certs = Some("out/certs".into());
            args.fleet = None;
        }
        // Neither TLS nor --insecure: refused with what to do.
        args.certs = None;
        let e = args.config().unwrap_err().to_string();
        assert!(e.contains("--insecure") && e.contains("--certs"), "{e}");
    }
}
