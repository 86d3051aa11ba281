//! The zenoh sessions of the link, every setting that matters set here and
//! explicitly: the archive's (router mode, listening) and an uplink's
//! (client mode, connecting to the archive only).
//!
//! - **Scouting off** (multicast and gossip): a robot reaches the archive
//!   at the endpoint it is given, never a router that answered a multicast.
//! - **Link lease** [`LEASE`]: a dead link (a cable, a killed archive) is
//!   noticed within it, and the archive's liveliness token goes with it.
//! - **A client that waits**: an uplink started before its archive, or
//!   whose archive went away, retries the connection forever (backoff up
//!   to [`RECONNECT_MAX`]) instead of failing.
//! - **Security**: [`Security::MutualTls`] by default; plain TCP only as
//!   [`Security::Insecure`], which a `tls/` endpoint refuses and a `tcp/`
//!   one requires, so a typo cannot downgrade a fleet. With TLS, the
//!   archive demands a client certificate of the fleet's CA, and an access
//!   rule per robot ([`access_rules`]) lets a robot upload only under its
//!   own name and read only the systems; everything else is denied.

use std::path::PathBuf;
use std::time::Duration;

use zenoh::Config;

use crate::LinkError;
use crate::keys::{FleetKeys, robot_name};

/// The link lease: a silent link is closed after this long.
pub const LEASE: Duration = Duration::from_secs(3);
/// Keep-alive messages per lease.
pub const KEEP_ALIVES_PER_LEASE: u32 = 4;
/// A client's first reconnection wait.
pub const RECONNECT_FIRST: Duration = Duration::from_millis(200);
/// A client's longest reconnection wait.
pub const RECONNECT_MAX: Duration = Duration::from_secs(2);
/// How long a query waits for its replies unless it says otherwise.
pub const QUERY_TIMEOUT: Duration = Duration::from_secs(10);

/// A certificate, its private key and the CA that signs its peers'.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TlsIdentity {
    /// The fleet's CA certificate (PEM).
    pub ca: PathBuf,
    /// This side's certificate (PEM).
    pub certificate: PathBuf,
    /// This side's private key (PEM).
    pub private_key: PathBuf,
}

impl TlsIdentity {
    /// Refuses an identity whose files are missing, naming the first.
    pub fn check(&self) -> Result<(), LinkError> {
        for path in [&self.ca, &self.certificate, &self.private_key] {
            if !path.is_file() {
                return Err(LinkError::Certificate(format!(
                    "{} is missing (make the fleet's certificates with `colearn certs`)",
                    path.display()
                )));
            }
        }
        Ok(())
    }
}

/// How the link is secured.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Security {
    /// Mutual TLS with the fleet's CA.
    MutualTls(TlsIdentity),
    /// Plain TCP, unauthenticated: for tests on loopback only.
    Insecure,
}

fn set(config: &mut Config, key: &str, value: impl Into<String>) -> Result<(), LinkError> {
    let value = value.into();
    config
        .insert_json5(key, &value)
        .map_err(|e| LinkError::Config(format!("{key} = {value}: {e}")))
}

fn json_string(s: &str) -> String {
    serde_json::to_string(s).unwrap_or_default()
}

fn json_path(path: &std::path::Path) -> String {
    json_string(&path.to_string_lossy())
}

/// Checks `endpoint` against `security`: `tls/` with TLS, `tcp/` only
/// insecure.
fn check_endpoint(endpoint: &str, security: &Security) -> Result<(), LinkError> {
    let protocol = endpoint.split_once('/').map(|(p, _)| p).unwrap_or("");
    match (protocol, security) {
        ("tls", Security::MutualTls(_)) | ("tcp", Security::Insecure) => Ok(()),
        ("tcp", Security::MutualTls(_)) => Err(LinkError::Config(format!(
            "{endpoint}: plain TCP carries robots' episodes unauthenticated; use a tls/ \
             endpoint, or say --insecure (loopback tests only)"
        ))),
        ("tls", Security::Insecure) => Err(LinkError::Config(format!(
            "{endpoint}: a tls/ endpoint needs the fleet's certificates, not --insecure"
        ))),
        _ => Err(LinkError::Config(format!(
            "{endpoint}: not an endpoint colearn speaks (tls/HOST:PORT, or tcp/HOST:PORT with \
             --insecure)"
        ))),
    }
}

