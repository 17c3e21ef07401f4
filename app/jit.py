"""The package's numba kernels, and how they run before they are compiled.

Every kernel is declared with :func:`kernel` (``numba.njit(cache=True)``). On a fresh
install nothing is in numba's on-disk cache and compiling all of them takes 10-40 s on
two cores. While :func:`run_as_python` is on, a kernel that has no compiled code in this
process runs its own Python source instead (with its callees' Python sources: one
interpreted call tree, no dispatch per inner call), so a first plan of a small grid
needs no compiler at all while a helper process fills the cache
(:mod:`app.tools.kernels`). Same source, same arithmetic: the plan is the same.

Turning it off goes back to numba's own path: load from the cache, else compile.
"""

from __future__ import annotations

import functools
import sys
import threading
import types
from collections.abc import Callable
from typing import Any, TypeVar, overload

from app._numba_cache import ensure_cache_dir

ensure_cache_dir()  # before the first kernel is declared with cache=True

import numba.core.registry  # noqa: E402
import numpy as np  # noqa: E402
from numba.cpython.unsafe.numbers import leading_zeros, trailing_zeros  # noqa: E402

_F = TypeVar("_F", bound=Callable[..., Any])

_kernels: list[Any] = []
_twins: dict[int, types.FunctionType] = {}
_entries: dict[int, Callable[..., Any]] = {}
_twins_lock = threading.Lock()
_python = False
_until: Callable[[], bool] | None = None


def _clz64(x: Any) -> int:
    return 64 - int(x).bit_length()


def _ctz64(x: Any) -> int:
    v = int(x)
    return (v & -v).bit_length() - 1 if v else 64


# numba intrinsics the kernels use, and what they compute in Python (a uint64 argument)
_PYTHON_OF_INTRINSIC: dict[int, Callable[[Any], int]] = {
    id(leading_zeros): _clz64,
    id(trailing_zeros): _ctz64,
}


@overload
def kernel(fn: _F, /) -> _F: ...
@overload
def kernel(*, inline: bool = False, nogil: bool = False) -> Callable[[_F], _F]: ...
def kernel(
    fn: _F | None = None, /, *, inline: bool = False, nogil: bool = False
) -> _F | Callable[[_F], _F]:
    """``numba.njit(cache=True)``; ``inline=True`` inlines it into its callers' numba IR
    (``inline="always"``: for small helpers only, each caller recompiles it)."""

    def wrap(f: _F) -> _F:
        d: Any = numba.njit(cache=True, nogil=nogil, inline="always" if inline else "never")(f)
        # numba's C dispatcher calls ``_compile_for_args`` when it has no compiled code for
        # the argument types, and calls whatever that returns (numba 0.68, _dispatcher.c
        # compile_and_invoke): the one hook between "not compiled" and "compile now".
        d._compile_for_args = functools.partial(_compile_or_python, d, d._compile_for_args)
        _kernels.append(d)
        return d  # type: ignore[no-any-return]  # a dispatcher is called like f

    return wrap if fn is None else wrap(fn)


def run_as_python(on: bool, until: Callable[[], bool] | None = None) -> None:
    """While on, kernels without compiled code in this process run as Python; ``until``
    (checked at each such call) turns it off once it returns True (the cache is full)."""
    global _python, _until
    _python, _until = on, until


def running_as_python() -> bool:
    """True while kernels run as Python (:func:`run_as_python`)."""
    global _python
    if _python and _until is not None and _until():
        _python = False
    return _python


def _compile_or_python(d: Any, compile_for_args: Callable[..., Any], *args: Any, **kws: Any) -> Any:
    if running_as_python():
        with _twins_lock:
            entry = _entries.get(id(d))
            if entry is None:
                entry = _entries[id(d)] = _entry(_python_of(d))
        return entry
    _load_numba_targets()
    return compile_for_args(*args, **kws)


_targets_lock = threading.Lock()
_BLAS_MODULE = "scipy.linalg.cython_blas"


def _load_numba_targets() -> None:
    """Import numba's array implementations without its BLAS probe.

    numba 0.68 loads ``numba.np.arraymath`` with its target registries on the first
    kernel a process loads from the cache, and that module's import-time check for a
    BLAS (``_check_blas``, for ``np.dot``) imports all of ``scipy.linalg``: about 40 % of
    the cache load of a warm ``narrowspace plan`` (0.2 of 0.5 s on two busy cores). No
    kernel here calls BLAS (tests/test_jit.py checks their sources), so the probe is
    made to find none; numba's ``np.dot`` then falls back to its own loop, and
    ``scipy.linalg`` imports as usual afterwards.
    """
    if "numba.np.arraymath" in sys.modules:
        return
    with _targets_lock:
        if "numba.np.arraymath" in sys.modules:
            return
        hide = _BLAS_MODULE not in sys.modules
        if hide:
            sys.modules[_BLAS_MODULE] = None  # type: ignore[assignment]  # import fails
        try:
            import numba.np.arraymath  # noqa: F401
        finally:
            if hide and sys.modules.get(_BLAS_MODULE, 0) is None:
                del sys.modules[_BLAS_MODULE]


def _entry(twin: Callable[..., Any]) -> Callable[..., Any]:
    def run(*args: Any) -> Any:
        # numba wraps unsigned integers and makes NaN and inf silently; numpy's scalars
        # do the same arithmetic but warn
        with np.errstate(over="ignore", invalid="ignore"):
            return twin(*args)

    return run


def python_of(d: Any) -> types.FunctionType:
    """The kernel's Python source as a function whose callees are theirs too (tests
    compare it with the compiled kernel)."""
    with _twins_lock:
        return _python_of(d)


def _python_of(d: Any) -> types.FunctionType:
    twin = _twins.get(id(d))
    if twin is not None:
        return twin
    f = d.py_func
    scope: dict[str, Any] = dict(sys.modules[f.__module__].__dict__)
    twin = types.FunctionType(f.__code__, scope, f.__name__, f.__defaults__, f.__closure__)
    twin.__kwdefaults__ = f.__kwdefaults__
    twin.__qualname__ = f.__qualname__
    _twins[id(d)] = twin  # before the callees: a kernel may call itself
    for name, value in list(scope.items()):
        if isinstance(value, numba.core.registry.CPUDispatcher) and value in _kernels:
            scope[name] = _python_of(value)
        elif id(value) in _PYTHON_OF_INTRINSIC:
            scope[name] = _PYTHON_OF_INTRINSIC[id(value)]
    return twin


def kernels() -> tuple[Any, ...]:
    """Every dispatcher declared with :func:`kernel` (in the modules imported so far)."""
    return tuple(_kernels)
