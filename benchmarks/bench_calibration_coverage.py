"""Do the calibration's 95 % intervals cover the truth? Simulated trials with known parameters.

Each trial (fixed seed) draws 2–4 parameters from :data:`POOL` and their true values at random
(log-uniform within the ranges below, inside the physical bounds), a JONSWAP sea (Hs, Tp) and a
tow speed; towsim simulates it with a realistic IMU (0.02 m/s², 0.002 rad/s white noise at 20 Hz)
and the errors a sea trial's sensors make but no record reveals: an IMU mounting misalignment in
pitch (drawn from N(0, 0.25°), the noise model's stated value), depth-sensor offsets of the towed
body and the lead fish (N(0, 0.05 m)) and a load-cell calibration error (N(0, 2 %)). The towed
body's pitch is then estimated from that IMU by ``trialkit attitude`` (Kalman filter + RTS
smoother), as on a sea trial. :func:`trialkit.simulator.calibrate.calibrate` fits the drawn
parameters from the baseline configuration over a 120 s segment.

Counted per (trial, parameter): held (the identifiability analysis found the data cannot identify
it, or the fit left its profile open; no interval), fitted (an interval: identified to ±15 %, or
constrained but not identified, in which case it is held in FITTED.toml but its interval is
reported and counted here), covered (the 95 % interval contains the truth), and for a parameter
reported identified whether the fitted value is within 15 % of the truth.

    python benchmarks/bench_calibration_coverage.py [--trials 20] [--workers 2] [--out results.jsonl]

Pass: coverage ≥ 90 % of the fitted (trial, parameter) pairs, and every identified parameter
within 15 %.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

POOL: dict[str, tuple[float, float]] = {
    "vertical_cable.normal_drag": (0.85, 1.7),
    "wave_section.float_net_buoyancy": (1.6, 2.6),
    "wave_section.sinker_net_weight": (1.6, 2.1),
    "wave_section.bending_stiffness": (0.02, 0.3),
    "towed_body.moment_rate": (-0.075, -0.028),
    "towed_body.moment_slope": (-0.042, -0.019),
}
"""Parameters drawn and the range of their true values (log-uniform; the key's unit)."""

SEGMENT = "40:160"
DURATION_S = 160.0
SIGMA_ALIGNMENT_DEG = 0.25
SIGMA_DEPTH_M = 0.05
SIGMA_TENSION = 0.02


def draw(k: int) -> dict[str, Any]:
    """Trial ``k``'s parameters, truths and sea (seed 1000 + k)."""
    rng = np.random.default_rng(1000 + k)
    n = int(rng.integers(2, 5))
    names = sorted(rng.choice(list(POOL), size=n, replace=False).tolist())
    truth = {}
    for name in names:
        lo, hi = POOL[name]
        a, b = math.log(abs(lo)), math.log(abs(hi))
        v = math.exp(rng.uniform(min(a, b), max(a, b)))
        truth[name] = -v if lo < 0 else v
    return {"k": k, "names": names, "truth": truth, "hs": float(rng.uniform(0.6, 1.2)),
            "tp": float(rng.uniform(4.5, 7.0)), "speed": float(rng.uniform(0.6, 1.2)),
            "align_rad": math.radians(float(rng.normal(0.0, SIGMA_ALIGNMENT_DEG))),
            "depth_off": float(rng.normal(0.0, SIGMA_DEPTH_M)),
            "lead_off": float(rng.normal(0.0, SIGMA_DEPTH_M)),
            "tension_gain": float(1.0 + rng.normal(0.0, SIGMA_TENSION)), "seed": 20 + k}


def make_trial(spec: dict[str, Any], path: Path) -> Path:
    """Simulate the trial and write it (with its sensors' errors) as a Trial; estimate attitude."""
    import towsim

    from trialkit.attitude import attitude_from_trial
    from trialkit.store import TrialWriter

    sets = [f"tow.speed={spec['speed']}", "tow.heave_spectrum=jonswap", f"tow.hs={spec['hs']}",
            f"tow.tp={spec['tp']}", f"run.duration={DURATION_S}", "run.imu_rate=20",
            "run.output_rate=10", "imu.accel_noise=0.02", "imu.gyro_noise=0.002",
            f"run.seed={spec['seed']}"] + [f"{k}={v}" for k, v in spec["truth"].items()]
    res = towsim.simulate(towsim.load_config("baseline", sets))
    streams = {k: (dict(c), dict(u)) for k, (c, u) in res.streams.items()}
    imu, _ = streams["imu"]
    d = spec["align_rad"]  # the IMU sits pitched by d on the body: it reads the pitch θ + d
    fx, fz = np.asarray(imu["accel_x"]), np.asarray(imu["accel_z"])
    imu["accel_x"] = fx * math.cos(d) - fz * math.sin(d)
    imu["accel_z"] = fx * math.sin(d) + fz * math.cos(d)
    body, _ = streams["towed_body"]
    body["z"] = np.asarray(body["z"]) - spec["depth_off"]
    lead, _ = streams["lead_fish"]
    lead["z"] = np.asarray(lead["z"]) - spec["lead_off"]
    ten, _ = streams["tension"]
    ten["tow_tension"] = np.asarray(ten["tow_tension"]) * spec["tension_gain"]
    with TrialWriter(path) as w:
        sink = w.source("sim", None, "towsim")
        for name in ("tow_point", "imu", "towed_body", "lead_fish", "tension"):
            cols, units = streams[name]
            sink.append(name, {k: np.asarray(v) for k, v in cols.items()}, units)
    attitude_from_trial(path, "sim/imu", smooth=True)
    return path


def run_trial(spec: dict[str, Any], work: Path, workers: int | None) -> dict[str, Any]:
    """Simulate, calibrate, and score one trial."""
    from trialkit.simulator.calibrate import calibrate

    t0 = time.perf_counter()
    trial = make_trial(spec, work / f"trial{spec['k']}")
    t_sim = time.perf_counter() - t0
    res = calibrate(trial, SEGMENT, "baseline", params=spec["names"], workers=workers)
    out: dict[str, Any] = {**{k: v for k, v in spec.items() if k != "truth"},
                           "truth": spec["truth"], "wall_s": time.perf_counter() - t0,
                           "sim_s": t_sim, "runs": res.evaluations,
                           "chi2": res.chi2.to_dict() if res.chi2 else None, "pairs": []}
    for p in res.parameters:
        t = spec["truth"][p.name]
        out["pairs"].append({"name": p.name, "status": "fitted", "truth": t, "value": p.value,
                             "interval": p.interval, "ci95": list(p.ci95), "method": p.method,
                             "identifiable": p.identifiable,
                             "covered": bool(p.ci95[0] <= t <= p.ci95[1]),
                             "rel_error": abs(p.value / t - 1.0)})
    for h in res.held:
        t = spec["truth"][h.name]
        if h.ci95 is not None:  # constrained by the fit, not identified: held, with an interval
            assert h.fitted_value is not None
            out["pairs"].append({"name": h.name, "status": "constrained", "truth": t,
                                 "value": h.fitted_value, "interval": h.interval,
                                 "ci95": list(h.ci95), "method": "profile",
                                 "identifiable": False, "covered": bool(h.ci95[0] <= t <= h.ci95[1]),
                                 "rel_error": abs(h.fitted_value / t - 1.0)})
            continue
        out["pairs"].append({"name": h.name, "status": "held", "truth": t,
                             "value": h.value, "verdict": h.verdict, "reason": h.reason})
    return out


def table(results: list[dict[str, Any]]) -> tuple[str, bool]:
    """The coverage table (markdown) and whether the checks pass."""
    rows = []
    tot = {"pairs": 0, "held": 0, "fitted": 0, "covered": 0, "ident": 0, "within": 0}
    for name in POOL:
        pr = [p for r in results for p in r["pairs"] if p["name"] == name]
        if not pr:
            continue
        fitted = [p for p in pr if p["status"] in ("fitted", "constrained")]
        cov = sum(p["covered"] for p in fitted)
        ident = [p for p in fitted if p["identifiable"]]
        within = sum(p["rel_error"] <= 0.15 for p in ident)
        worst = max((p["rel_error"] for p in ident), default=math.nan)
        held = len(pr) - len(fitted)
        rows.append(f"| `{name}` | {len(pr)} | {held} | {len(fitted)} | {cov}/{len(fitted)} "
                    f"({100 * cov / max(len(fitted), 1):.0f} %) | {within}/{len(ident)} | "
                    f"{100 * worst:.1f} % |")
        for k, v in (("pairs", len(pr)), ("held", held), ("fitted", len(fitted)), ("covered", cov),
                     ("ident", len(ident)), ("within", within)):
            tot[k] += v
    cover = tot["covered"] / max(tot["fitted"], 1)
    ok = cover >= 0.90 and tot["within"] == tot["ident"]
    head = ("| parameter | pairs | held | fitted | 95 % interval covers the truth | identified "
            "within 15 % | largest error (identified) |\n|---|---|---|---|---|---|---|")
    rows.append(f"| **all** | {tot['pairs']} | {tot['held']} | {tot['fitted']} | "
                f"**{tot['covered']}/{tot['fitted']} ({100 * cover:.0f} %)** | "
                f"{tot['within']}/{tot['ident']} | |")
    return head + "\n" + "\n".join(rows), ok


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--first", type=int, default=0, help="first trial index (seed 1000 + k)")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--out", type=Path, default=None, help="append each trial's result (JSONL)")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="bench_coverage_"))
    results = []
    t_all = time.perf_counter()
    for k in range(args.first, args.first + args.trials):
        spec = draw(k)
        r = run_trial(spec, work, args.workers)
        results.append(r)
        if args.out is not None:
            with args.out.open("a", encoding="utf-8") as f:
                f.write(json.dumps(r) + "\n")
        line = ", ".join(
            f"{p['name'].split('.')[-1]} {p['truth']:.4g}→"
            + (f"{p['value']:.4g} {p['interval']} {'✓' if p['covered'] else '✗'}"
               + ("" if p["status"] == "fitted" else " (constrained, held)")
               if p["status"] in ("fitted", "constrained") else "held")
            for p in r["pairs"])
        chi = r["chi2"]
        print(f"trial {k:2d} ({r['wall_s']:5.1f} s, {r['runs']} runs, χ²/ν "
              f"{chi['total'] / chi['dof'] if chi else math.nan:.2f}): {line}", flush=True)
    text, ok = table(results)
    print(f"\n{len(results)} trials in {time.perf_counter() - t_all:.0f} s\n")
    print(text)
    print(f"\n{'PASS' if ok else 'FAIL'}: coverage ≥ 90 % and every identified parameter within 15 %")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
