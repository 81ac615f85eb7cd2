"""The ``fcu`` command: run the emulated autopilot (the composition root).

::

    fcu [--plant paper|nonlinear] [--law pid|pd|lqr|plqr|pdlqr|pd2lqr] [--gains NAME|FILE]
        [--rate HZ] [--speedup X|max] [--duration S] [--mavlink URL[,signed|,unsigned]]...
        [--signing-key FILE] [--allow-unsigned-remote] [--instance N]
        [--params FILE] [--log DIR] [--seed N] [--faults FILE] [--home LAT,LON,ALT] [--no-send-process] [-v]

This is the only module that wires the layers together: parameters and firmware
(``fcu``), the vehicle (``plant``), and the MAVLink bridge (``mavlink_bridge``). It
lives in ``tools`` because that is the layer above both ``fcu`` and the bridge: ``fcu``
never imports the bridge, so a root inside ``fcu`` would be an import running up the
layers. ``python -m fcu`` reaches it through the entry shim :mod:`fcu.__main__`.

Exit codes: 0 after a clean stop (``--duration`` reached, Ctrl-C or SIGTERM; sockets
closed), 2 for bad usage or input (one line on stderr, before flying: a ``--params`` path
in no directory, a directory, an unreadable or invalid file; a bad ``--faults`` scenario), 130
after Ctrl-C (SIGINT) before the loop has started.

Parameters (``--params FILE``) are saved off the loop by :class:`fcu.paramsaver.ParamSaver`
when they change; a failed save in flight is a STATUSTEXT warning, counted and retried,
never an exit. At exit the values are saved only if they changed since the last save
(an unchanged run leaves the file untouched). A final save that fails is one warning line
on stderr and the exit code stays 0: the run itself ended cleanly, the failures were
reported as they happened, and the file keeps the last values saved (nothing recorded
is lost); an exit code would make a supervisor restart a vehicle that is fine.
"""

from __future__ import annotations

import argparse
import logging
import math
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING

from fcu.logpaths import TLOG_SUFFIX, check_log_dir, new_log_path
from mavlink_bridge.bridge import MavlinkBridge
from mavlink_bridge.interfaces import LogSource
from mavlink_bridge.offload import OffloadedOutbound
from mavlink_bridge.outbound import InlineOutbound, Outbound
from mavlink_bridge.signing import (
    LinkArg,
    SigningSession,
    StateSaver,
    open_session,
    parse_link_arg,
    trusted_links,
)
from mavlink_bridge.transport import Link, UdpLink, is_loopback, parse_device
from plant.errors import EmulatorError
from tools.cli import fail, version

if TYPE_CHECKING:  # imported by build (see there)
    from fcu.emulator import Emulator
    from fcu.filelog import FlightLogger
    from fcu.firmware import Firmware
    from fcu.paramsaver import ParamSaver
    from fcu.paramvalues import ParamValues
    from fcu.recorder import LoopRecorder

logger = logging.getLogger("fcu")

GCS_PORT = 14550
API_PORT = 14540


def _speedup(text: str) -> float | None:
    if text == "max":
        return None
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or 'max', got {text!r}") from None


def _home(text: str) -> tuple[float, float, float]:
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LAT,LON,ALT in degrees and m, got {text!r}") from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180 and math.isfinite(alt)):
        raise argparse.ArgumentTypeError(f"home {text!r} is out of range")
    return lat, lon, alt


def parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    p = argparse.ArgumentParser(prog="fcu", description="Emulated quadcopter autopilot (MAVLink 2 over UDP).")
    p.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    p.add_argument("--plant", choices=("paper", "nonlinear"), default="paper",
                   help="the paper's four transfer functions (default) or the nonlinear 6-DOF quadcopter")
    p.add_argument("--law", help="pid|pd|lqr|plqr|pdlqr|pd2lqr (default pd2lqr, or FCU_LAW of --params)")
    p.add_argument("--gains", help="gain set name or YAML (default: 'tuned' for the paper plant, the six "
                                   "laws tuned by fcu-tune; 'nonlinear' for the nonlinear plant; "
                                   "--gains paper flies the printed laws exactly; 'robust': the set tuned "
                                   "robustly for the --plant)")
    p.add_argument("--rate", type=float, default=1000.0, metavar="HZ", help="loop rate (default 1000)")
    p.add_argument("--speedup", type=_speedup, default=1.0, metavar="X|max",
                   help="simulated seconds per wall second, or max (lockstep); default 1")
    p.add_argument("--duration", type=float, metavar="S", help="stop after S simulated seconds")
    p.add_argument("--mavlink", action="append", metavar="URL",
                   help=f"link (repeatable): udpin:HOST:PORT or udpout:HOST:PORT (or MAVSDK's "
                        f"udpin://, udpout://, udp://[HOST]:PORT); default udpout:127.0.0.1:{GCS_PORT} and "
                        f"udpout:127.0.0.1:{API_PORT}+N; 'none' for no MAVLink. Append ',signed' to "
                        f"refuse unsigned messages on it, ',unsigned' to accept them (default: signed "
                        f"when --signing-key is given)")
    p.add_argument("--signing-key", type=Path, metavar="FILE",
                   help="MAVLink 2 signing key: 32 bytes, 64 hex digits or PX4's 40-byte key file (may "
                        "not exist yet: SETUP_SIGNING on a trusted link writes it); every link then "
                        "signs what it sends; state saved in FILE.state")
    p.add_argument("--allow-unsigned-remote", action="store_true",
                   help="allow a non-loopback link that does not require signing (anyone who can "
                        "reach it can command the vehicle)")
    p.add_argument("--instance", type=int, default=0, metavar="N",
                   help="PX4-style multi-vehicle instance: sysid N+1, API port 14540+N")
    p.add_argument("--params", type=Path, metavar="FILE",
                   help="load parameters from FILE and persist them there")
    p.add_argument("--log", type=Path, metavar="DIR",
                   help="write logs under DIR (created if missing), named as PX4 names them "
                        "(DIR/YYYY-MM-DD/HH_MM_SS.ulg): a ULog flight log per arming (SDLOG_MODE), "
                        "served to ground stations by the log protocol, and a .tlog of every MAVLink "
                        "message sent and received in the run")
    p.add_argument("--seed", type=int, default=0, metavar="N",
                   help="seed of the measurement noise (SIM_NOISE_*), the turbulence (SIM_WIND_W20), the "
                        "instruments (SIM_ESTIMATOR) and the injected faults, all off by default; default 0")
    p.add_argument("--faults", type=Path, metavar="FILE",
                   help="a fault scenario: YAML faults at simulated times (docs/faults.md), injected as "
                        "MAV_CMD_INJECT_FAILURE would (without SYS_FAILURE_EN), seeded by --seed")
    p.add_argument("--home", type=_home, default=(47.397742, 8.545594, 488.0), metavar="LAT,LON,ALT",
                   help="home position for GLOBAL_POSITION_INT (default PX4 SITL's Zurich home)")
    p.add_argument("--no-send-process", action="store_true",
                   help="frame and send MAVLink in the loop process (default: a child process does, "
                        "off the loop's core; see docs/architecture.md)")
    p.add_argument("-v", "--verbose", action="store_true", help="log firmware events")
    return p


def _check_ids(args: argparse.Namespace) -> None:
    """Refuse a bad ``--seed``, ``--instance`` or ``--log`` folder (before anything is started)."""
    if args.seed < 0:
        raise EmulatorError(f"--seed must be a non-negative integer, got {args.seed}")
    if not 0 <= args.instance <= 254:
        raise EmulatorError(f"--instance must be 0..254, got {args.instance}")
    if args.log is not None:
        why = check_log_dir(args.log)
        if why is not None:
            raise EmulatorError(f"--log: {why}")


