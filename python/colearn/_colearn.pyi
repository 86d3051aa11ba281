"""Type stubs of colearn's extension module (the Rust bindings)."""

from os import PathLike
from pathlib import Path
from typing import Any, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, PathLike[str]]
_Arc = Tuple[float, float, float]
_Matrix = npt.NDArray[np.float64]
"""A 2-D float64 array."""
_Vector = npt.NDArray[np.float64]
"""A 1-D float64 array."""

__version__: str

class ColearnError(Exception):
    """What colearn's Rust code refused; the message is the Rust error's."""

class Repertoire:
    """A gait repertoire (`.rep`)."""
    @staticmethod
    def load(path: _Path) -> Repertoire: ...
    def __len__(self) -> int: ...
    @property
    def path(self) -> Path: ...
    def baselines(self) -> _Matrix:
        """Each gait's mean simulated (dx, dy), shape (gaits, 2)."""
    def baseline_arcs(self) -> _Matrix:
        """Each gait's baseline arc (v, omega, phi), shape (gaits, 3)."""

class Offline:
    """An offline directory: kept repertoire, distortion basis, priors."""
    def __init__(self, dir: _Path) -> None: ...
    @property
    def dir(self) -> Path: ...
    @property
    def kept(self) -> Repertoire: ...
    @property
    def basis_sizes(self) -> Tuple[int, int]:
        """(s_xy, s_arc): the basis sizes of the displacement and arc outputs."""
    @property
    def noise_calibration(self) -> _Vector: ...

class AdaptationSystem:
    """An adaptation system (`.sys`): the archive's clusters."""
    @staticmethod
    def load(path: _Path) -> AdaptationSystem: ...
    @property
    def version(self) -> int: ...
    @property
    def representation(self) -> str:
        """"xy" or "arc"."""
    @property
    def alpha(self) -> float: ...
    @property
    def clusters(self) -> int: ...
    @property
    def episodes(self) -> int: ...
    @property
    def log_posterior(self) -> float: ...
    def cluster_episodes(self) -> npt.NDArray[np.uint32]: ...
    def assignment(self) -> list[Tuple[str, int]]: ...

class Rte:
    """RTE (Sec. III-A): the baseline learner."""
    def __init__(self, repertoire: Repertoire, capacity: int = 100) -> None: ...
    def observe(self, gait: int, dx: float, dy: float, arc: Optional[_Arc] = None) -> None: ...
    def predict(self) -> Tuple[_Matrix, _Matrix]:
        """(mean, variance) of (dx, dy) for every gait, each (gaits, 2)."""
    def reset(self) -> None: ...
    @property
    def observations(self) -> int: ...

class MixtureLearner:
    """The infinite mixture of GPs (Sec. IV-E): dpmm-xy or dpmm-arc."""
    def __init__(self, offline: Offline, system: AdaptationSystem, capacity: int = 100) -> None: ...
    @property
    def representation(self) -> str: ...
    def observe(self, gait: int, dx: float, dy: float, arc: Optional[_Arc] = None) -> None: ...
    def predict(self) -> Tuple[_Matrix, _Matrix]:
        """(mean, variance) of (dx, dy) for every gait, each (gaits, 2)."""
    def weights(self) -> _Vector:
        """Eq. 53's weights: one per cluster, then the new situation's."""
    def reset(self) -> None: ...
    @property
    def observations(self) -> int: ...

class GpRegression:
    """GP regression with maximum-likelihood hyperparameters."""
    def __init__(
        self,
        dim: int,
        kernel: str = "matern52",
        length_scale: float = 1.0,
        signal_variance: float = 1.0,
        noise_variance: float = 0.01,
        mean: float = 0.0,
    ) -> None: ...
    def fit(self, x: _Matrix, y: _Vector, restarts: int = 3, seed: int = 1) -> GpRegression: ...
    def condition(self, x: _Matrix, y: _Vector) -> GpRegression: ...
    def predict(self, x: _Matrix) -> Tuple[_Vector, _Vector]:
        """(mean, variance of the latent function) at the rows of x."""
    @property
    def length_scales(self) -> _Vector: ...
    @property
    def signal_variance(self) -> float: ...
    @property
    def noise_variance(self) -> float: ...
    @property
    def log_marginal_likelihood(self) -> Optional[float]: ...

def cluster_archive(
    db: _Path,
    offline: _Path,
    out: _Path,
    representation: str = "xy",
    seed: int = 1,
    threads: Optional[int] = None,
    report_dir: Optional[_Path] = None,
) -> dict[str, Any]:
    """Clusters an archive into an adaptation system saved at `out`."""

def cluster_episodes(
    episodes: list[dict[str, Any]],
    offline: _Path,
    out: _Path,
    representation: str = "xy",
    seed: int = 1,
    threads: Optional[int] = None,
    report_dir: Optional[_Path] = None,
) -> dict[str, Any]:
    """Clusters episodes given as arrays (one dict each) into an adaptation
    system saved at `out`; see `colearn.cluster_episodes`."""
