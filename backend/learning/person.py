"""A person-like simulated annotator: judges what a person sees, with a person's noise.

:class:`~backend.learning.expert.SimulatedExpert` answers as the learner's own
model assumes (the thesis's softmax on mean terrain shares). A person does not:
shown two paths on the labelling page, they judge

- traversability: how costly the whole path is to drive, i.e. its total cost on
  their costmap (length times cost per metre, as the planner charges it);
- concealment: how much of the path the adversary sees (metres in sight, the
  length breaking near ties: a metre in sight costs, say, ten hidden ones;
  :mod:`backend.evaluation.people`).

:class:`PersonLikeAnnotator` holds those costs (per-metre costs of every cell)
and answers with the noise of the preference-learning literature's simulated
teachers (B-Pref: Lee et al., "B-Pref: Benchmarking Preference-Based
Reinforcement Learning", NeurIPS 2021 Datasets and Benchmarks; Ghosal et al.,
"The Effect of Modeling Human Rationality Level on Learning Rewards from
Multiple Feedback Types", AAAI 2023). With ``c_A``, ``c_B`` the two costs and the
*relative difference* ``r = (c_B - c_A) / min(c_A, c_B)`` (positive when A is
cheaper), each answer is, in this order:

1. ``"skip"`` with probability ``skip``;
2. a random click on ``"a"`` or ``"b"`` with probability ``lapse`` (a mistake);
3. ``"equal"`` when ``|r| < threshold`` (the just-noticeable difference);
4. otherwise ``"a"`` with probability ``1 / (1 + exp(-k r))`` (rationality ``k``), else ``"b"``.

``myopia`` m in [0, 1) makes the person judge mostly the first part of a path:
a metre at fraction ``s`` of the path's length counts ``1 - m s`` (B-Pref's
myopic teacher weighs recent steps; on a map, a person looks from the start).

Response time follows a drift-diffusion model (Ratcliff 1978; as used for
preference learning by Li et al., "Enhancing Preference-based Linear Bandits
via Human Response Time", NeurIPS 2024): evidence drifts at ``k r / a`` between
two bounds ``a`` apart, starting midway, with unit noise, so the choice
probability is the logistic above; a decision takes the first-passage time
plus a non-decision time. With the start midway the first-passage time has the
same distribution at either bound, so the time is drawn given ``|r|`` alone:
clear pairs are answered fast, close calls slowly.

Everything is drawn from the annotator's own seeded generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from backend.planning.costs import travel_cost
from backend.planning.features import step_metres

OUTCOMES: tuple[str, ...] = ("a", "b", "equal", "skip")


@dataclass(frozen=True)
class PersonNoise:
    """How a person-like annotator errs (see the module docstring), validated.

    Examples
    --------
    >>> PersonNoise(steepness=25.0, lapse=0.1, threshold=0.02)
    PersonNoise(steepness=25.0, lapse=0.1, threshold=0.02, myopia=0.0, skip=0.0, boundary=1.5, non_decision_s=0.5, time_limit_s=20.0)
    """

    steepness: float = 25.0
    """k: the logistic's slope on the relative difference (10 careless, 50 careful)."""
    lapse: float = 0.1
    """Probability of a random click on A or B."""
    threshold: float = 0.02
    """Relative difference below which the two paths look the same ("equal")."""
    myopia: float = 0.0
    """m in [0, 1): the last metre of a path counts 1 - m of the first."""
    skip: float = 0.0
    """Probability of skipping a pair."""
    boundary: float = 1.5
    """Drift-diffusion bound separation a (unit noise)."""
    non_decision_s: float = 0.5
    """Seconds of looking and clicking added to every decision."""
    time_limit_s: float = 20.0
    """A decision still open then is taken at this time."""

    def __post_init__(self) -> None:
        checks = {
            "steepness": self.steepness > 0,
            "lapse": 0 <= self.lapse <= 1,
            "threshold": self.threshold >= 0,
            "myopia": 0 <= self.myopia < 1,
            "skip": 0 <= self.skip < 1,
            "boundary": self.boundary > 0,
            "non_decision_s": self.non_decision_s >= 0,
            "time_limit_s": self.time_limit_s > self.non_decision_s,
        }
        for name, ok in checks.items():
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and ok):
                raise ValueError(
                    f"{name} = {value!r} is out of range: steepness and boundary > 0; lapse in "
                    "[0, 1]; threshold >= 0; myopia and skip in [0, 1); non_decision_s >= 0 "
                    "and below time_limit_s."
                )
            object.__setattr__(self, name, float(value))


