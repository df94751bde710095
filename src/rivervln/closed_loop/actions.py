"""An action as the closed loop takes it: an array of real numbers, or a named error.

An agent's (or an env user's) action is body-frame increments (dx m, dy m, dyaw rad). Anything numpy
reads as real numbers (floats, integers, booleans; a list, a tuple, an array or a tensor of them) is
taken, as before; an array of text, of complex numbers or of Python objects, and a ragged list, are an
:class:`~rivervln.errors.ActionError` naming what was given ("1.5" is no increment, and a complex
number's imaginary part would be dropped), never numpy's traceback. Its shape and finiteness are the
caller's to check (the env wants (6, 3), the session (K >= 3, 3)).
"""

from __future__ import annotations

import numpy as np

from rivervln.errors import ActionError

REAL_KINDS = "biuf"  # numpy's kinds of booleans, signed and unsigned integers, floats


def real_array(action, what: str = "an action") -> np.ndarray:
    """``action`` as a float64 array; :class:`ActionError` where it is not an array of real numbers."""
    try:
        array = np.asarray(action)
    except (TypeError, ValueError, OverflowError) as exc:  # a ragged list, an object numpy cannot take
        raise ActionError(f"{what} is an array of real numbers (body-frame increments dx m, dy m, dyaw rad); got "
                          f"{type(action).__name__} numpy cannot read as one ({str(exc)[:80]})") from None
    if array.dtype.kind not in REAL_KINDS:
        raise ActionError(f"{what} is an array of real numbers (body-frame increments dx m, dy m, dyaw rad); got "
                          f"an array of {array.dtype} ({_kind(array.dtype)})")
    return array.astype(np.float64, copy=False)


def _kind(dtype: np.dtype) -> str:
    return {"c": "complex numbers", "U": "text", "S": "bytes", "O": "Python objects (or a ragged list)",
            "M": "dates", "m": "time spans", "V": "records"}.get(dtype.kind, "no numbers")
