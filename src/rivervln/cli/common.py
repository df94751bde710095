"""What every ``rivervln`` command shares."""

from __future__ import annotations

import errno
import functools
import math
import os
import shutil
import signal
import threading
from pathlib import Path

import click

from rivervln.cli.distinct_paths import check_distinct_paths
from rivervln.errors import InputTooDeep, OutputError, RiverVLNError
from rivervln.utils.parallel import Terminated, terminate_on_sigterm
from rivervln.world.validation import COORD_LIMIT

SEED = click.IntRange(0, 2**32 - 1)  # a seed every generator takes (numpy, torch, the dataset's planner)


class FiniteRange(click.FloatRange):
    """A ``click.FloatRange`` that also refuses NaN and infinities (a range test passes NaN)."""

    name = "finite float range"

    def convert(self, value, param, ctx):
        rv = super().convert(value, param, ctx)
        if not math.isfinite(rv):
            self.fail(f"{rv} is not a finite number", param, ctx)
        return rv


POSE_LIMIT = COORD_LIMIT  # m from the world's origin (no world reaches further) and rad of heading (the renderer's)


def parse_pose(text: str) -> tuple[float, float, float]:
    """``X,Y,YAW`` (m, m, rad) as three finite numbers within ``POSE_LIMIT`` (a frame from 1e300 m away
    is no view of the world, and float32 turns it to NaN); a usage error otherwise."""
    try:
        x, y, yaw = (float(v) for v in text.split(","))
    except ValueError:
        raise click.BadParameter(f"expected X,Y,YAW (metres, metres, radians); got {text!r:.80}") from None
    if not all(math.isfinite(v) and abs(v) <= POSE_LIMIT for v in (x, y, yaw)):
        raise click.BadParameter(f"X, Y and YAW must be finite numbers within ±{POSE_LIMIT:g} (m, m, rad); got "
                                 f"{text!r:.80}")
    return x, y, yaw


MAIN_EPILOG = """\b
Examples:
  rivervln demo --out demo                       one closed-loop PGT-NAV episode: GIF, map, metrics
  rivervln dataset build --out DATA --scale tiny
  rivervln features DATA                         cache the frozen backbone's features
  rivervln eval offline --data DATA --runs RUNS  Table I for every method in RUNS
  rivervln eval closed-loop --tasks left --trials 3 --out OUT
  rivervln export-mcap demo/episode.json --out bags/demo   a ROS 2 bag for Foxglove, RViz
  rivervln import-bag run.mcap --image-topic /camera/image/compressed \\
      --odom-topic /odom --instruction "Pass under the bridge, then stop." --out mine
  rivervln dataset export DATA --format lerobot --out DATA-lerobot

\b
Each command has --help. Also: python -m rivervln. Docs: README.md, docs/."""  # rivervln --help's epilog

COUNT = click.IntRange(1, 100_000)  # trials, epochs, rounds: at least one, not a run that never ends
SMALL_COUNT = click.IntRange(1, 1024)  # workers, threads, batch sizes


class OutPath(click.Path):
    """An output path: as ``click.Path``, but never empty (``--out ""`` would write into the current
    folder, which no command means)."""

    def convert(self, value, param, ctx):
        if isinstance(value, str) and not value.strip():
            self.fail("is empty; name the output path (use '.' for the current folder)", param, ctx)
        return super().convert(value, param, ctx)


WRITE_ERRNOS = {errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOSPC, errno.EDQUOT, errno.ENOTDIR, errno.EISDIR,
                errno.EFBIG, errno.EEXIST}  # EEXIST: a file where an output's folder should be made


def one_line(message: str) -> str:
    """``message`` on one line: every run of whitespace (line breaks of any kind, tabs) one space, so an
    error that embeds another tool's text (a YAML parser's, several lines long) stays one line."""
    return " ".join(str(message).split())


def friendly(fn):
    """Turn rivervln's named errors into a clean one-line CLI error (exit code 1); so too the failures
    no command can prevent: a file it may not write or that does not fit on the disk
    (:class:`~rivervln.errors.OutputError`) and input nested too deeply to parse. First, two outputs
    that are one path, or an output that is an input, are refused (:mod:`rivervln.cli.distinct_paths`)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            try:
                check_distinct_paths(click.get_current_context(silent=True), kwargs, OutPath)
                return fn(*args, **kwargs)
            except RecursionError as exc:
                raise InputTooDeep(f"{file_being_read(exc.__traceback__) or 'an input'}: nested too deeply to read (a "
                                   "JSON file of hundreds of levels is not one rivervln wrote); check or replace "
                                   "that file") from None
            except OSError as exc:
                if exc.errno not in WRITE_ERRNOS or isinstance(exc, RiverVLNError):
                    raise
                raise OutputError(f"{exc.filename or 'an output file'}: {exc.strerror or exc}; write into a folder "
                                  "you may write to, with room to spare") from None
        except RiverVLNError as exc:
            raise click.ClickException(one_line(f"{type(exc).__name__}: {exc}")) from exc

    return wrapper


def file_being_read(tb) -> str | None:
    """The file rivervln was reading where the traceback ``tb`` ends: the ``path`` of the innermost rivervln
    function that has one (each reader names its file so), or None. Each reader names a too-deep file
    itself; this is for one that does not (a checkpoint's config, a text encoder's header)."""
    found = None
    while tb is not None:
        frame = tb.tb_frame
        path = frame.f_locals.get("path") if frame.f_globals.get("__name__", "").startswith("rivervln.") else None
        if isinstance(path, (str, os.PathLike)) and str(path):
            found = path
        tb = tb.tb_next
    return None if found is None else str(found)


def end_progress_bars() -> None:
    """Close every progress bar a failed or interrupted command left open, so that the message after it
    starts on a line of its own instead of on the bar's."""
    from tqdm import tqdm

    for bar in list(getattr(tqdm, "_instances", ())):
        bar.close()


