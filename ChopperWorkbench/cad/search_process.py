"""The search in a worker process of its own, for callers inside FreeCAD.

Inside FreeCAD a search cannot start worker processes itself: sys.executable is FreeCAD (spawn
would start FreeCAD), and a forked worker dies at start where sys.stdin has no close()
(FreeCAD's), or may deadlock on a lock another thread (Qt's) held at the fork. So ``search``
writes the mesh and the settings to a temporary folder and starts ``python -m
ChopperWorkbench.cad.search_process FOLDER`` with FreeCAD's own Python interpreter and FreeCAD's
sys.path: a plain Python, whose search uses every core as the command line's does. Progress
comes back as JSON lines in a file (read without blocking), the plan as JSON; stopping ends the
worker's whole process group at once.

The worker imports only ChopperWorkbench.core (never FreeCAD), so this module imports FreeCAD
only to find its interpreter."""

import json
import logging
import os
import pickle
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import traceback

INPUT, PROGRESS, RESULT, ERRORS = "input.pickle", "progress.jsonl", "plan.json", "stderr.txt"
HURRY = "hurry"     # made by Worker.hurry: the worker's search finishes its best tree now
POLL_S = 0.05
_FOUND = {}          # sys.prefix -> (interpreter or None, why not)

logger = logging.getLogger(__name__)


def plain_python():
    """Whether this process can start the search's worker processes itself (core.search): not
    inside FreeCAD."""
    from ..core.search import _plain_python
    return _plain_python()


def interpreter():
    """(path of a Python interpreter of this process's version, "") or (None, why not). Inside
    FreeCAD sys.executable is FreeCAD itself; its Python is python3.X beside it, under
    sys.prefix, in FreeCAD's bin folder (bundled builds) or on PATH (distribution builds)."""
    key = sys.prefix
    if key not in _FOUND:
        _FOUND[key] = _find_interpreter()
    return _FOUND[key]


