//! The episodes robots upload to the archive (Sec. IV-D): the interactions one
//! robot experienced in one episode, each a gait executed and what it did.
//!
//! The archive clusters *episodes*, not points, so an episode is the unit of
//! upload, storage and identity. Its [`EpisodeId`] is globally unique and
//! chosen by the robot ([`EpisodeId::new`]: robot, session, per-robot counter),
//! so a robot can retry an upload until it is answered and the archive can
//! store it exactly once. Its [`RepertoireId`] names the repertoire whose gait
//! indices it uses, so an archive can refuse episodes of another repertoire.
//!
//! [`Episode::validate`] checks what a receiver must check before trusting an
//! episode: finite values, at least one and at most [`MAX_INTERACTIONS`]
//! interactions, gait indices inside the repertoire, an id that names the
//! episode's robot.

use crate::arc::ArcParams;
use crate::repertoire::Repertoire;
use serde::{Deserialize, Serialize};
use std::fmt;
use thiserror::Error;

/// Most interactions one episode may hold. The paper's episodes have 6 to 20
/// (Table I) and a maze run at most its step budget (100 by default); the
/// bound keeps a malformed upload from claiming unbounded storage.
pub const MAX_INTERACTIONS: usize = 10_000;

/// The globally unique id of an episode: 128 bits made of the robot id (bits
/// 96..128), a session number (bits 64..96) and a per-robot, per-session
/// counter (bits 0..64).
///
/// The session distinguishes runs of a robot whose counter does not survive a
/// restart (a boot counter, or a random number drawn at start-up); a robot
/// that persists its counter can keep the session at 0. Two different
/// episodes under one id are refused by the archive, never merged.
///
/// Displayed (and parsed, [`std::str::FromStr`]) as 32 lowercase hex digits,
/// which sort like the number.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct EpisodeId(pub u128);

impl EpisodeId {
    /// The id of the `sequence`-th episode of `robot` in `session`.
    pub const fn new(robot: u32, session: u32, sequence: u64) -> Self {
        Self(((robot as u128) << 96) | ((session as u128) << 64) | sequence as u128)
    }

    /// The robot field.
    pub const fn robot(self) -> u32 {
        (self.0 >> 96) as u32
    }

    /// The session field.
    pub const fn session(self) -> u32 {
        (self.0 >> 64) as u32
    }

    /// The counter field.
    pub const fn sequence(self) -> u64 {
        self.0 as u64
    }

    /// Big-endian bytes (so byte order is numeric order).
    pub const fn to_be_bytes(self) -> [u8; 16] {
        self.0.to_be_bytes()
    }

    /// From big-endian bytes.
    pub const fn from_be_bytes(bytes: [u8; 16]) -> Self {
        Self(u128::from_be_bytes(bytes))
    }
}

impl fmt::Display for EpisodeId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:032x}", self.0)
    }
}

impl std::str::FromStr for EpisodeId {
    type Err = std::num::ParseIntError;

    /// Parses hex digits (at most 32, as [`fmt::Display`] writes them).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        u128::from_str_radix(s, 16).map(Self)
    }
}

/// Names a repertoire: a 64-bit FNV-1a digest of its canonical (postcard)
/// encoding, [`RepertoireId::of`]. Episodes carry it so that an archive holds
/// episodes of one repertoire only (gait indices mean nothing across
/// repertoires). Displayed as 16 hex digits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct RepertoireId(pub u64);

impl RepertoireId {
    /// The id of `repertoire`: FNV-1a (64-bit) of its postcard encoding, so
    /// the same repertoire (grid, gaits, genes and outcomes, bit for bit) has
    /// the same id on every machine.
    pub fn of(repertoire: &Repertoire) -> Self {
        Self(crate::artifact::content_id(repertoire))
    }
}

impl fmt::Display for RepertoireId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:016x}", self.0)
    }
}

/// One interaction of an episode: a gait executed and what it did, in the
/// robot's frame at the start of the execution.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeInteraction {
    /// Index of the gait in the repertoire.
    pub gait: u32,
    /// Observed displacement (dx, dy), metres, robot frame.
    pub displacement: [f64; 2],
    /// Change of the robot's yaw over the execution, radians.
    pub yaw_change: f64,
    /// The arc fitted to the executed trajectory (Sec. IV-C).
    pub arc: ArcParams,
    /// Whether the motion hit an obstacle.
    pub collided: bool,
}