def build(args: argparse.Namespace) -> tuple[Emulator, ParamValues | None]:
    """Parameters, firmware and emulator from the parsed arguments (no I/O opened).

    The parameter values are the gain set's and the airframe's defaults, with
    ``FCU_LAW`` from ``--law``, then the ``--params`` file if it exists (an explicit
    ``--law`` wins over the file's ``FCU_LAW``).

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (:func:`parser`).

    Returns
    -------
    fcu.emulator.Emulator
        The firmware (with those values in force) and its vehicle, with no ``io`` yet.
    ParamValues or None
        The values the ``--params`` file holds (before ``--law``), None if there is none:
        what a save at exit compares with.

    Raises
    ------
    EmulatorError
        Bad ids, law, gain set, parameter file or loop settings (one line for the user).
    """
    # Imported here rather than at the top: :func:`main` first starts the send process,
    # which then starts on another core while these load (numpy and SciPy, most of the
    # time to the first heartbeat).
    from fcu.emulator import Emulator
    from fcu.faults import load_scenario
    from fcu.firmware import Firmware
    from fcu.gains import GainSet, default_gain_set, load_gain_set
    from fcu.laws import Law
    from fcu.loop import LOCKSTEP_IO_EVERY, LoopConfig
    from fcu.paramfile import check_path, load_values, unwritable
    from fcu.paramvalues import ParamValues
    from plant.airframe import load_airframe

    _check_ids(args)
    faults = load_scenario(args.faults) if args.faults is not None else ()
    exists = check_path(args.params) if args.params is not None else False
    law = Law.parse(args.law or "pd2lqr")
    gains: GainSet
    if args.gains is None:
        gains = default_gain_set(args.plant)
    else:
        gains = load_gain_set(args.gains, args.plant)
    if gains.plant != args.plant:
        raise EmulatorError(f"gain set '{gains.name}' is for the {gains.plant} plant, "
                            f"not --plant {args.plant}")
    values = ParamValues.from_gains(gains, load_airframe()).with_value("FCU_LAW", int(law))
    on_disk: ParamValues | None = None
    if args.params is not None:
        if exists:
            values = on_disk = load_values(args.params, values)
            if args.law is not None:  # an explicit --law wins over the file
                values = values.with_value("FCU_LAW", int(law))
        why = unwritable(args.params)
        if why is not None:
            logger.warning("%s: parameter changes will not be saved", why)
    config = LoopConfig(rate_hz=args.rate, speedup=args.speedup, duration_s=args.duration,
                        io_every=LOCKSTEP_IO_EVERY if args.speedup is None else 1)
    firmware = Firmware(values, args.plant, loop_period_s=config.dt)  # the closed-loop check's period
    recorder = _recorder(firmware, args.rate, args.log)
    return Emulator(firmware, config, seed=args.seed, recorder=recorder, faults=faults), on_disk


def _recorder(firmware: Firmware, rate_hz: float, log_dir: Path | None) -> LoopRecorder | None:
    """The loop-rate record of the last ``SDLOG_RING_S`` seconds, which the bridge serves
    as log 0 of the log protocol (the ground tool grades a step from it); with a
    ``log_dir`` at least one row, where the flight logger's rows are built
    (:func:`_flight_logger`). None when neither is wanted."""
    from fcu.recorder import LoopRecorder, ring_ticks

    ticks = ring_ticks(float(firmware.params.get("SDLOG_RING_S")), rate_hz)
    if not ticks and log_dir is None:
        return None
    return LoopRecorder(firmware, max(ticks, 1))


def _flight_logger(emulator: Emulator, log_dir: Path, rate_hz: float) -> FlightLogger:
    """The flight logger of ``fcu --log DIR`` (:mod:`fcu.filelog`) on the emulator's recorder:
    it also serves the logs, the ring (unless ``SDLOG_RING_S`` is 0) and the files."""
    from fcu.filelog import FlightLogger

    assert emulator.recorder is not None  # built with a log folder: see _recorder
    ring = float(emulator.firmware.params.get("SDLOG_RING_S")) > 0.0
    return FlightLogger(emulator.recorder, emulator.firmware, log_dir, loop_rate_hz=rate_hz, serve_ring=ring)


