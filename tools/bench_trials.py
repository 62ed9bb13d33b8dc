#!/usr/bin/env python3
"""The trial-switch and set cost of BENCHMARKS.md ("Trial switch cost"):
sessions of `dioptra run --control -` under a Weston already running
(WAYLAND_DISPLAY), each of 40 trials in a cycle of four: the grating set to
2.0 D and contrast 0.5 then shown, set to 3.0 D and contrast 1 then shown
again (a set with no switch), fronto shown, the default scene shown; each
shown for 6 refreshes with 4 blank between, after 40 blank. Every onset and
offset event carries the compositor's refresh count and the refresh it was
planned for; a frame on its target has them equal.

    tools/bench_trials.py BINARY CALIBRATION SESSIONS OUT_DIR
"""

import json
import os
import subprocess
import sys
from collections import Counter

CYCLE = [("g", (2.0, 0.5)), ("g", (3.0, 1.0)), ("f", None), ("d", None)]


def script():
    lines = [
        {"cmd": "load", "stimulus": "g", "scene": "builtin:grating?cpd=4&diopters=2.2"},
        {"cmd": "load", "stimulus": "f", "scene": "builtin:fronto"},
        {"cmd": "load", "stimulus": "d", "scene": "builtin:default"},
        {"cmd": "blank", "refreshes": 40},
    ]
    kinds = []
    previous = None
    for t in range(40):
        stim, values = CYCLE[t % len(CYCLE)]
        lines.append({"cmd": "trial_start", "trial": "t%02d" % t})
        if values:
            lines.append({"cmd": "set", "stimulus": stim, "diopters": values[0], "contrast": values[1]})
        lines.append({"cmd": "show", "stimulus": stim, "refreshes": 6})
        lines.append({"cmd": "blank", "refreshes": 4})
        lines.append({"cmd": "trial_end"})
        switch = stim != previous
        kinds.append({(True, False): "switch", (False, True): "set, same stimulus",
                      (True, True): "switch and set"}[(switch, values is not None)])
        previous = stim
    lines.append({"cmd": "quit"})
    return "".join(json.dumps(x) + "\n" for x in lines), kinds


def main():
    binary, cal, sessions, out = sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4]
    os.makedirs(out, exist_ok=True)
    text, kinds = script()
    onsets = {k: Counter() for k in set(kinds)}
    offsets = Counter()
    lengths = Counter()
    runs = []
    for s in range(sessions):
        stats = os.path.join(out, "trials-%d.json" % s)
        p = subprocess.run([binary, "run", "--control", "-", "--skip-sync-test", "--calibration", cal,
                            "--stats", stats], input=text, capture_output=True, text=True, timeout=600)
        if p.returncode != 0:
            sys.exit("session %d failed: %s" % (s, p.stderr.strip().splitlines()[-1:]))
        events = [json.loads(l) for l in p.stdout.splitlines() if l.strip()]
        on = [e for e in events if e["event"] == "onset"]
        off = [e for e in events if e["event"] == "offset"]
        assert len(on) == len(off) == len(kinds), (len(on), len(off))
        for k, a, b in zip(kinds, on, off):
            onsets[k][a["refresh"] - a["target_refresh"]] += 1
            offsets[b["refresh"] - b["target_refresh"]] += 1
            lengths[b["refreshes"]] += 1
        st = json.load(open(stats))
        builds = [round(e["build_ms"]) for e in events if e["event"] == "loaded"]
        runs.append((st["frames"], st["missed_frames"], st["missed_by_render"], builds))
    total = sessions * len(kinds)
    print("| edge | shown | on its target | late (refreshes: count) | early |")
    print("|---|---|---|---|---|")

    def row(name, c):
        n = sum(c.values())
        late = ", ".join("%d: %d" % (k, v) for k, v in sorted(c.items()) if k > 0) or "none"
        early = sum(v for k, v in c.items() if k < 0)
        print("| %s | %d | %d | %s | %d |" % (name, n, c[0], late, early))

    for k in ["switch", "set, same stimulus", "switch and set"]:
        row("onset after a " + k, onsets[k])
    row("offset (to blank)", offsets)
    print()
    print("stimuli shown for exactly 6 refreshes: %d of %d (%s)" % (
        lengths[6], total, ", ".join("%d: %d" % kv for kv in sorted(lengths.items()) if kv[0] != 6)))
    for i, (frames, missed, by_rendering, builds) in enumerate(runs):
        print("session %d: %s frames, %s refreshes missed (%s by rendering), build ms %s" % (
            i, frames, missed, by_rendering, builds))


if __name__ == "__main__":
    main()
