#!/usr/bin/env python3
"""A two-interval depth judgement at three distances, on a Dioptra display.

Each trial shows a grating at a reference distance and one 0.2 D nearer or
farther, in random order, each for --refreshes refreshes with a blank
between; the observer presses 1 or 2 for the interval that looked nearer
(or lets --timeout-ms pass). The grating is loaded once and moved between
intervals with `set` (its angular size, and so its cycles per degree, stay
the same). One CSV row per trial: the distances, the order, the key,
whether it was right, the response time from the second interval's offset,
and each interval's length and distance, all from the display's own events.

    python3 examples/depth_judgement.py --out responses.csv -- --calibration my-display.toml
"""

import argparse
import csv
import os
import random
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "python"))
from dioptra_client import Dioptra  # noqa: E402

REFERENCES_D = [2.0, 2.5, 3.0]
STEP_D = 0.2


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--dioptra", default="dioptra", help="the dioptra binary")
    p.add_argument("--out", required=True, help="responses CSV")
    p.add_argument("--trials-per-distance", type=int, default=4)
    p.add_argument("--refreshes", type=int, default=20, help="each interval's length")
    p.add_argument("--timeout-ms", type=float, default=3000)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("run_args", nargs="*", help="after --: arguments for dioptra run")
    a = p.parse_args()
    rng = random.Random(a.seed)

    trials = []
    for ref in REFERENCES_D:
        for _ in range(a.trials_per_distance):
            test = ref + rng.choice([-STEP_D, STEP_D])
            trials.append((ref, round(test, 3), rng.choice([1, 2])))
    rng.shuffle(trials)

    with Dioptra(a.run_args, binary=a.dioptra) as d, open(a.out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["trial", "reference_d", "test_d", "test_interval", "key",
                    "nearer_interval", "correct", "rt_ms", "interval_refreshes",
                    "interval_diopters"])
        # One grating, moved in place between intervals: no stimulus is
        # built during the experiment.
        d.load("g", "builtin:grating?cpd=4&diopters=%g" % REFERENCES_D[0])
        d.blank(20)  # settle before the first trial
        for i, (ref, test, test_interval) in enumerate(trials):
            tid = "t%02d" % i
            first, second = (test, ref) if test_interval == 1 else (ref, test)
            d.trial_start(tid)
            d.set("g", diopters=first)
            d.show("g", a.refreshes)
            d.blank(10)
            d.set("g", diopters=second)
            d.show("g", a.refreshes)
            d.wait_key(a.timeout_ms)
            d.trial_end()
            ev = d.until_trial_end(tid)
            offsets = [e for e in ev if e["event"] == "offset" and e["trial"] == tid]
            sets = [e for e in ev if e["event"] == "set" and e["trial"] == tid]
            keys = [e for e in ev if e["event"] == "key" and e["trial"] == tid]
            key = keys[0]["key"] if keys else ""
            nearer = {"1": 1, "2": 2}.get(key)
            truly_nearer = 1 if first > second else 2  # more diopters: nearer
            rt = ""
            if keys and offsets:
                rt = "%.1f" % ((keys[0]["time_monotonic_ns"] - offsets[-1]["onset_monotonic_ns"]) / 1e6)
            w.writerow([tid, ref, test, test_interval, key, nearer or "",
                        "" if nearer is None else int(nearer == truly_nearer), rt,
                        " ".join(str(e["refreshes"]) for e in offsets),
                        " ".join("%g" % e["diopters"] for e in sets)])
            f.flush()


if __name__ == "__main__":
    main()