def _links(args: argparse.Namespace) -> list[str]:
    urls = args.mavlink or [f"udpout:127.0.0.1:{GCS_PORT}", f"udpout:127.0.0.1:{API_PORT + args.instance}"]
    return [] if urls == ["none"] else urls


def _link_args(args: argparse.Namespace) -> list[LinkArg]:
    """The links with their signing rule resolved (required by default once a key file is given)."""
    out = []
    for text in _links(args):
        arg = parse_link_arg(text)
        required = arg.signing if arg.signing is not None else args.signing_key is not None
        if required and args.signing_key is None:
            raise EmulatorError(f"--mavlink {text}: a signed link needs --signing-key FILE")
        out.append(LinkArg(arg.device, required))
    return out


def _check_remote(links: Sequence[LinkArg], allow_unsigned_remote: bool) -> bool:
    """Refuse a non-loopback link that accepts unsigned messages unless the user opted in;
    True if such a link is opened (the caller warns)."""
    remote_unsigned = False
    for arg in links:
        device = parse_device(arg.device)
        if is_loopback(device.host) or arg.signing:
            continue
        if not allow_unsigned_remote:
            raise EmulatorError(f"--mavlink {device}: not a loopback address, and the link does not require "
                                f"signing: use --signing-key FILE (and '{device},signed'), or pass "
                                f"--allow-unsigned-remote")
        remote_unsigned = True
    return remote_unsigned


def _signing(args: argparse.Namespace,
             links: Sequence[LinkArg]) -> tuple[SigningSession | None, StateSaver | None]:
    """The signing session of ``links`` and the thread saving its state (None, None without a key file)."""
    if args.signing_key is None:
        return None, None
    required = [bool(a.signing) for a in links]
    loopback = [is_loopback(parse_device(a.device).host) for a in links]
    session, store = open_session(args.signing_key, required, trusted_links(required, loopback))
    if session.key is None:
        logger.warning("no signing key in %s yet: links that require signing refuse every message until "
                       "SETUP_SIGNING on a trusted link sets one", args.signing_key)
    return session, StateSaver(session, store)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    args = parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="fcu: %(message)s", stream=sys.stderr)
    links: list[UdpLink] = []
    outbound: Outbound | None = None
    bridge: MavlinkBridge | None = None
    saver: StateSaver | None = None
    flight_logger: FlightLogger | None = None
    try:
        _check_ids(args)
        link_args = _link_args(args)
        if _check_remote(link_args, args.allow_unsigned_remote):
            logger.warning("warning: a non-loopback link accepts unsigned MAVLink (--allow-unsigned-remote): "
                           "anyone who can reach it can command the vehicle")
        session, saver = _signing(args, link_args)
        links = [UdpLink(a.device, allow_remote=True) for a in link_args]
        sysid = args.instance + 1
        tlog = new_log_path(args.log, TLOG_SUFFIX) if args.log is not None and links else None
        if tlog is not None:
            logger.info("tlog: %s", tlog)
        make = outbound_factory(not args.no_send_process, lockstep=args.speedup is None, tlog=tlog)
        # A worker thread starts the send process (and waits until it runs) while this
        # thread imports and builds the firmware: the two start-ups overlap on two cores.
        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="fcu-outbound") as pool:
            starting: Future[Outbound] | None = pool.submit(make, tuple(links), sysid, 1) if links else None
            try:
                emulator, on_disk = build(args)
            except BaseException:
                if starting is not None:
                    _discard(starting)
                raise
            outbound = starting.result() if starting is not None else None
        if args.log is not None:
            flight_logger = _flight_logger(emulator, args.log, args.rate)
        logs: LogSource | None = flight_logger if flight_logger is not None else emulator.recorder
        if outbound is not None:
            bridge = MavlinkBridge(emulator.firmware, links, sysid=sysid, compid=1,
                                   home=args.home, loop_rate_hz=args.rate, logs=logs,
                                   outbound=lambda *_: outbound, signing=session, speedup=args.speedup)
            emulator.io = bridge
    except (EmulatorError, OSError, KeyboardInterrupt) as exc:
        if outbound is not None:
            outbound.close()  # stops the send process and closes the links
        for link in links:
            link.close()
        if saver is not None:
            saver.close()
        if isinstance(exc, KeyboardInterrupt):  # Ctrl-C while starting: stop quietly, as a shell does
            return 130
        return fail("fcu", exc)

    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    speed = "max" if args.speedup is None else f"{args.speedup:g}"
    logger.info("running: plant %s, law %s, %g Hz, speedup %s, links %s", args.plant,
                emulator.firmware.law.label, args.rate, speed, ", ".join(_links(args)) or "none")
    from fcu.paramsaver import ParamSaver  # its imports are loaded by build already (see there)

    firmware = emulator.firmware
    param_saver = ParamSaver(args.params, on_disk) if args.params is not None else None
    status = 0
    try:
        hook = persist_hook(firmware, param_saver) if param_saver is not None else None
        stats = emulator.run(stop, on_tick=hook)
        logger.info("stopped after %d ticks, %d late, %d overruns",
                    stats.ticks, stats.late_ticks, stats.overruns)
    except EmulatorError as exc:
        status = fail("fcu", exc)
    finally:
        if flight_logger is not None:
            flight_logger.close()  # the log being written ends with the run
        if param_saver is not None:
            problem = param_saver.close(firmware.params)
            if problem is not None:
                sys.stderr.write(f"fcu: warning: {' '.join(problem.splitlines())}\n")
            logger.info("parameters: %d save(s), %d failed", param_saver.saves, param_saver.failures)
        if bridge is not None:
            bridge.close()  # sends what is queued, stops the send process, closes the links
        if saver is not None:
            saver.close()  # the signing state: a restart must not reopen a replay window
    return status


