"""The Monte Carlo's arithmetic as compiled C, where a C compiler is at hand.

numpy evaluates the dynamics and obstacles one array operation at a time, each a pass over
memory; the same program in C carries a block of samples step by step with every
intermediate in registers, the obstacles' loop in the processor's vectors (underwater_feasible:
22 ms per 65,536-sample chunk where numpy's arithmetic takes 55-80 ms; with numpy's random
numbers, which both need, 3.55 against 1.47 million samples per second in two workers). The
C program is generated from the problem's expression trees with the operations of the numpy
path in the same order (Horner's scheme for the same sums of monomials, sums and products
left to right, powers by repeated squaring, sin and cos from the C library, which numpy calls
too), compiled with ``-ffp-contract=off`` (no fused multiply-adds: every operation rounds as
numpy's does), and given the same random numbers, drawn by numpy in the same order; the
counts are the numpy path's.

The library is built once per program text, compiler, platform and processor and kept in the
cache directory (``native/``). Without a compiler (or with ``RISKPLAN_NATIVE=0``) the numpy
path runs; :func:`kernel` returns None and :func:`unavailable` says why.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import os
import shlex
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from riskplan.cachedir import cache_dir
from riskplan.spec.expressions import Tree
from riskplan.verify.kernels import horner_scheme

#: seconds a compile may take before the numpy path is used instead
COMPILE_TIMEOUT = 60
FLAGS = ("-O3", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math", "-fno-math-errno")
#: tried first: the obstacles' loop in the machine's widest vectors (aerial's six balls:
#: 2.5x faster); where the compiler refuses them, the build runs without
MACHINE_FLAGS = ("-march=native",)
ENTRY = "riskplan_simulate"

#: (n, k0, k1, T, dt, controls, state, params, noise, hits, any_hit, total, total_sq, kept, keep, reached, ref)
_ARGS = [ctypes.c_int64] * 4 + [ctypes.c_double] + [ctypes.c_void_p] * 9 + [ctypes.c_int64] + [ctypes.c_void_p] * 2

#: per process: the kernel (or None) of each program content, why it is None, and the
#: program text, compiler and library name (written once even while the library is not built)
_LOADED: dict[Any, Any] = {}
_WHY: dict[Any, str] = {}
_TARGETS: dict[Any, tuple[str, list[str], str]] = {}


class Unsupported(Exception):
    """The problem uses something the C program does not write (then numpy runs)."""


class _Program:
    """Straight-line C for several trees: each distinct subtree once, into its own ``const
    double``, in the numpy path's order of operations."""

    def __init__(self, names: dict[str, str], prefix: str):
        self.names = names
        self.prefix = prefix
        self.lines: list[str] = []
        self._done: dict[Any, str] = {}

    def _new(self, text: str) -> str:
        name = f"{self.prefix}{len(self.lines)}"
        self.lines.append(f"const double {name} = {text};")
        return name

    def tree(self, tree: Tree) -> str:
        if tree in self._done:
            return self._done[tree]
        kind = tree[0]
        if kind == "num":
            out = _literal(tree[1])
        elif kind == "sym":
            if tree[1] not in self.names:
                raise Unsupported(f"symbol {tree[1]}")
            out = self.names[tree[1]]
        elif kind in ("add", "mul"):
            op = " + " if kind == "add" else " * "
            out = self.tree(tree[1][0])
            for child in tree[1][1:]:
                out = self._new(out + op + self.tree(child))
        elif kind == "neg":
            out = self._new(f"-{self.tree(tree[1])}")
        elif kind == "div":
            out = self._new(f"{self.tree(tree[1])} / {self.tree(tree[2])}")
        elif kind == "pow":
            out = self._pow(self.tree(tree[1]), tree[2])
        elif kind == "call" and tree[1] in ("sin", "cos"):
            out = self._new(f"{tree[1]}({self.tree(tree[2])})")
        else:
            raise Unsupported(f"operation {kind}")
        self._done[tree] = out
        return out

    def _pow(self, base: str, n: int) -> str:
        if n == 0:
            return self._new(f"{self._new(f'{base} * 0.0')} + 1.0")
        if n < 0:
            return self._new(f"1.0 / {self._pow(base, -n)}")
        result, square = None, base
        while n:
            if n & 1:
                result = square if result is None else self._new(f"{result} * {square}")
            n >>= 1
            if n:
                square = self._new(f"{square} * {square}")
        assert result is not None
        return result

    def obstacle(self, tree: Tree) -> str:
        """An obstacle's value: by Horner's scheme where the numpy path uses it."""
        scheme = horner_scheme(tree)
        return self.tree(tree) if scheme is None else self._horner(scheme)

    def _horner(self, scheme: Any) -> str:
        if not isinstance(scheme, tuple):
            return _literal(float(scheme))
        name, parts = scheme
        if name not in self.names:
            raise Unsupported(f"symbol {name}")
        x = self.names[name]
        value = self._horner(parts[0])
        for part in parts[1:]:
            value = self._new(f"{value} * {x}")
            if part is not None:
                value = self._new(f"{value} + {self._horner(part)}")
        return value


