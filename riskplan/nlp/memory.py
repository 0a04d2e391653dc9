"""How much memory a transcription of a compiled system needs, and how much there is."""

from __future__ import annotations

from riskplan.compile.model import CompiledSystem


def memory_estimate(system: CompiledSystem, transcription: str) -> int:
    """Bytes the solve needs beyond the interpreter, roughly. Single shooting: the forward
    sensitivities of the moments (n x k*nu at step k, T^2 n nu / 2 numbers), the dense
    constraint Jacobian (rows x T*nu) and the KKT matrix, times 8 for the copies CasADi's
    work vectors and MUMPS keep (calibrated on underwater: peak resident memory 137, 336 and
    784 MB at T = 80, 160 and 320, 125 MB at T = 10); multiple shooting: T blocks of the
    KKT matrix, each about (n + nu)^2 numbers, many times over, with n the states where the
    means are its variables (riskplan.nlp.means)."""
    n, nu, T = system.size, max(len(system.controls), 1), system.steps
    if transcription != "single" and system.in_means:
        n = len(system.states)
    rows = sum(len(c.steps) for c in system.constraints)
    if transcription == "single":
        numbers = 8 * (n * nu * T * T / 2 + 3 * rows * T * nu + (rows + T * nu) ** 2)
    else:
        numbers = 20 * T * (n + nu) ** 2
    return int(8 * numbers)


def available_memory() -> int | None:
    """Bytes this process may still use (MemAvailable), or None where unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None
