"""The ``minave`` command: the top floor, wiring hal/autopilot (the daemon) and sitl (the bench).

Each sub-command imports what it needs when it runs, so ``minave fly`` on the board never
imports ``sitl`` or jsbsim.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import socket
import sys
from pathlib import Path
from typing import Any, NoReturn

from autopilot.config import LinkConfig
from autopilot.guidance import LAWS

DEFAULT_GCS = LinkConfig().urls[0]  # where QGroundControl and MAVProxy listen by default


def _bench_guidance(args: argparse.Namespace) -> int:
    from sitl.benches import guidance as bg
    from sitl.runners.progress import progress

    offsets = (0.0, 1000.0) if args.quick else bg.OFFSETS_M
    winds = (0.0, 18.0) if args.quick else bg.WINDS_MPS
    rows = bg.run_bench(winds=winds, offsets=offsets, duration_s=args.duration, workers=args.workers, progress=progress)
    print(bg.summarise(rows))
    bg.write_json(rows, Path(args.json))
    print(f"wrote {len(rows)} rows to {args.json}")
    return 0


def _bench_landing(args: argparse.Namespace) -> int:
    from sitl.benches.landing import run_bench
    from sitl.runners.progress import progress

    out = Path(args.out)
    summary, rows = run_bench(args.runs, args.workers, out, seed=args.seed, progress=progress)
    _print_table(summary)
    _write_json(args.json, summary)
    _write_json(str(out / "landing_runs.json"), rows)  # each circuit's wind, throw and touchdown
    print(f"touchdowns: {out}/touchdowns.png")
    return 0


def _bench_survey(args: argparse.Namespace) -> int:
    from sitl.benches.survey import run_bench
    from sitl.runners.progress import progress

    out = Path(args.out)
    summary, rows = run_bench(args.runs, out, seed=args.seed, progress=progress)
    _print_table(summary)
    _write_json(args.json, summary)
    _write_json(str(out / "survey_runs.json"), rows)  # each run's figures, transect by transect
    return 0


def _bench_campaign(args: argparse.Namespace) -> int:
    from sitl.benches.campaign import run_bench, table
    from sitl.runners.progress import progress

    out = Path(args.out)
    summary, rows = run_bench(args.runs, args.workers, out, args.seed, not args.no_estimator, progress)
    print(table(summary))
    _write_json(args.json, summary)
    _write_json(str(out / "campaign_runs.json"), rows)
    return 0


def _bench_sitl(args: argparse.Namespace) -> int:
    from sitl.benches.runtime import bench_sitl

    result = bench_sitl(sim_seconds=args.seconds)
    _print_table(result)
    _write_json(args.json, result)
    return 0


def _bench_loop(args: argparse.Namespace) -> int:
    from sitl.benches.runtime import bench_loop

    result = bench_loop(realtime_s=args.seconds, load_other_core=not args.no_load)
    _print_table(result)
    _write_json(args.json, result)
    return 0


def _bench_armhf(args: argparse.Namespace) -> int:
    from sitl.benches.armhf import ArmCheckError, bench_armhf

    try:
        result = bench_armhf(Path(args.root), seconds=args.seconds)
    except ArmCheckError as err:
        print(f"minave bench armhf: {err}", file=sys.stderr)
        return 2
    _print_table(result)
    _write_json(args.json, result)
    return 0 if result["completed"] else 1


def _bench_link(args: argparse.Namespace) -> int:
    from sitl.benches.runtime import bench_link

    result = bench_link()
    _print_table(result)
    _write_json(args.json, result)
    return 0


def _bench_logdownload(args: argparse.Namespace) -> int:
    from sitl.benches.runtime import bench_logdownload

    result = bench_logdownload()
    _print_table(result)
    _write_json(args.json, result)
    return 0 if result["log_download_intact"] else 1


def _bench_airframe(args: argparse.Namespace) -> int:
    from sitl.benches.runtime import bench_airframe

    result = bench_airframe()
    _print_table(result)
    _write_json(args.json, result)
    return 0


def _bench_faults(args: argparse.Namespace) -> int:
    from sitl.benches.faults import FAULT_CASES, fault_table, run_fault_case
    from sitl.runners.progress import progress

    rows = []
    for i, case in enumerate(FAULT_CASES):
        rows.append(run_fault_case(case, Path(args.out)))
        progress(i + 1, len(FAULT_CASES))
    print(fault_table(rows))
    _write_json(args.json, rows)
    return 0 if all(r["airborne"] and r["triggered"] is not False for r in rows) else 1


def _bench_flood(args: argparse.Namespace) -> int:
    from sitl.benches.runtime import bench_flood

    result = bench_flood(args.seconds, args.rate)
    _print_table(result)
    _write_json(args.json, result)
    return 0


def _bench_durability(args: argparse.Namespace) -> int:
    from sitl.benches.runtime import bench_durability

    result = bench_durability(args.trials)
    _print_table(result)
    _write_json(args.json, result)
    return 0 if result["corrupt_files"] == 0 else 1


def _print_table(result: dict) -> None:
    width = max(len(k) for k in result)
    for key, value in result.items():
        shown = f"{value:.4g}" if isinstance(value, float) else str(value)
        print(f"{key:<{width}}  {shown}")


def _json_argument(parser: argparse.ArgumentParser, bench: str) -> None:
    parser.add_argument(
        "--json", type=output_file, default=f"bench/{bench}.json", help="where the JSON goes (default: %(default)s)"
    )


def _write_json(path: str, result: dict | list) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(result, indent=1))
    print(f"wrote {path}")


def _bench_view(args: argparse.Namespace) -> int:
    from minave.bench_view import bench_view

    result = bench_view(args.seconds, args.flight_seconds)
    _print_table(result)
    _write_json(args.json, result)
    return 0


def _fly(args: argparse.Namespace) -> int:
    from autopilot.daemon import run_daemon

    return run_daemon(
        board=args.board, config_path=Path(args.config) if args.config else None, overrides=args.set or []
    )


def _view(args: argparse.Namespace) -> int:
    try:
        from minave.view.server import ViewStartError, serve
    except ImportError as err:
        print(f"minave view: error: {err.name} is missing: pip install 'minave[view]'", file=sys.stderr)
        return 2
    try:
        serve(args.gcs, args.port, args.rate)
    except ViewStartError as err:
        print(f"minave view: error: {err}", file=sys.stderr)
        return 2
    return 0


def view_command(gcs_url: str, port: int) -> list[str]:
    """The one command line that starts the view beside a flight (``minave sitl --view``); it
    prints its address (``view_ready``) when it serves."""
    return [sys.executable, "-m", "minave", "view", "--gcs", gcs_url, "--port", str(port)]


def view_ready(port: int) -> str:
    return f"http://127.0.0.1:{port}/"


def view_address(line: str) -> str:
    """The address (with the run's token) in the line the view printed when it started."""
    return next(word for word in line.split() if word.startswith("http://"))


def sitl_command(*options: str) -> list[str]:
    """``minave sitl`` with ``options``, in a process of its own (the view's bench and tests)."""
    return [sys.executable, "-m", "minave", "sitl", *options]


def _sitl(args: argparse.Namespace) -> int:
    from sitl.runners.orchestrate import free_udp_port, run_sitl_command

    viewer = view_url = None
    if args.view:
        from sitl.runners.launch import ProcessStartError, start_process

        taken = tcp_port_taken(args.view_port)
        if taken:
            print(
                f"minave sitl: error: port {args.view_port} is taken ({taken}); choose another --view-port",
                file=sys.stderr,
            )
            return 2
        view_udp = free_udp_port()  # its own: a second listener on a ground station's port takes its stream
        try:
            viewer, line = start_process(
                view_command(f"udpin:127.0.0.1:{view_udp}", args.view_port), view_ready(args.view_port)
            )
        except ProcessStartError as err:
            said = str(err).strip().splitlines()[-1]  # the view's own one-line error, when it gave one
            print(f"minave sitl: error: the live view did not start: {said}", file=sys.stderr)
            return 2
        print(f"live view: {view_address(line)}", flush=True)
        view_url = f"udpout:127.0.0.1:{view_udp}"
    try:
        return run_sitl_command(
            args.scenario,
            args.out,
            report=not args.no_report,
            law=args.law,
            lockstep=args.lockstep,
            speedup=args.speedup or 1.0,
            seed=args.seed,
            gcs=tuple(args.gcs or [DEFAULT_GCS]),
            view_url=view_url,
            truth=args.truth,
            duration_s=args.duration,
            compass=not args.no_compass,
            board=args.board,
            calibrate=args.calibrate,
            mission=args.mission,
            fence=args.fence,
            rally=args.rally,
        )
    finally:
        if viewer is not None:
            from sitl.runners.launch import stop_process

            stop_process(viewer)


def _compare(args: argparse.Namespace) -> int:
    from sitl.runners.orchestrate import run_compare

    return run_compare(args.scenario, args.laws, args.wind, args.out, args.truth, args.duration)


def _campaign(args: argparse.Namespace) -> int:
    from sitl.runners.campaign import run_campaign

    return run_campaign(
        args.scenario,
        args.runs,
        args.vary,
        args.out,
        args.dask,
        args.workers,
        args.seed,
        args.duration,
        args.wind_max,
        calibrate=not args.no_calibrate,
        truth=args.truth,
        laws=tuple(args.law.split(",")) if args.law else (),
    )


def _fuzz(args: argparse.Namespace) -> int:
    from sitl.benches.fuzz import run_fuzz

    return run_fuzz(args.cases, args.seed, args.parser)


def _mission(args: argparse.Namespace) -> int:
    from autopilot.link.mission_protocol import refusal_text
    from autopilot.mission import MissionError
    from sitl.runners.mission_files import read_mission_file, write_mission_file

    try:
        plan = read_mission_file(Path(args.file))
    except (OSError, MissionError) as err:
        print(f"minave mission: error: {err}", file=sys.stderr)
        return 2
    if args.action == "show":
        for i, item in enumerate(plan.mission):
            print(f"{i:3d} {item.describe()}")
        for name, items in (("fence", plan.fence), ("rally", plan.rally)):
            for i, item in enumerate(items):
                print(f"{name} {i:3d} {item.describe()}")
        refused = []
        for item in plan.mission:
            try:
                item.validate(len(plan.mission))
            except MissionError as err:
                refused.append((item, err))
        if refused:
            print(f"the vehicle would refuse it: {refusal_text('Mission', refused)}")
        return 0
    out = args.out_file or args.out
    if not out:
        print("minave mission: error: convert needs OUT (or --out FILE)", file=sys.stderr)
        return 2
    try:
        left = write_mission_file(Path(out), plan)
    except OSError as err:
        print(f"minave mission: error: cannot write {out}: {err.strerror or err}", file=sys.stderr)
        return 2
    print(
        f"wrote {len(plan.mission)} items to {out}"
        + (f" (not {', '.join(left)}: a .waypoints file has none)" if left else "")
    )
    return 0


# --- minave log: list and download over MAVLink (LOG_REQUEST_LIST / LOG_REQUEST_DATA) ---------
LOG_LINK_DEFAULT = "udpin:0.0.0.0:14550"  # where the daemon's default link sends
HEARTBEAT_WAIT_S = 10.0


def _log_peer(url: str) -> Any:
    """A pymavlink connection to the vehicle, once it has been heard; None (and a line said) if not."""
    from sitl.runners.gcs_replay import UdpPeer

    peer = UdpPeer(url)
    peer.conn.mav.heartbeat_send(6, 8, 0, 0, 0)  # MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID: a udpout vehicle hears us
    if peer.conn.wait_heartbeat(timeout=HEARTBEAT_WAIT_S) is None:
        peer.close()
        return None
    return peer


def _log_list(args: argparse.Namespace) -> int:
    import time

    from autopilot.link.log_client import LogTimeout, log_list

    peer = _log_peer(args.link)
    if peer is None:
        print(f"minave log list: error: no heartbeat on {args.link} in {HEARTBEAT_WAIT_S:g} s", file=sys.stderr)
        return 1
    try:
        entries = log_list(peer, (peer.conn.target_system, peer.conn.target_component))
    except LogTimeout as err:
        print(f"minave log list: error: {err}", file=sys.stderr)
        return 1
    finally:
        peer.close()
    if not entries:
        print("no logs")
    for e in entries:
        when = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(e.time_utc)) if e.time_utc else "-"
        print(f"{e.id:5d}  {e.size:10d} bytes  {when} UTC")
    return 0