def relative_difference(cost_a: float, cost_b: float) -> float:
    """``(c_B - c_A) / min(c_A, c_B)``: positive when A is cheaper; 0 for two equal costs.

    An infinite cost (a path through an impassable cell) loses against any
    finite one (+-inf); two infinite costs are equal (0).

    Examples
    --------
    >>> relative_difference(100.0, 102.0)
    0.02
    >>> relative_difference(102.0, 100.0)
    -0.02
    """
    a, b = float(cost_a), float(cost_b)
    if not (a > 0 and b > 0):
        raise ValueError(f"Path costs must be positive; got {a} and {b}.")
    if math.isinf(a) or math.isinf(b):
        return 0.0 if a == b else (math.inf if math.isinf(b) else -math.inf)
    return (b - a) / min(a, b)


def choice_probabilities(r: float, noise: PersonNoise) -> dict[str, float]:
    """The exact probability of each answer given the relative difference ``r``.

    Examples
    --------
    >>> p = choice_probabilities(0.0, PersonNoise(lapse=0.1, threshold=0.02))
    >>> {k: round(v, 3) for k, v in p.items()}
    {'a': 0.05, 'b': 0.05, 'equal': 0.9, 'skip': 0.0}
    """
    keep = 1.0 - noise.skip
    rel = float(r)
    if abs(rel) < noise.threshold:
        p_a, p_equal = 0.0, 1.0
    else:
        p_a, p_equal = 0.5 * (1.0 + math.tanh(0.5 * noise.steepness * rel)), 0.0
    lapse = noise.lapse
    out = {
        "a": keep * (0.5 * lapse + (1.0 - lapse) * p_a),
        "b": keep * (0.5 * lapse + (1.0 - lapse) * (1.0 - p_a - p_equal)),
        "equal": keep * (1.0 - lapse) * p_equal,
        "skip": noise.skip,
    }
    return out


def decision_time(
    drift: float, boundary: float, rng: np.random.Generator, limit: float, dt: float = 0.002
) -> float:
    """First-passage time (s) of a Wiener process with ``drift`` from the middle of ``[0, boundary]``.

    Euler steps of ``dt`` seconds with unit noise; capped at ``limit``.
    """
    x = 0.5 * boundary
    t = 0.0
    sd = math.sqrt(dt)
    chunk = 512
    while t < limit:
        steps = drift * dt + sd * rng.standard_normal(chunk)
        path = x + np.cumsum(steps)
        out = np.nonzero((path <= 0.0) | (path >= boundary))[0]
        if out.size:
            return min(limit, t + (int(out[0]) + 1) * dt)
        x = float(path[-1])
        t += chunk * dt
    return limit