def _literal(value: Any) -> str:
    if not np.isfinite(value := float(value)):
        raise Unsupported("a number that is not finite")
    return f"({value.hex()})"


#: samples per block: a block's states and parameters stay in the CPU cache from step to step
BLOCK = 256


def source(problem: Any) -> str:
    """The C program for ``problem``: one function that advances ``n`` samples from step
    ``k0`` to step ``k1``, a block of samples at a time and, within a block, step by step
    (observing the obstacles at each, and the goal after T). Each step reads one cache line
    per array for eight samples, so the hardware's prefetch keeps up however many
    parameters there are (sample by sample, aerial's 27 parameter and noise arrays made
    every step wait on memory), and the samples of a block are independent, so their
    arithmetic overlaps."""
    states, params = list(problem.states), list(problem.parameters)
    names = {"t": "t", "k": "kd", "dt": "dt", "pi": _literal(np.pi)}
    names.update({s: f"x{j}" for j, s in enumerate(states)})
    names.update({p: f"p{j}" for j, p in enumerate(params)})
    ns, no = len(states), len(problem.obstacles)
    lines = ["#include <math.h>", "#include <stdint.h>",
             f"void {ENTRY}(int64_t n, int64_t k0, int64_t k1, int64_t T, double dt,",
             "    const double *restrict controls, double *restrict state, const double *restrict params,",
             "    const double *restrict noise, int64_t *restrict hits, uint8_t *restrict any_hit,",
             "    double *restrict total, double *restrict total_sq, double *restrict kept,",
             "    int64_t keep, int64_t *restrict reached, const double *restrict ref) {",
             f"  for (int64_t b0 = 0; b0 < n; b0 += {BLOCK}) {{",
             f"    const int64_t b1 = b0 + {BLOCK} < n ? b0 + {BLOCK} : n;",
             "    for (int64_t k = k0; k < k1; k++) {",
             "      const double t = (double)k * dt; const double kd = (double)k; (void)t; (void)kd;",
             f"      int64_t count[{max(no, 1)}] = {{0}};",
             f"      double sum[{ns}] = {{0}}, sum_sq[{ns}] = {{0}};",
             "      for (int64_t i = b0; i < b1; i++) {"]
    loads = [f"        const double x{j} = state[{j} * n + i];" for j in range(ns)]
    loads += [f"        const double p{j} = params[{j} * n + i];" for j in range(len(params))]
    lines += loads + _observe(problem, names) + ["      }", "      for (int64_t i = b0; i < b1; i++) {"]
    lines += loads + _sums(ns) + _step(problem, names) + ["      }"]
    lines += [f"      hits[{o} * (T + 1) + k] += count[{o}];" for o in range(no)]
    lines += [f"      total[k * {ns} + {j}] += sum[{j}]; total_sq[k * {ns} + {j}] += sum_sq[{j}];"
              for j in range(ns)]
    lines.append("    }")
    if problem.goal is not None:
        goal = _Program(names, "g")
        value = goal.tree(problem.goal.p.tree)  # as written, as the numpy path evaluates it
        lines += ["    if (k1 == T + 1) {",
                  "      const double t = (double)T * dt; const double kd = (double)T; (void)t; (void)kd;",
                  "      int64_t inside = 0;",
                  "      for (int64_t i = b0; i < b1; i++) {"]
        lines += [f"        const double x{j} = state[{j} * n + i];" for j in range(ns)]
        lines += [f"        const double p{j} = params[{j} * n + i];" for j in range(len(params))]
        lines += [f"        {line}" for line in goal.lines]
        lines += [f"        inside += {value} <= 0.0;", "      }", "      reached[0] += inside;", "    }"]
    lines += ["  }", "}", ""]
    return "\n".join(lines)


