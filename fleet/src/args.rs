//! The options of `colearn fleet`.

use std::path::PathBuf;

use learner_proc::Model;
use supervisor::live;

/// The first fleet robot's id: above Table I's robots (from
/// [`dynamics::table1::FIRST_ROBOT`], one per environment), whose episodes a
/// fleet's archive may hold, so the archive tells the fleet's robots apart.
pub const FIRST_ROBOT: u32 = dynamics::table1::FIRST_ROBOT + 100;

/// How long a fleet waits, by default, after its robots finish for the
/// archive's clustering to cover their uploads (seconds).
pub const FINAL_CLUSTERING_WAIT: f64 = 60.0;

/// Whether the robots share one archive.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Share {
    /// One archive for the fleet.
    On,
    /// An archive per robot.
    Off,
    /// Both, one after the other, with the same seeds.
    Both,
}

/// How a sharing fleet's robots reach their archive.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Transport {
    /// One host's shared memory: every robot and the archive in one
    /// iceoryx2 namespace.
    Shm,
    /// As if each robot were on its own host: its own iceoryx2 namespace
    /// and `uplink-proc`, the archive reached over zenoh on loopback,
    /// mutual TLS with certificates made for the run.
    Zenoh,
}

/// Where a fleet over zenoh puts its robots.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum HostsChoice {
    /// Every robot in this host's network, reaching the archive on
    /// loopback.
    Loopback,
    /// Each robot in a network namespace of its own, joined to the
    /// archive's by a veth pair (needs root and iproute2).
    Netns,
}

/// How long a cut link stays down by default (seconds): longer than
/// zenoh's lease (`archive_link::LEASE`, 3 s), so the uplink notices.
pub const LINK_DOWN: f64 = 5.0;

/// The options of `colearn fleet`.
#[derive(clap::Args, Debug)]
pub struct FleetArgs {
    /// The offline directory (kept repertoire, basis, priors) every robot
    /// and the archive use.
    #[arg(long, value_name = "DIR")]
    pub offline: PathBuf,
    /// Robots.
    #[arg(long, default_value_t = 4)]
    pub robots: usize,
    /// Maze episodes per robot.
    #[arg(long, default_value_t = 6)]
    pub episodes: usize,
    /// The robots' environments, the scenario's by name (Table I's env1 ...
    /// env4), given to robots in turn (several robots may share one);
    /// default: all of the scenario's.
    #[arg(long, value_delimiter = ',')]
    pub envs: Vec<String>,
    /// The environments the names come from (a scenario file, `colearn
    /// scenario`; default Table I's). A seed archive should be of the same
    /// scenario.
    #[arg(long, value_name = "FILE.toml")]
    pub scenario: Option<PathBuf>,
    /// Sharing on, off, or both.
    #[arg(long, value_enum, default_value = "both")]
    pub share: Share,
    /// How the robots reach the shared archive (sharing off keeps an
    /// archive beside each robot, on its host: nothing crosses a network).
    #[arg(long, value_enum, default_value = "shm")]
    pub transport: Transport,
    /// With --transport zenoh: plain TCP on loopback instead of mutual TLS.
    #[arg(long)]
    pub insecure: bool,
    /// With --transport zenoh: every robot on loopback, or each in its
    /// own network namespace (a host of its own: its processes, its
    /// uplink, a veth link to the archive).
    #[arg(long, value_enum, default_value = "loopback")]
    pub hosts: HostsChoice,
    /// Fault injection with --hosts netns: cut a robot's link this many
    /// seconds after the robots start, robots in turn, comma-separated for
    /// several; by `ip link set down` and `tc netem loss 100%` in turn
    /// (where the kernel has no netem: blackhole routes both ways, the same
    /// silent loss).
    #[arg(long, value_name = "SECONDS", value_delimiter = ',')]
    pub link_faults: Vec<f64>,
    /// How long a cut link stays down.
    #[arg(long, value_name = "SECONDS", default_value_t = LINK_DOWN)]
    pub link_down: f64,
    /// With sharing on, the archive starts as a copy of this one (e.g.
    /// `colearn table1`'s): other robots' experience. The archive clusters
    /// it first (the paper's 200 sweeps: about a minute for 10,000
    /// episodes on 2 cores) and the robots start with that system.
    /// Without it the fleet starts from nothing: RTE until the first
    /// clustering.
    #[arg(long, value_name = "DB")]
    pub archive: Option<PathBuf>,
    /// The robots' learner: dpmm-xy or dpmm-arc (the archive clusters in
    /// its representation).
    #[arg(long, value_enum, default_value = "dpmm-xy")]
    pub model: Model,
    /// New interactions that make a new clustering due.
    #[arg(long, default_value_t = dpmm::gibbs::LARGE_THRESHOLD as u64)]
    pub recluster_every: u64,
    /// Step budget per episode.
    #[arg(long, default_value_t = sim_proc::world::DEFAULT_MAX_STEPS)]
    pub max_steps: usize,
    /// Nice value of the archive's clustering (0 normal, 19 lowest).
    #[arg(long, default_value_t = archive_proc::recluster::CLUSTERING_NICE)]
    pub clustering_nice: i32,
    /// Split-merge proposals per incremental sweep of the archive's
    /// updates (`archive-proc serve --split-merge`; off by default).
    #[arg(long, default_value_t = 0)]
    pub split_merge: usize,
    /// Fault injection: SIGKILL the archive this many seconds after the
    /// robots start (sharing on or off: every archive of the run);
    /// comma-separated for several kills. An injected kill's restart is not
    /// counted against the archive's restart limit.
    #[arg(long, value_name = "SECONDS", value_delimiter = ',')]
    pub kill_archive_after: Vec<f64>,
    /// How long a killed archive stays down before it is started again.
    #[arg(long, value_name = "SECONDS", default_value_t = 0.0)]
    pub archive_down: f64,
    /// Fault injection in one robot: SIGKILL ROLE (sim, learner or planner)
    /// of the first robot (id 201) after that many of its robot states, and
    /// restart it at once or after SECONDS; the other robots run on.
    /// Repeatable.
    #[arg(long, value_name = "ROLE@STATES[+SECONDS]")]
    pub kill_robot_process: Vec<live::Kill>,
    /// After the robots finish, wait up to this long for the archive's
    /// clustering to cover what they uploaded (its rule: no clustering due),
    /// so the report's last system is what the fleet learned.
    #[arg(long, value_name = "SECONDS", default_value_t = FINAL_CLUSTERING_WAIT)]
    pub final_clustering_wait: f64,
    /// Seeds of the starts, the perturbation and the clusterings,
    /// comma-separated: the fleet runs once per seed (both ways), and the
    /// report's means and the figure's spread are over robots and seeds.
    #[arg(long = "seed", value_delimiter = ',', default_value = "1")]
    pub seeds: Vec<u64>,
    /// Directory of the report and the figure; each way's robots' records
    /// and logs and its archives go to OUT/share-on and OUT/share-off, which
    /// a new run replaces.
    #[arg(long, default_value = "out/fleet")]
    pub out: PathBuf,
    /// Also write a Rerun recording of the fleet to FILE (open it with
    /// `rerun FILE`): every robot's poses, paths, predicted arcs,
    /// collisions and mixture weights, and the archive's system versions
    /// over time, each way (sharing on, off) under its own root. Needs
    /// colearn built with `--features record`.
    #[arg(long, value_name = "FILE.rrd")]
    pub record: Option<std::path::PathBuf>,
}
