"""Build hook for the one compiled module, the model's inner loops (``plazer/_kernels.c``).

Everything else is declared in pyproject.toml.  The module is optional: where no C compiler is found the
install still succeeds and :mod:`plazer.model` runs the same arithmetic in NumPy (slower, the same results).
"""

from setuptools import Extension, setup

setup(
    ext_modules=[
        Extension(
            "plazer._kernels",
            sources=["plazer/_kernels.c"],
            extra_compile_args=["-O3", "-std=c99", "-Wall", "-Wextra", "-Werror"],
            optional=True,
        )
    ]
)
