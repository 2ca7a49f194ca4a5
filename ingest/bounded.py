"""Reading a log in a child process, with a wall-clock timeout and a memory limit.

The adapters defend against every hostile input known to us, but a log is untrusted input
read through third-party parsers. ``open_log_bounded`` is the last line: it runs
``open_log`` in a forked child whose address space is capped (``RLIMIT_AS``), kills the
child when it runs past the deadline, and turns each way the child can fail into one
``DamagedLog``::

    child returns a FlightLog       -> that FlightLog (its UserWarning re-emitted here)
    child raises                    -> the same exception, rebuilt here
    child runs out of memory        -> DamagedLog "reading needed more than ... of memory"
    child runs past timeout_s       -> DamagedLog "reading took longer than ... s (killed)"
    child dies by a signal          -> DamagedLog naming the signal
    child exits without a result    -> DamagedLog with its exit status

The result travels back through a pipe as plain containers and numpy arrays (``FlightLog``
holds read-only mapping proxies, which do not pickle) and is rebuilt here, so it compares
equal to what ``open_log`` returns. POSIX only (``fork`` and ``resource``).
"""

from __future__ import annotations

import math
import multiprocessing
import resource
import signal
import traceback
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, Final

from .errors import DamagedLog
from .flightlog import FlightLog, LogIssue, Topic
from .registry import open_log

Reader = Callable[[Path], FlightLog]
_EXIT_GRACE_S: Final = 5.0  # how long a child that has sent its result may take to exit


# --- the FlightLog on the wire -------------------------------------------------------------


def _to_wire(log: FlightLog) -> dict[str, Any]:
    """A FlightLog as picklable containers (mapping proxies become dicts)."""
    return {
        "format": log.format, "source": log.source, "params": dict(log.params), "messages": log.messages,
        "partial": log.partial,
        "topics": {name: (t.time_s, dict(t.columns)) for name, t in log.topics.items()},
        "issues": [(i.kind, i.message, i.offset) for i in log.issues],
    }


def _from_wire(wire: dict[str, Any]) -> FlightLog:
    """The FlightLog that ``_to_wire`` took apart."""
    topics = {name: Topic(time_s=time_s, columns=columns) for name, (time_s, columns) in wire["topics"].items()}
    issues = tuple(LogIssue(kind=k, message=m, offset=o) for k, m, o in wire["issues"])
    return FlightLog(format=wire["format"], source=wire["source"], topics=topics, params=wire["params"],
                     messages=wire["messages"], issues=issues, partial=wire["partial"])


def _exception_to_wire(err: BaseException) -> tuple[Any, ...]:
    """An exception as (class, args, attributes, traceback text); IngestError's constructor
    takes other arguments than its ``args``, so it is rebuilt without calling it."""
    return type(err), err.args, dict(vars(err)), "".join(traceback.format_exception(err))


def _exception_from_wire(cls: type[BaseException], args: tuple[Any, ...], attrs: dict[str, Any],
                         text: str) -> BaseException:
    """The exception ``_exception_to_wire`` took apart, its child traceback added as a note."""
    try:
        err = cls.__new__(cls)
        err.args = args
        vars(err).update(attrs)
    except Exception:  # noqa: BLE001 - a class that cannot be rebuilt this way
        err = RuntimeError(f"{cls.__name__}: {', '.join(map(str, args))}")
    err.add_note(f"raised in the reading process:\n{text}")
    return err


# --- the child ----------------------------------------------------------------------------------


def _limit_memory(max_memory_bytes: int) -> None:
    """Cap this process's address space (soft and hard), never above the current hard limit."""
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    cap = max_memory_bytes if hard == resource.RLIM_INFINITY else min(max_memory_bytes, hard)
    resource.setrlimit(resource.RLIMIT_AS, (cap, cap))


def _out_of_memory(err: BaseException | None) -> bool:
    """True for a MemoryError, also one that an adapter wrapped into its own error."""
    seen: set[int] = set()
    while err is not None and id(err) not in seen:
        if isinstance(err, MemoryError):
            return True
        seen.add(id(err))
        err = err.__cause__ or err.__context__
    return False


