"""The mission costmap: learned layers, lethal cells and inflation, as Nav2 values.

:func:`build_costmap` stacks, in order (see :mod:`backend.planning.layers`):

1. ``context`` (overwrite): the mission context's blend of the traversability
   and concealment costs, ``a_T * C_T + a_C * C_C`` (thesis section 3.9),
   scaled to Nav2's graded range 0..252;
2. ``lethal`` (maximum): 254 on the world's lethal classes;
3. ``keepout`` (maximum), only when keep-out zones are given: 254 on the cells
   inside them (:mod:`backend.planning.keepout`);
4. ``inflation`` (maximum): Nav2's decay around the lethal and keep-out cells
   for the robot's footprint (:mod:`backend.planning.inflation`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from backend.planning.costs import (
    FREE,
    INSCRIBED,
    LETHAL,
    MAX_NON_OBSTACLE,
    MODES,
    NO_INFORMATION,
    concealment_cost,
    ratio_costs,
    to_nav2_values,
    traversability_cost,
)
from backend.planning.features import cell_combination, feature_names
from backend.planning.inflation import InflationParams, inflation_values, obstacle_distance
from backend.planning.keepout import KeepoutZone, keepout_layer, rasterize_zones
from backend.planning.layers import Layer, combine_layers
from backend.planning.passability import check_standing
from backend.world import Grid, World

ContextName = Literal["traverse", "conceal", "balance"]
"""The thesis's mission contexts by name."""
CONTEXTS: dict[str, tuple[float, float]] = dict(
    zip(get_args(ContextName), ((1.0, 0.0), (0.0, 1.0), (0.5, 0.5)), strict=True)
)
"""The thesis's mission contexts (its Table 4.2): (a_T, a_C)."""

Weights = Mapping[str, float] | ArrayLike


def mission_context(context: str | tuple[float, float] | ArrayLike) -> tuple[float, float]:
    """A preset name (``traverse``, ``conceal``, ``balance``) or a pair -> (a_T, a_C).

    Both factors must be >= 0 and finite.
    """
    if isinstance(context, str):
        try:
            return CONTEXTS[context]
        except KeyError:
            raise ValueError(
                f"Unknown mission context '{context}'; use one of {', '.join(CONTEXTS)} or a pair "
                "(a_T, a_C)."
            ) from None
    pair = np.asarray(context, dtype=np.float64).reshape(-1)
    if pair.shape != (2,) or not np.isfinite(pair).all() or (pair < 0).any():
        raise ValueError(f"A mission context is two factors (a_T, a_C) >= 0; got {context!r}.")
    return (float(pair[0]), float(pair[1]))


def resolve_context(
    context: str | tuple[float, float] | ArrayLike | None,
    *,
    traversability: bool,
    concealment: bool,
) -> tuple[float, float]:
    """The (a_T, a_C) of a mission: ``context`` (see :func:`mission_context`), or by default
    the layers given: (1, 0) with traversability alone, (0, 1) with concealment alone,
    (0.5, 0.5) with both, (0, 0) (obstacles only) with neither.

    Examples
    --------
    >>> resolve_context(None, traversability=True, concealment=True)
    (0.5, 0.5)
    >>> resolve_context("conceal", traversability=True, concealment=False)
    (0.0, 1.0)
    """
    if context is not None:
        return mission_context(context)
    if traversability and concealment:
        return CONTEXTS["balance"]
    return (float(traversability), float(concealment))


def blend_costs(
    traversability: NDArray[np.float64] | None,
    concealment: NDArray[np.float64] | None,
    context: tuple[float, float],
    shape: tuple[int, int],
) -> NDArray[np.float64]:
    """``a_T * C_T + a_C * C_C`` in [0, 1]; a missing layer must have factor 0.

    Pairs summing to more than 1 are scaled down to sum 1, since the graded
    range of the costmap is bounded; pairs summing to less keep their scale
    (terrain then weighs less against distance).
    """
    a_t, a_c = context
    out = np.zeros(shape, np.float64)
    for a, c, name in ((a_t, traversability, "traversability"), (a_c, concealment, "concealment")):
        if a == 0:
            continue
        if c is None:
            raise ValueError(
                f"The mission context weighs {name} by {a:g} but no {name} weights were given; "
                f"give them or set its factor to 0."
            )
        out += a * c
    total = a_t + a_c
    if total > 1:
        out /= total
    return out


