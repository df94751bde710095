"""Named exceptions. Each message says what was wrong and what to do about it."""

from __future__ import annotations


class RiverVLNError(Exception):
    """Base class of every error rivervln raises on purpose."""


class ConfigError(RiverVLNError, ValueError):
    """A configuration value is unknown, missing or out of range."""


class WorldFormatError(RiverVLNError, ValueError):
    """A world file is malformed, has the wrong schema, or a version this code cannot read."""


class WorldGenerationError(RiverVLNError, RuntimeError):
    """The procedural generator could not build a world that satisfies its constraints."""


class VesselStateError(RiverVLNError, FloatingPointError):
    """The vessel state became non-finite (NaN or inf); the simulation refuses to propagate it."""


class RendererUnavailable(RiverVLNError, RuntimeError):
    """No headless OpenGL context could be created (missing EGL/Mesa packages or driver)."""


class CheckpointError(RiverVLNError, ValueError):
    """A policy checkpoint is missing, truncated, of another format, or does not match its config."""


class ActionError(RiverVLNError, ValueError):
    """An agent's action is malformed: not (K >= 3, 3) body-frame increments, or not finite; or it is
    taken where no episode can take it (before ``reset()``, after ``close()``)."""


class CallOrderError(RiverVLNError, RuntimeError):
    """An object's methods were called out of order (``observe()`` before ``reset()``, ``act()`` before the
    first ``observe()``, ``render()`` before ``load_world()``, a closed renderer used)."""


class EpisodeOver(ActionError, RuntimeError):
    """A step after the episode ended (terminated, truncated or stopped): ``reset()`` starts the next."""


class TrainingDiverged(RiverVLNError, FloatingPointError):
    """A training loss became NaN or infinite (NaN inputs, or a learning rate too high); nothing is kept."""


class OutputError(RiverVLNError, OSError):
    """An output could not be written: its folder is read-only, the disk is full, or the path is not a folder."""


class InputTooDeep(RiverVLNError, ValueError):
    """An input is nested too deeply to parse (JSON hundreds of levels deep is no file rivervln wrote)."""
