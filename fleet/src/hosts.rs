//! Robots on hosts of their own (`colearn fleet --hosts netns`): each
//! robot's processes in a network namespace of its own, joined to the
//! fleet's (where the archive listens) by a veth pair, and the faults
//! (`--link-faults`) that take a robot's link down and bring it back
//! during the run.
//!
//! It drives iproute2 (`ip`, and `tc` for netem where the kernel has it),
//! so it needs root: [`check`] says so
//! before anything starts. Shared memory is not a network: only the
//! robots' iceoryx2 namespaces (their domains) keep them apart there.

use std::net::Ipv4Addr;
use std::path::PathBuf;
use std::process::Command;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};

/// Where namespaces made by `ip netns add` are.
const NETNS_DIR: &str = "/var/run/netns";

/// Runs `program args`, returning its stdout; an error quotes its stderr.
fn run(program: &str, args: &[&str]) -> Result<String> {
    let output = Command::new(program)
        .args(args)
        .output()
        .with_context(|| format!("cannot run {program} (is iproute2 installed?)"))?;
    if !output.status.success() {
        bail!(
            "`{program} {}` failed: {}",
            args.join(" "),
            String::from_utf8_lossy(&output.stderr).trim()
        );
    }
    Ok(String::from_utf8_lossy(&output.stdout).into_owned())
}

/// Whether this machine lets the fleet make hosts and cut their links
/// (root, `ip netns`); the error says what is missing.
pub(crate) fn check() -> Result<()> {
    // SAFETY: geteuid(2) has no preconditions and cannot fail.
    let uid = unsafe { libc::geteuid() };
    if uid != 0 {
        bail!(
            "--hosts netns makes network namespaces and links, which needs root (this runs as \
             uid {uid}); run without it to keep every robot on loopback"
        );
    }
    // Root is not enough (a container without CAP_NET_ADMIN and
    // CAP_SYS_ADMIN): make and remove a namespace to know.
    let probe = format!("colearn-probe-{}", std::process::id());
    run("ip", &["netns", "add", &probe]).context(
        "--hosts netns could not make a network namespace (it needs root with CAP_NET_ADMIN and \
         CAP_SYS_ADMIN, and iproute2's `ip netns`); run without it to keep every robot on loopback",
    )?;
    run("ip", &["netns", "del", &probe]).context("removing the probe namespace")?;
    Ok(())
}

/// One robot's host: its namespace and the two ends of its link.
#[derive(Clone, Debug)]
pub(crate) struct RobotHost {
    /// The robot.
    pub(crate) robot: u32,
    /// Its namespace's name (`ip netns`).
    netns: String,
    /// The link's end on the fleet's side.
    fleet_dev: String,
    /// The link's end in the robot's namespace.
    robot_dev: String,
    /// The archive's address on this link: where the robot's uplink
    /// connects.
    pub(crate) archive_ip: Ipv4Addr,
    /// The robot's address on this link.
    robot_ip: Ipv4Addr,
}

impl RobotHost {
    /// Its namespace's file, which a process enters (setns(2)).
    pub(crate) fn netns_path(&self) -> PathBuf {
        PathBuf::from(NETNS_DIR).join(&self.netns)
    }
}

/// The robots' hosts, removed (namespaces and links) when dropped.
#[derive(Debug)]
pub(crate) struct Hosts {
    hosts: Vec<RobotHost>,
}

/// The namespaces of this process's fleets are `colearn-<pid>-robot-<id>`.
fn netns_name(pid: u32, robot: u32) -> String {
    format!("colearn-{pid}-robot-{robot}")
}

/// The pid in a fleet namespace's name, if it is one.
fn netns_owner(name: &str) -> Option<u32> {
    name.strip_prefix("colearn-")?
        .split_once("-robot-")?
        .0
        .parse()
        .ok()
}

/// Removes the namespaces a fleet that died without cleaning up left
/// (its pid no longer runs); their links go with them.
fn remove_stale() {
    let Ok(list) = run("ip", &["netns", "list"]) else {
        return;
    };
    for name in list.lines().filter_map(|l| l.split_whitespace().next()) {
        if let Some(pid) = netns_owner(name)
            && !std::path::Path::new(&format!("/proc/{pid}")).exists()
        {
            match run("ip", &["netns", "del", name]) {
                Ok(_) => tracing::info!("removed {name}, left by a fleet that is gone"),
                Err(e) => tracing::warn!("cannot remove the stale namespace {name}: {e:#}"),
            }
        }
    }
}