def _log_download(args: argparse.Namespace) -> int:
    import time

    from autopilot.link.log_client import LogTimeout, log_download, log_list

    if (args.id is None) == (not args.last):
        print("minave log download: error: give a log ID or --last (one of them)", file=sys.stderr)
        return 2
    peer = _log_peer(args.link)
    if peer is None:
        print(f"minave log download: error: no heartbeat on {args.link} in {HEARTBEAT_WAIT_S:g} s", file=sys.stderr)
        return 1
    target = (peer.conn.target_system, peer.conn.target_component)
    started = time.monotonic()
    shown = [0.0]

    def progress(have: int, size: int) -> None:
        now = time.monotonic()
        if now - shown[0] >= 0.5 or have == size:
            shown[0] = now
            rate = have / max(now - started, 1e-6) / 1000
            print(f"\r{have}/{size} bytes {100 * have / size:.0f}% {rate:.0f} kB/s", end="", file=sys.stderr)

    try:
        entries = log_list(peer, target)
        ids = [e.id for e in entries]
        if not entries or (args.id is not None and args.id not in ids):
            has = f"logs {ids[0]} to {ids[-1]}" if ids else "no logs"
            wanted = "a log" if args.last else f"log {args.id}"
            print(f"minave log download: error: no {wanted}: the vehicle has {has}", file=sys.stderr)
            return 2
        entry = entries[-1] if args.last else entries[ids.index(args.id)]
        data, retries = log_download(peer, entry, target, progress)
    except LogTimeout as err:
        print(f"\nminave log download: error: {err}", file=sys.stderr)
        return 1
    finally:
        peer.close()
    out = Path(args.out or f"log{entry.id}.bin")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_bytes(data)
    except OSError as err:
        print(f"\nminave log download: error: cannot write {out}: {err.strerror or err}", file=sys.stderr)
        return 2
    seconds = time.monotonic() - started
    print(f"\nwrote log {entry.id} to {out}: {len(data)} bytes in {seconds:.1f} s, {retries} ranges asked again")
    return 0


