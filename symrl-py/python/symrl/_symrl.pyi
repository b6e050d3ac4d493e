"""Type hints of symrl's native module."""

from os import PathLike
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

SignedTable = Tuple[Sequence[int], Sequence[float]]
"""A signed permutation in gather form: ``(indices, signs)``, entry ``i`` of the image is
``signs[i] * x[indices[i]]``."""

Permutation = Sequence[int]
"""A permutation of discrete actions: action ``a`` becomes ``perm[a]``."""

Element = Union[int, str]
"""A group element: its index in ``elements`` or its name."""

class Symmetry:
    """A finite group (one of the library's, or one generated from tables) with its action
    on an environment's observations, actions and state, given per generator and checked
    when given (see the class docstring at run time)."""

    def __init__(
        self,
        group: str,
        *,
        action: Union[Permutation, SignedTable, Sequence[Permutation], Sequence[SignedTable]],
        observation: Optional[Union[SignedTable, Sequence[SignedTable]]] = None,
        image: Optional[Tuple[int, int, int]] = None,
        state: Optional[Union[SignedTable, Sequence[SignedTable]]] = None,
    ) -> None: ...
    @staticmethod
    def generated(
        observation: Union[SignedTable, Sequence[SignedTable]],
        action: Union[Permutation, SignedTable, Sequence[Permutation], Sequence[SignedTable]],
        *,
        state: Optional[Union[SignedTable, Sequence[SignedTable]]] = None,
        names: Optional[Sequence[str]] = None,
    ) -> "Symmetry": ...
    @staticmethod
    def from_json(text: str) -> "Symmetry": ...
    def to_json(self) -> str: ...
    def with_observation(
        self,
        observation: Optional[Union[SignedTable, Sequence[SignedTable]]] = None,
        *,
        image: Optional[Tuple[int, int, int]] = None,
    ) -> "Symmetry": ...
    @property
    def state_symmetry(self) -> Optional["Symmetry"]: ...
    @property
    def group(self) -> str: ...
    @property
    def generators(self) -> List[str]: ...
    @property
    def elements(self) -> List[str]: ...
    @property
    def order(self) -> int: ...
    def compose(self, g: Element, h: Element) -> int: ...
    def inverse(self, g: Element) -> int: ...
    @property
    def action_kind(self) -> str: ...
    @property
    def observation_size(self) -> int: ...
    @property
    def action_size(self) -> int: ...
    @property
    def state_size(self) -> Optional[int]: ...
    def observation_table(self, g: Element) -> Tuple[List[int], List[float]]: ...
    def state_table(self, g: Element) -> Tuple[List[int], List[float]]: ...
    def action_table(self, g: Element) -> Union[List[int], Tuple[List[int], List[float]]]: ...
    def transform_observation(self, obs: npt.ArrayLike, g: Element) -> np.ndarray: ...
    def transform_state(self, state: npt.ArrayLike, g: Element) -> np.ndarray: ...
    def transform_action(self, action: Any, g: Element) -> Any: ...
    def rsl_rl_augmentation(self) -> Callable[..., Tuple[Any, Any]]: ...
    def __eq__(self, other: object) -> bool: ...

def table_from_names(
    names: Sequence[str],
    *,
    swap: Sequence[Tuple[str, str]] = (),
    negate: Sequence[str] = (),
) -> Tuple[List[int], List[float]]: ...

class Agent:
    """One of symrl's five PPO agents on a Gymnasium environment."""

    def __init__(
        self,
        env: Union[str, Callable[[], Any]],
        symmetry: Symmetry,
        agent: str = "ensemble",
        *,
        total_steps: Optional[int] = None,
        seed: int = 0,
        hidden: Sequence[int] = (64, 64),
        ppo: Optional[Dict[str, Any]] = None,
        log_dir: Optional[Union[str, PathLike]] = None,
    ) -> None: ...
    @staticmethod
    def load(
        run_dir: Union[str, PathLike],
        env: Union[str, Callable[[], Any]],
        *,
        log_dir: Optional[Union[str, PathLike]] = None,
        symmetry: Optional[Symmetry] = None,
    ) -> "Agent": ...
    def train(self, iterations: Optional[int] = None) -> List[Dict[str, float]]: ...
    def evaluate(self, episodes: int = 20, seed: int = 1_000_000) -> Dict[str, Any]: ...
    def act(self, obs: npt.ArrayLike, greedy: bool = True, seed: int = 0) -> Any: ...
    def save(self, run_dir: Union[str, PathLike]) -> Path: ...
    @property
    def progress(self) -> Dict[str, int]: ...
    @property
    def config(self) -> Dict[str, Any]: ...
    @property
    def agent(self) -> str: ...
    @property
    def symmetry(self) -> Symmetry: ...

class _Batch:
    def reset(self, seed: Optional[int] = None) -> Any: ...
    def step(self, actions: npt.ArrayLike) -> Tuple[Any, np.ndarray, np.ndarray, np.ndarray]: ...
    def observations(self) -> Any: ...
    def transform_observation(self, obs: Any, g: int) -> Any: ...
    def transform_action(self, action: float, g: int) -> float: ...
    @property
    def elements(self) -> List[str]: ...
    @property
    def num_envs(self) -> int: ...
    @property
    def observation_shapes(self) -> List[List[int]]: ...

class CartPoleVec(_Batch):
    def __init__(self, num_envs: int = 1, *, seed: int = 0, autoreset: bool = True) -> None: ...

class PendulumVec(_Batch):
    def __init__(self, num_envs: int = 1, *, seed: int = 0, autoreset: bool = True) -> None: ...

class UavCppVec(_Batch):
    def __init__(
        self,
        num_envs: int = 1,
        *,
        seed: int = 0,
        autoreset: bool = True,
        side: int = 16,
        maps: int = 4,
        map_seed: int = 0,
        map_files: Optional[Sequence[Union[str, PathLike]]] = None,
    ) -> None: ...
    def action_masks(self) -> np.ndarray: ...
    @property
    def side(self) -> int: ...

class _Discovery:
    """What the search found, before the Python side builds its groups."""

    def generators(self) -> List[Dict[str, Any]]: ...
    def near_misses(self) -> List[Dict[str, Any]]: ...
    def summary(self) -> Dict[str, Any]: ...
    def report(
        self,
        *,
        state_names: Sequence[str],
        state_parts: Sequence[Tuple[str, int, int]],
        observation_names: Sequence[str],
        action_names: Sequence[str],
    ) -> str: ...

def discover_raw(
    probe: Any,
    state_len: int,
    actions: Union[int, Tuple[Sequence[float], Sequence[float]]],
    *,
    anchors: Sequence[Sequence[float]],
    tolerance: float,
    near: float,
    seed: int,
    time_limit_s: Optional[float] = None,
) -> _Discovery: ...
