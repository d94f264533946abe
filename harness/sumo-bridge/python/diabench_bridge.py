"""diabench's Python side of the libsumo bridge: one call per step reads everything.

The Rust crate `sumo-bridge` loads this file into its embedded interpreter. Run as a
script it is the plain-Python baseline of `diabench bench-bridge`: the same reads, timed
in Python, so the two figures measure the same work.
"""

import sys
import time

import libsumo
from libsumo import _libsumo as _L

# Raw getters, looked up once: the per-vehicle cost is libsumo's own (~0.25 us a getter).
_ids = _L.vehicle_getIDList
_pos = _L.vehicle_getPosition
_angle = _L.vehicle_getAngle
_speed = _L.vehicle_getSpeed
_accel = _L.vehicle_getAcceleration
_lane = _L.vehicle_getLaneID
_lanepos = _L.vehicle_getLanePosition
_lat = _L.vehicle_getLateralLanePosition
_routeidx = _L.vehicle_getRouteIndex
_nexttls = _L.vehicle_getNextTLS
_route = _L.vehicle_getRoute
_type = _L.vehicle_getTypeID
_length = _L.vehicle_getLength
_time = _L.simulation_getTime
_departed = _L.simulation_getDepartedIDList
_arrived = _L.simulation_getArrivedIDList
_colliding = _L.simulation_getCollidingVehiclesNumber
_teleports = _L.simulation_getStartingTeleportNumber
_pending = _L.simulation_getMinExpectedNumber
_tls_ids = _L.trafficlight_getIDList
_tls_state = _L.trafficlight_getRedYellowGreenState

_signals = ()


def start(args):
    """Starts SUMO with a full argument list (argv[0] is ignored by libsumo)."""
    global _signals
    libsumo.start(list(args))
    _signals = tuple(_tls_ids())
    return len(_signals)


def libsumo_path():
    """The loaded `_libsumo.so`, whose C++ API the native state reader calls."""
    return _L.__file__


def step():
    libsumo.simulationStep()


def _first_tls(v):
    nxt = _nexttls(v)
    if nxt:
        tls_id, link_index, dist, state = nxt[0]
        return (tls_id, link_index, dist, state)
    return None


def read(pose=True, next_signal=True):
    """Everything the harness needs after one step, as columns. Without `pose` the
    position and angle columns are None, without `next_signal` the next-TLS column."""
    ids = _ids()
    vehicles = (
        ids,
        [_pos(v) for v in ids] if pose else None,
        [_angle(v) for v in ids] if pose else None,
        [_speed(v) for v in ids],
        [_accel(v) for v in ids],
        [_lane(v) for v in ids],
        [_lanepos(v) for v in ids],
        [_lat(v) for v in ids],
        [_routeidx(v) for v in ids],
        [_first_tls(v) for v in ids] if _signals and next_signal else None,
    )
    departed = [(v, _type(v), _length(v), _route(v)) for v in _departed()]
    signals = [(t, _tls_state(t)) for t in _signals]
    return (
        _time(),
        vehicles,
        departed,
        _arrived(),
        signals,
        _colliding(),
        _teleports(),
        _pending(),
    )


def route(vehicle):
    return _route(vehicle)


def junction_foes(vehicle, dist):
    """SUMO's own conflict zones ahead of a vehicle (a cross-check for the map)."""
    return [tuple(f) for f in libsumo.vehicle.getJunctionFoes(vehicle, dist)]


def leader(vehicle, dist):
    """SUMO's leader (along the best lanes, or a link leader inside a junction): (id, gap)
    or None (1.28 returns None when there is none)."""
    found = libsumo.vehicle.getLeader(vehicle, dist)
    if not found or not found[0]:
        return None
    return (found[0], found[1])


def follower(vehicle, dist):
    """SUMO's follower: (id, gap) or None (1.28 answers ('', -1.0) when there is none)."""
    found = libsumo.vehicle.getFollower(vehicle, dist)
    if not found or not found[0]:
        return None
    return (found[0], found[1])


def best_lanes(vehicle):
    """getBestLanes: (laneID, length, occupation, offset, allowsContinuation,
    continuationLanes) per lane of the current edge (inside a junction: of the next edge)."""
    return [
        (b[0], b[1], b[2], b[3], bool(b[4]), list(b[5]))
        for b in libsumo.vehicle.getBestLanes(vehicle)
    ]


def vehicle_length(vehicle):
    return libsumo.vehicle.getLength(vehicle)


def min_gap(vehicle):
    return libsumo.vehicle.getMinGap(vehicle)


def lane_links(lane):
    """(toLane, viaInternal) per link; the other six fields of getLinks are not needed."""
    return [(link[0], link[4]) for link in libsumo.lane.getLinks(lane)]


def lane_length(lane):
    return libsumo.lane.getLength(lane)


def close():
    libsumo.close()


def python_info():
    import importlib.metadata

    return (
        sys.version.split()[0],
        sys.prefix,
        sys.base_prefix,
        libsumo.__file__,
        importlib.metadata.version("libsumo"),
    )


def _bench(args, warmup, steps):
    """Plain-Python baseline: prints step and read seconds and vehicle-steps as JSON."""
    import json

    start(args)
    for _ in range(warmup):
        step()
        read()
    step_s = read_s = 0.0
    vehicle_steps = 0
    for _ in range(steps):
        t0 = time.perf_counter()
        step()
        t1 = time.perf_counter()
        state = read()
        t2 = time.perf_counter()
        step_s += t1 - t0
        read_s += t2 - t1
        vehicle_steps += len(state[1][0])
    close()
    print(json.dumps({"step_s": step_s, "read_s": read_s, "vehicle_steps": vehicle_steps}))


if __name__ == "__main__":
    # usage: diabench_bridge.py WARMUP STEPS SUMO_ARG...
    _bench(sys.argv[3:], int(sys.argv[1]), int(sys.argv[2]))


# Closed loop (the `closed-loop` crate): the harness drives some vehicles' speed.


def set_speed_mode(vehicle, mode):
    """SUMO's speed-mode bits for the vehicle (bit 3 off: no right of way at junctions)."""
    libsumo.vehicle.setSpeedMode(vehicle, mode)


def set_speed(vehicle, speed):
    """The vehicle's speed from the next step on; -1 hands it back to SUMO's model."""
    libsumo.vehicle.setSpeed(vehicle, speed)


def colliding_vehicles():
    """The ids of the vehicles SUMO found in a collision this step."""
    return list(libsumo.simulation.getCollidingVehiclesIDList())
