//! A fleet's private certificate authority and certificates (`colearn
//! certs`): the archive's, and one per robot, each robot's common name its
//! [`robot_name`], which the archive's access rules bind to its upload key.
//!
//! A directory holds one fleet:
//!
//! ```text
//! fleet.toml            the fleet's name, its robots and the archive's host names
//! ca.pem   ca.key       the fleet's CA (keep ca.key offline in a deployment)
//! archive.pem/.key      the archive's server certificate (names: the hosts)
//! robot-<id>.pem/.key   each robot's client certificate
//! ```
//!
//! Keys are ECDSA P-256, written readable by their owner only. A robot of
//! another fleet holds another CA's certificate, which the archive's TLS
//! refuses before any message.

use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use rcgen::{
    BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer, KeyPair,
    KeyUsagePurpose, SanType,
};
use serde::{Deserialize, Serialize};

use crate::LinkError;
use crate::config::TlsIdentity;
use crate::keys::{FleetKeys, robot_name};

/// The manifest's file name.
pub const MANIFEST: &str = "fleet.toml";
/// The CA's certificate.
pub const CA_CERTIFICATE: &str = "ca.pem";
const CA_KEY: &str = "ca.key";
/// The archive's certificate's stem.
pub const ARCHIVE: &str = "archive";

/// How many years the certificates are valid from the day they are made.
pub const VALID_YEARS: i32 = 10;

/// What `colearn certs` writes: the fleet, its robots and where the
/// archive is reached.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FleetManifest {
    /// The fleet's name (its keys' second segment).
    pub fleet: String,
    /// The robots that hold a certificate.
    pub robots: Vec<u32>,
    /// The archive's host names and addresses (its certificate's subject
    /// alternative names, which a robot checks when it connects).
    pub archive_hosts: Vec<String>,
}

/// A directory of a fleet's certificates.
#[derive(Clone, Debug)]
pub struct FleetCerts {
    dir: PathBuf,
    manifest: FleetManifest,
}

fn write_private(path: &Path, text: &str) -> Result<(), LinkError> {
    let io = |source| LinkError::Io {
        path: path.to_owned(),
        source,
    };
    let mut options = fs::OpenOptions::new();
    options.write(true).create(true).truncate(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt as _;
        options.mode(0o600);
    }
    let mut file = options.open(path).map_err(io)?;
    file.write_all(text.as_bytes()).map_err(io)?;
    file.sync_all().map_err(io)
}

fn write_public(path: &Path, text: &str) -> Result<(), LinkError> {
    fs::write(path, text).map_err(|source| LinkError::Io {
        path: path.to_owned(),
        source,
    })
}

fn cert_error(what: &str) -> impl FnOnce(rcgen::Error) -> LinkError + '_ {
    move |e| LinkError::Certificate(format!("{what}: {e}"))
}

/// Today's date (UTC), from the system clock, for the validity window.
fn today() -> (i32, u8, u8) {
    let days = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs() / 86_400) as i64;
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = (doy - (153 * mp + 2) / 5 + 1) as u8;
    let month = if mp < 10 { mp + 3 } else { mp - 9 } as u8;
    let year = (yoe + era * 400 + i64::from(month <= 2)) as i32;
    (year, month, day)
}

fn validity(params: &mut CertificateParams) {
    let (year, month, day) = today();
    // A day's slack before today, for clocks a little behind.
    params.not_before =
        rcgen::date_time_ymd(year, month, day) - std::time::Duration::from_secs(86_400);
    params.not_after = rcgen::date_time_ymd(year + VALID_YEARS, month, day.min(28));
}

