"""The export formats' optional dependencies, imported when used.

pyarrow (parquet), av (PyAV: video) and zarr + numcodecs come with the `export` extra
(`pip install "dexforce-studio[export]"`, which `make install` installs); the rest of the
project runs without them, and an export without them fails with a message naming it.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from dexforce_core.errors import MissingDependencyError

EXTRA = "export"


def require(module: str) -> ModuleType:
    """`import module`, or MissingDependencyError naming the extra that installs it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        package = module.split(".")[0]
        raise MissingDependencyError(
            f"exporting needs the Python package {package!r} ({exc}); install it with "
            f'pip install "dexforce-studio[{EXTRA}]"'
        ) from None
