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
]