def add_log_download_commands(lsub: Any) -> None:
    """``minave log list`` and ``minave log download``: the vehicle's logs over MAVLink."""
    listing = lsub.add_parser("list", help="the vehicle's onboard logs (id, size, time), over MAVLink")
    listing.add_argument("--link", type=mavlink_url, default=LOG_LINK_DEFAULT, help="the vehicle's MAVLink link")
    listing.set_defaults(func=_log_list)
    download = lsub.add_parser("download", help="fetch one onboard log over MAVLink, byte for byte")
    download.add_argument("id", nargs="?", type=count, help="the log's id, as 'minave log list' shows it")
    download.add_argument("--last", action="store_true", help="the newest log (instead of an id)")
    download.add_argument("--out", type=output_file, help="the file to write (default: logID.bin)")
    download.add_argument("--link", type=mavlink_url, default=LOG_LINK_DEFAULT, help="the vehicle's MAVLink link")
    download.set_defaults(func=_log_download)


class Parser(argparse.ArgumentParser):
    """argparse, with every error one line (``minave X: error: ... (minave X --help)``, exit 2)
    and every help text showing its default."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults shown, except where there is none to show (a switch, or an option whose help
    says what its absence means)."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        if action.default in (None, False, argparse.SUPPRESS) or action.required:
            return action.help
        return super()._get_help_string(action)


# The values options take, checked where they enter: each raises ArgumentTypeError with what
# is wrong, and argparse names the option (``argument --duration: ...``).
def _number(text: str, kind: type = float) -> float:
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
    return value


def positive(text: str) -> float:
    """A finite number above zero (a duration, a rate, a factor)."""
    value = _number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text} must be above 0")
    return value


def non_negative(text: str) -> float:
    value = _number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text} must be 0 or more")
    return value


def count(text: str) -> int:
    """An integer of at least 1 (runs, workers, trials, cases)."""
    value = int(_number(text, int))
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text} must be 1 or more")
    return value


def seed(text: str) -> int:
    value = int(_number(text, int))
    if not 0 <= value < 2**32:
        raise argparse.ArgumentTypeError(f"{text} must be 0 to 2^32 - 1")
    return value


def port(text: str) -> int:
    value = int(_number(text, int))
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{text} is not a port (1 to 65535)")
    return value


def pid(text: str) -> int:
    value = int(_number(text, int))
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text} is not a process id")
    return value


MAVLINK_SCHEMES = ("udpout", "udpin", "udp", "udpbcast", "tcp", "tcpin")


def mavlink_url(text: str) -> str:
    """A pymavlink link: SCHEME:HOST:PORT on the network, or a serial device DEVICE[,BAUD] (the
    XBee's /dev/ttyUSB0,57600)."""
    if text.startswith("/") or text.upper().startswith("COM"):
        _, sep, baud = text.partition(",")
        if sep and not (baud.isdigit() and int(baud) > 0):
            raise argparse.ArgumentTypeError(f"{text!r}: the baud rate after the comma must be a positive integer")
        return text
    scheme, _, rest = text.partition(":")
    host, sep, number = rest.rpartition(":")
    if scheme not in MAVLINK_SCHEMES or not sep or not host:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not SCHEME:HOST:PORT (SCHEME one of {', '.join(MAVLINK_SCHEMES)}) nor a serial DEVICE,BAUD"
        )
    port(number)
    return text


