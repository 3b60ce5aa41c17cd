"""Generated docs pages: what a bench script printed, under the machine and command that gave it.

A bench script records its run with :func:`record`; the page it writes is markdown:

1. a title and a line saying which script wrote it and that a rerun refreshes it;
2. a header: CPU model, cores, memory, OS, Python, numpy, SciPy (and CasADi or rclpy
   where the script uses them) versions, the BLAS and its thread setting, the load
   average at the start and the end, the exact command line, the UTC start and end of
   the run;
3. everything the script wrote to stdout while recording (its tables are markdown), then
   the figures it registered with :meth:`Page.figure`, linked relative to the page.

Figures in ``docs/`` come only from such pages, so none is pasted by hand. Without
``--docs`` a script prints as before and writes no page.
"""
from __future__ import annotations

import contextlib
import datetime
import importlib.metadata
import io
import os
import pathlib
import platform
import shlex
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent


def add_docs_option(parser, default_page: str) -> None:
    """Add ``--docs [PAGE]`` to ``parser``: ``--docs`` alone writes ``default_page``
    (a path relative to the repository root)."""
    parser.add_argument(
        "--docs", nargs="?", const=default_page, default=None, metavar="PAGE",
        help=f"also write this run as a markdown page with the machine, versions and command line "
             f"at its top (--docs alone: {default_page}; relative paths are from the repository root)")


def page_path(page: str | os.PathLike) -> pathlib.Path:
    """``page`` as an absolute path: relative paths are taken from the repository root."""
    p = pathlib.Path(page)
    return p if p.is_absolute() else ROOT / p


def relative_to_cwd(path: str | os.PathLike) -> str:
    """A repository path (relative to the root) as the script's own paths are given: from the
    working directory."""
    return os.path.relpath(page_path(path))


class _Tee(io.TextIOBase):
    """Writes to the real stdout and keeps a copy."""

    def __init__(self, out):
        self._out = out
        self.copy = io.StringIO()

    def write(self, s):
        self._out.write(s)
        self.copy.write(s)
        return len(s)

    def flush(self):
        self._out.flush()


class Page:
    """The page being recorded; ``path`` is None when no page was asked for."""

    def __init__(self, path: pathlib.Path | None):
        self.path = path
        self._figures: list[tuple[pathlib.Path, str]] = []

    def figure(self, image: str | os.PathLike, caption: str) -> None:
        """Link ``image`` (a file the script wrote) under the printed output."""
        if self.path is not None:
            self._figures.append((page_path(image), caption))

    def figures_markdown(self) -> str:
        lines = []
        for image, caption in self._figures:
            rel = os.path.relpath(image, self.path.parent)
            lines += [f"![{caption}]({rel})", "", f"*{caption}*", ""]
        return "\n".join(lines)


