"""The TOML reader of the running Python: ``tomllib`` (3.11+) or its backport ``tomli`` (3.10,
declared in pyproject.toml with a ``python_version < '3.11'`` marker). Same API either way."""

from __future__ import annotations

import sys

if sys.version_info >= (3, 11):
    import tomllib
else:  # Python 3.10
    import tomli as tomllib

TOMLDecodeError = tomllib.TOMLDecodeError
load = tomllib.load
loads = tomllib.loads

__all__ = ["TOMLDecodeError", "load", "loads"]
