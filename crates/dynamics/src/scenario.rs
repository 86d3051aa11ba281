//! Scenarios: the environments an archive's episodes come from, with their
//! episode counts, and optionally an unseen environment (Sec. VI-B's role,
//! Fig. 16-17). Table I is the built-in one; others come from a TOML file
//! or are drawn at random ([`Scenario::draw`]), so that a result can be
//! measured on environments no choice of the method was made on.
//!
//! ```toml
//! name = "table1"
//! [[environment]]
//! name = "env 1"
//! damage = "intact"      # intact | leg1 | leg2 | leg3 | leg4
//! friction = 0.95
//! torque = 0.95
//! episodes = 20
//! # length = 35          # optional: every episode's length; default Table I's uniform 6..20
//! [unseen]               # optional
//! name = "unseen"
//! damage = "leg4"
//! friction = 0.77
//! torque = 0.82
//! # episodes = 1, length = 35: Fig. 17's one episode, the defaults
//! ```
//!
//! It knows nothing of how episodes are generated or run.

use std::borrow::Cow;
use std::fmt::Write as _;
use std::ops::Range;
use std::path::Path;

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;

use crate::environment::EnvironmentLabel;
use crate::table1::{FIRST_ROBOT, ScenarioEnvironment, TABLE_I, UNSEEN};

/// The range of a drawn environment's friction and torque scale.
pub const DRAWN_PARAMETERS: Range<f64> = 0.7..1.0;
/// Table I's episode counts, which a drawn scenario's environments take in
/// random order.
pub const DRAWN_EPISODES: [usize; 4] = [20, 10, 5, 15];
/// Friction a scenario may name: a robot on ice to one on rubber.
pub const FRICTION: Range<f64> = 0.05..2.0;
/// Torque scales a scenario may name (a payload lowers it).
pub const TORQUE: Range<f64> = 0.05..1.5;
/// The most episodes one environment may have.
pub const MAX_EPISODES: usize = 1000;
/// The longest episode a scenario may ask for (interactions).
pub const MAX_LENGTH: usize = 100;

/// A scenario: its environments, in order, and the unseen one.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// Its name (reports, file names).
    pub name: String,
    /// The environments whose episodes the archive holds.
    pub environments: Vec<ScenarioEnvironment>,
    /// An environment none of theirs is, for the new-situation test.
    pub unseen: Option<ScenarioEnvironment>,
}

/// A scenario file that cannot be used: where, and why.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not a scenario (TOML syntax, a missing or unknown key, a
    /// value of the wrong type); the message names the line.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message, with the line.
        message: String,
    },
    /// A value out of its range, or two environments of one name.
    #[error("{path}, line {line}: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// The line of the environment at fault (1-based).
        line: usize,
        /// What is wrong.
        message: String,
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    name: String,
    environment: Vec<toml::Spanned<EnvironmentEntry>>,
    unseen: Option<toml::Spanned<EnvironmentEntry>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct EnvironmentEntry {
    name: String,
    damage: String,
    friction: f64,
    torque: f64,
    episodes: Option<usize>,
    length: Option<usize>,
}

/// `intact` or `legN` as the damaged leg.
pub fn parse_damage(text: &str) -> Option<Option<u8>> {
    match text {
        "intact" => Some(None),
        "leg1" => Some(Some(1)),
        "leg2" => Some(Some(2)),
        "leg3" => Some(Some(3)),
        "leg4" => Some(Some(4)),
        _ => None,
    }
}

/// The damage as a scenario file writes it.
pub fn damage_name(damaged_leg: Option<u8>) -> String {
    damaged_leg.map_or_else(|| "intact".to_owned(), |l| format!("leg{l}"))
}

impl Scenario {
    /// Table I (Sec. V-D) with Sec. VI-B's unseen environment.
    pub fn table1() -> Self {
        Self {
            name: "table1".to_owned(),
            environments: TABLE_I.to_vec(),
            unseen: Some(UNSEEN),
        }
    }

