"""Compiled builds of the batch engine's rules (Numba), and the switch between them and NumPy.

The NumPy rules are the reference: a kernel is the same rule written row by row, tested
bit-for-bit against it on random batches. Kernels run when numba is installed, unless
``BABBLELAB_KERNELS=numpy``. Each kernel compiles on its first call and the build is cached
on disk (in the environment's own ``var/``, not the user's home), so a machine pays the
compilation once and every later process loads it in milliseconds.
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from importlib.util import find_spec
from pathlib import Path
from typing import Any

SWITCH = "BABBLELAB_KERNELS"
CACHE_DIR = Path(sys.prefix) / "var" / "babblelab-numba-cache"
# Smaller batches (a live session is a batch of one) run the NumPy rules: loading numba and the
# compiled rules costs a process about half a second of CPU, more than they save on few rows.
# Both give the same bits, so the choice changes only the time.
MIN_ROWS = 1000
# Loading them costs a process about 0.4 s of CPU however much it then runs (warm cache, default
# study, 2 cores: importing numba 0.18-0.20 s, the first kernel's cache load with numba's own
# set-up 0.17 s, each later one 5-10 ms), which the compiled rules win back only on a long run:
# `simulate --sessions N` took 0.48/0.87 s CPU with the NumPy/compiled rules at N = 1000, 0.84/0.90
# at 10,000, 1.28/1.06 at 20,000 and 2.73/1.54 at 50,000 (2 conditions, at most 30 trials each).
# So a run that says how many row-trials it has at most (``expecting``) loads them from this many
# on (12,500 sessions a condition there; at 12,000 the NumPy rules took 1.01 s against 1.11-1.18 s
# compiled); a process that has loaded them uses them.
WORTH_LOADING = 750_000
_state: dict[str, Any] = {"on": os.environ.get(SWITCH, "numba") != "numpy" and find_spec("numba") is not None,
                          "min_rows": MIN_ROWS, "expected": None, "loaded": False, "forced": False}


def on(rows: int) -> bool:
    """Whether the rules run compiled for a batch of ``rows`` rows."""
    if not _state["on"] or rows < _state["min_rows"]:
        return False
    expected = _state["expected"]
    return bool(_state["forced"]) or expected is None or expected >= WORTH_LOADING or bool(_state["loaded"])


@contextmanager
def expecting(row_trials: int) -> Iterator[None]:
    """Inside the block, the work ahead is at most ``row_trials`` rows × trials: below
    ``WORTH_LOADING`` the NumPy rules run, unless the compiled ones are loaded already."""
    before = _state["expected"]
    _state["expected"] = row_trials
    try:
        yield
    finally:
        _state["expected"] = before


@contextmanager
def using(compiled: bool) -> Iterator[None]:
    """Run the rules compiled (for batches of any size, however short the run says it is) or in
    NumPy inside the block (tests compare the two)."""
    before = {key: value for key, value in _state.items() if key != "loaded"}  # loaded stays loaded
    if compiled and find_spec("numba") is None:
        raise RuntimeError("numba is not installed, so the compiled rules cannot run")
    _state.update(on=compiled, min_rows=0, forced=True)
    try:
        yield
    finally:
        _state.update(before)


def _cache_dir() -> Path:
    """The environment's own cache, or a private one in the temporary directory when the
    environment is read-only (a system-wide install): never beside the sources or in $HOME."""
    try:
        CACHE_DIR.mkdir(parents=True, exist_ok=True)
        if os.access(CACHE_DIR, os.W_OK):
            return CACHE_DIR
    except OSError:
        pass
    return Path(tempfile.gettempdir()) / f"babblelab-numba-cache-{os.getuid()}"


def _numba() -> Any:
    # Before the first import: numba reads its cache location then.
    os.environ.setdefault("NUMBA_CACHE_DIR", str(_cache_dir()))
    import numba

    if "numba.np.arraymath" not in sys.modules:
        with _without(_BLAS_PROBE):
            import numba.np.arraymath
    return numba


# numba's array rules probe for a BLAS by importing scipy.linalg (about 0.2 s of CPU) when the
# first kernel loads; no kernel of ours uses BLAS, so the probe is made to find none, unless
# scipy.linalg is loaded already (then the probe costs nothing and finds it).
_BLAS_PROBE = "scipy.linalg"


class _RefuseImport:
    """A finder that refuses to import one package (and its submodules) while it is installed."""

    def __init__(self, package: str):
        self.package = package

    def find_spec(self, name: str, path: Any = None, target: Any = None) -> None:
        if name == self.package or name.startswith(self.package + "."):
            raise ImportError(f"{name} is not imported while the compiled rules load")
        return None


@contextmanager
def _without(package: str) -> Iterator[None]:
    if package in sys.modules:
        yield
        return
    finder = _RefuseImport(package)
    sys.meta_path.insert(0, finder)
    try:
        yield
    finally:
        sys.meta_path.remove(finder)


class Kernel:
    """A function compiled on its first call (so importing a rule's module never loads numba)."""

    def __init__(self, function: Callable[..., Any], inline: bool = False):
        self.function = function
        self.inline = inline
        self.__name__ = function.__name__
        self.__doc__ = function.__doc__
        self._compiled: Callable[..., Any] | None = None

    def compiled(self) -> Callable[..., Any]:
        if self._compiled is None:
            # A kernel calls other kernels by their global names, and numba can only call what
            # it compiled: those names are pointed at the compiled builds first (Python callers
            # of them get the same function, compiled).
            names = self.function.__globals__
            for name in self.function.__code__.co_names:
                if isinstance(names.get(name), Kernel):
                    names[name] = names[name].compiled()
            # error_model="numpy": a division by zero gives inf or NaN, as in the NumPy rules.
            options = {"inline": "always"} if self.inline else {}
            self._compiled = _numba().njit(cache=True, nogil=True, error_model="numpy", **options)(self.function)
            _state["loaded"] = True
        return self._compiled

    def __call__(self, *args: Any) -> Any:
        compiled = self._compiled if self._compiled is not None else self.compiled()  # one call less, every trial
        return compiled(*args)


def kernel(function: Callable[..., Any]) -> Kernel:
    return Kernel(function)


def step(function: Callable[..., Any]) -> Kernel:
    """A piece of a kernel, inlined into the kernels that call it: a call that passes arrays
    costs reference counting per array, more than a few arithmetic operations of a row."""
    return Kernel(function, inline=True)


class _Intrinsic(Kernel):
    """A piece of machine code numba has no Python for, built on first use like a kernel."""

    def __init__(self, build: Callable[[], Any], name: str, doc: str):
        super().__init__(build)
        self.__name__, self.__doc__ = name, doc

    def compiled(self) -> Callable[..., Any]:
        if self._compiled is None:
            _numba()
            self._compiled = self.function()
        return self._compiled


def _build_prefetch() -> Any:
    from llvmlite import ir
    from numba.core import cgutils, types
    from numba.extending import intrinsic

    @intrinsic
    def prefetch(typingctx: Any, array: Any, index: Any) -> Any:
        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            table = context.make_array(signature.args[0])(context, builder, args[0])
            offset = builder.mul(context.cast(builder, args[1], signature.args[1], types.intp), table.itemsize)
            address = builder.inttoptr(builder.add(builder.ptrtoint(table.data, ir.IntType(64)), offset),
                                       ir.PointerType())
            i32 = ir.IntType(32)
            hint = cgutils.get_or_insert_function(builder.module, ir.FunctionType(ir.VoidType(), [ir.PointerType(), i32, i32, i32]),
                                                  "llvm.prefetch.p0")
            builder.call(hint, [address, ir.Constant(i32, 0), ir.Constant(i32, 3), ir.Constant(i32, 1)])  # read, keep, data
            return context.get_dummy_value()

        return types.none(array, index), codegen

    return prefetch


# Inside a kernel: ``prefetch(table, k)`` asks the CPU to bring in the cache line of element k of
# the C-ordered ``table`` (flat) while other rows are worked on: a hint, nothing is read, nothing can fail.
prefetch = _Intrinsic(_build_prefetch, "prefetch", "a read prefetch of the cache line of table's flat element k")