def persist_hook(firmware: Firmware, saver: ParamSaver) -> Callable[[], None]:
    """The per-tick hook that hands changed parameters to ``saver`` and its reports to the firmware.

    The values in force are immutable and replaced by every change, so a new object is a
    change: the tick costs an identity test and an attribute read, and the saving itself
    runs on the saver's thread (:mod:`fcu.paramsaver`). The saver's warnings become
    firmware events (STATUSTEXT) here, on the loop's thread, the only one that touches
    the firmware.
    """
    last = firmware.params

    def persist() -> None:
        nonlocal last
        values = firmware.params
        if values is not last:
            last = values
            saver.submit(values)
        if saver.has_events:
            for event in saver.drain_events():
                firmware.report(event.severity, event.text)
    return persist


def _discard(starting: Future[Outbound]) -> None:
    """Stop an outbound whose start is no longer wanted; the error being raised is the one to report."""
    try:
        starting.result().close()
    except Exception:  # reported, it would hide the error that made it unwanted
        logger.debug("closing the unwanted outbound failed", exc_info=True)


def outbound_factory(send_process: bool, *, lockstep: bool,
                     tlog: Path | None = None) -> Callable[[tuple[Link, ...], int, int], Outbound]:
    """The ``outbound`` for :class:`~mavlink_bridge.bridge.MavlinkBridge` that ``fcu`` uses:
    the send process (waiting for it when it lags in lockstep, where nothing is paced),
    or this process if ``send_process`` is False or the child cannot start (logged).
    With ``tlog`` the outbound records every frame sent and received there
    (:mod:`mavlink_bridge.tlog`; ``OSError`` if it cannot be opened)."""

    def make(links: tuple[Link, ...], sysid: int, compid: int) -> Outbound:
        if send_process:
            try:
                return OffloadedOutbound(links, sysid, compid, block=lockstep, tlog=tlog)
            except EmulatorError as exc:
                logger.warning("%s: sending from the loop process", exc)
        return InlineOutbound(links, sysid, compid, tlog=tlog)
    return make


if __name__ == "__main__":
    raise SystemExit(main())
