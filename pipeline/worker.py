"""A warm worker for the stage processes of a make run: imports paid once, not once per stage.

`make` runs one ``python -m pipeline <stage> ...`` per recording and table. Each such process
spends 0.2-1 s importing NumPy, SciPy, filterpy and pyuff before a stage that often computes for
less than 0.1 s. When ``PIPELINE_WORKER_DIR`` names a folder (the Makefile sets it), ``python -m
pipeline`` hands its command line to a worker process listening on a Unix socket in that folder.
The worker has imported those libraries once; for every command it forks a child that takes over
the caller's standard streams (passed over the socket), working folder, environment, umask and
arguments, runs :func:`pipeline.cli.main` exactly as the caller would have, and reports the exit
status back. The caller, a plain Python process that imports nothing heavy, exits with it, and
forwards SIGINT, SIGTERM and SIGHUP to the child while it waits.

What a child computes does not depend on the worker. The worker has imported the libraries of
`PRELOAD` and the reduction's own modules (never the virtual laboratory, the benchmarks or the
report's plotting), and each child starts from that state as a fresh process would after the
same imports. A worker serves only callers that would import the same code: the socket's name
is a hash of the interpreter, ``sys.path``, the size and time of every source file of this
package and of each preloaded library's top-level ``__init__``, and the thread settings of the
numerical libraries. Editing a source file or installing another version thus starts a new
worker, and the old one runs out of work and exits.

The first caller starts the worker (under a lock, so that parallel make jobs start one). It
exits when it has had nothing to do for ``PIPELINE_WORKER_IDLE_S`` seconds (2), or when its
socket is removed (``make clean``). Wherever a worker cannot be used (no folder given, a folder
that is not the user's own or is open to others, no Unix sockets, a socket path too long, a
caller with interpreter options of its own such as ``-X importtime``, a worker that failed to
start), the command runs in the caller's own process, with the same result.

``PIPELINE_STAGE_LOG``, if set, names a file to which every command, in either mode, appends
``stage,wall_s,peak_rss_mib,worker``: its wall time from the start of :func:`pipeline.cli.main`,
its process's peak resident memory and whether a worker ran it (``make bench`` uses it).

Only the standard library is imported here, so that a caller stays light.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import socket
import struct
import sys
import time

ENV_DIR = "PIPELINE_WORKER_DIR"
ENV_IDLE = "PIPELINE_WORKER_IDLE_S"
ENV_LOG = "PIPELINE_STAGE_LOG"
DEFAULT_IDLE_S = 2.0
START_TIMEOUT_S = 60.0

# The libraries the stages import; their import is what the worker saves.
PRELOAD = ("numpy", "scipy.linalg", "scipy.optimize", "scipy.special", "scipy.ndimage",
           "scipy.signal", "filterpy.kalman", "pyuff")
# Modules of this package the worker does not import: the virtual laboratory (the reduction never
# imports it), the benchmarks, the report's plotting (Matplotlib, one process) and the entry points.
# Named relative to the package.
NOT_PRELOADED = ("lab", "bench", "plots", "report", "worker", "__main__")
# Environment read when the interpreter starts or the preloaded libraries are imported (not
# later), besides every PYTHON* variable.
IMPORT_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
              "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NPY_PROMOTION_STATE",
              "SCIPY_ARRAY_API", "LANG", "LC_ALL", "LC_CTYPE")
# Longest path a Unix socket can bind on Linux (sun_path holds 108 bytes with the NUL).
MAX_SOCKET_PATH = 107
_HEADER = struct.Struct("!I")


# --- shared ----------------------------------------------------------------------------------

def fingerprint() -> str:
    """What a worker and its callers must share, hashed (16 hex digits).

    The interpreter, ``sys.path``, the size and modification time of each preloaded library's
    top-level ``__init__`` and of every source file of this package, and the import-time
    environment of `IMPORT_ENV`. Found without importing the libraries (``importlib.util.find_spec``
    of the top level) and by one ``stat`` per source file.
    """
    from importlib.util import find_spec

    parts = [sys.executable, sys.version, os.pathsep.join(sys.path)]
    for top in sorted({name.split(".")[0] for name in PRELOAD}):
        spec = find_spec(top)
        origin = spec.origin if spec is not None else None
        if origin and os.path.exists(origin):
            st = os.stat(origin)
            parts.append(f"{top}={origin}:{st.st_size}:{st.st_mtime_ns}")
        else:
            parts.append(f"{top}=missing")
    for path in _sources():
        st = os.stat(path)
        parts.append(f"{path}:{st.st_size}:{st.st_mtime_ns}")
    parts += [f"{k}={os.environ.get(k, '')}" for k in IMPORT_ENV]
    parts += sorted(f"{k}={v}" for k, v in os.environ.items() if k.startswith("PYTHON"))
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:16]


def _package_dir() -> str:
    return os.path.dirname(os.path.abspath(__file__))


def _sources() -> list[str]:
    """Every ``.py`` file of this package, sorted."""
    found = []
    for root, dirs, files in os.walk(_package_dir()):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        found += [os.path.join(root, f) for f in sorted(files) if f.endswith(".py")]
    return found


def _stage_modules() -> list[str]:
    """The modules of this package the worker imports (all but `NOT_PRELOADED`)."""
    names = []
    for path in _sources():
        parts = os.path.relpath(path, _package_dir())[:-3].split(os.sep)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        if not parts or parts[0] not in NOT_PRELOADED:
            names.append(".".join([__package__ or "pipeline", *parts]))
    return names


def socket_path(folder: str) -> str | None:
    """The socket of this interpreter's worker in `folder`, or None where it cannot bind.

    Relative to the working folder where the absolute path is too long for a Unix socket.
    """
    path = os.path.join(os.path.abspath(folder), f"{fingerprint()}.sock")
    if len(os.fsencode(path)) > MAX_SOCKET_PATH:
        path = os.path.relpath(path)
    return path if len(os.fsencode(path)) <= MAX_SOCKET_PATH else None


def _plain_interpreter() -> bool:
    """Whether this interpreter runs with default options, as the worker does.

    A caller started with ``-X``, ``-W``, ``-O``, ``-v``, ``-I``, ``-S``, ``-E``, ``-P``, ``-b`` or
    ``-i`` asked for something of its own process (``-X importtime`` reports its imports), so it
    runs the command itself.
    """
    f = sys.flags
    return not (sys._xoptions or sys.warnoptions or f.optimize or f.verbose or f.isolated
                or f.no_site or f.ignore_environment or f.bytes_warning or f.inspect
                or f.interactive or f.dev_mode or getattr(f, "safe_path", False))


def _private_folder(folder: str) -> bool:
    """Whether `folder` is ours and closed to others (the socket runs our commands)."""
    st = os.stat(folder)
    return st.st_uid == os.getuid() and not st.st_mode & 0o077


def _log(argv: list[str], t0: float, worker: bool) -> None:
    path = os.environ.get(ENV_LOG)
    if not path:
        return
    import resource

    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    stage = argv[0] if argv else ""
    line = f"{stage},{time.perf_counter() - t0:.4f},{peak_mib:.1f},{int(worker)}\n"
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        os.write(fd, line.encode())  # one short write with O_APPEND: lines do not interleave
    finally:
        os.close(fd)


def run_here(argv: list[str], *, worker: bool = False) -> int:
    """Run the command line in this process (what a worker's child does too)."""
    t0 = time.perf_counter()
    from pipeline.cli import main

    code = main(argv)
    _log(argv, t0, worker)
    return code


# --- caller ----------------------------------------------------------------------------------

class _NoWorker(Exception):
    """The worker did not start the command; run it here."""


def delegate(argv: list[str]) -> int | None:
    """Run `argv` in the worker of ``$PIPELINE_WORKER_DIR``; None if no worker can run it.

    Returns the command's exit status, or minus the signal that ended it.
    """
    folder = os.environ.get(ENV_DIR)
    if not folder or not hasattr(socket, "AF_UNIX") or not hasattr(socket, "send_fds") \
            or not _plain_interpreter():
        return None
    try:
        os.makedirs(folder, mode=0o700, exist_ok=True)
        if not _private_folder(folder):
            return None
        path = socket_path(folder)
    except OSError:
        return None
    if path is None:
        return None
    for _ in range(3):
        try:
            conn = _connect(path)
        except OSError:
            try:
                conn = _start_and_connect(path)
            except OSError:
                return None
        try:
            return _request(conn, argv)
        except _NoWorker:
            continue  # the worker was exiting as we came; start another
        except OSError:
            return None  # our standard streams cannot be passed (one is closed)
        finally:
            conn.close()
    return None


def _connect(path: str) -> socket.socket:
    conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        conn.connect(path)
    except OSError:
        conn.close()
        raise
    return conn


def _start_and_connect(path: str) -> socket.socket:
    """Start a worker on `path` (one caller at a time) and connect to it."""
    import fcntl
    import subprocess

    with open(path + ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            return _connect(path)  # another caller started it while we waited for the lock
        except OSError:
            pass
        if os.path.exists(path):
            os.unlink(path)  # a stale socket: its worker is gone (we hold the lock)
        proc = subprocess.Popen([sys.executable, "-m", "pipeline.worker", path],
                                stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True,
                                close_fds=True)
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:
            try:
                return _connect(path)
            except OSError:
                if proc.poll() is not None:
                    raise
                time.sleep(0.005)
        raise OSError(f"the worker did not listen on {path}")


def _request(conn: socket.socket, argv: list[str]) -> int:
    payload = json.dumps({
        "argv": argv, "argv0": sys.argv[0], "cwd": os.getcwd(), "env": dict(os.environ),
        "umask": _umask(), "encoding": [s.encoding if s else None
                                        for s in (sys.stdin, sys.stdout, sys.stderr)],
    }).encode()
    socket.send_fds(conn, [_HEADER.pack(len(payload)) + payload], [0, 1, 2])
    reader = conn.makefile("rb")
    started = reader.readline().split()
    if len(started) != 2 or started[0] != b"started":
        raise _NoWorker
    child = int(started[1])

    def forward(signum, _frame):
        try:
            os.kill(child, signum)
        except ProcessLookupError:
            pass

    old = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        ended = reader.readline().split()
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    if len(ended) != 2 or ended[0] != b"exit":
        print(f"error: pipeline worker: lost the stage process {child}", file=sys.stderr)
        return 1
    return int(ended[1])


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def exit_like(code: int) -> None:
    """Exit this process with status `code`, or by the signal -`code` (as the child did)."""
    if code < 0:
        sys.stdout.flush()
        sys.stderr.flush()
        signal.signal(-code, signal.SIG_DFL)
        os.kill(os.getpid(), -code)
    raise SystemExit(code)


# --- worker ----------------------------------------------------------------------------------

def serve(path: str, idle_s: float) -> None:
    """Listen on `path`, fork a child per command, exit after `idle_s` without work."""
    import importlib
    import selectors

    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    server.bind(path)  # before the imports: callers may connect and wait in the backlog
    server.listen(128)
    inode = os.stat(path).st_ino
    for name in (*PRELOAD, *_stage_modules()):
        try:
            importlib.import_module(name)
        except Exception:  # noqa: BLE001 - a child imports it again and reports the error itself
            sys.modules.pop(name, None)
    # A child's end wakes the loop at once: SIGCHLD writes to `wake` (signal.set_wakeup_fd).
    wake, woken = socket.socketpair()
    wake.setblocking(False)
    woken.setblocking(False)
    signal.signal(signal.SIGCHLD, lambda signum, frame: None)
    signal.set_wakeup_fd(wake.fileno(), warn_on_full_buffer=False)
    sel = selectors.DefaultSelector()
    sel.register(server, selectors.EVENT_READ)
    sel.register(woken, selectors.EVENT_READ)
    children: dict[int, socket.socket] = {}
    last = time.monotonic()
    while True:
        for key, _ in sel.select(timeout=0.25):
            if key.fileobj is woken:
                _recv_or_eof(woken)
            elif key.fileobj is server:
                conn, _ = server.accept()
                pid = _fork(server, conn, [sel, wake, woken, *children.values()])
                if pid is not None:
                    children[pid] = conn
                    sel.register(conn, selectors.EVENT_READ, pid)
            elif not _recv_or_eof(key.fileobj):
                # the caller hung up before its command ended: end the command too
                _signal(key.data, signal.SIGTERM)
                sel.unregister(key.fileobj)
        for pid, status in _reaped(children):
            conn = children.pop(pid)
            try:
                sel.unregister(conn)
            except KeyError:
                pass
            try:
                conn.sendall(f"exit {os.waitstatus_to_exitcode(status)}\n".encode())
            except OSError:
                pass
            conn.close()
        if children:
            last = time.monotonic()
        elif time.monotonic() - last > idle_s or not _still_ours(path, inode):
            break
    _unlink_if_ours(path, inode)
    server.close()


def _recv_or_eof(conn: socket.socket) -> bool:
    """Discard what a caller sent after its request; False once it has hung up."""
    try:
        return bool(conn.recv(4096, socket.MSG_DONTWAIT))
    except BlockingIOError:
        return True
    except OSError:
        return False


def _fork(server: socket.socket, conn: socket.socket, inherited: list) -> int | None:
    """Read a request from `conn` and fork its child; the child's pid, or None if malformed.

    `inherited` are the worker's other open sockets and its selector, which the child closes.
    """
    conn.settimeout(10.0)
    try:
        data, fds, _, _ = socket.recv_fds(conn, 1 << 16, 3)
        if len(data) < _HEADER.size or len(fds) != 3:
            raise OSError("a malformed request")
        (size,) = _HEADER.unpack(data[:_HEADER.size])
        data = data[_HEADER.size:]
        while len(data) < size:
            more = conn.recv(size - len(data))
            if not more:
                raise OSError("a truncated request")
            data += more
        request = json.loads(data)
    except (OSError, ValueError):
        conn.close()
        return None
    pid = os.fork()
    if pid == 0:
        signal.set_wakeup_fd(-1)
        signal.signal(signal.SIGCHLD, signal.SIG_DFL)
        server.close()
        for obj in inherited:
            obj.close()
        _child(conn, request, fds)  # does not return
    for fd in fds:
        os.close(fd)
    try:
        conn.sendall(f"started {pid}\n".encode())
    except OSError:
        _signal(pid, signal.SIGTERM)
    return pid


def _child(conn: socket.socket, request: dict, fds: list[int]) -> None:
    code = 1
    try:
        conn.close()
        for target, fd in zip((0, 1, 2), fds):
            os.dup2(fd, target)
            os.close(fd)
        enc = request["encoding"]
        sys.stdin = open(0, "r", encoding=enc[0], closefd=False)
        sys.stdout = open(1, "w", buffering=1 if os.isatty(1) else -1, encoding=enc[1],
                          closefd=False)
        sys.stderr = open(2, "w", buffering=1, encoding=enc[2], errors="backslashreplace",
                          closefd=False)
        for s in (signal.SIGTERM, signal.SIGHUP, signal.SIGCHLD):
            signal.signal(s, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        os.environ.clear()
        os.environ.update(request["env"])
        os.chdir(request["cwd"])
        os.umask(request["umask"])
        sys.argv = [request["argv0"], *request["argv"]]
        code = run_here(request["argv"], worker=True)
    except SystemExit as err:
        code = err.code if isinstance(err.code, int) else (0 if err.code is None else 1)
        if not isinstance(err.code, int) and err.code is not None:
            print(err.code, file=sys.stderr)
    except KeyboardInterrupt:
        import traceback

        traceback.print_exc()
        _flush()
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGINT)
    except BaseException:  # what an uncaught exception does in a process of its own
        import traceback

        traceback.print_exc()
        code = 1
    _flush()
    os._exit(code)


def _flush() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass


def _reaped(children: dict[int, socket.socket]):
    while children:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        if pid in children:
            yield pid, status


def _signal(pid: int, signum: int) -> None:
    try:
        os.kill(pid, signum)
    except ProcessLookupError:
        pass


def _still_ours(path: str, inode: int) -> bool:
    try:
        return os.stat(path).st_ino == inode
    except OSError:
        return False


def _unlink_if_ours(path: str, inode: int) -> None:
    import fcntl

    try:
        with open(path + ".lock", "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if _still_ours(path, inode):
                os.unlink(path)
    except OSError:
        pass


if __name__ == "__main__":
    serve(sys.argv[1], float(os.environ.get(ENV_IDLE, DEFAULT_IDLE_S)))