/// A `10.B.0.0/16` no interface of this machine has an address in and no
/// route goes to (a blackhole a killed fleet left counts), for the robots'
/// links (`10.B.<robot index + 1>.0/24`).
fn free_subnet() -> Result<u8> {
    let addresses = run("ip", &["-o", "-4", "addr", "show"])?;
    let routes = run("ip", &["-4", "route", "show", "table", "all"])?;
    (200..=254u8)
        .find(|b| {
            let prefix = format!("10.{b}.");
            !addresses.contains(&format!("inet {prefix}"))
                && !routes
                    .lines()
                    .any(|l| l.split_whitespace().any(|w| w.starts_with(&prefix)))
        })
        .context("no free 10.B.0.0/16 (B in 200..254) for the robots' links")
}

/// Held while a fleet picks its subnet and assigns it, so that two fleets
/// starting at once do not pick the same one (flock(2), released when
/// dropped).
struct SubnetLock {
    _file: std::fs::File,
}

impl SubnetLock {
    fn take() -> Result<Self> {
        use std::os::fd::AsRawFd;
        let path = std::env::temp_dir().join("colearn-hosts.lock");
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))?;
        // SAFETY: flock(2) on a descriptor this function owns.
        if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX) } != 0 {
            return Err(std::io::Error::last_os_error())
                .with_context(|| format!("locking {}", path.display()));
        }
        Ok(Self { _file: file })
    }
}

impl Hosts {
    /// A namespace and a link for each of `robots`.
    pub(crate) fn create(robots: &[u32]) -> Result<Self> {
        anyhow::ensure!(
            robots.len() < 255,
            "--hosts netns: at most 254 robots (a /24 each in one /16)"
        );
        remove_stale();
        let _lock = SubnetLock::take()?;
        let subnet = free_subnet()?;
        let pid = std::process::id();
        let mut made = Self { hosts: Vec::new() };
        for (i, &robot) in robots.iter().enumerate() {
            let third = i as u8 + 1;
            let host = RobotHost {
                robot,
                netns: netns_name(pid, robot),
                // Interface names hold at most 15 bytes: pid and index.
                fleet_dev: format!("cl{pid}a{i}"),
                robot_dev: format!("cl{pid}r{i}"),
                archive_ip: Ipv4Addr::new(10, subnet, third, 1),
                robot_ip: Ipv4Addr::new(10, subnet, third, 2),
            };
            // Pushed first: a set-up that fails half-way is removed too.
            made.hosts.push(host.clone());
            let (ns, fleet_dev, robot_dev) = (&host.netns, &host.fleet_dev, &host.robot_dev);
            let fleet_ip = format!("{}/24", host.archive_ip);
            let robot_ip = format!("{}/24", host.robot_ip);
            let steps: [&[&str]; 8] = [
                &["netns", "add", ns],
                &[
                    "link", "add", fleet_dev, "type", "veth", "peer", "name", robot_dev,
                ],
                &["link", "set", robot_dev, "netns", ns],
                &["addr", "add", &fleet_ip, "dev", fleet_dev],
                &["link", "set", fleet_dev, "up"],
                &["-n", ns, "addr", "add", &robot_ip, "dev", robot_dev],
                &["-n", ns, "link", "set", robot_dev, "up"],
                &["-n", ns, "link", "set", "lo", "up"],
            ];
            for step in steps {
                run("ip", step).with_context(|| format!("making robot {robot}'s host"))?;
            }
        }
        tracing::info!(
            "made {} robot hosts: namespaces colearn-{pid}-robot-*, links 10.{subnet}.N.1 (the \
             archive) <-> 10.{subnet}.N.2 (robot)",
            robots.len()
        );
        Ok(made)
    }

    /// Robot `robot`'s host.
    pub(crate) fn of(&self, robot: u32) -> Option<&RobotHost> {
        self.hosts.iter().find(|h| h.robot == robot)
    }

