"""Gymnasium environments on the SLAM-built grid; importing this package registers them.

=============================  ===============================================================
``legosm/GridNav-v0``          :class:`sim.nav.env.GridNavEnv`, continuous (v, omega)
``legosm/GridNavDiscrete-v0``  :class:`sim.nav.env.GridNavDiscreteEnv`, 7 discrete actions
``legosm/CrawlerNav-v0``       :class:`sim.nav.crawler_env.CrawlerNavEnv`, the same task driven by the
                               MuJoCo crawler, scan from the simulated LiDAR
=============================  ===============================================================

All are registered with ``max_episode_steps=1000`` (100 s at 10 Hz). Without importing this
package first, ``gymnasium.make("sim.nav:legosm/GridNav-v0", map_yaml=...)`` imports it.
"""
from gymnasium.envs.registration import register, registry

__all__ = ["ENV_IDS"]

ENV_IDS = {"legosm/GridNav-v0": "sim.nav.env:GridNavEnv",
           "legosm/GridNavDiscrete-v0": "sim.nav.env:GridNavDiscreteEnv",
           "legosm/CrawlerNav-v0": "sim.nav.crawler_env:CrawlerNavEnv"}

for _id, _entry in ENV_IDS.items():
    if _id not in registry:
        register(id=_id, entry_point=_entry, max_episode_steps=1000)
