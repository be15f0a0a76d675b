"""Terrain of the bench: a regular height grid, generators in a registry by name, a PyBullet mesh.

World frame: X right, Y forward, Z up, metres. ``z[iy, ix]`` is the height at ``(xs[ix], ys[iy])``.
The grid becomes a static triangle mesh (GEOM_FORCE_CONCAVE_TRIMESH; a heightfield would be
re-centred by PyBullet, and rays against a mesh are faster). PyBullet caps one mesh shape at
131072 vertices and about 524k indices, so a large grid is split into row bands that share
their boundary rows, joined as fixed links of one static multibody (one body id).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pybullet as p

from estimator.errors import ConfigError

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
    """Node coordinates (xs, ys) of a regular grid covering ``extent_m`` = (x0, x1, y0, y1)."""
    if not 0.005 <= resolution_m <= 0.2:
        raise ConfigError(f"terrain: resolution_m={resolution_m!r} must be in 0.005..0.2")
    if len(extent_m) != 4 or not (extent_m[0] < extent_m[1] and extent_m[2] < extent_m[3]):
        raise ConfigError(f"terrain: extent_m={extent_m!r} must be (x_min, x_max, y_min, y_max), increasing")
    nx = round((extent_m[1] - extent_m[0]) / resolution_m) + 1
    ny = round((extent_m[3] - extent_m[2]) / resolution_m) + 1
    return extent_m[0] + resolution_m * np.arange(nx), extent_m[2] + resolution_m * np.arange(ny)


def max_slope_deg(z: np.ndarray, resolution_m: float) -> float:
    """Largest slope of a height grid (deg), over central and one-sided differences."""
    gy, gx = np.gradient(z, resolution_m)
    central = np.hypot(gx, gy).max()
    dx = np.diff(z, axis=1)[:-1, :] / resolution_m
    dy = np.diff(z, axis=0)[:, :-1] / resolution_m
    forward = np.hypot(dx, dy).max()
    return float(np.degrees(np.arctan(max(central, forward))))


TerrainGenerator = Callable[..., Terrain]
TERRAINS: dict[str, TerrainGenerator] = {}
"""Terrain generators by name; each is ``gen(seed, **params) -> Terrain``."""


def register_terrain(name: str) -> Callable[[TerrainGenerator], TerrainGenerator]:
    """Decorator: add a generator to the registry under ``name``."""
    def decorate(gen: TerrainGenerator) -> TerrainGenerator:
        TERRAINS[name] = gen
        return gen
    return decorate


def terrain_kinds() -> list[str]:
    """Names of the known terrain generators."""
    import bench.terrain.kinds  # noqa: F401  (fills the registry)
    return sorted(TERRAINS)


def make_terrain(kind: str, seed: int, **params: object) -> Terrain:
    """Build the terrain ``kind`` with a seed; unknown kinds or parameters raise ConfigError."""
    kinds = terrain_kinds()
    if kind not in TERRAINS:
        raise ConfigError(f"unknown terrain kind {kind!r}; known kinds: {', '.join(kinds)}")
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool):
        raise ConfigError(f"terrain: seed={seed!r} must be an integer")
    gen = TERRAINS[kind]
    allowed = [n for n, prm in inspect.signature(gen).parameters.items() if prm.kind is prm.KEYWORD_ONLY]
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise ConfigError(f"terrain {kind!r}: unknown parameter(s) {', '.join(unknown)}; "
                          f"allowed: {', '.join(allowed)}")
    return gen(int(seed), **params)
