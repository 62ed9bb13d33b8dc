"""Run trials on a Dioptra display from Python (standard library only).

`Dioptra` starts `dioptra run --control -` (or connects to a run started with
`--control SOCKET`), sends it JSON-lines commands and reads its JSON-lines
events (README.md, "Running an experiment"). Commands after `load` queue up
on the display and run in order, each `show` for an exact number of
refreshes; events arrive as the compositor reports each frame shown, with
CLOCK_MONOTONIC nanosecond times (Python's `time.monotonic_ns()`).

    with Dioptra(["--calibration", "my-display.toml"]) as d:
        d.load("g", "builtin:grating?cpd=4&diopters=2.8")
        d.trial_start("t1")
        d.show("g", 30)
        d.set("g", diopters=2.2, contrast=0.5)   # in place, no reload
        d.show("g", 30)
        d.wait_key(2000)
        d.trial_end()
        events = d.until_trial_end("t1")   # onset, offset, key or timeout, ...
"""

import json
import queue
import socket
import subprocess
import threading

__all__ = ["Dioptra", "DioptraError"]


class DioptraError(RuntimeError):
    """An error event for a command of ours, or the display gone."""


class Dioptra:
    def __init__(self, args=(), binary="dioptra", socket_path=None, env=None, timeout_s=30.0):
        """Start `binary run --control - *args`, or, with `socket_path`,
        connect to a run already listening there (`--control PATH`)."""
        self.timeout_s = timeout_s
        self.events = []  # every event, in order of arrival
        self._queue = queue.Queue()
        self.proc = None
        if socket_path is None:
            self.proc = subprocess.Popen(
                [binary, "run", "--control", "-", *args],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                env=env,
                text=True,
                bufsize=1,
            )
            self._out, inp = self.proc.stdin, self.proc.stdout
        else:
            self._sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            self._sock.connect(socket_path)
            f = self._sock.makefile("rw", buffering=1, encoding="utf-8")
            self._out, inp = f, f
        threading.Thread(target=self._read, args=(inp,), daemon=True).start()

    def _read(self, inp):
        for line in inp:
            line = line.strip()
            if line:
                self._queue.put(json.loads(line))
        self._queue.put(None)

    def send(self, cmd, **fields):
        """One command (`cmd` and its fields) as a JSON line."""
        self._out.write(json.dumps({"cmd": cmd, **fields}) + "\n")
        self._out.flush()

    def next_event(self, timeout_s=None):
        """The next event, or None once the display has gone."""
        try:
            e = self._queue.get(timeout=timeout_s or self.timeout_s)
        except queue.Empty:
            raise DioptraError("no event within %.1f s" % (timeout_s or self.timeout_s))
        if e is not None:
            self.events.append(e)
        return e

    def wait_for(self, event, timeout_s=None, **match):
        """Events up to and including the first `event` whose fields match;
        an error event on the way raises DioptraError with its message."""
        seen = []
        while True:
            e = self.next_event(timeout_s)
            if e is None:
                raise DioptraError("the display ended while waiting for %r" % event)
            seen.append(e)
            if e.get("event") == "error":
                # A bad command, set or load of ours: the display went on
                # without it, so the experiment should not.
                raise DioptraError(e.get("message"))
            if e.get("event") == event and all(e.get(k) == v for k, v in match.items()):
                return seen

    # Commands.
    def load(self, stimulus, scene):
        """Build a stimulus off the frame loop; returns its `loaded` event."""
        self.send("load", stimulus=stimulus, scene=scene)
        return self.wait_for("loaded", stimulus=stimulus)[-1]

    def set(self, stimulus, object=None, diopters=None, contrast=None):
        """Change a loaded stimulus's object in place, from the frame the
        queue reaches this at: its distance in diopters (scaled about the
        head centre, so its angular size stays) and its Michelson contrast.
        A `set` event names the frame and refresh it was first shown in; a
        bad one is an error event naming its key."""
        fields = {"stimulus": stimulus}
        for k, v in (("object", object), ("diopters", diopters), ("contrast", contrast)):
            if v is not None:
                fields[k] = int(v) if k == "object" else float(v)
        self.send("set", **fields)

    def trial_start(self, trial):
        self.send("trial_start", trial=trial)

    def trial_end(self):
        self.send("trial_end")

    def show(self, stimulus, refreshes):
        self.send("show", stimulus=stimulus, refreshes=int(refreshes))

    def blank(self, refreshes):
        self.send("blank", refreshes=int(refreshes))

    def wait_key(self, timeout_ms):
        self.send("wait_key", timeout_ms=float(timeout_ms))

    def until_trial_end(self, trial, timeout_s=None):
        """The events of the queue up to `trial`'s end."""
        return self.wait_for("trial_end", timeout_s=timeout_s, trial=trial)

    def close(self):
        """Quit once everything queued is done; the run's exit status."""
        try:
            self.send("quit")
        except (BrokenPipeError, OSError):
            pass
        while self.next_event(self.timeout_s) is not None:
            pass
        if self.proc is not None:
            self.proc.stdin.close()
            return self.proc.wait(self.timeout_s)
        self._sock.close()
        return 0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