def _observe(problem: Any, names: dict[str, str]) -> list[str]:
    """Sample i's part of step k's counts: each obstacle hit (arithmetic and comparisons
    only, so that the compiler may do several samples at once)."""
    program = _Program(names, "o")
    values = [program.obstacle(o.p.tree) for o in problem.obstacles]
    lines = [f"        {line}" for line in program.lines]
    lines += [f"        const int h{o} = {value} <= 0.0; count[{o}] += h{o};" for o, value in enumerate(values)]
    if values:
        hit = " | ".join(f"h{o}" for o in range(len(values)))
        lines.append(f"        any_hit[i] |= (uint8_t)((k >= 1) & ({hit}));")
    return lines


def _sums(ns: int) -> list[str]:
    """Sample i's part of the sums of the states' differences from the reference path (and
    its kept values)."""
    lines = []
    for j in range(ns):
        lines.append(f"        {{ const double c = x{j} - ref[k * {ns} + {j}]; sum[{j}] += c; sum_sq[{j}] += c * c; }}")
        lines.append(f"        if (i < keep) kept[(k * keep + i) * {ns} + {j}] = x{j};")
    return lines


def _step(problem: Any, names: dict[str, str]) -> list[str]:
    """Sample i from step k to k + 1 (before T), with step k's controls and noise."""
    controls, noise = [u.name for u in problem.controls], list(problem.noise)
    program = _Program({**names, **{u: f"u{j}" for j, u in enumerate(controls)},
                        **{w: f"w{j}" for j, w in enumerate(noise)}}, "d")
    updates = [program.tree(problem.dynamics[s].tree) for s in problem.states]
    lines = ["        if (k < T) {"]
    lines += [f"          const double u{j} = controls[k * {len(controls)} + {j}];" for j in range(len(controls))]
    lines += [f"          const double w{j} = noise[((k - k0) * {len(noise)} + {j}) * n + i];"
              for j in range(len(noise))]
    lines += [f"          {line}" for line in program.lines]
    lines += [f"          state[{j} * n + i] = {value};" for j, value in enumerate(updates)]
    lines.append("        }")
    return lines


def compiler() -> list[str] | None:
    """The C compiler's command: ``CC`` from the environment, else the one Python was built
    with, else ``cc``; None if none of them is on the path."""
    for text in (os.environ.get("CC"), sysconfig.get_config_var("CC"), "cc", "gcc", "clang"):
        command = shlex.split(text or "")
        if command and shutil.which(command[0]):
            return command
    return None


def _library_dir() -> Path:
    return cache_dir() / "native"