    /// The scenario in `path`, or Table I's when `path` is `None`.
    pub fn load_or_table1(path: Option<&Path>) -> Result<Self, ScenarioError> {
        path.map_or_else(|| Ok(Self::table1()), Self::load)
    }

    /// Reads and checks the scenario in `path`.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parses and checks `text`; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let file: ScenarioFile = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            path: origin.to_owned(),
            message: parse_message(text, &e),
        })?;
        let line_of = |offset: usize| line_at(text, offset);
        let invalid = |offset: usize, message: String| ScenarioError::Invalid {
            path: origin.to_owned(),
            line: line_of(offset),
            message,
        };
        if file.environment.is_empty() {
            return Err(invalid(
                0,
                "no [[environment]]: a scenario needs one".into(),
            ));
        }
        let mut environments = Vec::new();
        for (k, spanned) in file.environment.iter().enumerate() {
            let e = spanned.get_ref();
            let robot = FIRST_ROBOT + k as u32;
            let env = entry(e, robot, 20, None).map_err(|m| invalid(spanned.span().start, m))?;
            if e.episodes.is_none() {
                return Err(invalid(
                    spanned.span().start,
                    format!("environment {:?} has no `episodes`", e.name),
                ));
            }
            if environments
                .iter()
                .any(|o: &ScenarioEnvironment| o.name == env.name)
            {
                return Err(invalid(
                    spanned.span().start,
                    format!("two environments are named {:?}", e.name),
                ));
            }
            environments.push(env);
        }
        let unseen = match &file.unseen {
            None => None,
            Some(spanned) => {
                let e = spanned.get_ref();
                let robot = FIRST_ROBOT + environments.len() as u32;
                let env = entry(e, robot, UNSEEN.episodes, UNSEEN.length)
                    .map_err(|m| invalid(spanned.span().start, m))?;
                if environments.iter().any(|o| o.name == env.name) {
                    return Err(invalid(
                        spanned.span().start,
                        format!("the unseen environment's name {:?} is taken", e.name),
                    ));
                }
                Some(env)
            }
        };
        Ok(Self {
            name: file.name,
            environments,
            unseen,
        })
    }

    /// A random scenario: `environments` (1 to 4) of distinct damage states
    /// (intact among them or not), friction and torque from
    /// [`DRAWN_PARAMETERS`], episode counts [`DRAWN_EPISODES`] in random
    /// order, and an unseen environment with a damage none of them has.
    pub fn draw(seed: u64, environments: usize) -> Result<Self, String> {
        if !(1..=DRAWN_EPISODES.len()).contains(&environments) {
            return Err(format!(
                "--environments {environments}: 1 to {} (five damage states, one left for the unseen environment)",
                DRAWN_EPISODES.len()
            ));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut damages: Vec<Option<u8>> = vec![None, Some(1), Some(2), Some(3), Some(4)];
        damages.shuffle(&mut rng);
        let mut counts = DRAWN_EPISODES;
        counts.shuffle(&mut rng);
        let mut draw_env =
            |k: usize, name: String, episodes: usize, length: Option<usize>| ScenarioEnvironment {
                name: Cow::Owned(name),
                nominal: EnvironmentLabel {
                    damaged_leg: damages[k],
                    friction: round3(rng.random_range(DRAWN_PARAMETERS)),
                    torque_scale: round3(rng.random_range(DRAWN_PARAMETERS)),
                },
                episodes,
                robot: FIRST_ROBOT + k as u32,
                length,
            };
        let drawn: Vec<ScenarioEnvironment> = (0..environments)
            .map(|k| draw_env(k, format!("env {}", k + 1), counts[k], None))
            .collect();
        let unseen = draw_env(
            environments,
            "unseen".to_owned(),
            UNSEEN.episodes,
            UNSEEN.length,
        );
        Ok(Self {
            name: format!("drawn-{seed}"),
            environments: drawn,
            unseen: Some(unseen),
        })
    }

    /// The scenario as a file [`Scenario::parse`] reads back.
    pub fn to_toml(&self) -> String {
        let mut out = format!("name = {}\n", quoted(&self.name));
        let mut write = |table: &str, e: &ScenarioEnvironment, episodes: bool| {
            let _ = writeln!(out, "\n[{table}]");
            let _ = writeln!(out, "name = {}", quoted(&e.name));
            let _ = writeln!(out, "damage = \"{}\"", damage_name(e.nominal.damaged_leg));
            let _ = writeln!(out, "friction = {}", e.nominal.friction);
            let _ = writeln!(out, "torque = {}", e.nominal.torque_scale);
            if episodes {
                let _ = writeln!(out, "episodes = {}", e.episodes);
            }
            if let Some(l) = e.length {
                let _ = writeln!(out, "length = {l}");
            }
        };
        for e in &self.environments {
            write("[environment]", e, true);
        }
        if let Some(u) = &self.unseen {
            write("unseen", u, u.episodes != UNSEEN.episodes);
        }
        out
    }

    /// The environment named `name` (`env1` matches `env 1`).
    pub fn environment(&self, name: &str) -> Option<&ScenarioEnvironment> {
        let wanted = name.replace(' ', "");
        self.environments
            .iter()
            .find(|e| e.name.replace(' ', "") == wanted)
    }

    /// The episodes its environments hold in all.
    pub fn episodes(&self) -> usize {
        self.environments.iter().map(|e| e.episodes).sum()
    }

    /// The environments' names, comma-separated.
    pub fn names(&self) -> String {
        self.environments
            .iter()
            .map(|e| e.name.as_ref())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// One environment of a file, checked; its episodes and length default to
/// `episodes` and `length`.
fn entry(
    e: &EnvironmentEntry,
    robot: u32,
    episodes: usize,
    length: Option<usize>,
) -> Result<ScenarioEnvironment, String> {
    let damaged_leg = parse_damage(&e.damage).ok_or_else(|| {
        format!(
            "environment {:?}: damage {:?} is not one of intact, leg1, leg2, leg3, leg4",
            e.name, e.damage
        )
    })?;
    let in_range = |value: f64, range: &Range<f64>, what: &str| {
        if range.contains(&value) {
            Ok(())
        } else {
            Err(format!(
                "environment {:?}: {what} {value} is outside [{}, {})",
                e.name, range.start, range.end
            ))
        }
    };
    in_range(e.friction, &FRICTION, "friction")?;
    in_range(e.torque, &TORQUE, "torque")?;
    let episodes = e.episodes.unwrap_or(episodes);
    if !(1..=MAX_EPISODES).contains(&episodes) {
        return Err(format!(
            "environment {:?}: episodes {episodes} is not 1 to {MAX_EPISODES}",
            e.name
        ));
    }
    let length = e.length.or(length);
    if let Some(l) = length
        && !(1..=MAX_LENGTH).contains(&l)
    {
        return Err(format!(
            "environment {:?}: length {l} is not 1 to {MAX_LENGTH}",
            e.name
        ));
    }
    if e.name.trim().is_empty() {
        return Err("an environment's name is empty".into());
    }
    Ok(ScenarioEnvironment {
        name: Cow::Owned(e.name.clone()),
        nominal: EnvironmentLabel {
            damaged_leg,
            friction: e.friction,
            torque_scale: e.torque,
        },
        episodes,
        robot,
        length,
    })
}

/// The parser's message with the line it names (toml's own message shows
/// the line and a caret; the first line of it is enough here).
fn parse_message(text: &str, e: &toml::de::Error) -> String {
    let line = e.span().map(|s| line_at(text, s.start));
    let message = e.message();
    match line {
        Some(l) => format!("line {l}: {message}"),
        None => message.to_owned(),
    }
}

/// The 1-based line of byte `offset` of `text`.
fn line_at(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

fn quoted(text: &str) -> String {
    format!("{text:?}")
}

/// Three decimals, as a file would write them by hand.
fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

#[cfg(test)]
mod tests {
    use super::*;

    const TABLE1_FILE: &str = r#"name = "table1"
[[environment]]
name = "env 1"
damage = "intact"
friction = 0.95
torque = 0.95
episodes = 20
[[environment]]
name = "env 2"
damage = "leg1"
friction = 0.85
torque = 0.92
episodes = 10
[[environment]]
name = "env 3"
damage = "leg2"
friction = 0.73
torque = 0.90
episodes = 5
[[environment]]
name = "env 4"
damage = "leg3"
friction = 0.88
torque = 0.76
episodes = 15
[unseen]
name = "unseen"
damage = "leg4"
friction = 0.77
torque = 0.82
"#;

    #[test]
    fn the_issues_file_is_table_i() {
        assert_eq!(
            Scenario::parse(TABLE1_FILE, "t.toml").unwrap(),
            Scenario::table1()
        );
    }

    #[test]
    fn a_scenario_reads_back_what_it_writes() {
        for scenario in [
            Scenario::table1(),
            Scenario::draw(3, 4).unwrap(),
            Scenario::draw(9, 2).unwrap(),
        ] {
            let text = scenario.to_toml();
            assert_eq!(Scenario::parse(&text, "x").unwrap(), scenario, "{text}");
        }
    }

    #[test]
    fn a_drawn_scenario_has_distinct_damages_and_an_unseen_one_apart() {
        for seed in 0..50 {
            let s = Scenario::draw(seed, 4).unwrap();
            let mut damages: Vec<Option<u8>> = s
                .environments
                .iter()
                .map(|e| e.nominal.damaged_leg)
                .collect();
            damages.push(s.unseen.as_ref().unwrap().nominal.damaged_leg);
            let mut sorted = damages.clone();
            sorted.sort();
            sorted.dedup();
            assert_eq!(sorted.len(), 5, "seed {seed}: {damages:?}");
            let mut counts: Vec<usize> = s.environments.iter().map(|e| e.episodes).collect();
            counts.sort();
            assert_eq!(counts, [5, 10, 15, 20]);
            for e in &s.environments {
                assert!(DRAWN_PARAMETERS.contains(&e.nominal.friction));
                assert!(DRAWN_PARAMETERS.contains(&e.nominal.torque_scale));
            }
        }
        assert_eq!(Scenario::draw(5, 4), Scenario::draw(5, 4));
        assert_ne!(Scenario::draw(5, 4), Scenario::draw(6, 4));
        assert!(Scenario::draw(1, 5).is_err());
    }

    #[test]
    fn a_bad_file_is_refused_with_its_line() {
        let err = |text: &str| Scenario::parse(text, "bad.toml").unwrap_err().to_string();
        // A value out of range: the line of its environment's header.
        let e = err(&TABLE1_FILE.replace("friction = 0.73", "friction = -1"));
        assert!(e.starts_with("bad.toml, line 14:"), "{e}");
        assert!(e.contains("friction -1"), "{e}");
        // An unknown damage.
        let e = err(&TABLE1_FILE.replace("\"leg3\"", "\"leg7\""));
        assert!(e.contains("leg7") && e.contains("line 20"), "{e}");
        // A key misspelt: the parser names the line.
        let e = err(&TABLE1_FILE.replace("torque = 0.92", "torq = 0.92"));
        assert!(e.contains("line 12") && e.contains("torq"), "{e}");
        // Syntax.
        let e = err("name = \"x\"\n[[environment]\n");
        assert!(e.contains("line 2"), "{e}");
        // Two of one name; none at all; no episodes.
        assert!(err(&TABLE1_FILE.replace("\"env 2\"", "\"env 1\"")).contains("two environments"));
        assert!(err("name = \"x\"\nenvironment = []\n").contains("needs one"));
        let e = err(&TABLE1_FILE.replace("episodes = 5\n", ""));
        assert!(e.contains("no `episodes`"), "{e}");
        // NaN is out of every range.
        assert!(err(&TABLE1_FILE.replace("torque = 0.90", "torque = nan")).contains("torque NaN"));
    }

    #[test]
    fn environments_are_found_by_name_with_or_without_the_space() {
        let t = Scenario::table1();
        assert_eq!(t.environment("env3").unwrap().name, "env 3");
        assert_eq!(t.environment("env 3").unwrap().name, "env 3");
        assert!(t.environment("env9").is_none());
        assert_eq!(t.episodes(), 50);
    }
}
