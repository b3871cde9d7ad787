"""The Warp module options of dersim's kernel modules: no adjoints, and CPU code generation that lets
LLVM's SLP vectorizer see whole 3 × 3 and 4 × 4 block products.

Warp's default CPU flags (``warp.config.cpu_compiler_flags``) cap the SLP vectorizer's recursion depth
at 4, LLVM's default is 12. At 4 the stencil kernel's Hessian algebra and the block Cholesky's products
compile to scalar code; at 12 they use packed AVX operations, with the same floating-point operations
in the same order (no reassociation, no contraction: results are bitwise the same). Measured at
N = 1000 (docs/performance.md, step cost): the evaluation with Hessian 0.55 → 0.50 ms, the block
Cholesky solve 0.37 → 0.31 ms; compile times unchanged.

A module's ``cpu_compiler_flags`` replaces the global string, so :data:`KERNEL_OPTIONS` carries the
global flags (as set when dersim is imported) with only the SLP depth changed.
"""

from __future__ import annotations

import warp as wp

#: LLVM's own default for ``-slp-recursion-max-depth``.
SLP_RECURSION_DEPTH = 12


def cpu_compiler_flags(base: str | None, depth: int = SLP_RECURSION_DEPTH) -> str:
    """``base`` (Warp's CPU flag string; None means Warp's fallback ``-march=native``) with any
    ``-slp-recursion-max-depth`` option, in the ``-mllvm=OPT`` or ``-mllvm OPT`` form, replaced by
    ``depth``."""
    words = ("-march=native" if base is None else base).split()
    kept: list[str] = []
    skip_next = False
    for i, word in enumerate(words):
        if skip_next:
            skip_next = False
            continue
        if word.startswith("-mllvm=-slp-recursion-max-depth"):
            continue
        if word == "-mllvm" and i + 1 < len(words) and words[i + 1].startswith("-slp-recursion-max-depth"):
            skip_next = True
            continue
        kept.append(word)
    return " ".join([*kept, f"-mllvm=-slp-recursion-max-depth={depth}"])


#: For ``wp.set_module_options`` in a kernel module, or ``module_options`` of a ``module="unique"``
#: kernel.
KERNEL_OPTIONS = {"enable_backward": False, "cpu_compiler_flags": cpu_compiler_flags(wp.config.cpu_compiler_flags)}
