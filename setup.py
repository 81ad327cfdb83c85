"""Builds the compiled kernels; everything else about the package is in pyproject.toml.

Each kernel is a C copy of one Python loop with the same floating-point operations in the
same order: ``-ffp-contract=off`` keeps the compiler from fusing a multiply and an add (one
rounding instead of two), sin/cos stay separate libm calls (not fused into sincos) and
x ** 2 stays libm's pow (not x * x), so the numbers are the Python loop's, bit for bit
(tests/plants/test_native_kernels.py).
``optional=True``: where no C compiler is found the install still succeeds and the Python
loops run instead (the same numbers, about 10x slower; docs/performance.md).
"""

from setuptools import Extension, setup

FLAGS = ["-O2", "-ffp-contract=off", "-fno-builtin-sin", "-fno-builtin-cos", "-fno-builtin-pow"]

setup(
    ext_modules=[
        Extension(
            "ssmr_mj.plants._reference_native",
            ["ssmr_mj/plants/_reference_native.c"],
            extra_compile_args=FLAGS,
            optional=True,
        ),
        Extension(
            "ssmr_mj.plants._mujoco_native",
            ["ssmr_mj/plants/_mujoco_native.c"],
            extra_compile_args=FLAGS,
            optional=True,
        ),
        Extension(
            "ssmr_mj.controllers._allocation_native",
            ["controllers/_allocation_native.c"],
            extra_compile_args=FLAGS,
            optional=True,
        ),
        Extension(
            "ssmr_mj.controllers._belt_native",
            ["controllers/_belt_native.c"],
            extra_compile_args=FLAGS,
            optional=True,
        ),
    ]
)
