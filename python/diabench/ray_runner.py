"""Runs `diabench bench`'s worker commands as Ray tasks (`diabench bench --ray ADDRESS`).

The Rust driver (`harness/cli/src/ray.rs`) starts this module as
`python -m diabench.ray_runner --address ADDRESS [--cpus N]` and talks to it in JSON lines:

* stdin, one line per task as the campaign's queue starts it:
  ``{"op": "run", "id", "label", "binary", "leading_args", "build", "inputs": [PATH…],
  "args", "output", "marker", "timeout"}`` (the task runs ``binary leading_args… args…``:
  the `diabench` binary, or the interpreter with ``-m diabench`` when diabench is
  pip-installed; ``build`` is the file that names the build), each arg a list of pieces — ``{"text": S}``, ``{"input": K}`` (the K-th
  path of ``inputs``, a file or folder the command reads) or ``{"output": PATH}`` (the
  command's ``--out``, a file or folder it makes); or ``{"op": "cancel"}`` (a stop: every
  task not ended is cancelled and ends as failed). End of input: shut down when the
  running tasks have ended.
* stdout, events: ``ready`` (cluster size), then ``started``, ``progress``, ``retry``
  and ``ended`` of each task (by its ``id``).

No shared file system is assumed. Each input is packed once into Ray's object store; a
task unpacks what it reads into a private staging folder on its node, runs the
`diabench` binary there (cwd = that folder, so nothing can resolve against the driver's
files), and returns its output packed; this driver writes it to the output path
atomically as soon as it arrives, so results already finished survive a driver that dies
(``bench --resume`` then reuses them).

Failures (how `bench` words them is up to it: a failed child's exit status and stderr
come back as they are): a child running past its ``timeout`` seconds is killed and ends
the task with ``timeout`` (not retried); a child killed by a signal (the OOM killer, a node going away, ``kill -9``) is
retried, at most ``TRIES`` tries in all; a Ray worker process or node that dies is
retried by Ray the same way. A child that exits with an error is not retried: the same
inputs give the same error. Either ends the task as failed with the child's own message.

Every node needs the same `diabench` build at the same path (the binary and the venv it
was built with, or the same environment with the same diabench wheel); a node whose
build file differs from the driver's is refused, so results never mix builds. This file is run as ``__main__``, so Ray ships its functions by value: workers
need Ray and the standard library, not this package.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import os
import queue
import shutil
import signal
import subprocess
import sys
import tarfile
import tempfile
import threading
from typing import Any
import time
from pathlib import Path

TRIES = 3
"""Tries of a task whose process dies (the first one included)."""

PROGRESS_PREFIX = "diabench-progress "
"""The line a `bench` worker prints as it simulates (harness/scene-loop)."""

POLL_S = 0.5


_EVENTS = sys.stdout
"""Where events go: the original stdout (`main` points fd 1 at stderr, so that what Ray
itself prints there cannot be mistaken for an event)."""


def emit(event: str, **fields) -> None:
    print(json.dumps({"event": event, **fields}), file=_EVENTS, flush=True)


def fail(message: str) -> None:
    print(f"error: {message}", file=sys.stderr, flush=True)
    sys.exit(1)


# --- packing: a file or a folder as bytes ------------------------------------------


def pack(path: Path) -> bytes:
    """A tar of `path` (file or folder) under the name "x"."""
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w") as tar:
        tar.add(str(path), arcname="x")
    return buffer.getvalue()


def unpack(blob: bytes, target: Path) -> None:
    """Writes what `pack` packed at `target` (which must not exist)."""
    with tempfile.TemporaryDirectory(dir=target.parent, prefix=".unpack-") as tmp:
        with tarfile.open(fileobj=io.BytesIO(blob), mode="r") as tar:
            tar.extractall(tmp, filter="data")
        os.replace(Path(tmp) / "x", target)


def place(blob: bytes, target: Path) -> None:
    """Puts an output at `target` atomically, replacing a stale one (a half-written
    folder of an earlier, killed run)."""
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.ray-"))
    try:
        unpack(blob, staging / "x")
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)
        os.replace(staging / "x", target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def digest(path: str) -> str:
    hasher = hashlib.sha256()
    with open(path, "rb") as file:
        for block in iter(lambda: file.read(1 << 20), b""):
            hasher.update(block)
    return hasher.hexdigest()


# --- the task, on a worker node ----------------------------------------------------

_DIGESTS: dict = {}


def binary_digest(path: str) -> str:
    """The build file's sha256, once per worker process and file version."""
    stat = os.stat(path)
    key = (path, stat.st_size, stat.st_mtime_ns)
    if key not in _DIGESTS:
        _DIGESTS[key] = digest(path)
    return _DIGESTS[key]