    /// Every host, in robot order.
    pub(crate) fn all(&self) -> &[RobotHost] {
        &self.hosts
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        for host in &self.hosts {
            // A blackhole cut still in place lives in the fleet's routing
            // table, not the robot's namespace: it goes first (absent: an
            // error, ignored).
            let _ = run(
                "ip",
                &[
                    "route",
                    "del",
                    "blackhole",
                    &format!("{}/32", host.robot_ip),
                ],
            );
            // Deleting the link is synchronous and takes both ends (even one
            // never moved into the namespace), so its name is free for the
            // next run; deleting the namespace then finishes it.
            let _ = run("ip", &["link", "del", &host.fleet_dev]);
            if let Err(e) = run("ip", &["netns", "del", &host.netns]) {
                tracing::warn!("cannot remove robot {}'s host: {e:#}", host.robot);
            }
        }
    }
}

/// How a link is cut, in turn: the interface down (the peer loses its
/// carrier, connects fail at once) or every packet lost both ways (the
/// link looks up, nothing gets through, only timeouts tell).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Cut {
    /// `ip link set DEV down`.
    LinkDown,
    /// `tc qdisc add dev DEV root netem loss 100%`, on both ends.
    Netem,
    /// Where the kernel has no netem (`sch_netem`): a blackhole route to
    /// the other end, on both ends. To the two ends it is the same fault:
    /// every packet lost, the link up.
    Blackhole,
}

impl Cut {
    fn describe(self) -> &'static str {
        match self {
            Cut::LinkDown => "ip link set down",
            Cut::Netem => "tc netem loss 100%",
            Cut::Blackhole => "blackhole routes both ways, as netem loss 100%",
        }
    }

    /// `tc ARGS` on the fleet's end, then on the robot's (`{dev}` is each
    /// end's interface).
    fn tc_both(host: &RobotHost, args: &[&str]) -> Result<()> {
        let with = |dev: &str| -> Vec<String> {
            args.iter()
                .map(|a| if *a == "{dev}" { dev } else { a }.to_owned())
                .collect()
        };
        let fleet = with(&host.fleet_dev);
        let fleet: Vec<&str> = fleet.iter().map(String::as_str).collect();
        let fleet_done = run("tc", &fleet);
        let mut robot = vec!["-n".to_owned(), host.netns.clone()];
        robot.extend(with(&host.robot_dev));
        let robot: Vec<&str> = robot.iter().map(String::as_str).collect();
        fleet_done.and(run("tc", &robot)).map(drop)
    }

    /// `ip route VERB blackhole` to the robot (on the fleet's side) and to
    /// the archive (in the robot's namespace).
    fn blackholes(host: &RobotHost, verb: &str) -> Result<()> {
        let robot = format!("{}/32", host.robot_ip);
        let archive = format!("{}/32", host.archive_ip);
        let fleet_done = run("ip", &["route", verb, "blackhole", &robot]);
        fleet_done
            .and(run(
                "ip",
                &["-n", &host.netns, "route", verb, "blackhole", &archive],
            ))
            .map(drop)
    }

    fn apply(self, host: &RobotHost) -> Result<()> {
        match self {
            Cut::LinkDown => run("ip", &["link", "set", &host.fleet_dev, "down"]).map(drop),
            Cut::Netem => Self::tc_both(
                host,
                &[
                    "qdisc", "add", "dev", "{dev}", "root", "netem", "loss", "100%",
                ],
            ),
            Cut::Blackhole => Self::blackholes(host, "add"),
        }
    }

    fn undo(self, host: &RobotHost) -> Result<()> {
        match self {
            Cut::LinkDown => run("ip", &["link", "set", &host.fleet_dev, "up"]).map(drop),
            Cut::Netem => Self::tc_both(host, &["qdisc", "del", "dev", "{dev}", "root"]),
            Cut::Blackhole => Self::blackholes(host, "del"),
        }
    }
}

/// The link faults of a run: the k-th takes robot k (in turn) off the
/// network for a while, by [`Cut::LinkDown`] and [`Cut::Netem`] in turn.
#[derive(Debug)]
pub(crate) struct LinkFaults {
    /// Faults still to come, soonest last: when, and which robot (index).
    due: Vec<(Instant, usize)>,
    down_for: Duration,
    /// Links cut now: which robot, how, until when.
    cut: Vec<(usize, Cut, Instant)>,
    /// Faults made so far (the next one's cut).
    made: usize,
    /// The silent cut this kernel allows: netem until it is found missing.
    silent: Cut,
    /// The first fault that could not be made or undone.
    pub(crate) failed: Option<String>,
}

