#!/usr/bin/env python3
"""The SciPy baseline of `dioptra bench simulate`: a multi-plane retinal image
as a naive script computes it.

Per accommodation state, each plane's RGB layer (already on the common
angular grid) is convolved with a point-sampled, normalised disc of that
plane's blur diameter (scipy.signal.oaconvolve, mode "same", float32) and
the planes are summed. A blur under half a pixel is a copy.

    tools/scipy_reference.py IN_DIR OUT_DIR

IN_DIR (written by `dioptra bench simulate`): meta.json
{"width", "height", "planes": [file, ...], "blur_px": [[per plane] per state]}
and one raw little-endian float32 RGB file (height x width x 3) per plane.
OUT_DIR: state-<k>.f32 (the same layout) and timing.json {"state_ms": [...]},
the time of each state's convolutions and sum (reading and writing excluded).

numpy and scipy come from pip into .venv-scipy/ at the repository root
(ignored by git), made on first use; the script re-runs itself there.
"""

import json
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VENV = os.path.join(ROOT, ".venv-scipy")


def ensure_venv():
    py = os.path.join(VENV, "bin", "python")
    if os.path.realpath(sys.prefix) == os.path.realpath(VENV):
        return
    if not os.path.exists(os.path.join(VENV, ".ready")):
        subprocess.check_call([sys.executable, "-m", "venv", VENV])
        subprocess.check_call(
            [py, "-m", "pip", "install", "--quiet", "numpy", "scipy"],
            stdout=sys.stderr,
        )
        open(os.path.join(VENV, ".ready"), "w").close()
    os.execv(py, [py, os.path.abspath(__file__)] + sys.argv[1:])


def disc(diameter):
    r = 0.5 * diameter
    k = int(r + 0.5)
    y, x = np.mgrid[-k : k + 1, -k : k + 1]
    d = (x * x + y * y <= r * r).astype(np.float32)
    return d / d.sum()


def main():
    if len(sys.argv) != 3:
        sys.exit("usage: scipy_reference.py IN_DIR OUT_DIR")
    src, dst = sys.argv[1], sys.argv[2]
    meta = json.load(open(os.path.join(src, "meta.json")))
    w, h = meta["width"], meta["height"]
    layers = [
        np.fromfile(os.path.join(src, f), dtype="<f4").reshape(h, w, 3)
        for f in meta["planes"]
    ]
    os.makedirs(dst, exist_ok=True)
    state_ms = []
    for k, blurs in enumerate(meta["blur_px"]):
        t0 = time.perf_counter()
        out = np.zeros((h, w, 3), dtype=np.float32)
        for layer, b in zip(layers, blurs):
            if b < 0.5:
                out += layer
                continue
            kern = disc(b)
            for c in range(3):
                out[:, :, c] += signal.oaconvolve(layer[:, :, c], kern, mode="same")
        state_ms.append((time.perf_counter() - t0) * 1e3)
        out.astype("<f4").tofile(os.path.join(dst, "state-%d.f32" % k))
    json.dump({"state_ms": state_ms, "numpy": np.__version__, "scipy": scipy.__version__},
              open(os.path.join(dst, "timing.json"), "w"))


if __name__ == "__main__":
    ensure_venv()
    import numpy as np
    import scipy
    from scipy import signal

    main()
