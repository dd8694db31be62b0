"""What pyproject.toml cannot say: madview's optional compiled kernels (LZSS, scene, GEO scanner).

``madview/formats/_lzss_c.pyx`` is built with Cython (a build requirement: pyproject's
[build-system]) when a C compiler is there; ``optional=True`` lets an install without one go on,
and madview then decodes LZSS with its numpy path (``madview.formats.lzss.KERNEL``).
``madview/_scene_c.pyx`` (the per-object work of ``SceneData.from_geo``) is built the same way, with
``-ffp-contract=off`` so its float64 area test rounds like numpy's (``madview.model.KERNEL``).
``madview/formats/_geo_c.pyx`` (``geo.read``'s record scanner for sound files) likewise
(``madview.formats.geo.KERNEL``).

``pip install -e .`` builds it next to its source. ``python setup.py inplace`` builds only it, in
place, with the Cython and setuptools of the running Python (any version: pyproject is not read),
e.g. in a git worktree that shares another checkout's venv.
"""

import sys

from setuptools import Distribution, Extension, setup

SOURCE = "madview/formats/_lzss_c.pyx"
SCENE_SOURCE = "madview/_scene_c.pyx"
GEO_SOURCE = "madview/formats/_geo_c.pyx"


def extensions() -> list:
    try:
        from Cython.Build import cythonize
    except ImportError:  # no Cython in the build environment: the numpy path only
        return []
    exts = cythonize(
        [
            Extension("madview.formats._lzss_c", [SOURCE], optional=True),
            Extension("madview.formats._geo_c", [GEO_SOURCE], optional=True),
            # no fused multiply-add: the zero-area test must round exactly like the numpy path
            Extension(
                "madview._scene_c", [SCENE_SOURCE], optional=True, extra_compile_args=["-ffp-contract=off"]
            ),
        ],
        compiler_directives={"language_level": 3},
        quiet=True,
    )
    for ext in exts:  # cythonize copies the Extension: keep it optional
        ext.optional = True
    return exts


if __name__ == "__main__" and sys.argv[1:] == ["inplace"]:
    import os

    os.chdir(os.path.dirname(os.path.abspath(__file__)))
    exts = extensions()
    if not exts:
        sys.exit("setup.py inplace: Cython is not installed (pip install 'Cython>=3')")
    for ext in exts:
        ext.optional = False  # asked for by hand: a failure is an error
    dist = Distribution({"name": "madview-kernels", "ext_modules": exts})
    dist.get_command_obj("build_ext").inplace = True
    dist.run_command("build_ext")
else:
    setup(ext_modules=extensions())