def assemble(args: list, inputs: dict, output: Path) -> list:
    """The command line with every input and the output at their staged paths."""
    line = []
    for pieces in args:
        text = []
        for piece in pieces:
            if "text" in piece:
                text.append(piece["text"])
            elif "input" in piece:
                text.append(str(inputs[piece["input"]]))
            else:
                text.append(str(output))
        line.append("".join(text))
    return line


def run_task(index, task, binary, build, expected_digest, progress, *blobs):
    """Runs one worker command on this node; returns (True, packed output), or (False,
    a message), or (False, {"status", "stderr"}) of a child that failed (`bench` words
    that as it words a local worker's failure)."""
    import ray

    node = ray.get_runtime_context().get_node_id()[:8]
    host = os.uname().nodename
    where = f"{host}/{node}"
    for path in dict.fromkeys((binary, build)):
        if not os.path.isfile(path):
            return False, f"node {where} has no {path} (every node needs the same diabench build at the same path)"
    if binary_digest(build) != expected_digest:
        return False, f"node {where}: {build} is another diabench build than the driver's (rebuild or reinstall the same checkout on every node)"
    stage = Path(tempfile.mkdtemp(prefix="diabench-ray-"))
    try:
        inputs = {}
        for k, blob in enumerate(blobs):
            slot = stage / "in" / str(k)
            slot.mkdir(parents=True)
            name = Path(task["inputs"][k]).name or "input"
            unpack(blob, slot / name)
            inputs[k] = slot / name
        out_name = Path(task["output"]).name or "output"
        (stage / "out").mkdir()
        output = stage / "out" / out_name
        argv = assemble(task["args"], inputs, output)
        env = dict(os.environ, DIABENCH_CACHE="off", DIABENCH_PROGRESS="1")
        progress.started.remote(index, where)
        child = subprocess.Popen(
            [binary, *task.get("leading_args", []), *argv],
            cwd=stage,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            errors="replace",
        )
        started = time.monotonic()
        timed_out = threading.Event()

        def overdue():
            timed_out.set()
            child.kill()

        limit = float(task.get("timeout") or 0)
        timer = threading.Timer(min(limit, threading.TIMEOUT_MAX), overdue)
        timer.daemon = True
        if limit > 0:
            timer.start()
        try:
            kept = []
            last_report = 0.0
            for line in child.stderr:
                if line.startswith(PROGRESS_PREFIX):
                    now = time.monotonic()
                    if now - last_report >= POLL_S:
                        last_report = now
                        try:
                            seconds = float(line[len(PROGRESS_PREFIX) :])
                        except ValueError:
                            continue
                        progress.advanced.remote(index, seconds)
                else:
                    kept.append(line)
        except BaseException:
            # A cancelled task (`bench` stopped) must not leave its worker behind.
            child.kill()
            child.wait()
            raise
        code = child.wait()
        timer.cancel()
        if timed_out.is_set():
            return False, {"timeout": time.monotonic() - started}
        if code < 0:
            why = f"killed by {signal.Signals(-code).name} on {where}"
            progress.died.remote(index, why)
            raise ChildProcessError(why)
        marker = output / task["marker"] if task["marker"] else output
        if code != 0 or not marker.exists():
            return False, {"status": code, "stderr": "".join(kept)}
        return True, pack(output)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


class Progress:
    """What the tasks report as they go (a Ray actor; the driver drains it)."""

    def __init__(self):
        self.events = []
        self.running = set()

    def started(self, index, where):
        self.running.add(index)
        self.events.append({"event": "started", "task": index, "node": where})

    def advanced(self, index, seconds):
        self.events.append({"event": "progress", "task": index, "seconds": seconds})

    def died(self, index, why):
        self.running.discard(index)
        self.events.append({"event": "retry", "task": index, "why": why})

    def finished(self, index):
        self.running.discard(index)

    def drain(self):
        events, self.events = self.events, []
        return events, len(self.running)


# --- the driver ------------------------------------------------------------------


def connect(address: str, cpus: int):
    try:
        import ray
    except ImportError:
        fail(f"Ray is not installed in {sys.prefix} (run `make ray`)")
    # Any: Ray's own annotations type each keyword apart, which a dict of mixed values
    # cannot meet (mypy checks them where Ray is installed).
    options: dict[str, Any] = dict(log_to_driver=False, logging_level="WARNING",
                                   configure_logging=True)
    if address not in ("local", "auto"):
        check_reachable(address)
    try:
        if address == "local":
            ray.init(num_cpus=max(cpus, 1), include_dashboard=False, **options)
        else:
            ray.init(address=address, **options)
    except Exception as error:  # Ray raises ConnectionError, RuntimeError, ValueError …
        fail(f"cannot reach a Ray cluster at {address}: {str(error).splitlines()[0] if str(error) else type(error).__name__}")
    return ray