impl EpisodeInteraction {
    /// Checks this interaction alone (as interaction `index` of an episode).
    pub fn validate(&self, index: usize, repertoire_size: usize) -> Result<(), EpisodeError> {
        if usize::try_from(self.gait).map_or(true, |g| g >= repertoire_size) {
            return Err(EpisodeError::UnknownGait {
                index,
                gait: self.gait,
                repertoire_size,
            });
        }
        let fields = [
            ("dx", self.displacement[0]),
            ("dy", self.displacement[1]),
            ("yaw_change", self.yaw_change),
            ("v", self.arc.v),
            ("omega", self.arc.omega),
            ("phi", self.arc.phi),
        ];
        if let Some(&(field, value)) = fields.iter().find(|(_, v)| !v.is_finite()) {
            return Err(EpisodeError::NotFinite {
                index,
                field,
                value,
            });
        }
        if self.arc.v < 0.0 {
            return Err(EpisodeError::NegativeSpeed {
                index,
                v: self.arc.v,
            });
        }
        Ok(())
    }
}

/// An episode as a robot uploads it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Episode {
    /// Globally unique id; its robot field is [`Self::robot`].
    pub id: EpisodeId,
    /// The robot that experienced it.
    pub robot: u32,
    /// The repertoire whose gait indices the interactions use.
    pub repertoire: RepertoireId,
    /// When the episode ended, unix time in milliseconds.
    pub recorded_at_ms: u64,
    /// The interactions in the order they happened.
    pub interactions: Vec<EpisodeInteraction>,
}

/// A robot keeps each finished episode in a file of its own until the
/// archive has answered its upload.
impl crate::Artifact for Episode {
    const KIND: crate::ArtifactKind = crate::ArtifactKind::Episode;
    const FORMAT_VERSION: u32 = 1;
}

impl Episode {
    /// Checks the episode against a repertoire of `repertoire_size` gaits:
    /// the id names [`Self::robot`], the time fits a signed 64-bit integer
    /// (what SQL stores), there are 1 to [`MAX_INTERACTIONS`] interactions,
    /// and each interaction is valid ([`EpisodeInteraction::validate`]).
    /// Reports the first problem found.
    pub fn validate(&self, repertoire_size: usize) -> Result<(), EpisodeError> {
        if self.id.robot() != self.robot {
            return Err(EpisodeError::IdRobotMismatch {
                id: self.id,
                robot: self.robot,
            });
        }
        if i64::try_from(self.recorded_at_ms).is_err() {
            return Err(EpisodeError::TimeOutOfRange(self.recorded_at_ms));
        }
        match self.interactions.len() {
            0 => return Err(EpisodeError::Empty),
            n if n > MAX_INTERACTIONS => return Err(EpisodeError::TooLong(n)),
            _ => {}
        }
        self.interactions
            .iter()
            .enumerate()
            .try_for_each(|(i, x)| x.validate(i, repertoire_size))
    }

    /// Interactions that hit an obstacle.
    pub fn collisions(&self) -> usize {
        self.interactions.iter().filter(|x| x.collided).count()
    }
}