def _build(code: str, command: list[str], path: Path) -> None:
    """Compile ``code`` into ``path`` (written whole or not at all), for this machine's
    processor where the compiler can."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=path.parent) as work:
        c_file = Path(work) / "kernel.c"
        c_file.write_text(code)
        out = Path(work) / path.name
        for extra in (MACHINE_FLAGS, ()):
            run = subprocess.run([*command, *FLAGS, *extra, "-o", str(out), str(c_file), "-lm"],
                                 capture_output=True, text=True, timeout=COMPILE_TIMEOUT)
            if run.returncode == 0 and out.exists():
                os.replace(out, path)
                return
        said = (run.stderr or run.stdout).strip()[:400]
        raise OSError(f"{command[0]} exited with status {run.returncode}" + (f": {said}" if said else ""))


def _processor() -> str:
    """What tells this machine's processor from another's (the library is built for it):
    its model and feature flags where Linux says them."""
    import platform

    text = platform.machine() + platform.processor()
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(("model name", "flags", "Features", "CPU part")):
                text += line
                if line.startswith(("flags", "Features")):
                    break
    return text


def _content(problem: Any) -> tuple[Any, ...]:
    """What the C program is made of."""
    return (tuple(problem.states), tuple(problem.noise), tuple(problem.parameters),
            tuple(u.name for u in problem.controls), tuple(o.p.tree for o in problem.obstacles),
            tuple(problem.dynamics[s].tree for s in problem.states),
            problem.goal.p.tree if problem.goal is not None else None)


def kernel(problem: Any, build: bool = True) -> Any | None:
    """The compiled simulation function for ``problem``, loaded from the cache (once per
    process) or, with ``build``, built first; None where the numpy path must run."""
    if os.environ.get("RISKPLAN_NATIVE", "1").strip().lower() in ("0", "false", "no", "off"):
        _WHY["off"] = OFF
        return None
    _WHY.pop("off", None)
    content = _content(problem)
    if content in _LOADED:
        return _LOADED[content]
    function, why = _kernel(problem, content, build)
    if function is not None or why != NOT_BUILT:
        _LOADED[content] = function
    if why is None:
        _WHY.pop(content, None)
    else:
        _WHY[content] = why
    return function


def _kernel(problem: Any, content: tuple[Any, ...], build: bool) -> tuple[Any | None, str | None]:
    if content not in _TARGETS:
        try:
            code = source(problem)
        except Unsupported as exc:
            return None, f"not written in C: {exc}"
        command = compiler()
        if command is None:
            return None, "no C compiler (set CC)"
        key = hashlib.sha256("|".join([code, " ".join(command), *FLAGS, *MACHINE_FLAGS, sys.platform,
                                       sysconfig.get_platform(), _processor()]).encode()).hexdigest()[:32]
        _TARGETS[content] = code, command, f"{key}{sysconfig.get_config_var('SHLIB_SUFFIX') or '.so'}"
    code, command, name = _TARGETS[content]
    path = _library_dir() / name
    try:
        if not path.exists():
            if not build:
                return None, NOT_BUILT
            _build(code, command, path)
        with contextlib.suppress(OSError):
            os.utime(path)
        function = getattr(ctypes.CDLL(str(path)), ENTRY)
    except (OSError, subprocess.SubprocessError, AttributeError) as exc:
        return None, f"could not build the C kernel: {exc}"
    function.argtypes = _ARGS
    function.restype = None
    return function, None


def unavailable(problem: Any) -> str | None:
    """Why the last :func:`kernel` call for ``problem`` gave None (None if it did not)."""
    return _WHY.get("off") or _WHY.get(_content(problem))


def _pointer(array: np.ndarray) -> int:
    return array.ctypes.data


#: what :func:`unavailable` says where the user turned the kernel off, and where the kernel
#: was not in the cache and too few samples were asked for to be worth building it
OFF = "RISKPLAN_NATIVE is off"
NOT_BUILT = "not built for so few samples"
#: the fewest samples for which a kernel not yet in the cache is built (0.4-1.4 s once; it
#: then serves every later run of the problem, whatever the plan)
BUILD_FROM = 500_000

#: random numbers drawn ahead per call of the kernel (the noise of a group of steps)
GROUP_VALUES = 1 << 21


def run_chunk(function: Any, problem: Any, controls: np.ndarray, size: int, rng: np.random.Generator,
              keep: int, ref: np.ndarray) -> tuple[np.ndarray, int, int, np.ndarray, np.ndarray, np.ndarray | None]:
    """One chunk through the compiled kernel, drawing the initial states, the parameters and
    then each step's noise in the numpy path's order. Returns (hits per obstacle and step,
    goal reached, trajectory hits, sums and sums of squares of the states' differences from
    ``ref``, the reference path, kept states)."""
    T, states, noise = problem.steps, list(problem.states), list(problem.noise.values())
    ns = len(states)
    ref = np.ascontiguousarray(ref, dtype=float)
    state = np.empty((ns, size))
    for j, s in enumerate(states):
        state[j] = problem.initial[s].sample(rng, size)
    params = np.empty((max(len(problem.parameters), 1), size))
    for j, d in enumerate(problem.parameters.values()):
        params[j] = d.sample(rng, size)
    hits = np.zeros((len(problem.obstacles), T + 1), dtype=np.int64)
    any_hit = np.zeros(size, dtype=np.uint8)
    total = np.zeros((T + 1, ns))
    total_sq = np.zeros((T + 1, ns))
    kept = np.zeros((T + 1, keep, ns)) if keep else np.zeros(1)
    reached = np.zeros(1, dtype=np.int64)
    plan = np.ascontiguousarray(controls, dtype=float).reshape(T, -1) if T else np.zeros((0, 1))
    group = max(1, GROUP_VALUES // max(len(noise) * size, 1))
    k0 = 0
    while k0 <= T:
        k1 = min(T + 1, k0 + group)
        draws = np.empty((max(min(k1, T) - k0, 0), max(len(noise), 1), size))
        for k in range(draws.shape[0]):
            for j, d in enumerate(noise):
                draws[k, j] = d.sample(rng, size)
        function(size, k0, k1, T, float(problem.dt), _pointer(plan), _pointer(state), _pointer(params),
                 _pointer(draws), _pointer(hits), _pointer(any_hit), _pointer(total), _pointer(total_sq),
                 _pointer(kept), keep, _pointer(reached), _pointer(ref))
        k0 = k1
    return (hits, int(reached[0]), int(np.count_nonzero(any_hit)), total, total_sq,
            kept if keep else None)
