"""TOML files (manifests, parameter files), read with :mod:`tomllib`; defects are InputErrors."""

from __future__ import annotations

import tomllib
from pathlib import Path

from pipeline.errors import InputError


def read_toml(path: str | Path, what: str = "file") -> dict:
    """The parsed TOML at `path`; `what` names the file in the error for a missing one.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        What it is, for the error.

    Returns
    -------
    dict
        The parsed TOML.

    Raises
    ------
    InputError
        A missing file or a TOML error (with its line).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"no such {what}", path)
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"not valid TOML ({err})", path) from None
    except UnicodeDecodeError:
        raise InputError("not a UTF-8 text file", path) from None
    except RecursionError:  # tomllib recurses once per level of nesting
        raise InputError("nested too deeply to read (arrays or tables within each other beyond "
                         "Python's recursion limit)", path) from None
