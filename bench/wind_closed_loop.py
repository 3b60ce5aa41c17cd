"""The demo mission in wind, closed loop: planned with the true wind, and with an estimate off it.

Each case is one ``bcbs-demo`` run (sim_clock, three sim_uav, three follower and the
planner, each its own process over DDS; case 1 with the mid-flight swap of uav2's and
uav3's goals): the simulators fly in ``--wind`` (their truth), the planner plans with
``--wind`` plus the case's estimate error, and the followers compute their feedforward
with the wind each plan carries. Printed per case, from the demo's summary (odometry
against the plans): T of both plans, arrival spread at t0 + T, largest miss of a goal,
minimum pairwise separation, worst tracking error, and the demo's verdict.

    python bench/wind_closed_loop.py [--wind 0,-8,0] [--errors 0,3,0 3,0,0] [--docs]
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import docs_page  # noqa: E402  (bench/ is on sys.path when run as a script)
from bcbs_ros.demo import wind_arg  # noqa: E402

DOCS_PAGE = "docs/bench/wind_closed_loop.md"
#: Wall seconds one demo run may take (a loaded machine: the flight is about a minute at x5).
RUN_TIMEOUT_S = 900.0


def _text(v) -> str:
    return ",".join(f"{x:g}" for x in v)


def fly(wind, error, speedup: float, domain_id: int, out: pathlib.Path) -> dict:
    """One demo run; its summary (``demo_summary.json``) with ``rc``, the exit status."""
    cmd = [sys.executable, "-m", "bcbs_ros.demo", "--out", str(out), "--speedup", f"{speedup:g}",
           "--domain-id", str(domain_id), f"--wind={_text(wind)}", f"--wind-error={_text(error)}"]
    proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=RUN_TIMEOUT_S)
    summary_path = out / "demo_summary.json"
    if not summary_path.exists():
        return {"rc": proc.returncode, "verdict": "no summary", "output": proc.stdout[-2000:]}
    return {"rc": proc.returncode, **json.loads(summary_path.read_text())}


def _row(label: str, estimate, s: dict) -> str:
    if "arrival_spread_s" not in s:
        return f"| {label} | {_text(estimate)} | - | - | - | - | - | {s.get('verdict', s.get('reason', 'stopped'))} |"
    return (f"| {label} | {_text(estimate)} | {', '.join(f'{t:.1f}' for t in s['T_s'])} | "
            f"{s['arrival_spread_s']:.3f} | {max(s['arrival_miss_m'].values()):.2f} | {s['min_separation_m']:.1f} | "
            f"{s['worst_tracking_error_m']:.2f} | {'PASS' if s['rc'] == 0 else 'FAIL'} |")


def run(args):
    cases = [("still air, planned for still air", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))] if args.still_air else []
    cases.append((f"wind {_text(args.wind)} m/s, planned with it", args.wind, (0.0, 0.0, 0.0)))
    cases += [(f"wind {_text(args.wind)} m/s, estimate off by {_text(e)} m/s", args.wind, e) for e in args.errors]
    print(f"The demo mission (case 1, uav2 and uav3 swap goals {60:g} s into the first plan) at speed-up "
          f"{args.speedup:g}; followers at the demo's 5 Hz, simulators at 10 Hz (bcbs_ros/fleet_layout.py). "
          "Separation required "
          "E_d = 300 m (the demo's check: 290 m). Columns: the planner's wind estimate (m/s), T of both plans "
          "(s), arrival spread at t0 + T (s), largest miss of a goal (m), minimum pairwise separation from "
          "odometry (m), worst tracking error (m), and the demo's verdict.\n")
    print("| case | estimate | T (s) | arrival spread (s) | miss (m) | min separation (m) | tracking (m) | verdict |")
    print("|---|---|---|---|---|---|---|---|")
    details = []
    with tempfile.TemporaryDirectory(prefix="bcbs_wind_") as tmp:
        for k, (label, wind, error) in enumerate(cases):
            s = fly(wind, error, args.speedup, args.domain_id + k, pathlib.Path(tmp) / f"case{k}")
            estimate = tuple(w + e for w, e in zip(wind, error))
            print(_row(label, estimate, s), flush=True)
            if "tracking_error_m" in s:
                per_uav = ", ".join(f"{u} {e:.2f} m" for u, e in s["tracking_error_m"].items())
                solves = ", ".join(f"{t:.0f}" for t in s["solve_time_ms"])
                details.append(f"- {label}: tracking per UAV {per_uav}; solve times {solves} ms")
    print()
    print("\n".join(details))
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--wind", type=wind_arg, default=(0.0, -8.0, 0.0), help="the true wind, WX,WY,WZ m/s")
    ap.add_argument("--errors", type=wind_arg, nargs="*", default=[(0.0, 3.0, 0.0), (3.0, 0.0, 0.0)],
                    help="errors of the planner's estimate, one case each, WX,WY,WZ m/s")
    ap.add_argument("--speedup", type=float, default=5.0, help="sim seconds per wall second (the demo's default 5)")
    # 215-232: the upper block of domain ids, outside the 1-101 the ROS tests lock (a test's
    # fleet and a case's in one domain would fly each other's plans).
    ap.add_argument("--domain-id", type=int, default=215, help="ROS_DOMAIN_ID of the first case (+1 per case)")
    ap.add_argument("--no-still-air", dest="still_air", action="store_false", help="skip the still-air baseline")
    return docs_page.parse_and_run(ap, run, page=DOCS_PAGE, title="The demo mission in wind, closed loop",
                                   script=__file__, argv=argv, extras=("rclpy",))


if __name__ == "__main__":
    raise SystemExit(main())
