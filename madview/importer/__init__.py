"""From glTF back to the game: ``madview import`` (glTF -> .geo/.lif/.mad/.shp/.lod).

* :mod:`madview.importer.gltfread` reads a .glb/.gltf into plain numpy data (nodes, meshes,
  materials, images) and samples its animations with glTF's own interpolation rules;
* :mod:`madview.importer.fit` converts sampled transforms to the game's six channels and fits
  the fewest TCB keys whose evaluation by the package's own spline (:mod:`madview.anim.tcb`)
  stays within a tolerance;
* :mod:`madview.importer.build` lays the result out as a ship in the game's folders.
"""
