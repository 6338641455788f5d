"""Calibration speed: three parameters on a 200 s segment (issue 13: under 3 minutes on 2 cores;
the identifiability analysis alone under 10 s).

A RUN is simulated with known parameters (the baseline system, JONSWAP heave Hs 1 m, Tp 6 s, at
1 m/s, IMU at 20 Hz with 0.02 m/s² / 0.002 rad/s noise), then ``trialkit.simulator.calibrate``
(1) analyses identifiability only (``identify_parameters``: 2n + 1 runs, nothing fitted) and
(2) fits three parameters from the baseline start, with their profile intervals, on all local
cores. Printed: wall times, how the fit splits (identifiability, optimiser, intervals; waiting for
simulator runs and everything else), the number of runs, and the recovered values with their
intervals against the truth. ``--dask`` repeats both on a ``dask.distributed.LocalCluster`` and
checks that the results are the same. ``--channels`` prints instead which channels identify which
parameters at the baseline (the README's table): the identifiability of the default parameters on
a baseline RUN (its pitch from ``trialkit attitude`` on the noisy IMU) with every channel, with the
towed body's IMU alone, and with the IMU and the towed body's depth.

    python benchmarks/bench_calibrate.py [--workers N] [--dask] [--channels]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

import towsim

from trialkit.simulator.calibrate import calibrate, identify_parameters

TRUTH = ["run.duration=241", "tow.speed=1.0", "tow.heave_spectrum=jonswap", "tow.hs=1.0",
         "tow.tp=6.0", "imu.accel_noise=0.02", "imu.gyro_noise=0.002", "run.imu_rate=20",
         "run.output_rate=10", "run.seed=1", "vertical_cable.normal_drag=1.4",
         "wave_section.float_net_buoyancy=2.2", "towed_body.moment_rate=-0.055"]
PARAMS = ["vertical_cable.normal_drag", "wave_section.float_net_buoyancy", "towed_body.moment_rate"]
SEGMENT = "40:240"


def _summary(res: Any) -> dict[str, Any]:
    return {"values": res.fitted_values, "held": [h.name for h in res.held],
            "intervals": {p.name: p.interval for p in res.parameters}}


CHANNEL_SETS = {
    "IMU only (pitch and acceleration spectra, mean pitch)":
        "depth_mean=0,lead_depth_mean=0,tension_mean=0",
    "IMU + towed-body depth": "lead_depth_mean=0,tension_mean=0",
    "every channel (IMU, towed-body and lead-fish depth, tension)": None,
}


def channels(workers: int | None) -> int:
    """Identifiability of the default parameters at the baseline, per channel set."""
    from trialkit.attitude import attitude_from_trial
    from trialkit.simulator.calibrate import DEFAULT_PARAMETERS

    tmp = Path(tempfile.mkdtemp(prefix="bench_channels_"))
    base = ["run.duration=241", "tow.heave_spectrum=jonswap", "tow.hs=1.0", "tow.tp=6.0",
            "imu.accel_noise=0.02", "imu.gyro_noise=0.002", "run.imu_rate=20",
            "run.output_rate=10", "run.seed=3"]
    for speed in (0.55, 1.0):
        run = tmp / f"run{speed}"
        towsim.write_run(towsim.simulate(towsim.load_config("baseline", [*base,
                                                                         f"tow.speed={speed}"])),
                         run)
        attitude_from_trial(run, "sim/imu", smooth=True)
        for label, w in CHANNEL_SETS.items():
            t0 = time.perf_counter()
            res = identify_parameters(run, SEGMENT, "baseline", params=list(DEFAULT_PARAMETERS),
                                      weights=w, workers=workers)
            print(f"\n### baseline at {speed} m/s, {label} ({res.evaluations} runs, "
                  f"{time.perf_counter() - t0:.1f} s)\n")
            print("| parameter | verdict | 95 % (×/÷) | carried by |\n|---|---|---|---|")
            for p in res.identifiability["parameters"]:
                f = p["factor95"]
                info = ", ".join(f"{k} {100 * v:.0f} %" for k, v in
                                 sorted(p["information"].items(), key=lambda x: -x[1]) if v >= 0.05)
                print(f"| `{p['name']}` | {p['verdict']} | {'∞' if f is None else f'{f:.3g}'} | "
                      f"{info} |")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--dask", action="store_true", help="also on a dask LocalCluster")
    ap.add_argument("--channels", action="store_true",
                    help="which channels identify which parameters at the baseline")
    args = ap.parse_args()
    if args.channels:
        return channels(args.workers)
    tmp = Path(tempfile.mkdtemp(prefix="bench_calibrate_"))
    truth = towsim.load_config("baseline", TRUTH)
    t0 = time.perf_counter()
    towsim.write_run(towsim.simulate(truth), tmp / "run")
    print(f"truth RUN simulated and written in {time.perf_counter() - t0:.2f} s (241 s simulated)")
    t0 = time.perf_counter()
    ident = identify_parameters(tmp / "run", SEGMENT, "baseline", params=PARAMS,
                                workers=args.workers)
    t_id = time.perf_counter() - t0
    print(f"\nidentifiability only: {ident.evaluations} runs on {ident.engine}, {t_id:.1f} s "
          "(whole call)")
    print(ident.identifiability_text)
    t0 = time.perf_counter()
    res = calibrate(tmp / "run", SEGMENT, "baseline", params=PARAMS, workers=args.workers)
    res.write(tmp / "fitted.toml", overwrite=True)
    wall = time.perf_counter() - t0
    tm = res.timing
    n = res.evaluations
    print(f"\ncalibrate: {len(PARAMS)} parameters, 200 s segment, {n} simulator runs on "
          f"{res.engine}")
    print(f"  wall, whole call incl. writing         {wall:7.1f} s")
    print(f"  identifiability (2n+1 runs)            {tm['identify_s']:7.1f} s")
    print(f"  optimiser (scan, two passes)           {tm['fit_s']:7.1f} s")
    print(f"  intervals                              {tm['intervals_s']:7.1f} s")
    print(f"  waiting for simulator batches          {tm['simulation_s']:7.1f} s "
          f"({100 * tm['simulation_s'] / tm['total_s']:.0f} %)")
    print(f"  summed compute of the runs             {tm['simulation_compute_s']:7.1f} s "
          f"({tm['simulation_compute_s'] / max(n, 1):.2f} s per run: the 200 s segment and its "
          "spin-up)")
    print(f"\n{'parameter':34s} {'truth':>9s} {'fitted':>9s}  {'95 % interval':24s} method    "
          "verdict")
    for p in res.parameters:
        print(f"{p.name:34s} {truth[p.name]:9.4g} {p.value:9.4g}  {p.interval:24s} "
              f"{p.method:9s} {p.verdict}")
    for h in res.held:
        print(f"{h.name:34s} {truth[h.name]:9.4g} held ({h.verdict})")
    if res.chi2 is not None:
        print(res.chi2.text())
    ok = wall < 180.0 and t_id < 10.0
    if args.dask:
        from dask.distributed import LocalCluster

        with LocalCluster(n_workers=args.workers or 2, threads_per_worker=1, processes=True,
                          dashboard_address=None) as cluster:
            t0 = time.perf_counter()
            remote = calibrate(tmp / "run", SEGMENT, "baseline", params=PARAMS, engine="dask",
                               scheduler=cluster.scheduler_address)
            print(f"\non {remote.engine}: {time.perf_counter() - t0:.1f} s")
        same = _summary(remote) == _summary(res)
        print(f"same fitted values, held list and intervals as the local run: {same}")
        ok = ok and same
    print(f"\n{'PASS' if ok else 'FAIL'}: fit under 3 minutes ({wall:.0f} s), identifiability "
          f"under 10 s ({t_id:.1f} s)")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