def removes_empty_out(fn):
    """A command whose ``out`` folder it created is removed again when the command fails before writing
    any file into it (a failed train or closed-loop run leaves no empty folders behind; a folder that
    was there before, or holds results, is kept)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        out = kwargs.get("out")
        created = out is not None and not Path(out).exists()
        try:
            return fn(*args, **kwargs)
        except BaseException:
            if created and Path(out).is_dir() and not any(p.is_file() for p in Path(out).rglob("*")):
                shutil.rmtree(out)
            raise

    return wrapper


def foxglove_option(fn):
    """``--foxglove [HOST:]PORT`` and ``--foxglove-speed``: the command's episodes streamed to Foxglove
    (docs/ecosystem.md); the command gets ``live``, the running LiveView or None."""

    @functools.wraps(fn)
    def wrapper(*args, foxglove_at: str | None, foxglove_speed: float, **kwargs):
        if foxglove_at is None:
            return fn(*args, live=None, **kwargs)
        from rivervln.evaluation.live_view import LiveView

        host, _, port = foxglove_at.rpartition(":")
        if not port.isdigit() or not 0 <= int(port) <= 65535:
            raise click.BadParameter(f"expected [HOST:]PORT, e.g. 8765 or 127.0.0.1:8765; got {foxglove_at!r}",
                                     param_hint="--foxglove")
        with LiveView(host or "127.0.0.1", int(port), foxglove_speed) as view:
            click.echo(f"Foxglove live view on ws://{host or '127.0.0.1'}:{view.port} (Foxglove: Open connection)",
                       err=True)
            return fn(*args, live=view, **kwargs)

    wrapper = click.option("--foxglove-speed", type=FiniteRange(min=0, max=1000, min_open=True), default=5.0,
                           show_default=True, help="With --foxglove: stream at this multiple of real time.")(wrapper)
    return click.option("--foxglove", "foxglove_at", is_flag=False, flag_value="127.0.0.1:8765", default=None,
                        metavar="[HOST:]PORT", help="Stream the episodes live to Foxglove over its WebSocket "
                        "protocol (loopback port 8765 without a value).")(wrapper)


def executor_options(fn):
    """``--executor local|ray`` and ``--ray-address HOST:PORT`` (an existing Ray cluster, docs/scaling.md;
    it implies ``--executor ray``); the command gets ``executor`` and ``ray_address``."""

    @functools.wraps(fn)
    def wrapper(*args, executor: str, ray_address: str | None, **kwargs):
        return fn(*args, executor="ray" if ray_address else executor, ray_address=ray_address, **kwargs)

    wrapper = click.option("--ray-address", "ray_address", default=None, metavar="HOST:PORT",
                           help="Run the jobs on this running Ray cluster (`ray start --head` prints it; "
                                "'auto': the one this machine belongs to); implies --executor ray.")(wrapper)
    return click.option("--executor", type=click.Choice(["local", "ray"]), default="local", show_default=True,
                        help="Local processes, or Ray (this machine, or the cluster of --ray-address).")(wrapper)


runtime_option = click.option(
    "--runtime", type=click.Choice(["onnx", "torch"]), default=None,
    help="What runs the learned policies' backbone and decisions: ONNX Runtime (an error where it is not "
         "installed) or eager PyTorch (default: ONNX Runtime where installed, else PyTorch).")


INTERRUPTED = 130  # the shell's exit status for a run stopped by SIGINT (128 + 2)
TERMINATED = 143  # ... and by SIGTERM (128 + 15)


class InterruptibleGroup(click.Group):
    """Ctrl-C ends any command with status 130 and one line, instead of click's "Aborted!" and 1; SIGTERM
    unwinds the same way (workers stopped, partial output cleaned) and ends it with 143."""

    def invoke(self, ctx: click.Context):
        before = terminate_on_sigterm() if threading.current_thread() is threading.main_thread() else None
        try:
            return super().invoke(ctx)
        except Terminated:
            end_progress_bars()
            click.echo("Terminated.", err=True)
            ctx.exit(TERMINATED)
        except KeyboardInterrupt:
            end_progress_bars()
            click.echo("Interrupted.", err=True)
            ctx.exit(INTERRUPTED)
        except Exception:
            end_progress_bars()
            raise
        finally:
            if before is not None:
                signal.signal(signal.SIGTERM, before)
