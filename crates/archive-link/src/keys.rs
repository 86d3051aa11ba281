//! The key expressions of one fleet's robot <-> archive traffic.
//!
//! ```text
//! colearn/<fleet>/archive/episodes/robot-<id>/<episode id>   upload queryable (robot -> archive)
//! colearn/<fleet>/archive/alive                              the archive's liveliness token
//! colearn/<fleet>/archive/systems                            adaptation systems, published as made
//! colearn/<fleet>/archive/latest-system                      the newest system, for a late joiner
//! ```
//!
//! The robot's name is in the upload's key so that an access rule can bind
//! it to the robot's certificate: robot 7 may query only under
//! `.../episodes/robot-7/`, and the archive checks that the episode inside
//! is robot 7's ([`FleetKeys::parse_episode`]).

use dynamics::EpisodeId;

use crate::LinkError;

/// The first segment of every key.
pub const ROOT: &str = "colearn";

/// The name a robot goes by in keys, certificates and access rules.
pub fn robot_name(robot: u32) -> String {
    format!("robot-{robot}")
}

/// The robot id of a name made by [`robot_name`].
pub fn parse_robot_name(name: &str) -> Option<u32> {
    let digits = name.strip_prefix("robot-")?;
    // No sign, no leading zeros: one name per robot.
    if digits.is_empty() || (digits.len() > 1 && digits.starts_with('0')) {
        return None;
    }
    if !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    digits.parse().ok()
}

/// Keys of one fleet.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FleetKeys {
    fleet: String,
}

impl FleetKeys {
    /// The keys of `fleet`: ASCII letters, digits, `-` and `_`, 1 to 64 of
    /// them (a key segment with no wildcard or separator in it).
    pub fn new(fleet: &str) -> Result<Self, LinkError> {
        let valid = !fleet.is_empty()
            && fleet.len() <= 64
            && fleet
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
        if !valid {
            return Err(LinkError::FleetName(fleet.to_owned()));
        }
        Ok(Self {
            fleet: fleet.to_owned(),
        })
    }

    /// The fleet's name.
    pub fn fleet(&self) -> &str {
        &self.fleet
    }

    fn archive(&self) -> String {
        format!("{ROOT}/{}/archive", self.fleet)
    }

    /// Where `robot` uploads episode `id`.
    pub fn episode(&self, robot: u32, id: EpisodeId) -> String {
        format!("{}/episodes/{}/{id}", self.archive(), robot_name(robot))
    }

    /// Every upload of `robot` (its access rule's key).
    pub fn robot_episodes(&self, robot: u32) -> String {
        format!("{}/episodes/{}/*", self.archive(), robot_name(robot))
    }

    /// Every upload of the fleet (the archive's queryable).
    pub fn all_episodes(&self) -> String {
        format!("{}/episodes/*/*", self.archive())
    }

    /// The robot and episode an upload key names, if it is one of this
    /// fleet's upload keys.
    pub fn parse_episode(&self, key: &str) -> Option<(u32, EpisodeId)> {
        let rest = key
            .strip_prefix(&self.archive())?
            .strip_prefix("/episodes/")?;
        let (robot, id) = rest.split_once('/')?;
        let robot = parse_robot_name(robot)?;
        if id.is_empty() || id.len() > 32 || !id.bytes().all(|b| b.is_ascii_hexdigit()) {
            return None;
        }
        Some((robot, id.parse().ok()?))
    }

    /// The archive's liveliness token.
    pub fn alive(&self) -> String {
        format!("{}/alive", self.archive())
    }

    /// The adaptation systems, published as they are made.
    pub fn systems(&self) -> String {
        format!("{}/systems", self.archive())
    }

    /// The newest adaptation system, for a learner that joins late.
    pub fn latest_system(&self) -> String {
        format!("{}/latest-system", self.archive())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_upload_key_names_its_robot_and_episode_and_nothing_else_parses() {
        let keys = FleetKeys::new("yard_2").unwrap();
        let id = EpisodeId::new(7, 3, 12);
        let key = keys.episode(7, id);
        assert_eq!(key, format!("colearn/yard_2/archive/episodes/robot-7/{id}"));
        assert_eq!(keys.parse_episode(&key), Some((7, id)));
        for bad in [
            "colearn/other/archive/episodes/robot-7/1".to_owned(),
            "colearn/yard_2/archive/episodes/robot-07/1".to_owned(),
            "colearn/yard_2/archive/episodes/robot-7/".to_owned(),
            "colearn/yard_2/archive/episodes/robot-7/xyz".to_owned(),
            "colearn/yard_2/archive/episodes/robot-7/1/2".to_owned(),
            "colearn/yard_2/archive/episodes/robot-/1".to_owned(),
            "colearn/yard_2/archive/episodes/robot-+7/1".to_owned(),
            format!(
                "colearn/yard_2/archive/episodes/robot-7/{}0",
                "f".repeat(32)
            ),
        ] {
            assert_eq!(keys.parse_episode(&bad), None, "{bad}");
        }
        assert!(FleetKeys::new("a/b").is_err());
        assert!(FleetKeys::new("*").is_err());
        assert!(FleetKeys::new("").is_err());
    }
}
