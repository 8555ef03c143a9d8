"""Public names of a package imported at their first use (PEP 562 module ``__getattr__``).

A package lists ``{name: module}`` and takes the two functions :func:`attach` makes, so that importing
the package loads none of its heavy modules (Pinocchio, numba, scipy) until a name is used.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable, Mapping
from typing import Any


def attach(package: str, names: Mapping[str, str], namespace: dict[str, Any],
           extra: Iterable[str] = ()) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:  # fmt: skip
    """``(__getattr__, __dir__)`` for the package ``package`` whose module namespace is ``namespace``.

    ``names`` maps each public name to the full name of the module defining it (a name equal to its
    module's last part is that module itself). The first access imports the module and stores the value
    in the namespace, so later ones are plain lookups. ``__dir__`` lists the public names and ``extra``.
    """

    def __getattr__(name: str) -> Any:
        module = names.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        mod = importlib.import_module(module)
        value = mod if module.rsplit(".", 1)[-1] == name else getattr(mod, name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted({*names, *extra})

    return __getattr__, __dir__
