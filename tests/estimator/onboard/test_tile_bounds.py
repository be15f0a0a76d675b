"""The onboard's terrain tiles stay within the interface document's map: a tile whose indices lie beyond
TILE_INDEX_LIMIT is never sent (counted in TileMap.outside), so every reconstruction_tile encodes."""

import numpy as np

from estimator.onboard.ground.telemetry_out import CELL_M, TileMap
from estimator.protocols.telemetry import encode_packet
from estimator.protocols.telemetry.definitions import TILE_CELLS, TILE_INDEX_LIMIT


def test_tiles_beyond_the_document_extent_are_left_out_and_counted():
    edge = TILE_INDEX_LIMIT * TILE_CELLS * CELL_M                  # 10.24 m: the first tile beyond
    points = np.array([[0.1, 0.1, 0.01], [edge - 0.01, -edge, 0.02], [edge + 0.01, 0.0, 0.03],
                       [0.0, -edge - 0.01, 0.04]])
    tiles = TileMap()
    tiles.add("reference", points)
    sent = tiles.take(10)
    corner = (TILE_INDEX_LIMIT - 1, -TILE_INDEX_LIMIT)
    assert sorted((t["tile_ix"], t["tile_iy"]) for t in sent) == [(0, 0), corner]
    assert tiles.outside == 2
    for values in sent:
        encode_packet("reconstruction_tile", 1.0, values)
