"""Names of a package imported on first use (PEP 562 module ``__getattr__``).

A package lists its public names with the module each lives in; importing the package then
costs nothing, and a light submodule (an exception class, settings) can be imported without
pulling in the numerics and scipy.
"""

from __future__ import annotations

import importlib

__all__ = ["lazy_names"]


def lazy_names(package, table, namespace):
    """``(__getattr__, __dir__)`` for ``package`` whose name ``n`` lives in ``table[n]``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    table : dict of str
        Public name → the module it is imported from: absolute, or relative to ``package``
        (``".flight"``).
    namespace : dict
        The package's ``globals()``; a name, once imported, is stored there.

    Returns
    -------
    tuple of callable
        The package's ``__getattr__`` and ``__dir__``.
    """

    def __getattr__(name):
        try:
            module = table[name]
        except KeyError:
            raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = getattr(importlib.import_module(module, package), name)
        namespace[name] = value
        return value

    def __dir__():
        return sorted(set(namespace) | set(table))

    return __getattr__, __dir__