impl LinkFaults {
    /// Faults `after` seconds from now, each `down` seconds long, over
    /// `robots` robots in turn.
    pub(crate) fn new(after: &[f64], down: f64, robots: usize) -> Self {
        let now = Instant::now();
        let mut at: Vec<f64> = after.to_vec();
        at.sort_by(f64::total_cmp);
        // In time order, robot by robot; then soonest last.
        let mut due: Vec<(Instant, usize)> = at
            .iter()
            .enumerate()
            .map(|(k, &s)| (now + Duration::from_secs_f64(s), k % robots.max(1)))
            .collect();
        due.reverse();
        Self {
            due,
            down_for: Duration::from_secs_f64(down),
            cut: Vec::new(),
            made: 0,
            silent: Cut::Netem,
            failed: None,
        }
    }

    /// Cuts the links that are due, brings back those whose time is over.
    pub(crate) fn tick(&mut self, hosts: &Hosts) {
        let now = Instant::now();
        let mut i = 0;
        while i < self.cut.len() {
            if now >= self.cut[i].2 {
                let (index, cut, _) = self.cut.swap_remove(i);
                self.undo(hosts, index, cut);
            } else {
                i += 1;
            }
        }
        while self.due.last().is_some_and(|&(t, _)| now >= t) {
            let Some((_, index)) = self.due.pop() else {
                break;
            };
            let host = &hosts.all()[index];
            // A link already cut stays as it is (its fault runs on).
            if self.cut.iter().any(|&(i, _, _)| i == index) {
                tracing::info!("robot {}'s link is already cut: fault skipped", host.robot);
                continue;
            }
            let mut cut = if self.made.is_multiple_of(2) {
                Cut::LinkDown
            } else {
                self.silent
            };
            self.made += 1;
            let mut applied = cut.apply(host);
            if cut == Cut::Netem
                && let Err(e) = &applied
            {
                // A kernel without sch_netem (or no `tc`): the same fault
                // by routes.
                tracing::info!(
                    "netem cannot cut a link here ({e:#}): packets are lost by blackhole routes \
                     instead"
                );
                let _ = cut.undo(host);
                self.silent = Cut::Blackhole;
                cut = Cut::Blackhole;
                applied = cut.apply(host);
            }
            match applied {
                Ok(()) => {
                    tracing::warn!(
                        "taking robot {}'s link down ({}) for {} s (fault injection)",
                        host.robot,
                        cut.describe(),
                        self.down_for.as_secs_f64()
                    );
                    self.cut.push((index, cut, now + self.down_for));
                }
                Err(e) => {
                    self.fail(format!("cutting robot {}'s link: {e:#}", host.robot));
                    // Whatever half of it was made is undone.
                    let _ = cut.undo(host);
                }
            }
        }
    }

    fn undo(&mut self, hosts: &Hosts, index: usize, cut: Cut) {
        let host = &hosts.all()[index];
        match cut.undo(host) {
            Ok(()) => tracing::warn!(
                "robot {}'s link is up again ({} undone)",
                host.robot,
                cut.describe()
            ),
            Err(e) => self.fail(format!("restoring robot {}'s link: {e:#}", host.robot)),
        }
    }

    fn fail(&mut self, message: String) {
        tracing::error!("{message}");
        self.failed.get_or_insert(message);
    }

    /// Drops the faults still to come (the robots are done); those under
    /// way run their time.
    pub(crate) fn no_more(&mut self) {
        self.due.clear();
    }

    /// Brings every cut link back now.
    pub(crate) fn end(&mut self, hosts: &Hosts) {
        self.due.clear();
        for (index, cut, _) in std::mem::take(&mut self.cut) {
            self.undo(hosts, index, cut);
        }
    }

    /// Faults made so far.
    pub(crate) fn made(&self) -> usize {
        self.made
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fleet_namespace_names_its_owner() {
        assert_eq!(netns_owner(&netns_name(4321, 201)), Some(4321));
        assert_eq!(netns_owner("colearn-x-robot-201"), None);
        assert_eq!(netns_owner("other"), None);
    }

    #[test]
    fn faults_take_the_robots_in_turn_soonest_first() {
        let faults = LinkFaults::new(&[5.0, 1.0, 3.0], 2.0, 2);
        // Soonest last; the k-th soonest fault is robot k % 2's.
        let robots: Vec<usize> = faults.due.iter().rev().map(|&(_, r)| r).collect();
        assert_eq!(robots, vec![0, 1, 0]);
        assert!(faults.due.windows(2).all(|w| w[0].0 >= w[1].0));
        assert_eq!(faults.made(), 0);
    }
}