impl FleetCerts {
    /// Makes a new CA and the certificates of `manifest`'s archive and
    /// robots in `dir` (created if missing). Refuses a directory that
    /// already holds a fleet: a new CA would invalidate every certificate
    /// its robots hold.
    pub fn create(dir: &Path, manifest: FleetManifest) -> Result<Self, LinkError> {
        FleetKeys::new(&manifest.fleet)?;
        if manifest.archive_hosts.is_empty() {
            return Err(LinkError::Certificate(
                "the archive needs at least one host name or address".into(),
            ));
        }
        if dir.join(MANIFEST).exists() || dir.join(CA_CERTIFICATE).exists() {
            return Err(LinkError::Certificate(format!(
                "{} already holds a fleet's certificates; a new CA would make every robot's \
                 certificate worthless: choose another directory, or remove it first",
                dir.display()
            )));
        }
        fs::create_dir_all(dir).map_err(|source| LinkError::Io {
            path: dir.to_owned(),
            source,
        })?;

        let ca_key = KeyPair::generate().map_err(cert_error("the CA's key"))?;
        let mut ca = CertificateParams::new(Vec::<String>::new()).map_err(cert_error("the CA"))?;
        ca.distinguished_name.push(
            DnType::CommonName,
            format!("colearn fleet {} CA", manifest.fleet),
        );
        ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
        ca.key_usages = vec![
            KeyUsagePurpose::KeyCertSign,
            KeyUsagePurpose::CrlSign,
            KeyUsagePurpose::DigitalSignature,
        ];
        validity(&mut ca);
        let ca_cert = ca.self_signed(&ca_key).map_err(cert_error("the CA"))?;
        write_public(&dir.join(CA_CERTIFICATE), &ca_cert.pem())?;
        write_private(&dir.join(CA_KEY), &ca_key.serialize_pem())?;
        let issuer = Issuer::new(ca, ca_key);

        let leaf = |name: &str, sans: &[String], usage: ExtendedKeyUsagePurpose| {
            let key = KeyPair::generate().map_err(cert_error(name))?;
            let mut params =
                CertificateParams::new(Vec::<String>::new()).map_err(cert_error(name))?;
            params.distinguished_name.push(DnType::CommonName, name);
            for san in sans {
                params
                    .subject_alt_names
                    .push(match san.parse::<std::net::IpAddr>() {
                        Ok(ip) => SanType::IpAddress(ip),
                        Err(_) => SanType::DnsName(san.clone().try_into().map_err(|e| {
                            LinkError::Certificate(format!("host name {san:?}: {e}"))
                        })?),
                    });
            }
            params.key_usages = vec![KeyUsagePurpose::DigitalSignature];
            params.extended_key_usages = vec![usage];
            validity(&mut params);
            let cert = params.signed_by(&key, &issuer).map_err(cert_error(name))?;
            write_public(&dir.join(format!("{name}.pem")), &cert.pem())?;
            write_private(&dir.join(format!("{name}.key")), &key.serialize_pem())
        };
        leaf(
            ARCHIVE,
            &manifest.archive_hosts,
            ExtendedKeyUsagePurpose::ServerAuth,
        )?;
        for &robot in &manifest.robots {
            // A robot's name is also a subject alternative name: rustls
            // wants one in every end-entity certificate.
            let name = robot_name(robot);
            leaf(
                &name,
                std::slice::from_ref(&name),
                ExtendedKeyUsagePurpose::ClientAuth,
            )?;
        }
        let text = toml::to_string(&manifest)
            .map_err(|e| LinkError::Certificate(format!("the manifest: {e}")))?;
        write_public(&dir.join(MANIFEST), &text)?;
        Ok(Self {
            dir: dir.to_owned(),
            manifest,
        })
    }

    /// The fleet of `dir`, as `colearn certs` wrote it.
    pub fn open(dir: &Path) -> Result<Self, LinkError> {
        let path = dir.join(MANIFEST);
        let text = fs::read_to_string(&path).map_err(|source| LinkError::Io {
            path: path.clone(),
            source,
        })?;
        let manifest: FleetManifest = toml::from_str(&text).map_err(|e| {
            LinkError::Certificate(format!("{}: not a fleet manifest: {e}", path.display()))
        })?;
        FleetKeys::new(&manifest.fleet)?;
        Ok(Self {
            dir: dir.to_owned(),
            manifest,
        })
    }

    /// The manifest.
    pub fn manifest(&self) -> &FleetManifest {
        &self.manifest
    }