class PersonLikeAnnotator:
    """Answers pairs of paths by their cost on a person's own costmap, with human noise.

    Parameters
    ----------
    cost_per_metre
        (H, W) the person's cost per metre of each cell (``np.inf`` = impassable),
        e.g. ``travel_cost(costmap.values)`` of their costmap.
    resolution
        Metres per cell.
    noise
        :class:`PersonNoise` (default: k = 25, lapse 0.1, threshold 2 %).
    seed
        Seeds the annotator's own generator.

    Examples
    --------
    >>> cost = np.array([[1.0, 1.0, 1.0], [3.0, 3.0, 3.0]])
    >>> person = PersonLikeAnnotator(cost, noise=PersonNoise(lapse=0.0, steepness=1e3), seed=0)
    >>> person.answer([[0, 0], [0, 1], [0, 2]], [[1, 0], [1, 1], [1, 2]])
    'a'
    """

    def __init__(
        self,
        cost_per_metre: ArrayLike,
        resolution: float = 1.0,
        noise: PersonNoise | None = None,
        seed: int = 0,
    ) -> None:
        cost = np.asarray(cost_per_metre, dtype=np.float64)
        if cost.ndim != 2 or cost.size == 0:
            raise ValueError(f"The cost per metre must be an (H, W) grid; got shape {cost.shape}.")
        if np.isnan(cost).any() or (cost <= 0).any():
            raise ValueError("Costs per metre must be positive numbers (np.inf = impassable).")
        if not (math.isfinite(resolution) and resolution > 0):
            raise ValueError(
                f"The resolution must be a positive number of metres; got {resolution}."
            )
        self.cost = cost
        self.resolution = float(resolution)
        self.noise = noise or PersonNoise()
        self.rng = np.random.default_rng(seed)

    @classmethod
    def from_costmap(
        cls, costmap: Any, noise: PersonNoise | None = None, seed: int = 0
    ) -> PersonLikeAnnotator:
        """The person whose costs are a :class:`~backend.planning.Costmap`'s, as the planner reads them."""
        return cls(travel_cost(costmap.values), costmap.grid.resolution, noise, seed)

    def with_noise(self, **changes: float) -> PersonLikeAnnotator:
        """The same person (costmap, generator state copied) with other noise."""
        out = object.__new__(PersonLikeAnnotator)
        out.__dict__.update(self.__dict__)
        out.noise = replace(self.noise, **changes)
        return out

    def path_cost(self, cells: ArrayLike) -> float:
        """The path's cost as this person judges it: metres times cost per metre (myopia aside)."""
        rc = np.asarray(cells, np.int64).reshape(-1, 2)
        h, w = self.cost.shape
        if rc.shape[0] < 2:
            raise ValueError("A path to judge needs at least two cells.")
        if (rc < 0).any() or (rc[:, 0] >= h).any() or (rc[:, 1] >= w).any():
            raise ValueError(f"A path leaves the person's {h} x {w} costmap.")
        metres = step_metres(rc, self.resolution)
        if self.noise.myopia > 0:
            along = np.cumsum(metres) - 0.5 * metres
            metres = metres * (1.0 - self.noise.myopia * along / max(float(metres.sum()), 1e-12))
        return float(metres @ self.cost[rc[:, 0], rc[:, 1]])

    def relative(self, cells_a: ArrayLike, cells_b: ArrayLike) -> float:
        """:func:`relative_difference` of the two paths' costs."""
        return relative_difference(self.path_cost(cells_a), self.path_cost(cells_b))

    def probabilities(self, cells_a: ArrayLike, cells_b: ArrayLike) -> dict[str, float]:
        """:func:`choice_probabilities` for the pair (A, B)."""
        return choice_probabilities(self.relative(cells_a, cells_b), self.noise)

    def respond(self, cells_a: ArrayLike, cells_b: ArrayLike) -> tuple[str, float]:
        """One answer and its response time in seconds."""
        r = self.relative(cells_a, cells_b)
        p = choice_probabilities(r, self.noise)
        choice = OUTCOMES[int(self.rng.choice(4, p=np.array([p[o] for o in OUTCOMES])))]
        n = self.noise
        drift = n.steepness * min(abs(r), 1e3) / n.boundary
        seconds = n.non_decision_s + decision_time(
            drift, n.boundary, self.rng, n.time_limit_s - n.non_decision_s
        )
        return choice, seconds

    def answer(self, cells_a: ArrayLike, cells_b: ArrayLike) -> str:
        """One answer to "which of A and B is better?"."""
        return self.respond(cells_a, cells_b)[0]

    def ambiguous(self, cells_a: ArrayLike, cells_b: ArrayLike) -> bool:
        """Whether this person cannot tell the two apart: ``|r|`` below their threshold."""
        return abs(self.relative(cells_a, cells_b)) < self.noise.threshold


def response_times(seconds: NDArray[np.float64]) -> NDArray[np.float64]:
    """Validated (N,) response times in seconds (finite, > 0)."""
    t = np.asarray(seconds, np.float64).reshape(-1)
    if not np.isfinite(t).all() or (t <= 0).any():
        raise ValueError("Response times must be positive numbers of seconds.")
    return t
