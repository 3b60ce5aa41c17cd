"""Fault report: every fault scenario run several times, one table.

Each mission is paper case 1 flown closed loop (3 sim_uav, 3 followers, the planner,
sim_clock, every node its own process) inside a fresh network namespace with Fast DDS on
UDP only, by ``test/faults/fault_mission.py``; runs are seeded (seed k > 0 perturbs the
start states: N(0, 100 m) horizontally, N(0, 30 m) up, N(0, 5 deg) heading, U(-2, 2) m/s
speed, ``np.random.default_rng(k)``). Scenarios:

- ``loss20``: 20 % of all UDP datagrams dropped (nftables ``numgen random``), whole flight.
- ``cut10``: at t = 60 s into the first plan uav2 and uav3 swap goals; the planner's links
  are cut (every datagram to or from its sockets dropped) for 10 s from the moment the
  trigger is sent; the plan epoch is 20 s after the trigger.
- ``cut12_late``: the same with a 12 s cut and the epoch 8 s after the trigger, so it
  passes during the cut (a solve under load can take seconds): the follower's
  late-plan policy decides.
- ``probe``: the loss reaches DDS: a best-effort topic under 0, 20 and 30 % rules.
- ``storm`` (no namespace): 50 valid and 50 malformed triggers within 1 s, then 1000 more,
  against a running planner: answers, heartbeat gaps and memory.

Columns: runs; safe arrivals (no error, every node alive, every setpoint on a verified
plan, separation from odometry >= E_d - 10 m, every UAV within 10 m of its plan's end
point and within 1 s of its end time); minimum separation (m, from odometry, over all
runs); worst tracking error (m, commanded vs flown, over all runs); plans refused / lost
(refusals logged by the followers / plans the planner published that a follower neither
took nor refused); and how long after its epoch the last follower took its first plan
over (a plan delayed by the lossy link: the follower holds straight flight until then and
takes it over at once, so the worst tracking error is that late takeover's jump).

Needs root (``ip netns``, nftables). Run from the repository root with the venv active:

    python bench/fault_report.py [--runs 20] [--cut-runs 5] [--json results.json]
        [--scenarios loss20,cut10,cut12_late] [--planner-param rejoin_on_refusal=true]
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
FAULTS = ROOT / "test" / "faults"
sys.path.insert(0, str(FAULTS))

from netns import UDP_ONLY_ENV, NetNamespace, unavailable_reason  # noqa: E402

import docs_page  # noqa: E402  (bench/ is on sys.path when run as a script)

DOCS_PAGE = "docs/bench/faults.md"

DRIVER = FAULTS / "fault_mission.py"
SEPARATION_MARGIN_M = 10.0
ON_PLAN_TOLERANCE_M = 1e-6


def _env(log_root: pathlib.Path) -> dict:
    env = dict(os.environ)
    prefix = env.get("AMENT_PREFIX_PATH", "")
    if sys.prefix not in prefix.split(os.pathsep):
        env["AMENT_PREFIX_PATH"] = os.pathsep.join(p for p in (sys.prefix, prefix) if p)
    # A private namespace per run: the domain id cannot collide with anything outside.
    env.update({"ROS_DOMAIN_ID": "42", "ROS_LOG_DIR": str(log_root / "roslog"), "PYTHONUNBUFFERED": "1"})
    env.pop("ROS_LOCALHOST_ONLY", None)
    return env


def run_driver(args, env, work: pathlib.Path, name: str, netns=True, timeout=900.0) -> dict:
    out = work / f"{name}.json"
    cmd = [sys.executable, str(DRIVER), *args, "--out", str(out)]
    if args[0] != "loss-probe":
        cmd += ["--log-dir", str(work / f"{name}_logs")]
    with open(work / f"{name}.log", "w") as log:
        if netns:
            with NetNamespace.create("bcbsrep") as ns:
                code = _wait(subprocess.Popen(ns.prefix + cmd, env={**env, **UDP_ONLY_ENV}, stdout=log,
                                              stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL), timeout)
        else:
            env = {**env, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
            code = _wait(subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT,
                                          stdin=subprocess.DEVNULL), timeout)
    if not out.exists():
        return {"error": f"driver exited {code} without a result (see {work / (name + '.log')})"}
    return json.loads(out.read_text())


def _wait(popen, timeout):
    try:
        return popen.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        for sig in (signal.SIGINT, signal.SIGTERM):
            popen.send_signal(sig)
            try:
                return popen.wait(timeout=30.0)
            except subprocess.TimeoutExpired:
                continue
        return None


def safe(r: dict) -> bool:
    try:
        return (r["error"] is None and all(r["alive"].values()) and r["off_plan_m"] < ON_PLAN_TOLERANCE_M
                and r["min_separation_m"] >= r["separation_m"] - SEPARATION_MARGIN_M
                and max(r["miss_m"]) < 10.0 and max(abs(x) for x in r["arrival_late_s"]) < 1.0)
    except (KeyError, TypeError, ValueError):
        return False


def refused_lost(r: dict):
    published = r.get("planner", {}).get("published", 0)
    followers = r.get("followers", {})
    refused = sum(c["refused"] for c in followers.values())
    lost = sum(max(0, published - c["accepted"] - c["refused"]) for c in followers.values())
    return refused, lost


SCENARIOS = {
    "loss20": ["mission", "--loss", "20"],
    "cut10": ["mission", "--cut-s", "10"],
    "cut12_late": ["mission", "--cut-s", "12", "--replan-delay-s", "8"],
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=20, help="seeded runs of loss20")
    ap.add_argument("--cut-runs", type=int, default=5, help="seeded runs of cut10 and of cut12_late")
    ap.add_argument("--scenarios", default="probe,loss20,cut10,cut12_late,storm")
    ap.add_argument("--probe-runs", type=int, default=3, help="loss probes per rule (0, 20, 30 %%)")
    ap.add_argument("--json", help="write every run's measurements here")
    ap.add_argument("--work", help="folder for logs (default: a new temporary one)")
    ap.add_argument("--from-json", help="print the report of a previous --json file, run nothing")
    ap.add_argument("--planner-param", action="append", default=[], metavar="NAME=JSON",
                    help="a planner parameter for every mission, e.g. rejoin_on_refusal=true (repeatable)")
    docs_page.add_docs_option(ap, DOCS_PAGE)
    args = ap.parse_args(argv)
    reason = None if args.from_json else unavailable_reason()
    if reason:
        print(f"fault_report: {reason}", file=sys.stderr)
        return 2
    with docs_page.record(args.docs, "Fault report", script=__file__, argv=argv, extras=("rclpy",)):
        return run(args)


def run(args) -> int:
    """Fly every scenario asked for (or read them from --from-json) and print the report."""
    if args.from_json:
        print_report(json.loads(pathlib.Path(args.from_json).read_text()))
        return 0
    work = pathlib.Path(args.work or tempfile.mkdtemp(prefix="bcbs_faults_"))
    work.mkdir(parents=True, exist_ok=True)
    env = _env(work)
    chosen = args.scenarios.split(",")
    results = {}
    t0 = time.monotonic()
    if "probe" in chosen:
        results["probe"] = [run_driver(["loss-probe", "--loss", str(p), "--count", "300"], env, work, f"probe_{p}")
                            for p in (0, 20, 30) for _ in range(args.probe_runs)]
    extra = [a for kv in args.planner_param for a in ("--planner-param", kv)]
    for name in [s for s in chosen if s in SCENARIOS]:
        runs = args.runs if name == "loss20" else args.cut_runs
        results[name] = []
        for seed in range(runs):
            r = run_driver(SCENARIOS[name] + ["--seed", str(seed)] + extra, env, work, f"{name}_{seed}")
            results[name].append(r)
            print(f"- [{time.monotonic() - t0:6.0f} s] {name} seed {seed}: {'safe' if safe(r) else 'NOT SAFE'}"
                  f" sep {r.get('min_separation_m', float('nan')):.1f} m,"
                  f" tracking {r.get('tracking_error_m', float('nan')):.2f} m, refused/lost {refused_lost(r)}"
                  f"{'' if r.get('error') is None else ', error: ' + str(r['error'])}", flush=True)
    if "storm" in chosen:
        results["storm"] = [run_driver(["storm"], env, work, "storm", netns=False)]
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(results, indent=1, default=float))
    print_report(results)
    print(f"\n(logs: {work})")
    return 0


def _late_takeover(r) -> float:
    late = r.get("first_plan_taken_over_s_after_epoch") or {}
    return max(late.values()) if late else float("nan")


def print_report(results: dict) -> None:
    """The table (markdown) and the probe and storm lines, from the runs' measurements."""
    print("\n| scenario | runs | safe arrivals | min separation (m) | worst tracking error (m) "
          "| plans refused / lost | latest first-plan takeover after its epoch (s) |")
    print("|---|---|---|---|---|---|---|")
    for name, runs in results.items():
        if name in ("storm", "probe"):
            continue
        seps = [r["min_separation_m"] for r in runs if "min_separation_m" in r]
        trk = [r["tracking_error_m"] for r in runs if "tracking_error_m" in r]
        rl = [refused_lost(r) for r in runs]
        print(f"| {name} | {len(runs)} | {sum(safe(r) for r in runs)} | "
              f"{min(seps) if seps else float('nan'):.1f} | {max(trk) if trk else float('nan'):.2f} | "
              f"{sum(a for a, _ in rl)} / {sum(b for _, b in rl)} | {max(_late_takeover(r) for r in runs):.1f} |")
    if results.get("probe"):
        print("\nloss probe (best-effort std_msgs/String, 300 samples at 100 Hz from the first one received):\n")
        for r in results["probe"]:
            if r.get("error"):
                print(f"- error {r['error']}")
                continue
            print(f"- rule {r['loss_percent']:3d} %: {r['received']} of {r['window']} arrived "
                  f"({100 * r['lost_share']:.1f} % lost), {r['dropped_datagrams']} datagrams dropped by the rule")
    for r in results.get("storm", []):
        if r.get("error"):
            print(f"\nstorm: error {r['error']}")
            continue
        print(f"\nstorm: {r['valid_sent']} valid + {r['malformed_sent']} malformed triggers in {r['storm_s']:.2f} s: "
              f"{r['answered']} answered ({r['events']}), plans for triggers {r['published_for']}, "
              f"last valid {r['last_valid_trigger']}; heartbeat max gap {r['heartbeat_max_gap_s']:.2f} s; "
              f"refusal latency median {r['refusal_latency_s']['median'] * 1e3:.1f} ms, "
              f"max {r['refusal_latency_s']['max'] * 1e3:.1f} ms; RSS {r['rss_before_mb']:.1f} -> "
              f"{r['rss_after_mb']:.1f} MB over {r['rss_triggers']} triggers ({r['rss_answered']} answered; "
              f"the planner received {r['triggers_received_by_planner']} of the {r['triggers_sent_total']} sent)")


if __name__ == "__main__":
    raise SystemExit(main())
