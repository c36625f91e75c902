"""Inject a failure into one airship from a MAVSDK ground station, and optionally take it back.

    python -m gcs_scripts.inject_fault --airship 2 radio off --for 20
    python -m gcs_scripts.inject_fault --airship 1 thruster off --instance 3
    python -m gcs_scripts.inject_fault --airship 1 thruster ok --instance 3
    python -m gcs_scripts.inject_fault --airship 3 rudder stuck --for 30

What fails (MAVSDK's failure plugin, MAV_CMD_INJECT_FAILURE, as PX4's SITL takes it):

    thruster   a thruster gives no thrust (--instance 1..4, 0 all)        off, ok
    elevator   the elevator's servo (stuck: holds its deflection)         off, stuck, ok
    rudder     the rudder's servo                                         off, stuck, ok
    link       the airship's MAVLink links to the ground                  off, ok
    radio      the airship's swarm radio: the swarm loses it              off, ok
    comms      both links                                                 off, ok

The airship refuses failures until its SYS_FAILURE_EN parameter is 1; ``--enable`` sets it first.
With ``--for S`` the script holds the failure S seconds of wall time, printing what the airship
says (its STATUSTEXTs) meanwhile, then clears it (type ok). Exit code 0 when every command was
accepted, 1 when one was refused (the reason is printed) or the airship did not answer.

This is a ground tool: it talks MAVLink through MAVSDK and imports nothing of the emulator.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import sys
import time

from mavsdk.asyncio import Configuration, Mavsdk
from mavsdk.asyncio.plugins.failure import FailureAsync, FailureError, FailureType, FailureUnit
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync
from mavsdk.component_type import ComponentType

API_BASE_PORT = 14540
AFTERWORD_S = 2.0  # the airship's STATUSTEXTs are relayed this long after the last command

# part -> (failure unit, instance it fixes, or None: --instance chooses)
PARTS = {
    "thruster": (FailureUnit.SYSTEM_MOTOR, None),
    "elevator": (FailureUnit.SYSTEM_SERVO, 1),
    "rudder": (FailureUnit.SYSTEM_SERVO, 2),
    "comms": (FailureUnit.SYSTEM_MAVLINK_SIGNAL, 0),
    "link": (FailureUnit.SYSTEM_MAVLINK_SIGNAL, 1),
    "radio": (FailureUnit.SYSTEM_MAVLINK_SIGNAL, 2),
}
KINDS = {"off": FailureType.OFF, "stuck": FailureType.STUCK, "ok": FailureType.OK}


def say(text: str) -> None:
    print(f"[gcs {time.strftime('%H:%M:%S')}] {text}", flush=True)


async def inject(failure: FailureAsync, part: str, kind: str, instance: int) -> bool:
    unit, fixed = PARTS[part]
    instance = fixed if fixed is not None else instance
    try:
        await failure.inject(unit, KINDS[kind], instance)
    except FailureError as e:
        say(f"{part} {kind} (instance {instance}) refused: {e}")
        return False
    say(f"{part} {kind} (instance {instance}): accepted")
    return True


async def relay_status(telemetry: TelemetryAsync, k: int) -> None:
    async for status in telemetry.subscribe_status_text():
        say(f"airship {k}: {status.text}")


async def run(args: argparse.Namespace) -> int:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    url = args.url or f"udpin://0.0.0.0:{args.base_port + args.airship - 1}"
    async with Mavsdk(config) as sdk:
        await sdk.add_any_connection(url)
        try:
            system = await sdk.first_autopilot(timeout_s=args.connect_timeout_s)
        except Exception as e:  # MAVSDK says why: no heartbeat in time
            say(f"airship {args.airship} at {url}: not connected ({e})")
            return 1
        if system is None:
            say(f"airship {args.airship}: no heartbeat at {url} within {args.connect_timeout_s:g} s; "
                f"is its autopilot running, and is this its API port?")  # fmt: skip
            return 2
        say(f"airship {args.airship}: connected on {url}")
        if args.enable:
            params = ParamAsync(system)
            if await params.get_param_float("SYS_FAILURE_EN") != 1.0:
                await params.set_param_float("SYS_FAILURE_EN", 1.0)
                say("SYS_FAILURE_EN set to 1")
        relay = asyncio.create_task(relay_status(TelemetryAsync(system), args.airship))
        try:
            failure = FailureAsync(system)
            if not await inject(failure, args.part, args.kind, args.instance):
                return 1
            if args.hold_s is not None and args.kind != "ok":
                say(f"holding the failure for {args.hold_s:g} s")
                await asyncio.sleep(args.hold_s)
                if not await inject(failure, args.part, "ok", args.instance):
                    return 1
            await asyncio.sleep(AFTERWORD_S)
            return 0
        finally:
            relay.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await relay


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m gcs_scripts.inject_fault",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=__doc__.split("\n\n", 2)[2].split("\n\nThis is a ground tool")[0],
    )
    parser.add_argument("part", choices=tuple(PARTS), help="what fails")
    parser.add_argument("kind", choices=tuple(KINDS), help="how (ok clears it)")
    parser.add_argument("--airship", type=int, default=1, help="its system id (API port 14540+k-1)")
    parser.add_argument("--instance", type=int, default=0, help="thruster 1..4, 0 all")
    parser.add_argument("--for", dest="hold_s", type=float, default=None, metavar="S",
                        help="clear the failure after S seconds")  # fmt: skip
    parser.add_argument("--enable", action="store_true", help="set SYS_FAILURE_EN to 1 first")
    parser.add_argument("--base-port", type=int, default=API_BASE_PORT)
    parser.add_argument("--url", default=None, help="a MAVSDK connection URL instead of the port")
    parser.add_argument("--connect-timeout-s", type=float, default=30.0)
    args = parser.parse_args(argv)
    if args.kind == "stuck" and args.part not in ("elevator", "rudder"):
        parser.error("only the elevator and the rudder can be stuck")
    if args.part == "thruster" and not 0 <= args.instance <= 4:
        parser.error("--instance: a thruster 1..4, or 0 for all")
    if args.hold_s is not None and args.hold_s < 0:
        parser.error("--for: seconds, >= 0")
    return asyncio.run(run(args))


if __name__ == "__main__":
    sys.exit(main())
