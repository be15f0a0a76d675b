"""Terrain of the bench: a regular height grid, generators in a registry by name, a PyBullet mesh.

World frame: X right, Y forward, Z up, metres. ``z[iy, ix]`` is the height at ``(xs[ix], ys[iy])``.
The grid becomes a static triangle mesh (GEOM_FORCE_CONCAVE_TRIMESH; a heightfield would be
re-centred by PyBullet, and rays against a mesh are faster). PyBullet caps one mesh shape at
131072 vertices and about 524k indices, so a large grid is split into row bands that share
their boundary rows, joined as fixed links of one static multibody (one body id).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from estimator.errors import ConfigError
from estimator.validation import (
    BadValueError,
    Problem,
    Validated,
    check_number,
    check_table,
    custom,
    format_problems,
    number,
    show,
)

DEFAULT_RESOLUTION_M = 0.025
"""Grid spacing (2.5 cm)."""
DEFAULT_EXTENT_M = (-4.0, 4.0, -1.5, 8.5)
"""(x_min, x_max, y_min, y_max): the LRF sees out to ~8 m ahead and +-4 m sideways."""
MAX_MESH_VERTICES = 131072
MAX_MESH_TRIANGLES = 170000
TERRAIN_FRICTION = 1.0
"""Lateral friction of the ground (the wheels' friction combines with it)."""


@dataclass(frozen=True, eq=False)
class Terrain:
    """A regular height grid with the generator's name, seed, parameters and features."""

    kind: str
    seed: int
    xs: np.ndarray
    ys: np.ndarray
    z: np.ndarray
    params: dict = field(default_factory=dict)
    features: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.z.shape != (len(self.ys), len(self.xs)):
            raise ConfigError(f"Terrain: z shape {self.z.shape} != (len(ys), len(xs)) = "
                              f"{(len(self.ys), len(self.xs))}")
        if len(self.xs) < 2 or len(self.ys) < 2:
            raise ConfigError("Terrain: the grid needs at least 2 x 2 nodes")

    @property
    def resolution_m(self) -> float:
        """Grid spacing (m)."""
        return float(self.xs[1] - self.xs[0])

    def height_at(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Bilinear height at world (x, y); points outside the grid take the edge value."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        fx = (x - self.xs[0]) / (self.xs[1] - self.xs[0])
        fy = (y - self.ys[0]) / (self.ys[1] - self.ys[0])
        ix = np.clip(np.floor(fx).astype(int), 0, len(self.xs) - 2)
        iy = np.clip(np.floor(fy).astype(int), 0, len(self.ys) - 2)
        tx = np.clip(fx - ix, 0.0, 1.0)
        ty = np.clip(fy - iy, 0.0, 1.0)
        z = self.z
        bottom = z[iy, ix] * (1 - tx) + z[iy, ix + 1] * tx
        top = z[iy + 1, ix] * (1 - tx) + z[iy + 1, ix + 1] * tx
        return bottom * (1 - ty) + top * ty

    def mesh_bands(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(vertices (N,3), triangle indices (3M,)) of each row band of the mesh, normals up."""
        nx = len(self.xs)
        rows = max(1, min(MAX_MESH_VERTICES // nx - 1, MAX_MESH_TRIANGLES // (2 * (nx - 1))))
        X, Y = np.meshgrid(self.xs, self.ys)
        bands = []
        for r0 in range(0, len(self.ys) - 1, rows):
            r1 = min(r0 + rows, len(self.ys) - 1)
            sub = slice(r0, r1 + 1)
            verts = np.column_stack([X[sub].ravel(), Y[sub].ravel(), self.z[sub].ravel()])
            bands.append((verts, grid_triangles(r1 - r0 + 1, nx)))
        return bands

    def add_to(self, client_id: int) -> int:
        """Build the terrain as a static triangle mesh in a PyBullet client; return its body id."""
        import pybullet as p  # here, so that checking a scenario's terrain needs no physics

        shapes = [
            p.createCollisionShape(p.GEOM_MESH, vertices=verts.tolist(), indices=idx.tolist(),
                                   flags=p.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=client_id)
            for verts, idx in self.mesh_bands()
        ]
        n = len(shapes) - 1
        body = p.createMultiBody(
            baseMass=0, baseCollisionShapeIndex=shapes[0], basePosition=[0, 0, 0],
            linkMasses=[0] * n, linkCollisionShapeIndices=shapes[1:], linkVisualShapeIndices=[-1] * n,
            linkPositions=[[0, 0, 0]] * n, linkOrientations=[[0, 0, 0, 1]] * n,
            linkInertialFramePositions=[[0, 0, 0]] * n, linkInertialFrameOrientations=[[0, 0, 0, 1]] * n,
            linkParentIndices=[0] * n, linkJointTypes=[p.JOINT_FIXED] * n, linkJointAxis=[[0, 0, 1]] * n,
            physicsClientId=client_id)
        for link in range(-1, n):
            p.changeDynamics(body, link, lateralFriction=TERRAIN_FRICTION, physicsClientId=client_id)
        return body


def grid_triangles(ny: int, nx: int) -> np.ndarray:
    """Flat index array of two counter-clockwise (seen from above) triangles per grid cell."""
    i = np.arange(ny * nx, dtype=np.int64).reshape(ny, nx)
    a, b = i[:-1, :-1].ravel(), i[:-1, 1:].ravel()
    c, d = i[1:, 1:].ravel(), i[1:, :-1].ravel()
    return np.column_stack([a, b, c, a, c, d]).ravel()


def make_grid(resolution_m: float, extent_m: tuple) -> tuple[np.ndarray, np.ndarray]:
    """Node coordinates (xs, ys) of a regular grid covering ``extent_m`` = (x0, x1, y0, y1) (GridParams)."""
    nx = round((extent_m[1] - extent_m[0]) / resolution_m) + 1
    ny = round((extent_m[3] - extent_m[2]) / resolution_m) + 1
    return extent_m[0] + resolution_m * np.arange(nx), extent_m[2] + resolution_m * np.arange(ny)


def _extent(value: object) -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) in metres, each within +-50 m, increasing in x and in y."""
    if not isinstance(value, list | tuple) or len(value) != 4:
        raise BadValueError(f"{show(value)}: expected an array [x_min, x_max, y_min, y_max] (m)")
    x0, x1, y0, y1 = (check_number(v, -50.0, 50.0) for v in value)
    if not (x0 < x1 and y0 < y1):
        raise BadValueError(f"{show(value)}: expected x_min < x_max and y_min < y_max")
    return (x0, x1, y0, y1)


@dataclass(frozen=True)
class GridParams(Validated):
    """The height grid every terrain kind has: spacing and extent."""

    resolution_m: float = number(DEFAULT_RESOLUTION_M, 0.005, 0.2, doc="grid spacing")
    extent_m: tuple = custom(DEFAULT_EXTENT_M, _extent, doc="x_min, x_max, y_min, y_max",
                             schema={"type": "array", "items": {"type": "number", "minimum": -50.0,
                                                                "maximum": 50.0},
                                     "minItems": 4, "maxItems": 4})


def max_slope_deg(z: np.ndarray, resolution_m: float) -> float:
    """Largest slope of a height grid (deg), over central and one-sided differences."""
    gy, gx = np.gradient(z, resolution_m)
    central = np.hypot(gx, gy).max()
    dx = np.diff(z, axis=1)[:-1, :] / resolution_m
    dy = np.diff(z, axis=0)[:, :-1] / resolution_m
    forward = np.hypot(dx, dy).max()
    return float(np.degrees(np.arctan(max(central, forward))))


TerrainGenerator = Callable[..., Terrain]
TERRAINS: dict[str, tuple[TerrainGenerator, type[GridParams]]] = {}
"""Terrain generators by name with their declared parameters; each is ``gen(seed, params) -> Terrain``."""


def register_terrain(name: str, params: type[GridParams]) -> Callable[[TerrainGenerator], TerrainGenerator]:
    """Decorator: add a generator and the dataclass declaring its parameters to the registry."""
    def decorate(gen: TerrainGenerator) -> TerrainGenerator:
        TERRAINS[name] = (gen, params)
        return gen
    return decorate


def terrain_kinds() -> list[str]:
    """Names of the known terrain generators."""
    import bench.terrain.kinds  # noqa: F401  (fills the registry)
    return sorted(TERRAINS)


def terrain_params(kind: str) -> type[GridParams]:
    """The dataclass declaring the parameters of a terrain kind (ConfigError for an unknown kind)."""
    kinds = terrain_kinds()
    if kind not in TERRAINS:
        raise ConfigError(f"unknown terrain kind {kind!r}; known kinds: {', '.join(kinds)}")
    return TERRAINS[kind][1]


def check_terrain_params(kind: str, params: Mapping[str, Any], path: str = "") -> tuple[dict, list[Problem]]:
    """The checked parameters of a kind and every problem (unknown keys, types, ranges, relations)."""
    return check_table(terrain_params(kind), params, path)


def make_terrain(kind: str, seed: int, **params: object) -> Terrain:
    """Build the terrain ``kind`` with a seed; unknown kinds or bad parameters raise ConfigError."""
    values, problems = check_terrain_params(kind, params)
    if not isinstance(seed, int | np.integer) or isinstance(seed, bool):
        problems.append(("seed", f"expected an integer, got {show(seed)}"))
    if problems:
        raise ConfigError(format_problems(f"terrain {kind!r}", problems))
    gen, cls = TERRAINS[kind]
    return gen(int(seed), cls(**values))
