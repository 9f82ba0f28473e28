"""`uav-autopilot`: the autopilot process (HIL link to the simulator, MAVLink to ground stations)."""
from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from uavlink.urls import parse_url

from .params import GCS_LINKS

# Native runs serve this machine only; other interfaces are opted in by URL (the Docker image does).
DEFAULT_SIM = "udpin:127.0.0.1:14560"
# Link 0 (SR0_) is TCP 5760, as SERIAL0 in ArduPilot SITL; link 1 (SR1_) the UDP a GCS listens on.
DEFAULT_GCS = ["tcpin:127.0.0.1:5760", "udpout:127.0.0.1:14550"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="uav-autopilot", description=__doc__)
    ap.add_argument("--sim", default=DEFAULT_SIM, help="where the HIL link listens (udpin:ADDR:PORT)")
    ap.add_argument("--gcs", action="append", default=None,
                    help="ground-station link, repeatable: udpout:HOST:PORT, udpin:ADDR:PORT, tcpin:ADDR:PORT "
                         "(default: tcpin:127.0.0.1:5760 and udpout:127.0.0.1:14550); the n-th link's stream "
                         "rates are SRn_")
    ap.add_argument("--state-dir", default=".uav-state", help="where parameters and plans persist")
    ap.add_argument("--params", help="parameter file (default STATE_DIR/params.parm)")
    ap.add_argument("--plans", help="mission/fence/rally file (default STATE_DIR/plans.json)")
    ap.add_argument("--stats", help="on exit, write control-loop timing, missed deadlines, dropped input "
                                    "and signing counters (JSON) here")
    ap.add_argument("--signing-key", metavar="FILE",
                    help="MAVLink 2 signing key: 32 raw bytes, 64 hex digits, or a passphrase (SHA-256, as "
                         "MAVProxy's 'signing setup'). Unsigned writes are then refused. Without it, a key set "
                         "by SETUP_SIGNING is kept in STATE_DIR/signing.key")
    ap.add_argument("--no-logs", action="store_true",
                    help="write no onboard logs (by default each armed flight writes STATE_DIR/logs/NNNNNNNN.BIN, "
                         "as ArduPilot SITL's logs/)")
    ap.add_argument("--terrain", metavar="DIR",
                    help="SRTM .hgt tiles (S36E149.hgt, SRTM1 or SRTM3) for the terrain frame and TERRAIN_REPORT; "
                         "without it the terrain is asked of the ground stations (TERRAIN_REQUEST, as ArduPilot) and "
                         "kept in STATE_DIR/terrain (ArduPilot's .DAT files); until it arrives terrain-frame items "
                         "are flown above home and a mission with them does not arm")
    ap.add_argument("--sysid", type=int, metavar="N",
                    help="set SYSID_THISMAV to N (1-255) in STATE_DIR's parameters before starting, as "
                         "ArduPilot SITL's --sysid (uav-gcs up --count gives each vehicle its own)")
    ap.add_argument("-v", "--verbose", action="store_true")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(asctime)s uav-autopilot %(levelname)s %(message)s")
    try:
        sim = parse_url(args.sim)
        if sim.kind != "udpin":
            raise ValueError(f"--sim {args.sim}: the HIL link must be udpin:ADDR:PORT")
        gcs = [parse_url(u) for u in (args.gcs or DEFAULT_GCS)]
        if len(gcs) > GCS_LINKS:
            raise ValueError(f"--gcs given {len(gcs)} times: at most {GCS_LINKS} links (SR0_ .. SR{GCS_LINKS - 1}_, "
                             "as ArduPlane's MAVLink channels)")
        for u in gcs:
            if u.kind == "tcp":
                raise ValueError(f"--gcs {u}: use tcpin:ADDR:PORT to serve TCP ground stations")
        if args.sysid is not None and not 1 <= args.sysid <= 255:
            raise ValueError(f"--sysid {args.sysid}: a MAVLink system id is 1-255")
        from uavmath.terrain import SrtmTerrain
        from .terrain_disk import TerrainStore
        from .terrain_grid import GcsTerrain
        state = Path(args.state_dir)
        # Without tiles of its own, what the ground stations send (TERRAIN_REQUEST), kept in
        # STATE_DIR/terrain as ArduPilot SITL keeps it in terrain/.
        terrain = SrtmTerrain(args.terrain) if args.terrain else GcsTerrain(store=TerrainStore(state / "terrain"))
    except ValueError as e:
        print(f"uav-autopilot: error: {e}", file=sys.stderr)
        return 2
    state.mkdir(parents=True, exist_ok=True)
    params = Path(args.params) if args.params else state / "params.parm"
    plans = Path(args.plans) if args.plans else state / "plans.json"
    key = Path(args.signing_key) if args.signing_key else state / "signing.key"
    from .persistence import StoreError
    from .process import run
    if args.sysid is not None:
        try:
            _set_sysid(params, args.sysid)
        except (StoreError, OSError) as e:
            print(f"uav-autopilot: error: --sysid: {e}", file=sys.stderr)
            return 2
    try:
        return run(sim, gcs, params, plans, args.stats, key, args.signing_key is not None,
                   state / "signing.state", None if args.no_logs else state / "logs", terrain)
    except StoreError as e:
        print(f"uav-autopilot: error: --signing-key: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        print(f"uav-autopilot: error: {e}", file=sys.stderr)
        return 1


def _set_sysid(params_path: Path, sysid: int) -> None:
    """SYSID_THISMAV = sysid in the parameter file, kept there (as a PARAM_SET would keep it), so
    the running vehicle and its state directory agree. A file that cannot be read is an error
    here: starting on defaults would put a second vehicle on system id 1."""
    from .persistence import load_params, save_params
    params, _ = load_params(params_path)
    if int(params["SYSID_THISMAV"]) != sysid:
        params.set("SYSID_THISMAV", sysid)
        save_params(params_path, params)


if __name__ == "__main__":
    from uavlink.lifetime import exit_now
    exit_now(main())
