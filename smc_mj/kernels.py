"""Compiled laws written beside their Python laws, without importing numba until one runs.

A controller, an estimator or a plant writes the compiled twin of its law in its own module,
as plain Python in numba's subset, under :func:`kernel`. Nothing here imports numba: a run on
the reference path pays nothing for the twins it does not use. When the compiled loop
(:mod:`smc_mj.harness.kernel_entry`) needs them, a kernel's :meth:`kernel.dispatcher` is
compiled over its module's globals with the kernels, MuJoCo C functions
(:func:`c_function`) and intrinsics (:func:`intrinsic`) it names resolved
(:func:`resolved`), so that numba sees dispatchers it can inline.

The records a compiled law reads and writes are named tuples (``collections.namedtuple``;
numba types them field by field): :class:`CompiledLaw` is what a controller offers the loop
and :class:`PlantKernel` what a plant does.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple, cast


class kernel:  # noqa: N801 - used as a decorator, like numba.njit
    """A function in numba's nopython subset, compiled on first use by the compiled loop.

    Called from Python it runs as plain Python (a test can step it against the Python
    law); :meth:`dispatcher` is its ``numba.njit`` form (after :func:`enable`)."""

    def __init__(self, fn: Callable, *, inline: Literal["never", "always"] = "never"):
        self.py_func = fn
        functools.update_wrapper(self, fn)
        self._dispatcher: Any = None
        self._inline = inline

    @classmethod
    def inline(cls, fn: Callable) -> kernel:
        """A kernel numba inlines into its callers' own code (``inline="always"``): for the
        small functions of every physics step, where passing the records as arguments (and
        their reference counts) would cost more than the work."""
        return cls(fn, inline="always")

    def __call__(self, *args):
        return self.py_func(*args)

    def dispatcher(self):
        """``numba.njit(py_func)``, built once (no disk cache of its own: the compiled loop's
        entry points are cached whole, :mod:`smc_mj.harness.kernel_entry`)."""
        if self._dispatcher is None:
            import types

            import numba

            enable()
            f = self.py_func
            # its own function object over its module's globals with the kernels and lazy
            # objects it names resolved: numba then sees dispatchers, which it can inline
            g = resolved(dict(f.__globals__), f.__code__.co_names)
            fn = types.FunctionType(f.__code__, g, f.__name__, f.__defaults__, f.__closure__)
            fn.__qualname__, fn.__module__, fn.__doc__ = f.__qualname__, f.__module__, f.__doc__
            self._dispatcher = numba.njit(fn, inline=self._inline)
        return self._dispatcher

    @property
    def where(self) -> str:
        """``module:qualname``, how an entry point imports it."""
        return f"{self.py_func.__module__}:{self.py_func.__qualname__}"

    def source_files(self) -> set[str]:
        """The files of this kernel and of every kernel it calls by a global name."""
        seen: set[int] = set()
        files: set[str] = set()

        def visit(k: kernel) -> None:
            if id(k) in seen:
                return
            seen.add(id(k))
            files.add(inspect.getsourcefile(k.py_func) or "")
            for name in k.py_func.__code__.co_names:
                g = k.py_func.__globals__.get(name)
                if isinstance(g, kernel):
                    visit(g)
                elif isinstance(g, _Lazy):
                    files.add(g.source_file)

        visit(self)
        return files


class _Lazy:
    """A numba object built on first use (a C function or an intrinsic)."""

    def __init__(self, make: Callable[[], Any], source_file: str):
        self._make, self._value, self.source_file = make, None, source_file

    def resolve(self):
        if self._value is None:
            enable()
            self._value = self._make()
        return self._value


def c_function(name: str, restype: str, *argtypes: str) -> _Lazy:
    """A C function of a library :func:`enable` loaded (MuJoCo's), by its symbol ``name``,
    with numba type names (``"void"``, ``"uintp"``, ``"intc"``) for its signature."""
    file = inspect.stack()[1].filename

    def make():
        from numba.core import types

        return types.ExternalFunction(name, getattr(types, restype)(*(getattr(types, a) for a in argtypes)))

    return _Lazy(make, file)


def intrinsic(build: Callable[[], Any]) -> _Lazy:
    """A ``numba.extending.intrinsic`` that ``build()`` (which may import numba) returns."""
    return _Lazy(build, inspect.getsourcefile(build) or "")


def resolved(namespace: dict, names=None) -> dict:
    """``namespace`` with its :class:`kernel` objects (of ``names``, default all) replaced by
    their dispatchers and its lazy objects by what they stand for (in place; returned)."""
    for name in list(namespace) if names is None else names:
        v = namespace.get(name)
        if isinstance(v, kernel):
            namespace[name] = v.dispatcher()
        elif isinstance(v, _Lazy):
            namespace[name] = v.resolve()
    return namespace


_LIBRARIES: list[Callable[[], str]] = []


def load_library(path: Callable[[], str]) -> None:
    """A shared library whose symbols :func:`c_function` names, loaded at :func:`enable`
    (``path()`` gives its file then; it may raise ``ImportError``)."""
    if path not in _LIBRARIES:
        _LIBRARIES.append(path)
        if _enabled:
            import llvmlite.binding as llvm  # type: ignore[import-untyped]

            llvm.load_library_permanently(path())


_enabled = False


def enable() -> None:
    """Import numba and load the libraries :func:`c_function` names (idempotent)."""
    global _enabled
    if _enabled:
        return
    import llvmlite.binding as llvm

    for path in _LIBRARIES:
        llvm.load_library_permanently(path())
    _enabled = True


class CompiledLaw(NamedTuple):
    """A controller's law for the compiled loop.

    ``law(c, k, t, x, y, ref, xs) -> (sigma, e_hat, u_demand)`` at sample ``k``, time ``t``
    [s]: ``x (n,)`` the plant's state view, ``y (p,)`` the measurement, ``ref (2,)`` the
    reference and its rate; it writes into ``xs (n,)`` the state it acted on (x or the
    observer's ``x_hat``). ``after(c, k, sigma, u, u_demand, xs, y, ref)`` then advances the
    controller's states with the applied ``u``. ``record``: the named tuple ``c`` (the
    controller's own arrays, advanced in place). Both are :class:`kernel` functions."""

    law: kernel
    after: kernel
    record: tuple


class PlantKernel(NamedTuple):
    """A plant's part of the compiled loop: the named tuple ``record`` its hooks read, and the
    hooks (:class:`kernel` functions of ``(mj, pk, ...)``; ``mj`` the MjData's arrays,
    :data:`smc_mj.plants.mujoco_c.MjArrays`):

    * ``state(mj, pk, x)``: the view's state into ``x`` at a sample;
    * ``rate(mj, pk, x, xd)``: its rate into ``xd`` after the sample's forward pass;
    * ``measure(mj, pk, y)``: the measurement row into ``y`` (the sensors' indices are the
      record's);
    * ``forces(m_ptr, d_ptr, t, j, mj, pk) -> bool``: the plant's own forces of physics step
      ``j`` at ``t`` (applied arrays cleared first; ``True``), or nothing (``False``);
    * ``actuate(pk, k, u, ctrl, act)``: the command ``u`` into ``ctrl`` at sample ``k``;
    * ``ended(mj, pk) -> bool``: the plant ends the run after this sample.

    ``reads_sensors``: a force law that reads ``sensordata`` at every physics step (the loop
    keeps the sensors on); ``limits``: ``(N, 2)`` the input range at each sample where the
    plant moves it (the vehicle's driver angle), else ``None``; ``restore()``: the law's state
    put back on the plant after a run (or ``None``)."""

    record: tuple
    state: kernel
    rate: kernel
    measure: kernel
    forces: kernel
    actuate: kernel
    ended: kernel
    reads_sensors: bool = False
    limits: Any = None
    restore: Callable[[], None] | None = None


@dataclass(frozen=True)
class NotCompiled:
    """Why a controller or a plant has no compiled law for this run (one line)."""

    reason: str

    def __bool__(self) -> bool:
        return False


def _build_bare():
    from numba.core import types
    from numba.extending import intrinsic as numba_intrinsic

    def uncounted(context, builder, ty: Any, value):
        if isinstance(ty, types.BaseTuple):  # a record inside a record
            members: list[Any] = list(cast(Any, ty))
            items = [uncounted(context, builder, t, builder.extract_value(value, i)) for i, t in enumerate(members)]
            return context.make_tuple(builder, ty, items)
        if not isinstance(ty, types.Array):
            return value
        ary = context.make_array(ty)(context, builder, value=value)
        out = context.make_array(ty)(context, builder)
        context.populate_array(
            out, data=ary.data, shape=ary.shape, strides=ary.strides, itemsize=ary.itemsize, meminfo=None
        )
        return out._getvalue()

    @numba_intrinsic
    def bare(typingctx, tup):
        if not isinstance(tup, types.BaseTuple):
            return None

        def codegen(context, builder, sig, args):
            return uncounted(context, builder, tup, args[0])

        return tup(tup), codegen

    return bare


#: ``bare(record)``: the record with its arrays as uncounted views (the same memory, shapes
#: and strides, no meminfo). The loop holds the caller's arrays for the whole call, and a
#: counted array taken out of a tuple in a helper costs an atomic add and subtract at every
#: physics step (measured: 11-13 % of the vehicle's loop, as much as its force law).
bare = intrinsic(_build_bare)
