"""Build the compiled rules' cache at install time: ``python -m babblelab.simulate.warm``.

numba compiles each kernel on its first call (about 5 s of CPU for all of them) and keeps the
build in the environment's cache. A simulation of the default length is too short to load them
(``kernels.WORTH_LOADING``), so this one runs with them forced on; the first long simulation,
benchmark or test then loads the build instead of waiting for it.
"""

from __future__ import annotations

from babblelab import kernels
from babblelab.simulate.run import simulate
from babblelab.study import default_study


def main() -> None:
    # 2,000 sessions a condition: some batches still run after sessions end, so every rule runs.
    with kernels.using(True):
        simulate(default_study(), "atp", ["dot", "nondot"], 2000, 0)


if __name__ == "__main__":
    main()
