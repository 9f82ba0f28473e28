"""A ground station's side of the terrain protocol, as MAVProxy's terrain module and
QGroundControl's TerrainProtocolHandler answer ArduPilot: each TERRAIN_REQUEST answered with a
TERRAIN_DATA for every 4x4 grid its mask asks for, the heights (int16 m AMSL) taken from a terrain
model (uavmath.terrain: SRTM tiles) at the grid's points, laid out from the request's corner as
the vehicle lays them (autopilot/terrain_grid.py). A grid the model has no data for is not sent,
as MAVProxy skips it."""
from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.terrain_grid import PIECE, PIECES_X, PIECES_Y, offset
from uavmath.terrain import TerrainError


def terrain_data(request, model) -> list:
    """The TERRAIN_DATA messages answering one TERRAIN_REQUEST (lat, lon, grid_spacing, mask)."""
    out = []
    for bit in range(PIECES_X * PIECES_Y):
        if not request.mask >> bit & 1:
            continue
        x0, y0 = (bit // PIECES_Y) * PIECE, (bit % PIECES_Y) * PIECE
        try:
            heights = []
            for i in range(PIECE):
                for j in range(PIECE):
                    lat, lon = offset(request.lat, request.lon, (x0 + i) * request.grid_spacing,
                                      (y0 + j) * request.grid_spacing)
                    heights.append(max(-32768, min(32767, round(model.height_amsl(lat * 1e-7, lon * 1e-7)))))
        except TerrainError:
            continue
        out.append(mavlink.MAVLink_terrain_data_message(request.lat, request.lon, request.grid_spacing, bit, heights))
    return out
