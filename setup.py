"""Build of the compiled text loops (``motionsphere.io._ctext``); the rest is in pyproject.toml.

Plain C over Python buffers: building needs a C compiler and Python's headers, nothing else.
``-ffp-contract=off``: the exact residual of the decimal parser relies on each product being
rounded on its own (a fused multiply-add the compiler chose would break it).
"""

import sys

from setuptools import Extension, setup

flags = [] if sys.platform == "win32" else ["-O2", "-ffp-contract=off"]
setup(ext_modules=[Extension("motionsphere.io._ctext", ["src/motionsphere/io/_ctext.c"],
                             extra_compile_args=flags)])