@dataclass(frozen=True, eq=False)
class Costmap:
    """A Nav2 costmap over a world's grid, with the layers it was built from."""

    grid: Grid
    values: NDArray[np.uint8]
    """(H, W) uint8 Nav2 values: 0..252 graded, 253 inscribed, 254 lethal, 255 unknown."""
    layers: tuple[Layer, ...] = ()
    """The layers, in the order they were combined (kept for previews)."""
    traversability: NDArray[np.float64] | None = None
    """(H, W) float64 traversability cost C_T in [0, 1], if given."""
    concealment: NDArray[np.float64] | None = None
    """(H, W) float64 concealment cost C_C in [0, 1], if given."""
    context: tuple[float, float] = (1.0, 0.0)
    """(a_T, a_C) of the mission context."""
    inflation: InflationParams = field(default_factory=InflationParams)
    obstacle_distance: NDArray[np.float64] | None = None
    """(H, W) float64 metres from each cell centre to the nearest lethal or keep-out cell centre."""
    world: World | None = None
    """The world it was built on (names obstacles in error messages)."""
    keepout: tuple[KeepoutZone, ...] = ()
    """The keep-out zones whose cells are lethal."""
    keepout_index: NDArray[np.int32] | None = None
    """(H, W) int32 index into ``keepout`` of the zone holding each cell's centre, -1 elsewhere."""

    def __post_init__(self) -> None:
        v = np.asarray(self.values)
        if v.shape != self.grid.shape or v.dtype != np.uint8:
            raise ValueError(
                f"Costmap values must be a {self.grid.shape} uint8 array; got {v.dtype} {v.shape}."
            )
        v = np.ascontiguousarray(v)
        v.setflags(write=False)
        object.__setattr__(self, "values", v)

    @classmethod
    def from_values(cls, values: ArrayLike, grid: Grid) -> Costmap:
        """A costmap from Nav2 values alone (e.g. a loaded ``.npy``)."""
        v = np.asarray(values)
        if not np.issubdtype(v.dtype, np.integer) or v.ndim != 2:
            raise ValueError(
                f"Costmap values must be a 2-D integer array; got {v.dtype} {v.shape}."
            )
        if v.size and (v.min() < 0 or v.max() > 255):
            raise ValueError("Costmap values must lie in 0..255 (Nav2 uint8).")
        return cls(grid=grid, values=v.astype(np.uint8), context=(0.0, 0.0))

    @property
    def shape(self) -> tuple[int, int]:
        return self.grid.shape

    def layer(self, name: str) -> Layer:
        """The layer called ``name``."""
        for layer in self.layers:
            if layer.name == name:
                return layer
        raise KeyError(
            f"This costmap has no layer '{name}'; it has {[x.name for x in self.layers]}."
        )

    def check_point(self, point: ArrayLike, what: str) -> tuple[int, int]:
        """The cell of an [x, y] ``what`` ("start", "goal"), if the robot may stand there.

        The one passability rule (:func:`backend.planning.passability.check_standing`)
        on this costmap's values and inscribed radius.

        Raises
        ------
        PlanningError
            Off the map, inside an obstacle (naming its class when the world is
            known), within the inscribed radius of one, or on an unknown cell.
        """
        return check_standing(
            self.grid,
            self.values,
            point,
            what,
            inscribed_radius=self.inflation.inscribed_radius,
            world=self.world,
            keepout=self.keepout,
            keepout_index=self.keepout_index,
        )

    def stats(self) -> dict[str, Any]:
        """Cell counts and graded-cost summary, for the API and the CLI."""
        v = self.values
        graded = v[v <= MAX_NON_OBSTACLE]
        return {
            "cells": int(v.size),
            "free": int((v == FREE).sum()),
            "graded": int(((v > FREE) & (v <= MAX_NON_OBSTACLE)).sum()),
            "inscribed": int((v == INSCRIBED).sum()),
            "lethal": int((v == LETHAL).sum()),
            "unknown": int((v == NO_INFORMATION).sum()),
            "mean_graded_cost": float(graded.mean()) if graded.size else None,
            "context": list(self.context),
        }


def metres_cost(
    world: World,
    mode: str,
    weights: Mapping[str, float] | ArrayLike,
    sight: object = None,
    uninformed: Sequence[int] = (),
) -> NDArray[np.float64]:
    """Per-cell cost in [0, 1] of path-integral (metres) weights: :func:`ratio_costs` on every cell.

    Parameters
    ----------
    mode
        "traversability" (weights: the groups, then "ungrouped") or
        "concealment" (the groups, then "relief", "exposed").
    weights
        (F,) in :func:`backend.planning.features.feature_names` order, or a
        mapping by those names.
    sight
        Concealment: the adversary's Visibility (what it sees, and gamma).

    Returns
    -------
    (H, W) float64: a path's cost per metre on it, ``1 + 2 cost``, summed along
    the path, is ``c . m(path)`` with ``c`` the per-feature costs per metre.
    """
    names = feature_names(world, mode=mode, kind="metres")
    if isinstance(weights, Mapping):
        unknown = sorted(set(weights) - set(names))
        missing = [n for n in names if n not in weights]
        if unknown or missing:
            raise ValueError(
                f"Metres weights need exactly the features {', '.join(names)}"
                + (f"; unknown: {', '.join(unknown)}" if unknown else "")
                + (f"; missing: {', '.join(missing)}" if missing else "")
                + "."
            )
        w = np.array([float(weights[n]) for n in names])
    else:
        w = np.asarray(weights, dtype=np.float64).reshape(-1)
        if w.shape != (len(names),):
            raise ValueError(
                f"Expected {len(names)} metres weights ({', '.join(names)}); got {w.size}."
            )
    return cell_combination(world, mode, sight, ratio_costs(w, uninformed))