def _version(module: str) -> str:
    """``module``'s version; every distribution that installs it, when more than one does
    (a pip-installed ROS can carry two rclpy distributions)."""
    dists = importlib.metadata.packages_distributions().get(module, [module])
    found = []
    for dist in dict.fromkeys(dists):
        try:
            found.append((dist, importlib.metadata.version(dist)))
        except importlib.metadata.PackageNotFoundError:
            pass
    if not found:
        return "not installed"
    if len(found) == 1:
        return found[0][1]
    return "(" + ", ".join(f"{dist} {version}" for dist, version in found) + ")"


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def _memory() -> str:
    try:
        with open("/proc/meminfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("MemTotal:"):
                    return f"{int(line.split()[1]) / 1024 ** 2:.1f} GiB"
    except (OSError, ValueError, IndexError):
        pass
    return "unknown"


def _os() -> str:
    name = platform.system()
    try:
        with open("/etc/os-release", encoding="utf-8") as f:
            info = dict(line.rstrip("\n").split("=", 1) for line in f if "=" in line)
        name = info.get("PRETTY_NAME", name).strip('"')
    except OSError:
        pass
    return f"{name}, kernel {platform.release()}"


def _blas() -> str:
    import numpy

    try:
        name = numpy.show_config(mode="dicts")["Build Dependencies"]["blas"]["name"]
    except Exception:  # the layout of show_config differs between numpy releases
        name = "BLAS"
    threads = {k: os.environ[k] for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
               if k in os.environ}
    setting = ", ".join(f"{k}={v}" for k, v in threads.items()) or "no thread variable set"
    return f"{name}, {setting}"


def _load() -> str:
    try:
        return " / ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "unknown"


def header(script: str, argv: list[str], extras: tuple[str, ...], started: datetime.datetime,
           load_start: str) -> str:
    """The header block of a page, as markdown."""
    import numpy
    import scipy

    ended = datetime.datetime.now(datetime.timezone.utc)
    rel = os.path.relpath(pathlib.Path(script).resolve(), ROOT)
    versions = [f"Python {platform.python_version()}", f"numpy {numpy.__version__}",
                f"SciPy {scipy.__version__}"] + [f"{name} {_version(name.lower())}" for name in extras]
    stamp = "%Y-%m-%d %H:%M:%S UTC"
    rows = [
        ("machine", f"{_cpu_model()}, {os.cpu_count()} cores, {_memory()} memory"),
        ("OS", _os()),
        ("versions", ", ".join(versions)),
        ("BLAS", _blas()),
        ("load average (1 / 5 / 15 min)", f"{load_start} at the start, {_load()} at the end"),
        ("command", f"`{shlex.join(['python', rel, *argv])}` (from the repository root)"),
        ("run", f"{started.strftime(stamp)} to {ended.strftime(stamp)} "
                f"({(ended - started).total_seconds():.0f} s)"),
    ]
    return "\n".join(["| | |", "|---|---|"] + [f"| {k} | {v} |" for k, v in rows])


@contextlib.contextmanager
def record(page: str | os.PathLike | None, title: str, *, script: str, argv: list[str] | None = None,
           extras: tuple[str, ...] = ()):
    """Record stdout into the page ``page`` (nothing is recorded when it is None).

    ``script`` is the bench script's ``__file__``, ``argv`` its arguments (default
    ``sys.argv[1:]``), ``extras`` the distributions whose versions the header adds
    (``"CasADi"``, ``"rclpy"``). The page is written when the block ends, also when the
    script's checks failed; not when it raised.
    """
    path = None if page is None else page_path(page)
    result = Page(path)
    if path is None:
        yield result
        return
    argv = list(sys.argv[1:] if argv is None else argv)
    started = datetime.datetime.now(datetime.timezone.utc)
    load_start = _load()
    tee = _Tee(sys.stdout)
    with contextlib.redirect_stdout(tee):
        yield result
    body = tee.copy.getvalue().strip("\n")
    rel = os.path.relpath(pathlib.Path(script).resolve(), ROOT)
    text = "\n\n".join(part for part in (
        f"# {title}",
        f"Written by `{rel}` (generated: do not edit by hand; the command below refreshes it).",
        header(script, argv, extras, started, load_start),
        body,
        result.figures_markdown().rstrip("\n"),
    ) if part) + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    print(f"docs page: {os.path.relpath(path, ROOT)}", file=sys.stderr)


def run_with_page(args, run, *, title: str, script: str, argv: list[str] | None = None,
                  extras: tuple[str, ...] = (), plot: str | None = None, caption: str = ""):
    """``run(args)`` recorded into the page ``args.docs`` (see :func:`record`); returns what
    ``run`` returns. With ``plot`` (a repository path), a page run without ``--plot`` draws
    its figure there, and the page links whatever ``args.plot`` names."""
    with record(args.docs, title, script=script, argv=argv, extras=extras) as page:
        if plot is not None and args.docs and not args.plot:
            args.plot = relative_to_cwd(plot)
        status = run(args)
        if plot is not None and args.plot:
            page.figure(args.plot, caption)
    return status


def parse_and_run(parser, run, *, page: str, title: str, script: str, argv: list[str] | None = None,
                  **options):
    """The ``main`` of a bench script whose arguments need no check of their own: add
    ``--docs`` (alone: ``page``, :func:`add_docs_option`) to ``parser``, parse ``argv``
    (default ``sys.argv[1:]``) and return :func:`run_with_page` of ``run`` with ``options``
    (``extras``, ``plot``, ``caption``)."""
    add_docs_option(parser, page)
    return run_with_page(parser.parse_args(argv), run, title=title, script=script, argv=argv, **options)