fn common(config: &mut Config, mode: &str) -> Result<(), LinkError> {
    set(config, "mode", json_string(mode))?;
    set(config, "scouting/multicast/enabled", "false")?;
    set(config, "scouting/gossip/enabled", "false")?;
    set(config, "adminspace/enabled", "false")?;
    set(
        config,
        "transport/link/tx/lease",
        LEASE.as_millis().to_string(),
    )?;
    set(
        config,
        "transport/link/tx/keep_alive",
        KEEP_ALIVES_PER_LEASE.to_string(),
    )?;
    set(
        config,
        "queries_default_timeout",
        QUERY_TIMEOUT.as_millis().to_string(),
    )?;
    // No shared memory between a robot and its archive: other hosts.
    Ok(())
}

/// Mutual TLS with `identity` on the `side` ("listen" or "connect") of
/// the link. zenoh sends a client's certificate only with mTLS on at the
/// client too, so both ends set it.
fn mutual_tls(config: &mut Config, identity: &TlsIdentity, side: &str) -> Result<(), LinkError> {
    identity.check()?;
    set(
        config,
        "transport/link/tls/root_ca_certificate",
        json_path(&identity.ca),
    )?;
    set(
        config,
        &format!("transport/link/tls/{side}_certificate"),
        json_path(&identity.certificate),
    )?;
    set(
        config,
        &format!("transport/link/tls/{side}_private_key"),
        json_path(&identity.private_key),
    )?;
    set(config, "transport/link/tls/enable_mtls", "true")
}

/// The archive's session: a router listening on `endpoints` (one per
/// address it serves on), serving the fleet of `keys` whose robots are
/// `robots` (each gets an access rule).
pub fn archive_config(
    endpoints: &[String],
    security: &Security,
    keys: &FleetKeys,
    robots: &[u32],
) -> Result<Config, LinkError> {
    if endpoints.is_empty() {
        return Err(LinkError::Config(
            "the archive needs at least one endpoint to listen on".into(),
        ));
    }
    for endpoint in endpoints {
        check_endpoint(endpoint, security)?;
    }
    let mut config = Config::default();
    common(&mut config, "router")?;
    let listed: Vec<String> = endpoints.iter().map(|e| json_string(e)).collect();
    set(
        &mut config,
        "listen/endpoints",
        format!("[{}]", listed.join(", ")),
    )?;
    set(&mut config, "connect/endpoints", "[]")?;
    if let Security::MutualTls(identity) = security {
        mutual_tls(&mut config, identity, "listen")?;
        set(
            &mut config,
            "transport/link/tls/close_link_on_expiration",
            "true",
        )?;
        set(
            &mut config,
            "access_control",
            access_rules(keys, robots).to_string(),
        )?;
    }
    Ok(config)
}

/// An uplink's session: a client of the archive at `endpoint`.
pub fn uplink_config(endpoint: &str, security: &Security) -> Result<Config, LinkError> {
    check_endpoint(endpoint, security)?;
    let mut config = Config::default();
    common(&mut config, "client")?;
    set(
        &mut config,
        "connect/endpoints",
        format!("[{}]", json_string(endpoint)),
    )?;
    // Wait for the archive for ever, and do not exit when it is not there.
    set(&mut config, "connect/timeout_ms", "-1")?;
    set(&mut config, "connect/exit_on_failure", "false")?;
    set(
        &mut config,
        "connect/retry",
        format!(
            "{{ period_init_ms: {}, period_max_ms: {}, period_increase_factor: 2 }}",
            RECONNECT_FIRST.as_millis(),
            RECONNECT_MAX.as_millis()
        ),
    )?;
    set(&mut config, "listen/endpoints", "[]")?;
    if let Security::MutualTls(identity) = security {
        mutual_tls(&mut config, identity, "connect")?;
        set(
            &mut config,
            "transport/link/tls/verify_name_on_connect",
            "true",
        )?;
    }
    Ok(config)
}

