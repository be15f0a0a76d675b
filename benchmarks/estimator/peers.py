"""The peer registration methods of bench_peers.py, each behind one interface: ``prepare(map_points)``
once per standing map, then ``align(line_points, T0) -> T`` per line (None: no estimate).

The peers are benchmark-only extras (``pip install -e '.[peers]'``), imported lazily: a peer that is
not installed is reported with its import error and left out. Every peer runs on one thread.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")  # Open3D's ICP uses OpenMP: one core, like the others

import numpy as np

MAX_CORRESPONDENCE_M = 0.2
"""Correspondence gate of every peer (generous: the 15 cm prior offset case stays inside it)."""
MAP_VOXEL_M = 0.01
"""Voxel size the peers downsample the standing map to (the dense matcher's grid is 1 cm too)."""
MAX_ITERATIONS = 30


class SmallGicp:
    """small_gicp's GICP (Koide), the map preprocessed once (voxel downsampling, covariances, KD-tree)."""

    name = "small_gicp GICP"

    def __init__(self, kind: str = "GICP") -> None:
        import small_gicp

        self.sg, self.kind = small_gicp, kind
        self.name = f"small_gicp {kind}"

    def prepare(self, map_points: np.ndarray) -> None:
        """Downsample the map, estimate its covariances and build its KD-tree."""
        self.target, self.tree = self.sg.preprocess_points(map_points, downsampling_resolution=MAP_VOXEL_M,
                                                           num_neighbors=10, num_threads=1)

    def align(self, line: np.ndarray, init: np.ndarray) -> np.ndarray | None:
        """Register one line (its covariances from 10 neighbours along it) from the initial guess."""
        source = self.sg.PointCloud(line)
        self.sg.estimate_covariances(source, num_neighbors=10, num_threads=1)
        res = self.sg.align(self.target, source, self.tree, init, registration_type=self.kind,
                            max_correspondence_distance=MAX_CORRESPONDENCE_M, num_threads=1,
                            max_iterations=MAX_ITERATIONS)
        return np.asarray(res.T_target_source) if res.num_inliers > 0 else None


class KissIcp:
    """KISS-ICP's registration (Vizzo et al.): point-to-point ICP with a robust kernel on its voxel map."""

    name = "KISS-ICP"
    KERNEL_M = 0.01
    """Robust kernel scale (KISS-ICP adapts it as sigma / 3 over a sequence; here one seeded match)."""

    def __init__(self) -> None:
        from kiss_icp.mapping import VoxelHashMap
        from kiss_icp.registration import Registration

        self.map_cls = VoxelHashMap
        self.reg = Registration(max_num_iterations=MAX_ITERATIONS * 10, convergence_criterion=1e-4,
                                max_num_threads=1)

    def prepare(self, map_points: np.ndarray) -> None:
        """The standing map as KISS-ICP's voxel hash map."""
        self.map = self.map_cls(voxel_size=2 * MAP_VOXEL_M, max_distance=100.0, max_points_per_voxel=20)
        self.map.add_points(np.ascontiguousarray(map_points, dtype=np.float64))

    def align(self, line: np.ndarray, init: np.ndarray) -> np.ndarray | None:
        """Register one line from the initial guess."""
        return np.asarray(self.reg.align_points_to_map(np.ascontiguousarray(line, dtype=np.float64), self.map,
                                                       init, MAX_CORRESPONDENCE_M, self.KERNEL_M))


class Open3dPlane:
    """Open3D's point-to-plane ICP, the map's normals estimated once (hybrid radius / 20 neighbours)."""

    name = "Open3D point-to-plane ICP"

    def __init__(self) -> None:
        import open3d as o3d

        self.o3d = o3d
        self.estimation = o3d.pipelines.registration.TransformationEstimationPointToPlane()
        self.criteria = o3d.pipelines.registration.ICPConvergenceCriteria(max_iteration=MAX_ITERATIONS)

    def prepare(self, map_points: np.ndarray) -> None:
        """Downsample the map and estimate its normals."""
        cloud = self.o3d.geometry.PointCloud(self.o3d.utility.Vector3dVector(map_points))
        cloud = cloud.voxel_down_sample(MAP_VOXEL_M)
        cloud.estimate_normals(self.o3d.geometry.KDTreeSearchParamHybrid(radius=0.05, max_nn=20))
        self.target = cloud

    def align(self, line: np.ndarray, init: np.ndarray) -> np.ndarray | None:
        """Register one line from the initial guess."""
        source = self.o3d.geometry.PointCloud(self.o3d.utility.Vector3dVector(line))
        res = self.o3d.pipelines.registration.registration_icp(
            source, self.target, MAX_CORRESPONDENCE_M, init, self.estimation, self.criteria)
        return np.asarray(res.transformation) if res.fitness > 0 else None


PEERS = {"small_gicp": SmallGicp, "small_gicp_plane": lambda: SmallGicp("PLANE_ICP"), "kiss_icp": KissIcp,
         "open3d": Open3dPlane}
"""Peer factories by key."""


def load_peers(names: list[str]) -> tuple[dict, dict[str, str]]:
    """The peers that import, and for each that does not, its import error."""
    ready, missing = {}, {}
    for key in names:
        try:
            ready[key] = PEERS[key]()
        except ImportError as exc:
            missing[key] = f"{type(exc).__name__}: {exc}"
    return ready, missing