/// Why an episode is refused.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum EpisodeError {
    /// The episode has no interaction.
    #[error("the episode has no interaction")]
    Empty,
    /// More than [`MAX_INTERACTIONS`] interactions.
    #[error("the episode has {0} interactions, more than the {MAX_INTERACTIONS} allowed")]
    TooLong(usize),
    /// The id's robot field is not the episode's robot.
    #[error("episode id {id} names robot {}, but the episode is robot {robot}'s", id.robot())]
    IdRobotMismatch {
        /// The id.
        id: EpisodeId,
        /// The episode's robot.
        robot: u32,
    },
    /// The time does not fit a signed 64-bit integer.
    #[error("recorded_at_ms {0} is out of range (at most i64::MAX)")]
    TimeOutOfRange(u64),
    /// A gait index outside the repertoire.
    #[error("interaction {index}: gait {gait} is not in a repertoire of {repertoire_size} gaits")]
    UnknownGait {
        /// Position of the interaction in the episode.
        index: usize,
        /// The gait index.
        gait: u32,
        /// Gaits in the repertoire.
        repertoire_size: usize,
    },
    /// A value that is NaN or infinite.
    #[error("interaction {index}: {field} is {value}, not finite")]
    NotFinite {
        /// Position of the interaction in the episode.
        index: usize,
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// An arc with negative speed (v is never negative, [`ArcParams`]).
    #[error("interaction {index}: arc speed v = {v} is negative")]
    NegativeSpeed {
        /// Position of the interaction in the episode.
        index: usize,
        /// The speed.
        v: f64,
    },
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::repertoire::{GENE_COUNT, Gait, Grid};

    fn interaction(gait: u32) -> EpisodeInteraction {
        EpisodeInteraction {
            gait,
            displacement: [0.4, -0.1],
            yaw_change: 0.2,
            arc: ArcParams::new(0.1, 0.05, -0.2),
            collided: false,
        }
    }

    fn episode() -> Episode {
        Episode {
            id: EpisodeId::new(7, 1, 42),
            robot: 7,
            repertoire: RepertoireId(0xfeed),
            recorded_at_ms: 1_700_000_000_000,
            interactions: vec![interaction(0), interaction(3), interaction(9)],
        }
    }

    #[test]
    fn id_fields_round_trip() {
        let id = EpisodeId::new(u32::MAX, 5, u64::MAX - 1);
        assert_eq!(id.robot(), u32::MAX);
        assert_eq!(id.session(), 5);
        assert_eq!(id.sequence(), u64::MAX - 1);
        assert_eq!(EpisodeId::from_be_bytes(id.to_be_bytes()), id);
        let shown = id.to_string();
        assert_eq!(shown.len(), 32);
        assert_eq!(shown.parse::<EpisodeId>(), Ok(id));
        assert_eq!(EpisodeId::new(0, 0, 1).to_string(), format!("{:032}", 1));
        assert!("not hex".parse::<EpisodeId>().is_err());
        // Numeric order is byte order and display order.
        let (a, b) = (EpisodeId::new(1, 0, 9), EpisodeId::new(2, 0, 0));
        assert!(a < b && a.to_be_bytes() < b.to_be_bytes() && a.to_string() < b.to_string());
    }

    #[test]
    fn valid_episode_passes() {
        assert_eq!(episode().validate(10), Ok(()));
        assert_eq!(episode().collisions(), 0);
    }

    #[test]
    fn each_problem_is_reported() {
        let mut e = episode();
        e.interactions.clear();
        assert_eq!(e.validate(10), Err(EpisodeError::Empty));

        let mut e = episode();
        e.interactions = vec![interaction(0); MAX_INTERACTIONS + 1];
        assert_eq!(
            e.validate(10),
            Err(EpisodeError::TooLong(MAX_INTERACTIONS + 1))
        );

        assert_eq!(
            episode().validate(9),
            Err(EpisodeError::UnknownGait {
                index: 2,
                gait: 9,
                repertoire_size: 9
            })
        );
        assert!(matches!(
            episode().validate(0),
            Err(EpisodeError::UnknownGait { index: 0, .. })
        ));

        let mut e = episode();
        e.robot = 8;
        assert!(matches!(
            e.validate(10),
            Err(EpisodeError::IdRobotMismatch { robot: 8, .. })
        ));

        let mut e = episode();
        e.recorded_at_ms = u64::MAX;
        assert_eq!(e.validate(10), Err(EpisodeError::TimeOutOfRange(u64::MAX)));

        for (field, set) in [
            (
                "dx",
                (|x: &mut EpisodeInteraction| x.displacement[0] = f64::NAN) as fn(&mut _),
            ),
            ("dy", |x| x.displacement[1] = f64::INFINITY),
            ("yaw_change", |x| x.yaw_change = f64::NEG_INFINITY),
            ("v", |x| x.arc.v = f64::NAN),
            ("omega", |x| x.arc.omega = f64::NAN),
            ("phi", |x| x.arc.phi = f64::INFINITY),
        ] {
            let mut e = episode();
            set(&mut e.interactions[1]);
            match e.validate(10) {
                Err(EpisodeError::NotFinite {
                    index: 1, field: f, ..
                }) => assert_eq!(f, field),
                other => panic!("{field}: {other:?}"),
            }
        }

        let mut e = episode();
        e.interactions[2].arc.v = -0.1;
        assert!(matches!(
            e.validate(10),
            Err(EpisodeError::NegativeSpeed { index: 2, .. })
        ));
    }

    #[test]
    fn errors_read_well() {
        let mut e = episode();
        e.interactions[1].yaw_change = f64::NAN;
        let message = e.validate(10).unwrap_err().to_string();
        assert_eq!(message, "interaction 1: yaw_change is NaN, not finite");
    }

    #[test]
    fn postcard_round_trip() {
        let e = episode();
        let bytes = postcard::to_allocvec(&e).unwrap();
        let back: Episode = postcard::from_bytes(&bytes).unwrap();
        assert_eq!(back, e);
    }

    #[test]
    fn repertoire_id_tells_repertoires_apart() {
        let grid = Grid::default();
        let gait = |x: f64| Gait {
            genes: [0.5; GENE_COUNT],
            cell: grid.cell_of([x, 0.0]).unwrap(),
            fitness: 1.0,
            displacement: [x, 0.0],
            yaw_change: 0.0,
            arc: ArcParams::new(0.3, 0.0, 0.0),
            arc_fit_loss: 0.0,
            lifespan_steps: 400,
            electrical_cost: 1.0,
            baseline: None,
        };
        let a = Repertoire::new(grid, vec![gait(1.0)]).unwrap();
        let b = Repertoire::new(grid, vec![gait(1.0), gait(-2.0)]).unwrap();
        assert_eq!(RepertoireId::of(&a), RepertoireId::of(&a.clone()));
        assert_ne!(RepertoireId::of(&a), RepertoireId::of(&b));
        assert_eq!(RepertoireId(0xab).to_string(), "00000000000000ab");
        // FNV-1a reference values.
        use crate::artifact::fnv1a64;
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
    }
}