def build_costmap(
    world: World,
    *,
    traversability: Weights | None = None,
    concealment: Weights | None = None,
    gamma: Any = None,
    context: str | tuple[float, float] | None = None,
    inflation: InflationParams | None = None,
    features: str | Mapping[str, str] = "thesis",
    uninformed: Mapping[str, Sequence[int]] | None = None,
    keepout: Sequence[KeepoutZone] = (),
) -> Costmap:
    """The costmap of a mission over ``world``.

    Parameters
    ----------
    traversability, concealment
        Learned weights per group (a mapping, or a (G,) array in
        ``world.group_names`` order); either may be left out when its context
        factor is 0.
    gamma
        (H, W, G) concealment features for the adversary (from
        ``backend.sight``), needed with ``concealment``.
    context
        ``"traverse"``, ``"conceal"``, ``"balance"`` or (a_T, a_C); by default
        the layers given (:func:`resolve_context`).
    inflation
        The robot's inflation parameters (default: the Warthog's).
    features
        What the weights are weights of: ``"thesis"`` (per group; min-max
        normalised, :func:`~backend.planning.costs.traversability_cost` and
        :func:`~backend.planning.costs.concealment_cost`) or ``"metres"``
        (per metre of each path-integral feature; costs in ratio,
        :func:`metres_cost`, and ``gamma`` must be the
        adversary's Visibility); or a mapping by mode, for layers of
        both kinds (a mode left out: ``"thesis"``).
    uninformed
        Metres only: per mode, the features no answer informed (their weight means nothing).
    keepout
        Zones the robot must not enter (:func:`backend.planning.keepout.parse_keepout`
        reads them): their cells are lethal and inflated like obstacles. None by default.
    """
    params = inflation if inflation is not None else InflationParams()
    ctx = resolve_context(
        context, traversability=traversability is not None, concealment=concealment is not None
    )
    kinds = (
        {mode: features for mode in MODES}
        if isinstance(features, str)
        else {mode: features.get(mode, "thesis") for mode in MODES}
    )
    for kind in kinds.values():
        if kind not in ("thesis", "metres"):
            raise ValueError(f"Unknown features {kind!r}; choose one of thesis, metres.")
    skip = uninformed or {}
    c_t = None
    if traversability is not None:
        c_t = (
            traversability_cost(world, traversability)
            if kinds["traversability"] == "thesis"
            else metres_cost(
                world, "traversability", traversability, None, skip.get("traversability", ())
            )
        )
    c_c = None
    if concealment is not None:
        if gamma is None:
            raise ValueError(
                "Concealment weights need the adversary's concealment features (gamma); "
                "give an adversary position."
            )
        if kinds["concealment"] == "thesis":
            c_c = concealment_cost(world, getattr(gamma, "gamma", gamma), concealment)
        else:
            c_c = metres_cost(world, "concealment", concealment, gamma, skip.get("concealment", ()))
    blended = blend_costs(c_t, c_c, ctx, world.shape)
    zones = tuple(keepout)
    blocked = world.lethal_mask
    layers: tuple[Layer, ...] = (
        Layer("context", to_nav2_values(blended), "overwrite"),
        Layer("lethal", np.where(world.lethal_mask, LETHAL, FREE).astype(np.uint8), "maximum"),
    )
    index = None
    if zones:
        index = rasterize_zones(zones, world.grid)
        blocked = blocked | (index >= 0)
        layers += (keepout_layer(index),)
    distance = obstacle_distance(blocked, world.resolution)
    layers += (Layer("inflation", inflation_values(distance, params), "maximum"),)
    return Costmap(
        grid=world.grid,
        values=combine_layers(layers, world.shape),
        layers=layers,
        traversability=c_t,
        concealment=c_c,
        context=ctx,
        inflation=params,
        obstacle_distance=distance,
        world=world,
        keepout=zones,
        keepout_index=index,
    )
