"""The ``trialkit`` command line: thin commands over library functions (DESIGN.md §3).

Exit codes: 0 success; 1 bad input (one line on stderr naming the file, the field and what was
expected); 2 usage errors (click). ``--json`` prints exactly one JSON document on stdout; logs,
warnings and progress go to stderr.

Commands live in their own modules and are imported only when used, so ``trialkit --help`` is quick: it
lists them from :data:`SUMMARIES` (each command's first docstring paragraph, checked against the
command by the tests) without importing any. To add one, add its ``"name": "module:function"`` entry to
:data:`COMMANDS` and its summary to :data:`SUMMARIES`.
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import json
import math
import os
import re
import signal
import sys
import threading
import warnings
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import click

from .._version import __version__
from ..errors import DataWarning, InputError, TrialkitError

COMMANDS: dict[str, str] = {
    "ingest": "trialkit.cli.ingest:ingest_cmd",
    "info": "trialkit.cli.info:info_cmd",
    "sim": "trialkit.cli.sim:sim_cmd",
    "attitude": "trialkit.cli.attitude:attitude_cmd",
    "segments": "trialkit.cli.segments:segments_cmd",
    "stability": "trialkit.cli.stability:stability_cmd",
    "report": "trialkit.cli.report:report_cmd",
    "calibrate": "trialkit.cli.calibrate:calibrate_cmd",
    "compare": "trialkit.cli.compare:compare_cmd",
    "sweep": "trialkit.cli.sweep:sweep_cmd",
    "waves": "trialkit.cli.waves:waves_cmd",
    "export": "trialkit.cli.export:export_cmd",
    "demo": "trialkit.cli.demo:demo_cmd",
}
"""Command name → ``"module:function"`` of its click command, in the order ``trialkit --help`` lists them."""

SUMMARIES: dict[str, str] = {
    "ingest": "Read MAVLink .tlog, DataFlash .bin and text .log, MCAP and CSV files into a Trial.",
    "info": "Streams, spans, rates and the ingest ledger of a Trial.",
    "sim": "Run the towed-system simulator; the RUN is a Trial that every command reads.",
    "attitude": "Estimate pitch and roll (and gyro biases) from an IMU stream; writes derived/attitude.",
    "segments": "Per-segment statistics: mean, variance, ATR, dominant frequency, harmonics, transfer.",
    "stability": "Towed-body static and dynamic stability margins (paper Eq. 1 and Eq. 2).",
    "report": "Write one self-contained HTML report: tables, time histories, PSDs, ledger, provenance.",
    "calibrate": "Fit simulator parameters so the simulated towed body matches trial segments.",
    "compare": "Plot a simulator RUN against a trial and tabulate both side by side.",
    "sweep": "Run a design sweep and mark the Pareto-optimal layouts per speed.",
    "waves": "Sea state per record: Hm0 [m], Tp [s] with its 90 % range, Tm01 [s], Tz [s].",
    "export": "Export a trial or RUN to MCAP, CSV or CF netCDF.",
    "demo": "Run the whole pipeline on the bundled sample trial and end with the report's path.",
}
"""Command name → the first paragraph of its docstring, for ``trialkit --help`` (no import needed)."""


def _clean(o: Any) -> Any:
    """Make an object strict-JSON friendly: NaN/inf become null, numpy scalars plain numbers."""
    if isinstance(o, dict):
        return {str(k): _clean(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_clean(v) for v in o]
    if hasattr(o, "tolist") and not isinstance(o, str):
        return _clean(o.tolist())
    if isinstance(o, float) and not math.isfinite(o):
        return None
    return o


def emit_json(obj: dict[str, Any]) -> None:
    """Print one JSON document on stdout (the ``--json`` contract).

    Parameters
    ----------
    obj : dict
        The document; NaN and infinities become ``null``, numpy values plain numbers (strict JSON).
    """
    click.echo(json.dumps(_clean(obj), indent=1, allow_nan=False))


def comma_list(values: tuple[str, ...] | str | None) -> list[str] | None:
    """The items of a list option given once with commas, repeated, or both (``--x a,b --x c``).

    Parameters
    ----------
    values : tuple of str, str or None
        The option's values as click gives them.

    Returns
    -------
    list of str or None
        The items in order, blanks and duplicates dropped; ``None`` when there are none.
    """
    if isinstance(values, str):
        values = (values,)
    out = [c.strip() for v in values or () for c in v.split(",") if c.strip()]
    return list(dict.fromkeys(out)) or None


def json_option(f: Callable[..., Any]) -> Callable[..., Any]:
    """The shared ``--json`` flag (passed to the command as ``as_json``).

    Parameters
    ----------
    f : callable
        The click command function to decorate.

    Returns
    -------
    callable
        ``f`` with the option.
    """
    return click.option("--json", "as_json", is_flag=True, help="Print one JSON document on stdout.")(f)


def overwrite_option(f: Callable[..., Any]) -> Callable[..., Any]:
    """The shared ``--overwrite`` flag (passed to the command as ``overwrite``).

    Parameters
    ----------
    f : callable
        The click command function to decorate.

    Returns
    -------
    callable
        ``f`` with the option.
    """
    return click.option("--overwrite", is_flag=True, help="Replace an existing output.")(f)


OUTPUT_FLAGS: dict[str, str] = {"out": "--out", "overwrite": "--overwrite"}
"""The flags every writing command has, by the library parameter they set (:mod:`trialkit.outputs`)."""

_MARK = re.compile(r"`(\w+)`")
"""A library parameter named in a message: ```name```."""


def flagged(e: BaseException, flags: Mapping[str, str]) -> str:
    """The one line a :class:`TrialkitError` shows on the command line, parameters shown as flags.

    Both ways a library error names a parameter are renamed: an :class:`InputError`'s structured
    ``parameter`` (:meth:`InputError.naming`), and ```name``` marks in the text. Names not in
    ``flags`` stay as they are.

    Parameters
    ----------
    e : BaseException
        The error.
    flags : mapping of str to str
        Library parameter → the command's flag (``{"segment": "--segment"}``).

    Returns
    -------
    str
        The message on one line (without the ``trialkit:`` prefix).
    """
    if isinstance(e, InputError):
        e = e.naming(flags)
    text = _MARK.sub(lambda m: flags.get(m.group(1), m.group(0)), str(e))
    return _one_line(text)


def _one_line(text: str) -> str:
    return " ".join(part.strip() for part in str(text).splitlines() if part.strip())


def os_error_line(e: OSError) -> str:
    """One line for an :class:`OSError`: the path(s) and the operating system's reason.

    Parameters
    ----------
    e : OSError
        The error (``filename`` and ``strerror`` when the OS gave them; a library's own text else).

    Returns
    -------
    str
        ``PATH: reason`` (``PATH → PATH2: reason`` for a rename), or the reason alone.
    """
    reason = e.strerror or (str(e.args[0]) if len(e.args) == 1 else str(e)) or type(e).__name__
    where = "" if e.filename is None else os.fsdecode(e.filename)
    if e.filename2 is not None:
        where += f" → {os.fsdecode(e.filename2)}"
    if where and where in reason:  # the library's text names it already
        where = ""
    return _one_line(f"{where}: {reason}" if where else reason)


class _NumbaCache:
    """A writable cache for numba's compiled kernels, found before any kernel module is imported.

    numba caches into ``NUMBA_CACHE_DIR``, else the ``__pycache__`` beside the source, else the
    user's cache folder (``$XDG_CACHE_HOME`` or ``~/.cache``); with none writable, decorating a kernel
    raises "cannot cache function ...: no locator available". Then a private temporary folder
    (removed at exit) is used instead, and the command says so once when it is done.
    """

    checked = False
    fallback: str | None = None
    said = False

    @staticmethod
    def _writable(path: str) -> bool:
        import tempfile

        try:
            os.makedirs(path, exist_ok=True)
            tempfile.TemporaryFile(dir=path).close()
        except OSError:
            return False
        return True

    @classmethod
    def ensure(cls) -> None:
        if cls.checked:
            return
        cls.checked = True
        import atexit
        import shutil
        import tempfile

        own = os.environ.get("NUMBA_CACHE_DIR")
        if own and cls._writable(own):
            return
        pkg = Path(__file__).resolve().parents[1]
        trees = [pkg, *(d for d in pkg.rglob("*") if d.is_dir() and d.name != "__pycache__"
                        and (d / "__init__.py").is_file())]
        if all(cls._writable(str(d / "__pycache__")) for d in trees):
            return
        home = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        if sys.platform == "darwin":
            home = os.path.join(os.path.expanduser("~"), "Library", "Caches")
        if cls._writable(os.path.join(home, "numba")):
            return
        try:
            tmp = tempfile.mkdtemp(prefix="trialkit-numba-")
        except OSError:
            return  # nothing writable at all: numba's own error becomes one line (friendly)
        atexit.register(shutil.rmtree, tmp, True)
        os.environ["NUMBA_CACHE_DIR"] = tmp
        cls.fallback = tmp
        numba_config = sys.modules.get("numba.core.config")
        if numba_config is not None:
            numba_config.CACHE_DIR = tmp  # type: ignore[attr-defined]

    @classmethod
    def note(cls) -> None:
        if cls.fallback is not None and not cls.said and "numba" in sys.modules:
            cls.said = True
            click.echo(f"trialkit: note: no writable cache folder for compiled code (NUMBA_CACHE_DIR, "
                       f"~/.cache); compiled into {cls.fallback} for this run only", err=True)


def friendly(f: Callable[..., Any] | None = None, *,
             flags: Mapping[str, str] | None = None) -> Any:
    """Turn what a user can cause into one line on stderr; show DataWarnings as lines.

    :class:`TrialkitError` → its message with library parameters shown as the command's flags
    (:func:`flagged`; ``--out`` and ``--overwrite`` always), exit 1; :class:`OSError` (a full or
    read-only disk, a missing file) → the path and the system's reason (:func:`os_error_line`),
    exit 1; an interrupt (Ctrl-C, or SIGTERM, see :class:`LazyGroup`) → "trialkit: interrupted",
    exit 130. Temporaries are removed on the way out (:meth:`trialkit.outputs.Target.building`).
    Anything else is a bug and keeps its traceback. Use as ``@friendly`` or
    ``@friendly(flags=FLAGS)``.

    Parameters
    ----------
    f : callable, optional
        The command function.
    flags : mapping of str to str, optional
        Library parameter → this command's flag for it.

    Returns
    -------
    callable
        The wrapped function (or, without ``f``, the decorator).
    """
    if f is None:
        return functools.partial(friendly, flags=flags)
    names = {**OUTPUT_FLAGS, **(flags or {})}

    @functools.wraps(f)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        def show(message: Any, category: Any, filename: Any, lineno: Any, file: Any = None,
                 line: Any = None) -> None:
            if issubclass(category, DataWarning):
                click.echo(f"trialkit: warning: {message}", err=True)
            else:
                sys.stderr.write(warnings.formatwarning(message, category, filename, lineno, line))

        def fail(line: str, code: int = 1) -> None:
            click.echo(f"trialkit: {line}", err=True)
            sys.exit(code)

        old = warnings.showwarning
        warnings.showwarning = show
        _NumbaCache.ensure()
        try:
            out = f(*args, **kwargs)
        except TrialkitError as e:
            fail(flagged(e, names))
        except BrokenPipeError:  # the reader of stdout went away (``| head``): nothing to say
            with contextlib.suppress(OSError):
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            sys.exit(1)
        except OSError as e:
            fail(os_error_line(e))
        except KeyboardInterrupt:
            fail("interrupted", 130)
        except RuntimeError as e:
            if "cannot cache function" not in str(e):
                raise
            fail("numba cannot cache compiled code: no writable cache folder; set NUMBA_CACHE_DIR "
                 "to a writable folder")
        finally:
            warnings.showwarning = old
        _NumbaCache.note()
        return out

    return wrapper


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM takes the path of Ctrl-C (KeyboardInterrupt) for the block: temporaries are removed."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "SIGTERM"):
        yield
        return

    def term(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGTERM, term)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def _command_path(ctx: click.Context | None) -> str:
    """``trialkit`` and the subcommand's name, whatever the program was called (``python -m ...``)."""
    names = []
    while ctx is not None and ctx.parent is not None:
        names.append(ctx.info_name or "")
        ctx = ctx.parent
    return " ".join(["trialkit", *reversed(names)])


class LazyGroup(click.Group):
    """A click group whose commands are imported on first use.

    Run standalone (the ``trialkit`` program), it prints usage errors as one line (``trialkit ingest:
    error: Missing option '--out' (see 'trialkit ingest --help')``, exit 2), turns SIGTERM into the
    interrupt path of Ctrl-C and reports an interrupt outside a command as "trialkit: interrupted"
    (exit 130).
    """

    def main(self, args: Any = None, prog_name: str | None = None, complete_var: str | None = None,
             standalone_mode: bool = True, **extra: Any) -> Any:
        """Run the program (click's ``main``), errors on one line in standalone mode.

        Parameters
        ----------
        args, prog_name, complete_var, standalone_mode, **extra
            As :meth:`click.Command.main`.
        """
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, False, **extra)
        with _sigterm_as_interrupt():
            try:
                rv = super().main(args, prog_name, complete_var, False, **extra)
            except click.UsageError as e:
                if type(e).__name__ == "NoArgsIsHelpError":  # a bare ``trialkit``: its help
                    e.show()
                    sys.exit(e.exit_code)
                where = _command_path(e.ctx)
                msg = _one_line(e.format_message()).rstrip(".")
                click.echo(f"{where}: error: {msg} (see '{where} --help')", err=True)
                sys.exit(e.exit_code)
            except click.ClickException as e:
                click.echo(f"trialkit: {_one_line(e.format_message())}", err=True)
                sys.exit(e.exit_code)
            except (click.Abort, KeyboardInterrupt, EOFError):
                click.echo("trialkit: interrupted", err=True)
                sys.exit(130)
            except BrokenPipeError:
                with contextlib.suppress(OSError):
                    os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
                sys.exit(1)
            except OSError as e:
                click.echo(f"trialkit: {os_error_line(e)}", err=True)
                sys.exit(1)
        sys.exit(rv if isinstance(rv, int) else 0)

    def list_commands(self, ctx: click.Context) -> list[str]:
        """The command names, in :data:`COMMANDS` order (none imported)."""
        return list(COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        """The command of that name, its module imported now; ``None`` for an unknown name."""
        target = COMMANDS.get(cmd_name)
        if target is None:
            return None
        mod, attr = target.split(":")
        cmd = getattr(importlib.import_module(mod), attr)
        assert isinstance(cmd, click.Command)
        return cmd

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The "Commands" section of ``trialkit --help``, from :data:`SUMMARIES` (nothing imported).

        The rows are click's own (``get_short_help_str`` at click's width limit) of a stand-in command
        carrying the summary; a command without one is imported.
        """
        names = self.list_commands(ctx)
        if not names:
            return
        limit = formatter.width - 6 - max(len(n) for n in names)
        rows = []
        for name in names:
            summary = SUMMARIES.get(name)
            cmd = click.Command(name, help=summary) if summary is not None else self.get_command(ctx, name)
            if cmd is not None and not cmd.hidden:
                rows.append((name, cmd.get_short_help_str(limit)))
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="trialkit")
def main() -> None:
    """trialkit: sea-trial analysis for wave-glider towed systems.

    \b
    Typical session:
      trialkit ingest glider.tlog towed.mcap --out trial
      trialkit attitude trial --imu towed/imu
      trialkit segments trial --auto 3
      trialkit sim baseline --out run --json
    """


if __name__ == "__main__":  # pragma: no cover
    main()
