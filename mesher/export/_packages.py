"""Optional Python packages a writer needs (netCDF4 for Exodus, h5py for MED)."""

from __future__ import annotations

import importlib

from ..errors import ExportError


def require_package(module: str, fmt: str):
    """Import ``module`` for the ``fmt`` writer, or say which package to install.

    Parameters
    ----------
    module : str
        Importable name, e.g. ``"netCDF4"``.
    fmt : str
        The format that needs it, for the message.

    Returns
    -------
    module

    Raises
    ------
    ExportError
        The package is not installed.
    """
    try:
        return importlib.import_module(module)
    except ImportError:
        raise ExportError(
            f"the {fmt} format needs the Python package {module!r}, which is not installed "
            f"(pip install {module})"
        ) from None
