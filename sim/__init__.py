"""The MuJoCo bench of legosm: physics (worlds, robot, pedestrians, control), sensor (the raycast LiDAR),
truth (grids, boxes, loop pairs, map scoring), bench (scenarios, runs, regressions, reports) and nav (the
gymnasium env on the built grid). Needs the ``[bench]`` extra: ``pip install "legosm[bench]"``."""
from importlib.util import find_spec

if find_spec("mujoco") is None:
    raise ImportError('the legosm bench (package "sim") needs MuJoCo: pip install "legosm[bench]"')
