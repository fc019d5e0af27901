"""Map products: point-cloud map, GPF ground removal, SOR, OctoMap, 2-D occupancy grid (seed paper §5).

One module per stage: ``pointcloud`` (map keyframes, map.pcd), ``ground_plane`` (GPF),
``outliers`` (SOR), ``octomap`` (the OctoMap: ``voxel_logodds`` its ray insertion, ``octree_bt`` its pruned tree
and ``.bt``, both bit for bit OctoMap 1.10; pyoctomap reads ``.bt`` files), ``grid`` (projection), ``products``
(the chain).
"""
from legosm.maps.pointcloud import MapKeyframes
from legosm.maps.products import MAP_FILES, MapProducts, build_map_products, write_map_products

__all__ = ["MapKeyframes", "MapProducts", "build_map_products", "write_map_products", "MAP_FILES"]