def _find_interpreter():
    version = "%d.%d" % sys.version_info[:2]
    exe = ".exe" if sys.platform == "win32" else ""
    names = ["python" + version + exe, "python3" + exe, "python" + exe]
    folders = [os.path.dirname(sys.executable or ""), os.path.join(sys.prefix, "bin"),
               sys.prefix, os.path.join(sys.exec_prefix, "bin")]
    try:
        import FreeCAD
        folders.append(os.path.join(FreeCAD.getHomePath(), "bin"))
    except Exception:
        pass
    candidates = [os.path.join(f, n) for f in folders if f for n in names]
    candidates += [shutil.which(n) for n in names]
    tried = []
    for path in candidates:
        if not path or path in tried or not os.path.isfile(path) or not os.access(path, os.X_OK):
            continue
        tried.append(path)
        try:
            said = subprocess.run([path, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
                                  capture_output=True, text=True, timeout=20, env=_environment(),
                                  stdin=subprocess.DEVNULL)
        except (OSError, subprocess.SubprocessError):
            continue
        if said.returncode == 0 and said.stdout.strip() == version:
            return path, ""
    return None, (f"no Python {version} interpreter found beside FreeCAD or on PATH"
                  + (f" (tried {', '.join(tried)}: another version)" if tried else ""))


def _environment():
    """The worker's environment: this one, with PYTHONPATH = this process's sys.path (FreeCAD's
    module folders and the user's AdditionalPythonPackages are not on a plain Python's)."""
    env = dict(os.environ)
    paths = [p for p in sys.path if p and os.path.isdir(p)]
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env["PYTHONPATH"] = os.pathsep.join(dict.fromkeys([root] + paths))
    return env


class Worker:
    """One search in a worker process: ``start``, then ``poll`` until it returns a Plan."""

    def __init__(self, mesh, settings, python):
        import numpy as np
        self.folder = tempfile.mkdtemp(prefix="chopper-search-")
        with open(os.path.join(self.folder, INPUT), "wb") as f:    # plain arrays: no trimesh
            pickle.dump({"vertices": np.asarray(mesh.vertices), "faces": np.asarray(mesh.faces),
                         "settings": settings, "parent": os.getpid()},
                        f, protocol=pickle.HIGHEST_PROTOCOL)
        self.python = python
        self.process = None
        self._offset = 0
        self._pending = b""

    def start(self):
        kwargs = {}
        if sys.platform == "win32":
            kwargs["creationflags"] = subprocess.CREATE_NEW_PROCESS_GROUP
        else:
            kwargs["start_new_session"] = True     # its own group: stop() ends its workers too
        self.errors = open(os.path.join(self.folder, ERRORS), "wb")
        # Its temporary files (the search's step files for spawned workers) go in its folder,
        # which close() removes: a worker ended by stop() cannot remove them itself.
        scratch = os.path.join(self.folder, "tmp")
        os.mkdir(scratch)
        env = {**_environment(), "TMPDIR": scratch, "TEMP": scratch, "TMP": scratch}
        self.process = subprocess.Popen(
            [self.python, "-m", "ChopperWorkbench.cad.search_process", self.folder],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=self.errors,
            env=env, cwd=self.folder, **kwargs)
        logger.debug("search worker %d started: %s, in %s", self.process.pid, self.python,
                     self.folder)
        return self

    @property
    def pid(self):
        return self.process.pid if self.process is not None else None

    def progress(self):
        """The Progress lines written since the last call: [core.search.Progress]."""
        from ..core.search import Progress
        try:
            with open(os.path.join(self.folder, PROGRESS), "rb") as f:
                f.seek(self._offset)
                data = f.read()
        except FileNotFoundError:
            return []
        self._offset += len(data)
        lines = (self._pending + data).split(b"\n")
        self._pending = lines.pop()             # a line not written whole yet
        found = []
        for line in lines:
            p = json.loads(line)
            found.append(Progress(p["step"], [tuple(b) for b in p["beam"]], p["candidates"],
                                  p["elapsed_s"], [(tuple(n), d) for n, d in p["cuts"]]))
        return found

    def finished(self):
        return self.process.poll() is not None

    def hurry(self):
        """Ask the search to finish its best tree now (core.search.search's should_hurry)."""
        open(os.path.join(self.folder, HURRY), "w").close()

    def result(self):
        """The Plan, or the worker's error raised here (SearchError keeps its message)."""
        from ..core.plan import Plan
        from ..core.search import Cancelled, SearchError
        path = os.path.join(self.folder, RESULT)
        if self.process.returncode == 0 and os.path.exists(path):
            with open(path) as f:
                answer = json.load(f)
            if "plan" in answer:
                plan = Plan.from_dict(answer["plan"])
                plan.first_plan_s = answer.get("first_plan_s")
                return plan
            kinds = {"SearchError": SearchError, "Cancelled": Cancelled, "ValueError": ValueError}
            raise kinds.get(answer["error"], RuntimeError)(answer["message"])
        self.errors.flush()
        with open(os.path.join(self.folder, ERRORS), "rb") as f:
            tail = f.read().decode(errors="replace").strip().splitlines()[-12:]
        raise RuntimeError(f"the search process ended with exit status {self.process.returncode}"
                           + (": " + "\n".join(tail) if tail else ""))

    def stop(self):
        """End the worker and its own workers now (idempotent)."""
        if self.process is not None and self.process.poll() is None:
            try:
                if sys.platform == "win32":
                    subprocess.run(["taskkill", "/F", "/T", "/PID", str(self.process.pid)],
                                   capture_output=True)
                else:
                    os.killpg(self.process.pid, signal.SIGKILL)
            except (OSError, ProcessLookupError):
                pass
            self.process.wait()

    def close(self):
        self.stop()
        if getattr(self, "errors", None) is not None:
            self.errors.close()
        shutil.rmtree(self.folder, ignore_errors=True)


def search(mesh, settings, progress=None, should_stop=None, started=None, should_hurry=None):
    """core.search.search(mesh, settings, progress, should_stop, should_hurry), run where the
    search can use every core: in this process outside FreeCAD; inside it, in a worker process
    (``started`` is then called with the Worker), or, without a Python interpreter to run one,
    in this process and on one core, saying why (a warning on this module's logger)."""
    from ..core.search import search as search_here
    if plain_python():
        return search_here(mesh, settings, progress, should_stop, should_hurry)
    python, why = interpreter()
    if python is None:
        logger.warning("the search runs on one core (%s); install FreeCAD's Python, "
                       "python%d.%d, for all cores", why, *sys.version_info[:2])
        return search_here(mesh, settings, progress, should_stop, should_hurry)
    return run_worker(mesh, settings, python, progress, should_stop, started, should_hurry)


def run_worker(mesh, settings, python, progress=None, should_stop=None, started=None,
               should_hurry=None):
    """The search in a worker process run by ``python``; see ``search``."""
    from ..core.search import Cancelled
    worker = Worker(mesh, settings, python)
    try:
        worker.start()
        if started is not None:
            started(worker)
        while True:
            if should_stop is not None and should_stop():   # also after a stop() elsewhere
                worker.stop()
                raise Cancelled("search cancelled")
            if should_hurry is not None and should_hurry():
                worker.hurry()
            done = worker.finished()
            for p in worker.progress():
                if progress is not None:
                    progress(p)
            if done:
                return worker.result()
            time.sleep(POLL_S)
    finally:
        worker.close()


def main(folder):
    """The worker: search the mesh of FOLDER/input.pickle, write progress and the plan there.
    It stops when the process that started it has gone (FreeCAD closed or killed)."""
    import numpy as np
    import trimesh
    from ..core.search import search as search_here, SearchError, Cancelled
    with open(os.path.join(folder, INPUT), "rb") as f:
        given = pickle.load(f)
    parent = given["parent"]
    mesh = trimesh.Trimesh(np.asarray(given["vertices"]), np.asarray(given["faces"]),
                           process=False)
    out = open(os.path.join(folder, PROGRESS), "w")

    def progress(p):
        beam = [[float(score), int(leaves), int(fit)] for score, leaves, fit in p.beam]
        out.write(json.dumps({"step": p.step, "beam": beam,
                              "candidates": int(p.candidates), "elapsed_s": p.elapsed_s,
                              "cuts": [[list(n), d] for n, d in p.cuts]}) + "\n")
        out.flush()

    def orphaned():
        return os.getppid() != parent if sys.platform != "win32" else False

    try:
        plan = search_here(mesh, given["settings"], progress, orphaned,
                           lambda: os.path.exists(os.path.join(folder, HURRY)))
        answer = {"plan": plan.to_dict(), "first_plan_s": plan.first_plan_s}
    except (SearchError, Cancelled, ValueError) as error:
        traceback.print_exc()
        answer = {"error": type(error).__name__, "message": str(error)}
    out.close()
    with open(os.path.join(folder, RESULT + ".part"), "w") as f:
        json.dump(answer, f)
    os.replace(os.path.join(folder, RESULT + ".part"), os.path.join(folder, RESULT))


if __name__ == "__main__":
    main(sys.argv[1])