    /// The directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn identity(&self, stem: &str) -> Result<TlsIdentity, LinkError> {
        let identity = TlsIdentity {
            ca: self.dir.join(CA_CERTIFICATE),
            certificate: self.dir.join(format!("{stem}.pem")),
            private_key: self.dir.join(format!("{stem}.key")),
        };
        identity.check()?;
        Ok(identity)
    }

    /// The archive's certificate, key and CA.
    pub fn archive(&self) -> Result<TlsIdentity, LinkError> {
        self.identity(ARCHIVE)
    }

    /// Robot `robot`'s certificate, key and CA.
    pub fn robot(&self, robot: u32) -> Result<TlsIdentity, LinkError> {
        if !self.manifest.robots.contains(&robot) {
            return Err(LinkError::Certificate(format!(
                "{} holds no certificate for robot {robot} (its robots: {:?}); make the fleet's \
                 certificates with `colearn certs --robots`",
                self.dir.display(),
                self.manifest.robots
            )));
        }
        self.identity(&robot_name(robot))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fleet_directory_holds_every_identity_and_is_not_overwritten() {
        let dir = std::env::temp_dir().join(format!("colearn-certs-test-{}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        let manifest = FleetManifest {
            fleet: "test".into(),
            robots: vec![201, 202],
            archive_hosts: vec!["localhost".into(), "127.0.0.1".into()],
        };
        FleetCerts::create(&dir, manifest.clone()).unwrap();
        let certs = FleetCerts::open(&dir).unwrap();
        assert_eq!(certs.manifest(), &manifest);
        assert!(certs.archive().is_ok());
        assert!(certs.robot(202).is_ok());
        assert!(
            certs
                .robot(203)
                .unwrap_err()
                .to_string()
                .contains("robot 203")
        );
        let again = FleetCerts::create(&dir, manifest).unwrap_err();
        assert!(again.to_string().contains("already holds"), "{again}");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt as _;
            let mode = fs::metadata(dir.join("robot-201.key"))
                .unwrap()
                .permissions()
                .mode();
            assert_eq!(mode & 0o077, 0, "a private key readable by others");
        }
        fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn today_is_a_civil_date() {
        let (y, m, d) = today();
        assert!(y >= 2024 && (1..=12).contains(&m) && (1..=31).contains(&d));
    }
}

/// The fleet name when neither `--fleet` nor a certificate directory gives
/// one.
pub const DEFAULT_FLEET: &str = "colearn";

/// Which end of the link a process is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// The archive (its server certificate).
    Archive,
    /// A robot's uplink (its client certificate).
    Robot(u32),
}

/// A process's link settings, from its command line.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Resolved {
    /// How the link is secured.
    pub security: crate::Security,
    /// The fleet's keys.
    pub keys: FleetKeys,
    /// The fleet's robots (the manifest's; empty when insecure).
    pub robots: Vec<u32>,
}

/// The link settings of `side` from `--certs`, `--insecure` and `--fleet`:
/// TLS with the certificates of `certs` (whose manifest names the fleet;
/// a `--fleet` that differs is refused), or plain TCP when `insecure`
/// (fleet `fleet`, default [`DEFAULT_FLEET`]). Neither, or both, is an
/// error that says what to do.
pub fn resolve(
    certs: Option<&Path>,
    insecure: bool,
    fleet: Option<&str>,
    side: Side,
) -> Result<Resolved, LinkError> {
    match (certs, insecure) {
        (Some(_), true) => Err(LinkError::Certificate(
            "--certs and --insecure together: choose TLS with the fleet's certificates, or \
             plain TCP for a loopback test"
                .into(),
        )),
        (None, false) => Err(LinkError::Certificate(
            "the link is mutual TLS by default: give the fleet's certificates with --certs DIR \
             (made by `colearn certs`), or say --insecure for plain TCP on loopback"
                .into(),
        )),
        (None, true) => Ok(Resolved {
            security: crate::Security::Insecure,
            keys: FleetKeys::new(fleet.unwrap_or(DEFAULT_FLEET))?,
            robots: Vec::new(),
        }),
        (Some(dir), false) => {
            let fleet_certs = FleetCerts::open(dir)?;
            let manifest = fleet_certs.manifest();
            if let Some(asked) = fleet
                && asked != manifest.fleet
            {
                return Err(LinkError::Certificate(format!(
                    "--fleet {asked}, but {} holds fleet {}'s certificates",
                    dir.display(),
                    manifest.fleet
                )));
            }
            let identity = match side {
                Side::Archive => fleet_certs.archive()?,
                Side::Robot(robot) => fleet_certs.robot(robot)?,
            };
            Ok(Resolved {
                security: crate::Security::MutualTls(identity),
                keys: FleetKeys::new(&manifest.fleet)?,
                robots: manifest.robots.clone(),
            })
        }
    }
}