/// The archive's access rules: deny by default; robot `r` (its
/// certificate's common name [`robot_name`]) may query only under its own
/// upload key and be answered there, and every robot may subscribe to and
/// query the systems and watch the archive's liveliness.
pub fn access_rules(keys: &FleetKeys, robots: &[u32]) -> serde_json::Value {
    use serde_json::json;
    let mut rules = vec![
        json!({
            "id": "read-systems-in",
            "messages": ["declare_subscriber", "query", "declare_liveliness_subscriber", "liveliness_query"],
            "flows": ["ingress"],
            "permission": "allow",
            "key_exprs": [keys.systems(), keys.latest_system(), keys.alive()],
        }),
        json!({
            "id": "read-systems-out",
            "messages": ["put", "reply", "liveliness_token", "declare_queryable"],
            "flows": ["egress"],
            "permission": "allow",
            "key_exprs": [keys.systems(), keys.latest_system(), keys.alive()],
        }),
    ];
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    for &robot in robots {
        let name = robot_name(robot);
        rules.push(json!({
            "id": format!("upload-{name}-in"),
            "messages": ["query"],
            "flows": ["ingress"],
            "permission": "allow",
            "key_exprs": [keys.robot_episodes(robot)],
        }));
        rules.push(json!({
            "id": format!("upload-{name}-out"),
            "messages": ["reply", "declare_queryable"],
            "flows": ["egress"],
            "permission": "allow",
            "key_exprs": [keys.robot_episodes(robot)],
        }));
        subjects.push(json!({ "id": name, "cert_common_names": [name] }));
        policies.push(json!({
            "id": format!("{name}-policy"),
            "rules": ["read-systems-in", "read-systems-out", format!("upload-{name}-in"), format!("upload-{name}-out")],
            "subjects": [name],
        }));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_endpoint_must_match_the_security_asked_for() {
        let tls = Security::MutualTls(TlsIdentity {
            ca: "/nonexistent/ca.pem".into(),
            certificate: "/nonexistent/a.pem".into(),
            private_key: "/nonexistent/a.key".into(),
        });
        assert!(
            uplink_config("tcp/127.0.0.1:7447", &tls)
                .unwrap_err()
                .to_string()
                .contains("--insecure")
        );
        assert!(uplink_config("tls/127.0.0.1:7447", &Security::Insecure).is_err());
        assert!(uplink_config("udp/127.0.0.1:7447", &Security::Insecure).is_err());
        // Missing files are named.
        let e = uplink_config("tls/127.0.0.1:7447", &tls)
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/ca.pem"), "{e}");
        assert!(uplink_config("tcp/127.0.0.1:7447", &Security::Insecure).is_ok());
        let keys = FleetKeys::new("f").unwrap();
        let endpoints = |e: &[&str]| e.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert!(
            archive_config(
                &endpoints(&["tcp/127.0.0.1:7447", "tcp/10.0.0.1:7447"]),
                &Security::Insecure,
                &keys,
                &[1]
            )
            .is_ok()
        );
        assert!(archive_config(&[], &Security::Insecure, &keys, &[1]).is_err());
    }

    #[test]
    fn access_rules_parse_as_zenoh_reads_them() {
        let keys = FleetKeys::new("f").unwrap();
        let mut config = Config::default();
        set(
            &mut config,
            "access_control",
            access_rules(&keys, &[201, 202]).to_string(),
        )
        .unwrap();
    }
}
