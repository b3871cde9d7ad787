"""dersim's Warp module options: Warp's CPU flags with only the SLP vectorizer's depth changed."""

import warp as wp

from dersim.block_cholesky import _factor_solve
from dersim.effects.stencil import STENCIL_TERMS_KERNELS
from dersim.frames import edge_frames_kernel
from dersim.kernel_options import KERNEL_OPTIONS, SLP_RECURSION_DEPTH, cpu_compiler_flags

DEPTH = f"-mllvm=-slp-recursion-max-depth={SLP_RECURSION_DEPTH}"


def test_the_depth_is_replaced_in_either_form_and_the_rest_kept() -> None:
    base = "-march=native -mllvm=-inline-threshold=9000 -mllvm=-slp-recursion-max-depth=4 -mllvm=-x=1"
    assert cpu_compiler_flags(base) == f"-march=native -mllvm=-inline-threshold=9000 -mllvm=-x=1 {DEPTH}"
    assert cpu_compiler_flags("-O1 -mllvm -slp-recursion-max-depth=4 -mllvm -y") == f"-O1 -mllvm -y {DEPTH}"
    assert cpu_compiler_flags(None) == f"-march=native {DEPTH}"  # Warp's own fallback for None
    assert cpu_compiler_flags("", 8) == "-mllvm=-slp-recursion-max-depth=8"


def test_the_kernel_modules_carry_the_options() -> None:
    assert KERNEL_OPTIONS["cpu_compiler_flags"] == cpu_compiler_flags(wp.config.cpu_compiler_flags)
    for kernel in (edge_frames_kernel, _factor_solve, STENCIL_TERMS_KERNELS[False]):  # shared, unique modules
        options = kernel.module.options
        assert options["cpu_compiler_flags"] == KERNEL_OPTIONS["cpu_compiler_flags"]
        assert options["enable_backward"] is False