def _child(reader: Reader, path: Path, max_memory_bytes: int, conn: Any) -> None:
    """Read ``path`` and send one message: ("ok", log, warnings), ("memory",) or ("raised", ...)."""
    try:
        _limit_memory(max_memory_bytes)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            log = reader(path)
        message: tuple[Any, ...] = ("ok", _to_wire(log), [(w.category, str(w.message)) for w in caught])
    except BaseException as err:  # noqa: BLE001 - every outcome goes back to the parent
        message = ("memory",) if _out_of_memory(err) else ("raised", *_exception_to_wire(err))
    try:
        conn.send(message)
    except MemoryError:
        conn.send(("memory",))
    except Exception as err:  # noqa: BLE001 - e.g. an exception whose arguments do not pickle
        conn.send(("raised", RuntimeError, (f"{type(err).__name__}: {err}",), {}, traceback.format_exc()))
    finally:
        conn.close()


# --- the parent ---------------------------------------------------------------------------------


def _size_text(n: int) -> str:
    return f"{n / 2**30:.3g} GiB" if n >= 2**30 else f"{n / 2**20:.3g} MiB"


def _check_limits(timeout_s: float, max_memory_bytes: int) -> None:
    if not (math.isfinite(timeout_s) and timeout_s > 0):
        raise ValueError(f"{timeout_s=} must be a positive number of seconds")
    if isinstance(max_memory_bytes, bool) or not isinstance(max_memory_bytes, int) or max_memory_bytes <= 0:
        raise ValueError(f"{max_memory_bytes=} must be a positive whole number of bytes")


def _died(path: Path, exitcode: int | None) -> DamagedLog:
    """The error for a child that ended without sending a result."""
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return DamagedLog(path, f"the reading process was killed by {name}")
    return DamagedLog(path, f"the reading process exited with status {exitcode} without a result")


def _outcome(path: Path, message: tuple[Any, ...], max_memory_bytes: int) -> FlightLog:
    """The FlightLog the child sent, or the exception it stands for."""
    if message[0] == "ok":
        _, wire, caught = message
        for category, text in caught:
            warnings.warn(text, category, stacklevel=3)
        return _from_wire(wire)
    if message[0] == "memory":
        raise DamagedLog(path, f"reading needed more than {_size_text(max_memory_bytes)} of memory")
    raise _exception_from_wire(*message[1:])


def open_log_bounded(path: str | Path, *, timeout_s: float = 60.0, max_memory_bytes: int = 4 * 2**30,
                     reader: Reader | None = None) -> FlightLog:
    """``open_log`` in a child process that may use at most ``timeout_s`` and ``max_memory_bytes``.

    Parameters
    ----------
    path : str or Path
        The log file.
    timeout_s : float
        Wall-clock limit [s]; the child is killed (SIGKILL) when it expires.
    max_memory_bytes : int
        The child's address-space limit (``RLIMIT_AS``) [bytes]. It counts everything the
        process maps, the interpreter and the libraries it inherited included (a few
        hundred MB), not only what reading allocates.
    reader : callable, optional
        What runs in the child, ``reader(path) -> FlightLog``; default ``ingest.open_log``.

    Returns
    -------
    FlightLog
        Equal to ``open_log(path)``; the UserWarning a damaged log gives is re-emitted.

    Raises
    ------
    DamagedLog
        Reading took longer than ``timeout_s``, needed more memory than allowed, or the child
        died (the message names the signal or exit status).
    IngestError
        Whatever ``open_log`` raises in the child is raised again here.
    """
    _check_limits(timeout_s, max_memory_bytes)
    p = Path(path)
    ctx = multiprocessing.get_context("fork")
    receive, send = ctx.Pipe(duplex=False)
    child = ctx.Process(target=_child, args=(reader or open_log, p, max_memory_bytes, send), daemon=True)
    child.start()
    send.close()  # the child holds the only sending end: its exit is EOF here
    try:
        if not receive.poll(timeout_s):
            child.kill()
            raise DamagedLog(p, f"reading took longer than {timeout_s:g} s (killed)")
        try:
            message = receive.recv()
        except EOFError:
            child.join(_EXIT_GRACE_S)
            raise _died(p, child.exitcode) from None
        return _outcome(p, message, max_memory_bytes)
    finally:
        receive.close()
        child.join(_EXIT_GRACE_S)
        if child.is_alive():
            child.kill()
            child.join()
        child.close()


__all__ = ["open_log_bounded"]