def ground_station(text: str) -> str:
    """Where the daemon sends MAVLink: one of its links (udpout:HOST:PORT, udpin:HOST:PORT,
    serial:DEVICE:BAUD), or '' for none."""
    from autopilot.link.transports import split_link_url

    if text:
        try:
            split_link_url(text)
        except ValueError as err:
            raise argparse.ArgumentTypeError(str(err)) from None
    return text


def scenario(text: str) -> str:
    """A scenario that loads: a name in config/scenarios or a TOML file."""
    from sitl.sim.scenario import ScenarioError, load_scenario

    try:
        load_scenario(text)
    except (ScenarioError, OSError) as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    return text


def laws(text: str) -> str:
    names = [x.strip() for x in text.split(",") if x.strip()]
    unknown = [n for n in names if n not in LAWS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a comma-separated list of {', '.join(LAWS)}")
    return ",".join(names)


def override(text: str) -> str:
    """A daemon configuration override SECTION.KEY=VALUE whose section and key exist."""
    from autopilot.config import ConfigError, check_key

    key, sep, _ = text.partition("=")
    section, dot, name = key.partition(".")
    if not sep or not dot:
        raise argparse.ArgumentTypeError(f"{text!r} is not SECTION.KEY=VALUE")
    try:
        check_key(section, name)
    except ConfigError as err:
        raise argparse.ArgumentTypeError(f"{text!r}: {err}") from None
    return text


def host_port(text: str) -> tuple[str, int]:
    host, sep, number = text.rpartition(":")
    if not sep or not number.isdigit() or not 0 <= int(number) <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not HOST:PORT")
    return host or "127.0.0.1", int(number)


def _writable(path: Path, text: str) -> None:
    """ArgumentTypeError unless ``path`` can be made: its nearest existing folder is writable."""
    above = path
    while not above.exists():
        above = above.parent
    if not above.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r}: {above} is a file, not a folder")
    if not os.access(above, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{text!r}: {above} is not writable")


def folder(text: str) -> str:
    """An output folder: one that exists, or can be made."""
    _writable(Path(text), text)
    return text


def output_file(text: str) -> str:
    """A file to write: not a folder, in a folder that exists or can be made."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder, not a file")
    _writable(path.parent, text)
    return text


def tcp_port_taken(number: int, host: str = "127.0.0.1") -> str | None:
    """Why ``number`` cannot be listened on (another program holds it), or None."""
    try:
        with socket.create_server((host, number)):
            return None
    except OSError as err:
        return err.strerror or str(err)


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="minave", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    fly = sub.add_parser("fly", help="run the onboard autopilot daemon")
    fly.add_argument("--board", default="linux", choices=["linux", "sitl-udp", "mnav-serial"])
    fly.add_argument(
        "--config", help="TOML configuration file (default: the shipped config/minave1.toml with --board linux)"
    )
    fly.add_argument(
        "--set",
        action="append",
        type=override,
        metavar="KEY=VALUE",
        help="override a config value (repeatable; default: the file's values), "
        "e.g. --set 'link.urls=[\"udpout:127.0.0.1:14560\"]'",
    )
    fly.set_defaults(func=_fly)

    sitl = sub.add_parser("sitl", help="fly a scenario in SITL under the real daemon")
    sitl.add_argument("--scenario", type=scenario, default="paper_sinusoid", help="name in config/scenarios or a file")
    sitl.add_argument("--law", choices=list(LAWS), help="the guidance law (default: the scenario's)")
    mode = sitl.add_mutually_exclusive_group()
    mode.add_argument("--lockstep", action="store_true", help="deterministic, as fast as possible")
    mode.add_argument("--speedup", type=positive, help="real time x this factor (default: 1, real time)")
    sitl.add_argument("--seed", type=seed, help="the simulator's noise and turbulence seed (default: the scenario's)")
    sitl.add_argument("--duration", type=positive, help="seconds of flight (default: the scenario's [run] duration_s)")
    sitl.add_argument("--out", type=folder, default="runs/latest", help="folder for metrics.json, tlog, report")
    sitl.add_argument(
        "--gcs",
        action="append",
        type=ground_station,
        help="where the daemon sends MAVLink (repeatable: one for each ground station; '' for none; "
        f"default: {DEFAULT_GCS}, where QGroundControl and MAVProxy listen)",
    )
    sitl.add_argument("--truth", action="store_true", help="feed truth to the law, not estimates")
    sitl.add_argument("--no-report", action="store_true", help="skip the PNG report")
    sitl.add_argument(
        "--board",
        choices=("mnav", "linux"),
        default="mnav",
        help="mnav: the MNAV100CA bus; linux: the MINAVE I's own drivers against emulated devices (real time)",
    )
    sitl.add_argument(
        "--no-compass",
        action="store_true",
        help="drop the MNAV's magnetometer: the estimator flies the MINAVE I's compass-free sensor set",
    )
    sitl.add_argument(
        "--calibrate",
        action="store_true",
        help="calibrate the board's gyros and level on a stand first, as its user would (mnav board)",
    )
    sitl.add_argument(
        "--view",
        action="store_true",
        help="open the browser live view beside the flight (on a MAVLink port of its own)",
    )
    sitl.add_argument("--view-port", type=port, default=8080, help="the live view's page port (with --view)")
    sitl.add_argument(
        "--mission",
        type=lambda t: Path(existing_file(t)),
        help="fly this .plan or .waypoints file from its home (default: the scenario's path or mission)",
    )
    sitl.add_argument(
        "--fence",
        type=lambda t: Path(existing_file(t)),
        help="a fence (.plan or .waypoints) for --mission (default: the mission file's own, else none)",
    )
    sitl.add_argument(
        "--rally",
        type=lambda t: Path(existing_file(t)),
        help="rally points (.plan or .waypoints) for --mission (default: the mission file's own, else none)",
    )
    sitl.set_defaults(func=_sitl)

    viewer = sub.add_parser("view", help="the browser live view: map, instruments, plots, gains (a MAVLink GCS)")
    viewer.add_argument(
        "--gcs", type=mavlink_url, default="udpin:127.0.0.1:14550", help="the vehicle's MAVLink link (pymavlink URL)"
    )
    viewer.add_argument("--port", type=port, default=8080, help="the page's port on 127.0.0.1")
    viewer.add_argument("--rate", type=positive, default=10.0, help="snapshots a second sent to each tab")
    viewer.set_defaults(func=_view)

    compare = sub.add_parser("compare", help="one scenario under each law (and wind)")
    compare.add_argument(
        "--scenario", type=scenario, default="paper_sinusoid", help="name in config/scenarios or a file"
    )
    compare.add_argument(
        "--wind", action="append", type=non_negative, help="crosswind m/s (repeatable; default: the scenario's wind)"
    )
    compare.add_argument("--laws", type=laws, default=",".join(LAWS), help="the laws to fly, comma-separated")
    compare.add_argument(
        "--out", type=folder, default="runs/compare", help="folder for each flight, compare.json and compare.png"
    )
    compare.add_argument("--truth", action="store_true", help="the laws fly the simulator's truth, not the estimate")
    compare.add_argument("--duration", type=positive, help="seconds of flight (default: the scenario's)")
    compare.set_defaults(func=_compare)

    campaign = sub.add_parser("campaign", help="Monte-Carlo flights, local pool or Dask")
    campaign.add_argument(
        "--scenario", type=scenario, default="paper_sinusoid", help="name in config/scenarios or a file"
    )
    campaign.add_argument("--runs", type=count, default=8, help="flights")
    campaign.add_argument(
        "--vary",
        default="start,wind",
        help="what each flight draws: start, wind (0 to --wind-max), turbulence (light or moderate), "
        "elevation (the field 0-3000 m above sea level), comma-separated",
    )
    campaign.add_argument(
        "--law",
        type=laws,
        help="fly each seed under these laws, comma-separated (default: the scenario's); "
        "the first two are compared run by run",
    )
    campaign.add_argument(
        "--dask", metavar="ADDRESS", help="Dask scheduler address, or 'local' (default: a local process pool)"
    )
    campaign.add_argument("--workers", type=count, default=2, help="flights at once")
    campaign.add_argument(
        "--out", type=folder, default="runs/campaign", help="folder for the flights, summary and histograms"
    )
    campaign.add_argument("--duration", type=positive, help="seconds of each flight (default: the scenario's)")
    campaign.add_argument("--seed", type=seed, default=1, help="the first flight's seed (the others follow it)")
    campaign.add_argument("--wind-max", type=non_negative, default=10.0, help="strongest steady wind drawn, m/s")
    campaign.add_argument(
        "--no-calibrate",
        action="store_true",
        help="fly each board uncalibrated (by default its gyros and level are calibrated on a stand first)",
    )
    campaign.add_argument("--truth", action="store_true", help="the law flies the simulator's truth, not the estimate")
    campaign.set_defaults(func=_campaign)

    bench = sub.add_parser("bench", help="benchmarks: print a table and write JSON")
    bsub = bench.add_subparsers(dest="bench", required=True)
    bg = bsub.add_parser("guidance", help="laws x paths x starts x wind, kinematic")
    _json_argument(bg, "guidance")
    bg.add_argument("--quick", action="store_true", help="two offsets and two winds only")
    bg.add_argument("--duration", type=positive, default=400.0, help="seconds of each kinematic flight")
    bg.add_argument("--workers", type=count, default=2, help="processes")
    bg.set_defaults(func=_bench_guidance)
    bland = bsub.add_parser("landing", help="hand-launched circuits to the disarm in varied wind (SITL, lockstep)")
    _json_argument(bland, "landing")
    bland.add_argument("--runs", type=count, default=64, help="circuits flown")
    bland.add_argument("--workers", type=count, default=2, help="flights at once")
    bland.add_argument("--seed", type=seed, default=1, help="the first run's seed (the wind, the throw)")
    bland.add_argument("--out", type=folder, default="runs/bench_landing", help="the runs' folders and touchdowns.png")
    bland.set_defaults(func=_bench_landing)
    bsv = bsub.add_parser("survey", help="the shipped survey plan flown to the disarm, a few seeds (SITL, lockstep)")
    _json_argument(bsv, "survey")
    bsv.add_argument("--runs", type=count, default=3, help="flights, one after another")
    bsv.add_argument("--seed", type=seed, default=1, help="the first run's seed (noise, turbulence)")
    bsv.add_argument("--out", type=folder, default="runs/bench_survey", help="the runs' folders")
    bsv.set_defaults(func=_bench_survey)
    bc = bsub.add_parser(
        "campaign", help="Lyapunov and NPFG on the four paths, same seeds: start, wind, elevation varied (6-DoF)"
    )
    _json_argument(bc, "campaign")
    bc.add_argument("--runs", type=count, default=64, help="flights per path and law")
    bc.add_argument("--workers", type=count, default=2, help="flights at once")
    bc.add_argument("--seed", type=seed, default=1, help="the first run's seed")
    bc.add_argument("--no-estimator", action="store_true", help="fly on truth only (not the estimator-on campaign)")
    bc.add_argument("--out", type=folder, default="runs/bench_campaign", help="the runs' folders")
    bc.set_defaults(func=_bench_campaign)
    bs = bsub.add_parser("sitl", help="JSBSim, sensors + codec, UDP bus speeds")
    _json_argument(bs, "sitl")
    bs.add_argument("--seconds", type=positive, default=60.0, help="sim seconds per stage")
    bs.set_defaults(func=_bench_sitl)
    bl = bsub.add_parser("loop", help="daemon cycle cost and real-time period jitter")
    _json_argument(bl, "loop")
    bl.add_argument("--seconds", type=positive, default=30.0, help="real-time seconds measured")
    bl.add_argument("--no-load", action="store_true", help="do not load the other core")
    bl.set_defaults(func=_bench_loop)
    ba = bsub.add_parser("airframe", help="trim, speed envelope, turn and roll mode of the JSBSim model")
    _json_argument(ba, "airframe")
    ba.set_defaults(func=_bench_airframe)
    bf = bsub.add_parser("faults", help="every fault of the faults issue in SITL: failsafe, cross-track, recovery")
    _json_argument(bf, "faults")
    bf.add_argument("--out", type=folder, default="runs/faults", help="folder for each fault's flight")
    bf.set_defaults(func=_bench_faults)
    bfl = bsub.add_parser("flood", help="loop period p99, quiet and under 10^4 MAVLink messages/s")
    _json_argument(bfl, "flood")
    bfl.add_argument("--seconds", type=positive, default=15.0, help="seconds of each phase")
    bfl.add_argument("--rate", type=positive, default=10_000.0, help="flood datagrams a second")
    bfl.set_defaults(func=_bench_flood)
    bd = bsub.add_parser("durability", help="kill -9 during PARAM_SET bursts; count corrupt params files")
    _json_argument(bd, "durability")
    bd.add_argument("--trials", type=count, default=100, help="kills")
    bd.set_defaults(func=_bench_durability)
    bv = bsub.add_parser("view", help="live view: MAVLink-to-page latency, server CPU, page bytes, loop with a view")
    _json_argument(bv, "view")
    bv.add_argument("--seconds", type=positive, default=20.0, help="measured window of the latency and CPU run")
    bv.add_argument("--flight-seconds", type=positive, default=40.0, help="each real-time flight of the loop check")
    bv.set_defaults(func=_bench_view)
    bk = bsub.add_parser(
        "link", help="QGC connect, parameters (FTP and list), mission upload, log download, loop period"
    )
    _json_argument(bk, "link")
    bk.set_defaults(func=_bench_link)
    bld = bsub.add_parser(
        "logdownload", help="a log over the MAVLink log protocol: kB/s, and the loop period meanwhile"
    )
    _json_argument(bld, "logdownload")
    bld.set_defaults(func=_bench_logdownload)

    from_root = str(Path.home() / ".cache" / "minave" / "armhf-bookworm")
    barm = bsub.add_parser("armhf", help="install on Debian armhf from wheels; fly SITL under qemu-arm-static")
    barm.add_argument("--root", default=from_root, help="the cached armhf root file system (built when absent)")
    barm.add_argument("--seconds", type=positive, default=60.0, help="sim seconds of the paper scenario")
    _json_argument(barm, "armhf")
    barm.set_defaults(func=_bench_armhf)

    simulator = sub.add_parser(
        "simulator", help="the SITL simulator process alone: JSBSim + sensors on the MNAV bus (minave sitl starts it)"
    )
    simulator.add_argument("--scenario", type=scenario, required=True, help="name in config/scenarios or a file")
    simulator.add_argument("--out", type=folder, required=True, help="folder for truth.json and bus.json")
    simulator.add_argument("--autopilot", type=host_port, default=("127.0.0.1", 5770), help="where the daemon listens")
    simulator.add_argument("--bind", type=host_port, default=("127.0.0.1", 0), help="the bus's own address (0: any)")
    simulator.add_argument("--seed", type=seed, help="noise and turbulence seed (default: the scenario's)")
    simulator.add_argument("--duration", type=positive, help="seconds of flight (default: the scenario's)")
    simulator.add_argument("--lockstep", action="store_true", help="a frame only once the daemon answered the last")
    simulator.add_argument("--speedup", type=positive, default=1.0, help="real time x this factor")
    simulator.add_argument("--paced", action="store_true", help="with --lockstep: hold frames to real time x speedup")
    simulator.add_argument(
        "--spin-us", type=non_negative, default=0.0, help="lockstep: poll this long for the reply before blocking"
    )
    simulator.add_argument("--no-noise", action="store_true", help="perfect sensors")
    simulator.add_argument("--truth", action="store_true", help="append the truth record for the daemon's truth switch")
    simulator.add_argument(
        "--devices", help="emulate the MINAVE I's devices in this folder (default: the MNAV bus, no devices)"
    )
    simulator.add_argument(
        "--stand", action="store_true", help="the aircraft held level and still at its start (ground calibration)"
    )
    simulator.add_argument(
        "--start-on-stdin", action="store_true", help="load and trim, then wait for a line on stdin to fly"
    )
    simulator.add_argument(
        "--watch-port",
        type=port,
        help="hear the daemon's MAVLink on this UDP port: the launch after arming, the end at the disarm "
        "(default: none; minave sitl gives one)",
    )
    simulator.set_defaults(func=_simulator)

    flood = sub.add_parser("flood", help="a MAVLink flood on 127.0.0.1 (the robustness bench runs it)")
    flood.add_argument("--port", type=port, required=True, help="the UDP port flooded")
    flood.add_argument("--seconds", type=positive, default=10.0, help="how long")
    flood.add_argument("--rate", type=positive, default=10_000.0, help="datagrams a second")
    flood.add_argument("--pid", type=pid, help="sample this process's resident memory once a second (default: none)")
    flood.set_defaults(func=_flood)

    fuzz = sub.add_parser("fuzz", help="long fuzz runs over every parser")
    fuzz.add_argument("--cases", type=count, default=100_000, help="inputs per parser")
    fuzz.add_argument("--seed", type=seed, default=0, help="the inputs' seed")
    fuzz.add_argument("--parser", action="append", help="only this parser (repeatable; default: every parser)")
    fuzz.set_defaults(func=_fuzz)

    mission = sub.add_parser("mission", help="mission files: QGC .plan (JSON) and QGC WPL 110 (.waypoints, .txt)")
    mission.add_argument("action", choices=["show", "convert"])
    mission.add_argument("file", help="a .plan or a QGC WPL 110 file (told apart by their content)")
    mission.add_argument(
        "out_file", nargs="?", type=output_file, metavar="OUT", help="convert: the file to write (.plan, else WPL 110)"
    )
    mission.add_argument("--out", type=output_file, help="convert: the file to write, as OUT (no default: give one)")
    mission.set_defaults(func=_mission)

    config = sub.add_parser("config", help="write the shipped board configuration or systemd unit to edit")
    config.add_argument("what", choices=["init", "unit"], help="init: the MINAVE I board config; unit: the service")
    config.add_argument("--out", type=output_file, help="file to write (default: ./minave1.toml or ./minave.service)")
    config.add_argument("--force", action="store_true", help="overwrite an existing file")
    config.set_defaults(func=_config)

    check = sub.add_parser(
        "check",
        help="what CI runs: lint, format, types, layering, then the test suite (in a source checkout with the "
        "test extras: pip install -e '.[test]')",
    )
    check.add_argument(
        "--only",
        action="append",
        choices=[name for name, _ in CHECKS],
        help="run only this check (repeatable; default: every check)",
    )
    check.set_defaults(func=_check)
    _add_log_commands(sub)
    return parser


# --- onboard logs: ``minave log ...`` and ``minave report LOG`` ---------------------------------
def _add_log_commands(sub) -> None:
    """``minave log`` (list and download over MAVLink, dump) and ``minave report LOG``."""
    log = sub.add_parser("log", help="onboard DataFlash logs (.bin): list, download over MAVLink, dump")
    lsub = log.add_subparsers(dest="log", required=True)
    add_log_download_commands(lsub)
    dump = lsub.add_parser("dump", help="a log's records as text or CSV (pymavlink's DFReader reads it)")
    dump.add_argument("file", type=existing_file, help="a DataFlash .bin log")
    dump.add_argument("--type", action="append", default=[], metavar="NAME", help="only records of NAME (repeatable)")
    dump.add_argument("--csv", action="store_true", help="CSV: one --type, its columns, a row per record")
    dump.set_defaults(func=_log_dump)
    report = sub.add_parser("report", help="the paper's figures from a DataFlash .bin log (any flight's)")
    report.add_argument("log", type=existing_file, help="a DataFlash .bin log")
    report.add_argument("--out", type=folder, default=None, help="folder for the PNGs (default: beside the log)")
    report.set_defaults(func=_report)
    bench = next(a for a in sub.choices["bench"]._actions if isinstance(a, argparse._SubParsersAction))
    blog = bench.add_parser("logging", help="the DataFlash log: cost per loop cycle, records dropped, bytes/s")
    _json_argument(blog, "logging")
    blog.set_defaults(func=_bench_logging)


def _bench_logging(args: argparse.Namespace) -> int:
    from sitl.benches.runtime import bench_logging

    result = bench_logging()
    _print_table(result)
    _write_json(args.json, result)
    return 0


def existing_file(text: str) -> str:
    if not Path(text).is_file():
        raise argparse.ArgumentTypeError(f"{text!r} is not a file")
    return text


def _log_dump(args: argparse.Namespace) -> int:
    import csv

    from pymavlink import DFReader

    if args.csv and len(args.type) != 1:
        print("minave log dump: error: --csv takes exactly one --type (CSV has one set of columns)", file=sys.stderr)
        return 2
    reader = DFReader.DFReader_binary(args.file, zero_time_base=True)
    types = args.type or None
    writer = None
    try:
        while (m := reader.recv_match(type=types)) is not None:
            if m.get_type() == "BAD_DATA":
                continue
            if not args.csv:
                print(m)
                continue
            if writer is None:
                writer = csv.writer(sys.stdout)
                writer.writerow(m.get_fieldnames())
            writer.writerow([getattr(m, name) for name in m.get_fieldnames()])
    except BrokenPipeError:  # | head
        return 0
    return 0


def _report(args: argparse.Namespace) -> int:
    from sitl.runners.report import draw_log_report

    log = Path(args.log)
    out = Path(args.out) if args.out else log.with_suffix("").parent / f"{log.stem}_report"
    try:
        figures = draw_log_report(log, out)
    except ValueError as err:
        print(f"minave report: error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {len(figures)} figures to {out}")
    return 0


def _simulator(args: argparse.Namespace) -> int:
    from sitl.sim.simulator import SimulatorOptions, run_simulator

    return run_simulator(
        SimulatorOptions(
            scenario=args.scenario,
            out=Path(args.out),
            autopilot=args.autopilot,
            bind=args.bind,
            seed=args.seed,
            duration_s=args.duration,
            lockstep=args.lockstep,
            speedup=args.speedup,
            paced=args.paced,
            spin_us=args.spin_us,
            noise=False if args.no_noise else None,
            truth=args.truth,
            devices=Path(args.devices) if args.devices else None,
            stand=args.stand,
            start_on_stdin=args.start_on_stdin,
            watch_port=args.watch_port,
        )
    )


def _flood(args: argparse.Namespace) -> int:
    from sitl.benches.flood import run_flood

    return run_flood(args.port, args.seconds, args.rate, args.pid)


def _config(args: argparse.Namespace) -> int:
    """Write a shipped file for a user to edit: the board configuration or the systemd unit
    (its ExecStart pointed at this installation's ``minave``)."""
    import shutil

    from minave_data import BOARD_CONFIG, SYSTEMD_UNIT, data_path

    source = data_path(BOARD_CONFIG if args.what == "init" else SYSTEMD_UNIT)
    out = Path(args.out or ("minave1.toml" if args.what == "init" else "minave.service"))
    if out.exists() and not args.force:
        print(f"minave config: {out} exists; use --force to overwrite", file=sys.stderr)
        return 2
    text = source.read_text()
    if args.what == "unit":
        exe = shutil.which("minave") or str(Path(sys.executable).parent / "minave")
        text = text.replace("/usr/local/bin/minave", exe)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text)
    except OSError as err:
        print(f"minave config: cannot write {out}: {err}", file=sys.stderr)
        return 2
    print(f"wrote {out} (from {source})")
    return 0


# What CI checks, in order (``minave check``, the README's second quick-start line): each a
# command run from the repository root; the first that fails ends the check with its status.
# The project's own Python: a virtual environment made inside the checkout under any name is
# not linted (ruff skips only the names it knows, such as .venv). The suite runs in two
# parts: the tests that keep to no wall clock on two pytest-xdist workers (CI's two cores),
# then those marked ``realtime`` (live sessions, real-time flights, the ARM emulation, waits
# timed to the millisecond), two at a time as well. Most of these wait on the wall clock; the
# ones that need the CPU or time deadlines (the board's drivers in real time, the emulation,
# Chromium, loop-rate and heartbeat-gap limits) share the xdist group ``cpu``, so no two of
# them run together: beside a CPU-bound test the real-time board flight missed 1480 of its
# 9000 cycles' deadlines, 83 alone.
SOURCE_TREES = ("autopilot", "hal", "sitl", "minave", "tests", "config", "setup.py")
CHECKS = (
    ("lint", ["ruff", "check", *SOURCE_TREES, "pyproject.toml"]),
    ("format", ["ruff", "format", "--check", *SOURCE_TREES]),
    ("types", ["mypy"]),  # hal and autopilot, as pyproject's [tool.mypy] says
    ("layering", ["pytest", "-q", "tests/unit/test_layering.py"]),
    ("docs", ["mkdocs", "build", "--strict", "--site-dir", "site"]),  # mkdocs.yml; no broken link
    ("suite", ["pytest", "-n", "2", "--dist", "worksteal", "-m", "not realtime"]),
    ("realtime", ["pytest", "-n", "2", "--dist", "loadgroup", "-m", "realtime"]),
)


def _check(args: argparse.Namespace) -> int:
    import shutil
    import subprocess

    root = Path(__file__).resolve().parent.parent
    chosen = [(name, cmd) for name, cmd in CHECKS if not args.only or name in args.only]
    missing = sorted({cmd[0] for _, cmd in chosen if shutil.which(cmd[0]) is None})
    checkout = (root / "pyproject.toml").is_file() and (root / "tests").is_dir()
    if not checkout or missing:
        lacks = f"{', '.join(missing)} not found" if missing else f"{root} is no source checkout"
        print(
            f"minave check: error: it needs a source checkout with the test extras (pip install -e '.[test]'): {lacks}",
            file=sys.stderr,
        )
        return 2
    for name, cmd in chosen:
        print(f"minave check: {name}: {' '.join(cmd)}", flush=True)
        rc = subprocess.run(cmd, cwd=root).returncode
        if rc != 0:
            print(f"minave check: {name} failed (exit {rc})", file=sys.stderr)
            return rc
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
