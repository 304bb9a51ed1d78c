"""A lateral kick into the flange: the README's table (Known behaviour) for the rigid and the Hertz contact.

Smooth track, 200 km/h, a lateral bump of both rails (½ a (1 − cos), over 10 m from x = 20 m) drives ws1.R
into its flange. Per model and step, for ws1.R: the largest 2 m sliding mean of Y and of Y/Q (EN 14363's
processing, as the assessment does), the raw peak Y, the step-to-step chatter of Q (RMS of Q's second
difference / 4 over 0.45–0.60 s), the largest lateral excursion of ws1, and the count of step-to-step
alternations of Q by more than the static wheel load (simulator.contact_chatter). Every case runs in its
own process, two at a time.

Run: python docs/checks/flange_kick.py [--depth 0.008] [--cases "hertz:5e-5 constraint:2e-3 …"]
"""
import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

CASE = r"""
import json, sys, warnings
import numpy as np
from vehicle_track_fmu import load_scenario, simulate
from vehicle_track_fmu.simulator import contact_chatter
depth, model, dt = float(sys.argv[1]), sys.argv[2], float(sys.argv[3])
kick = f'irregularity.defects=[{{kind="lateral-bump", x=20.0, length=10.0, depth={depth}, rail="both"}}]'
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    r = simulate(load_scenario("smooth", [kick, "distance_m=45", f'contact_model="{model}"', f"dt={dt}",
                                          f"output_interval={dt}"]))
t, Q, Y = r["time"], r["ws1.R.Q"], r["ws1.R.Y"]
n2 = max(1, int(round(2.0 / (200 / 3.6) / dt)))                  # 2 m at 200 km/h, in samples
mean2 = lambda x: np.convolve(x, np.ones(n2) / n2, mode="same")
window = (t[1:-1] > 0.45) & (t[1:-1] < 0.60)
chatter = np.sqrt(np.mean(((Q[2:] - 2 * Q[1:-1] + Q[:-2])[window] / 4) ** 2))
alternations = contact_chatter(r, 62e3).get("ws1.R", (0,))[0]
print(json.dumps({"Y2m": float(mean2(Y).max()), "YQ2m": float(np.max(mean2(Y) / np.maximum(mean2(Q), 1.0))),
                  "peakY": float(Y.max()), "chatter": float(chatter), "excursion": float(np.abs(r["ws1.y_rel"]).max()),
                  "alternations": int(alternations)}))
"""


def run(depth, case):
    model, dt = case.split(":")
    out = subprocess.run([sys.executable, "-c", CASE, str(depth), model, dt], capture_output=True, text=True)
    if out.returncode:
        return case, {"error": out.stderr.strip().splitlines()[-1]}
    return case, json.loads(out.stdout)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--depth", type=float, default=0.008, help="bump amplitude [m] (README: 0.008 and 0.012)")
    ap.add_argument("--cases", default="hertz:2.5e-5 hertz:5e-5 hertz:1e-4 constraint:2.5e-4 constraint:5e-4 "
                                       "constraint:1e-3 constraint:2e-3")
    args = ap.parse_args()
    with ThreadPoolExecutor(2) as pool:
        results = list(pool.map(lambda c: run(args.depth, c), args.cases.split()))
    print(f"lateral kick {args.depth * 1e3:g} mm, ws1.R")
    print(f"{'case':18s} {'(Y)2m kN':>9s} {'(Y/Q)2m':>8s} {'peak Y kN':>10s} {'chatter kN':>11s} "
          f"{'excursion mm':>13s} {'alternations':>13s}")
    for case, r in results:
        if "error" in r:
            print(f"{case:18s} {r['error']}")
            continue
        print(f"{case:18s} {r['Y2m'] / 1e3:9.1f} {r['YQ2m']:8.3f} {r['peakY'] / 1e3:10.1f} {r['chatter'] / 1e3:11.1f} "
              f"{r['excursion'] * 1e3:13.2f} {r['alternations']:13d}")


if __name__ == "__main__":
    main()
