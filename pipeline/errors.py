"""The pipeline's own exceptions.

Every problem with what a user fed in (a file, a band, a parameter) is an :class:`InputError`.
The command line turns it into exit status 2 and one line on stderr,
``error: <file>: <what is wrong>``; library callers catch it as a ``ValueError``.
"""

from __future__ import annotations

from collections.abc import Iterable
from os import PathLike

#: The most items a message lists; the rest are counted (a file of 2,000 columns or 500
#: datasets would otherwise make a line of many thousand characters).
LISTED = 12


class InputError(ValueError):
    """Bad input: a malformed, truncated or inconsistent file, or an argument the data refuse.

    Parameters
    ----------
    message : str
        What is wrong, naming the offending value.
    file : str or path-like, optional
        The file the problem was found in; ``None`` for a pure argument error.
    """

    def __init__(self, message: str, file: str | PathLike[str] | None = None):
        super().__init__(message)
        self.message = message
        self.file = None if file is None else str(file)

    def with_file(self, file: str | PathLike[str]) -> "InputError":
        """Return the same error attributed to `file` (keeps an existing attribution).

        Parameters
        ----------
        file : str or path-like
            The file the error concerns.

        Returns
        -------
        InputError
            The attributed error.
        """
        if self.file is not None:
            return self
        return InputError(self.message, file)

    def __str__(self) -> str:
        return f"{self.file}: {self.message}" if self.file else self.message


def located(err: InputError, manifest: str | None = None, key: str | None = None,
            intermediate: tuple = ()) -> str:
    """The text of an ``error:`` line for `err`: ``<file>: <what is wrong>``. For a campaign's
    recording (`manifest` and its `key`) it always names the entry: where the error lies in no
    file or in one of its `intermediate` files (an ingested CSV the user never wrote),
    ``<manifest>: recording <key>: <what is wrong>``; where in the user's file,
    ``<file>: <what is wrong> (recording <key>)``.

    Parameters
    ----------
    err : InputError
        The refusal.
    manifest : str, optional
        The campaign's manifest.
    key : str, optional
        The recording's key.
    intermediate : tuple
        Files made by the pipeline, not the user.

    Returns
    -------
    str
        The text after ``error:``.
    """
    own = {str(f) for f in intermediate if f is not None}
    if manifest and key and (err.file is None or err.file in own):
        return f"{manifest}: recording {key}: {err.message}"
    if manifest and key:
        return f"{err} (recording {key})"
    return str(err)


def listed(items: Iterable[object], sep: str = ", ", limit: int = LISTED) -> str:
    """`items` joined by `sep` for a message, the first `limit` of them and a count of the rest.

    Parameters
    ----------
    items : iterable
        What to list (each shown with ``str``).
    sep : str
        The separator.
    limit : int
        The most items shown.

    Returns
    -------
    str
        ``"a, b, c"``, or ``"a, b, ... (and 498 more)"``.

    Examples
    --------
    >>> listed(range(20), limit=3)
    '0, 1, 2, ... (and 17 more)'
    """
    items = [str(i) for i in items]
    if len(items) <= limit:
        return sep.join(items)
    return sep.join(items[:limit]) + f"{sep}... (and {len(items) - limit} more)"
