"""colearn from Python: the learners, the clustering and the GP regression
of colearn (legged robots that adapt to damage by learning together), the
same Rust code the processes run, with numpy arrays in and out.

    import colearn
    offline = colearn.Offline("out/demo/offline")
    system = colearn.AdaptationSystem.load("out/demo/.../system-v1.sys")
    learner = colearn.MixtureLearner(offline, system)
    learner.observe(gait, dx, dy, arc=(v, omega, phi))
    mean, variance = learner.predict()       # (gaits, 2) each
    weights = learner.weights()              # clusters, then a new situation

Every Rust error is raised as an exception with the Rust message:
ValueError for bad values (mismatched lengths, NaN, an unknown gait, a
missing arc), TypeError for an argument of the wrong type (an array of
another dimension or dtype: arrays are float64), ColearnError for what the
libraries refuse (a truncated file, a system of other priors).
"""

import numpy as _np

from . import _colearn
from ._colearn import (
    AdaptationSystem,
    ColearnError,
    GpRegression,
    MixtureLearner,
    Offline,
    Repertoire,
    Rte,
    __version__,
    cluster_archive,
)

# An episode's arrays, the dtype each is read as, and the kinds of numpy
# array accepted for it (integers for gaits and booleans for collisions, so
# that a gait of 1.7 is refused rather than truncated).
_EPISODE_ARRAYS = {
    "gaits": (_np.int64, "iu"),
    "displacements": (_np.float64, "iuf"),
    "yaw_changes": (_np.float64, "iuf"),
    "arcs": (_np.float64, "iuf"),
    "collided": (_np.bool_, "b"),
}


def _episode_array(i, key, value):
    """Episode `i`'s `key` as the array its dtype says, or a ValueError
    naming both."""
    dtype, kinds = _EPISODE_ARRAYS[key]
    try:
        array = _np.asarray(value)
    except (TypeError, ValueError) as e:
        raise ValueError(f"episode {i}: {key}: {e}") from None
    if array.size and array.dtype.kind not in kinds:
        raise ValueError(f"episode {i}: {key} holds {array.dtype} values; "
                         f"{key} are {_np.dtype(dtype).name}")
    return array.astype(dtype)


def cluster_episodes(episodes, offline, out, representation="xy", seed=1, threads=None,
                     report_dir=None):
    """Clusters episodes given as arrays into an adaptation system saved at
    `out`, by the paper's sampler (Sec. IV-D), as `archive-proc cluster` does.

    Each episode is a dict: `gaits` (n ints), `displacements` ((n, 2): dx, dy
    in the robot frame, metres), `yaw_changes` (n, radians), `arcs` ((n, 3):
    v, omega, phi of Sec. IV-C), and optionally `collided` (n bools), `id` (1
    to 32 hex digits; default: the robot's i-th episode, i its place in the
    list), `robot`, `recorded_at_ms` and `label` (the true environment's name,
    for the report's agreement only). Lists are accepted where arrays are.

    The episodes are stored, in order, into a fresh archive
    `REPORT_DIR/episodes.db` (default REPORT_DIR: `OUT.report`; a file of that
    name, with its -wal and -shm, is replaced) and clustered from it: the
    same episodes in the same order give the same system as
    `archive-proc cluster` on the archive they came from. Returns the
    report's numbers as `cluster_archive` does, and `db`, the archive.
    Raises ValueError naming the episode for bad input (a missing key, a
    wrong shape, a NaN, an unknown gait, two episodes with one id).
    """
    arrays = []
    for i, episode in enumerate(episodes):
        if not isinstance(episode, dict):
            raise TypeError(f"episode {i}: a dict, not {type(episode).__name__}")
        arrays.append({key: _episode_array(i, key, value) if key in _EPISODE_ARRAYS else value
                       for key, value in episode.items()})
    return _colearn.cluster_episodes(arrays, offline, out, representation=representation,
                                     seed=seed, threads=threads, report_dir=report_dir)


__all__ = [
    "AdaptationSystem",
    "ColearnError",
    "GpRegression",
    "MixtureLearner",
    "Offline",
    "Repertoire",
    "Rte",
    "__version__",
    "cluster_archive",
    "cluster_episodes",
]
