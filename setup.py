"""The one compiled part of cgrl-sumo, the observation's graph builder (cgrl_sumo/mdp/_graph.c,
used by cgrl_sumo/mdp/graph.py: CompiledGraph); everything else is in pyproject.toml.

Optional: where no C compiler is found the install goes on without it and the numpy builder
serves. No contraction of a * b + c into one rounding, whatever CFLAGS say: numpy's bits.
"""

from setuptools import Extension, setup

setup(ext_modules=[Extension("cgrl_sumo.mdp._graph", sources=["cgrl_sumo/mdp/_graph.c"], extra_compile_args=["-ffp-contract=off"],
                             optional=True)])
