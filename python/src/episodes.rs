//! Episodes given from Python as arrays, one dict per episode, read into
//! the archive's [`dynamics::Episode`]s and checked as the archive checks
//! an upload ([`dynamics::Episode::validate`]), so that bad input is a
//! `ValueError` naming the episode before anything is stored.

use numpy::{PyReadonlyArray1, PyReadonlyArrayDyn};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use dynamics::{ArcParams, Episode, EpisodeId, EpisodeInteraction, RepertoireId};

use crate::errors;

/// The keys an episode's dict may have: the first four are required; an
/// episode without an `id` is the `i`-th of its robot's session 0 (`i` its
/// place in the list), one without `collided` had no collision, one
/// without `recorded_at_ms` is stamped 0.
const KEYS: [&str; 9] = [
    "gaits",
    "displacements",
    "yaw_changes",
    "arcs",
    "collided",
    "id",
    "robot",
    "recorded_at_ms",
    "label",
];

/// An episode and, if it was given one, its environment's name (read by
/// the report only, as a generated archive's labels are).
#[derive(Clone, Debug)]
pub(crate) struct GivenEpisode {
    pub(crate) episode: Episode,
    pub(crate) label: Option<String>,
}

/// Episode `index` of the caller's list, `dict`, over the kept repertoire
/// `repertoire` of `gaits` gaits.
pub(crate) fn read(
    index: usize,
    dict: &Bound<'_, PyDict>,
    repertoire: RepertoireId,
    gaits: usize,
) -> PyResult<GivenEpisode> {
    let context = |e: PyErr| -> PyErr {
        let py = dict.py();
        let kind = e.get_type(py);
        let message = format!("episode {index}: {}", e.value(py));
        PyErr::from_type(kind, message)
    };
    read_unlabelled(index, dict, repertoire)
        .and_then(|(episode, label)| {
            episode
                .validate(gaits)
                .map_err(|e| errors::value(e.to_string()))?;
            Ok(GivenEpisode { episode, label })
        })
        .map_err(context)
}

/// `result` with a failed extraction's message prefixed by the key it read:
/// the exception's type kept (a TypeError for a value of the wrong type),
/// but a number out of its field's range (PyO3's OverflowError, e.g. a
/// negative robot) is a ValueError, as every other bad value is.
fn named<T>(py: Python<'_>, key: &str, result: PyResult<T>) -> PyResult<T> {
    result.map_err(|e| {
        let message = format!("{key}: {}", e.value(py));
        if e.is_instance_of::<pyo3::exceptions::PyOverflowError>(py) {
            errors::value(message)
        } else {
            PyErr::from_type(e.get_type(py), message)
        }
    })
}

fn read_unlabelled(
    index: usize,
    dict: &Bound<'_, PyDict>,
    repertoire: RepertoireId,
) -> PyResult<(Episode, Option<String>)> {
    let py = dict.py();
    for key in dict.keys() {
        let key: String = key.extract()?;
        if !KEYS.contains(&key.as_str()) {
            return Err(errors::value(format!(
                "unknown key {key:?}: the keys are {}",
                KEYS.join(", ")
            )));
        }
    }
    let required = |key: &str| -> PyResult<Bound<'_, PyAny>> {
        dict.get_item(key)?.ok_or_else(|| {
            errors::value(format!(
                "no {key:?}: an episode needs gaits, displacements, yaw_changes and arcs"
            ))
        })
    };
    let gaits: PyReadonlyArray1<'_, i64> = named(py, "gaits", required("gaits")?.extract())?;
    let displacements: PyReadonlyArrayDyn<'_, f64> =
        named(py, "displacements", required("displacements")?.extract())?;
    let yaw_changes: PyReadonlyArrayDyn<'_, f64> =
        named(py, "yaw_changes", required("yaw_changes")?.extract())?;
    let arcs: PyReadonlyArrayDyn<'_, f64> = named(py, "arcs", required("arcs")?.extract())?;
    let collided: Option<PyReadonlyArrayDyn<'_, bool>> = dict
        .get_item("collided")?
        .map(|c| named(py, "collided", c.extract()))
        .transpose()?;
    let (gaits, displacements, yaw_changes, arcs) = (
        gaits.as_array(),
        displacements.as_array(),
        yaw_changes.as_array(),
        arcs.as_array(),
    );
    let n = gaits.len();
    if n == 0 {
        return Err(errors::value("the episode has no interaction"));
    }
    let shape = |name: &str, found: &[usize], expected: &[usize]| -> PyResult<()> {
        if found == expected {
            Ok(())
        } else {
            Err(errors::value(format!(
                "{name} has shape {found:?}; {n} gaits need {expected:?}"
            )))
        }
    };
    shape("displacements", displacements.shape(), &[n, 2])?;
    shape("yaw_changes", yaw_changes.shape(), &[n])?;
    shape("arcs", arcs.shape(), &[n, 3])?;
    let collided = collided.as_ref().map(|c| c.as_array());
    if let Some(c) = &collided {
        shape("collided", c.shape(), &[n])?;
    }
    let mut interactions = Vec::with_capacity(n);
    for i in 0..n {
        // The repertoire's range is `Episode::validate`'s to check.
        let gait = u32::try_from(gaits[i]).map_err(|_| {
            errors::value(format!(
                "interaction {i}: gait {} is not a gait index",
                gaits[i]
            ))
        })?;
        interactions.push(EpisodeInteraction {
            gait,
            displacement: [displacements[[i, 0]], displacements[[i, 1]]],
            yaw_change: yaw_changes[[i]],
            arc: ArcParams::new(arcs[[i, 0]], arcs[[i, 1]], arcs[[i, 2]]),
            collided: collided.as_ref().is_some_and(|c| c[[i]]),
        });
    }
    let robot: Option<u32> = dict
        .get_item("robot")?
        .map(|r| named(py, "robot", r.extract()))
        .transpose()?;
    let id = match dict.get_item("id")? {
        Some(id) => {
            let text: String = named(py, "id", id.extract())?;
            let hex = !text.is_empty() && text.chars().all(|c| c.is_ascii_hexdigit());
            hex.then(|| text.parse::<EpisodeId>().ok())
                .flatten()
                .ok_or_else(|| errors::value(format!("id {text:?}: not 1 to 32 hex digits")))?
        }
        // The `index`-th episode of the robot's session 0: ids only need to
        // be unique within the archive, which is the caller's list.
        None => EpisodeId::new(robot.unwrap_or(0), 0, index as u64),
    };
    let robot = robot.unwrap_or_else(|| id.robot());
    let recorded_at_ms: u64 = dict
        .get_item("recorded_at_ms")?
        .map(|t| named(py, "recorded_at_ms", t.extract()))
        .transpose()?
        .unwrap_or(0);
    let label: Option<String> = dict
        .get_item("label")?
        .map(|l| named(py, "label", l.extract()))
        .transpose()?;
    Ok((
        Episode {
            id,
            robot,
            repertoire,
            recorded_at_ms,
            interactions,
        },
        label,
    ))
}