def check_reachable(address: str) -> None:
    """Fails fast on a head that does not answer (`ray.init` would retry for minutes)."""
    import socket

    host, _, port = address.rpartition(":")
    if not host or not port.isdigit():
        fail(f"a Ray address is HOST:PORT, `auto` or `local`, not `{address}`")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=10).close()
    except OSError as error:
        fail(f"cannot reach a Ray cluster at {address}: {error.strerror or error} (is `ray start --head --port {port}` running there?)")


class Inputs:
    """Each input packed into the object store once per version of it on disk while
    tasks that read it are pending, and released when the last of them has ended (a
    scene folder is read by one task: 10,000 scenes must not all sit in the store)."""

    def __init__(self, ray):
        self.ray = ray
        self.refs = {}
        self.readers = {}

    def ref(self, path: str):
        stat = os.stat(path)
        key = (path, stat.st_size, stat.st_mtime_ns)
        if key not in self.refs:
            self.refs[key] = self.ray.put(pack(Path(path)))
            self.readers[key] = 0
        self.readers[key] += 1
        return key, self.refs[key]

    def release(self, keys) -> None:
        for key in keys:
            self.readers[key] -= 1
            if self.readers[key] == 0:
                del self.refs[key], self.readers[key]


def read_lines(lines: queue.Queue[Any]) -> None:
    """Feeds stdin's lines to `lines`, then None at its end (a thread: the driver
    must poll Ray while no line comes)."""
    for line in sys.stdin:
        if line.strip():
            lines.put(json.loads(line))
    lines.put(None)


def serve(ray, remote, progress, inputs) -> None:
    """Starts each task as its line comes, reports events as they happen, and returns
    when the input has ended and no task is pending."""
    lines: queue.Queue[Any] = queue.Queue()
    threading.Thread(target=read_lines, args=(lines,), daemon=True).start()
    pending: dict[Any, Any] = {}
    tries: dict[Any, int] = {}
    expected = {}
    open_input = True
    while open_input or pending:
        try:
            while True:
                line = lines.get(timeout=0 if pending else POLL_S)
                if line is None:
                    open_input = False
                    break
                if line.get("op") == "cancel":
                    for ref in pending:
                        ray.cancel(ref)
                    continue
                binary = line["binary"]
                build = line.get("build", binary)
                if build not in expected:
                    expected[build] = binary_digest(build)
                keys, blobs = zip(*(inputs.ref(path) for path in line["inputs"])) if line["inputs"] else ((), ())
                ref = remote.remote(line["id"], line, binary, build, expected[build], progress, *blobs)
                pending[ref] = (line["id"], line, keys)
        except queue.Empty:
            pass
        if not pending:
            continue
        # Everything that is ready within the poll interval, in one call (a call per
        # task would cost O(tasks²) over a run of 10,000).
        ready, _ = ray.wait(list(pending), num_returns=len(pending), timeout=POLL_S)
        events, busy = ray.get(progress.drain.remote())
        for event in events:
            if event["event"] == "started":
                tries[event["task"]] = tries.get(event["task"], 0) + 1
                event["try"] = tries[event["task"]]
            emit(event.pop("event"), **event, busy=busy)
        for ref in ready:
            index, task, keys = pending.pop(ref)
            progress.finished.remote(index)
            try:
                ok, value = ray.get(ref)
            except ray.exceptions.TaskCancelledError:
                ok, value = False, "cancelled: bench was stopped"
            except ray.exceptions.RayTaskError as error:
                cause = error.cause if isinstance(error.cause, ChildProcessError) else error
                ok, value = False, f"{str(cause).splitlines()[-1]} ({TRIES} tries)"
            except ray.exceptions.RayError as error:
                ok, value = False, f"{type(error).__name__}: {str(error).splitlines()[0]}"
            inputs.release(keys)
            if ok:
                try:
                    place(value, Path(task["output"]))
                except OSError as error:
                    ok, value = False, f"cannot write {task['output']}: {error}"
            failure = {} if ok else value if isinstance(value, dict) else {"error": value}
            emit("ended", task=index, ok=ok, **failure, busy=busy)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--address", required=True)
    parser.add_argument("--cpus", type=int, default=1, help="CPUs of a `local` cluster")
    options = parser.parse_args()
    global _EVENTS
    _EVENTS = os.fdopen(os.dup(1), "w")
    os.dup2(2, 1)
    ray = connect(options.address, options.cpus)
    remote = ray.remote(num_cpus=1, max_retries=TRIES - 1, retry_exceptions=[ChildProcessError])(run_task)
    progress = ray.remote(num_cpus=0)(Progress).remote()
    resources = ray.cluster_resources()
    nodes = sum(1 for node in ray.nodes() if node.get("Alive"))
    emit("ready", cpus=int(resources.get("CPU", 0)), nodes=nodes, tries=TRIES)
    serve(ray, remote, progress, Inputs(ray))
    ray.shutdown()


if __name__ == "__main__":
    main()
