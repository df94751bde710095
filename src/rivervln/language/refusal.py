"""What the decomposers say when they will not guess: :class:`UnreadableInstruction` (a refusal naming
the words) and :class:`IgnoredWords` (a warning listing words read as carrying no navigation meaning),
with the short quotes both use."""

from __future__ import annotations

from rivervln.errors import RiverVLNError


class UnreadableInstruction(RiverVLNError, ValueError):
    """The decomposer could not read the instruction; ``words`` lists what it could not place."""

    def __init__(self, message: str, words: list[str] | None = None):
        super().__init__(message)
        self.words = list(words or [])


class IgnoredWords(UserWarning):
    """Words the decomposer read as carrying no navigation meaning; ``words`` lists them."""

    def __init__(self, message: str, words: list[str]):
        super().__init__(message)
        self.words = list(words)


# the longest instruction any reader takes, in characters, checked before anything tokenises it (the longest
# hand-written one is 315; a 64 MiB instruction took 4 minutes and 5 GB to refuse)
MAX_INSTRUCTION_CHARS = 10_000
QUOTE_CHARS = 160  # an error message quotes at most this much of an instruction
QUOTE_WORDS = 12  # ... and lists at most this many unplaceable words


def quoted(text: str) -> str:
    """``text`` as an error message quotes it: whole when short, else its start and its length."""
    if len(text) <= QUOTE_CHARS:
        return repr(text)
    return f"{text[:QUOTE_CHARS]!r}... ({len(text):,} characters in all)"


def clipped(text: str, limit: int = QUOTE_CHARS) -> str:
    """``text`` as a report prints it: at most ``limit`` characters of it (then its length), a character
    that is not printable (a control, a line break, a lone surrogate) as its escape."""
    shown = "".join(ch if ch.isprintable() else ch.encode("unicode_escape").decode("ascii") for ch in text[:limit])
    return shown if len(text) <= limit else f"{shown}... ({len(text):,} characters in all)"


def check_instruction(text: object) -> str:
    """``text`` itself where an instruction reader may take it: a ``str`` of at most
    :data:`MAX_INSTRUCTION_CHARS` characters; else :class:`UnreadableInstruction`, quoting only its start."""
    if not isinstance(text, str):
        raise UnreadableInstruction(f"an instruction must be text (a str), not {type(text).__name__}", [])
    if len(text) > MAX_INSTRUCTION_CHARS:
        raise UnreadableInstruction(f"the instruction is longer than the {MAX_INSTRUCTION_CHARS:,} characters an "
                                    f"instruction may have: {quoted(text)}; shorten it", [])
    return text


def quoted_words(words: list[str]) -> str:
    shown = ", ".join(repr(w[:40]) for w in words[:QUOTE_WORDS])
    return f"[{shown}]" if len(words) <= QUOTE_WORDS else f"[{shown}, ... ({len(words):,} words in all)]"
