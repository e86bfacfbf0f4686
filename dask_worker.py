"""A Dask worker that can run the plugin's tiles (correctcameras' TILE_LENGTH, triangulate's
TILE_SIZE) for a cluster that a QGIS run reaches with its SCHEDULER address.

Tiles run core/ only, so a worker needs no QGIS: only a Python with the plugin package on its
path, the same numpy/scipy as the QGIS that submits them, and the plugin's pinned packages
(pycolmap, dask, distributed), which this adds as the plugin does. Start one per machine:

    PYTHONPATH=<folder holding street_asset_geotagger> <QGIS's python3> -m street_asset_geotagger.dask_worker \
        tcp://scheduler:8786 [any `dask worker` option, e.g. --nworkers 4 --nthreads 1]

or, from a checkout, `make dask-worker SCHEDULER=tcp://scheduler:8786`.
"""
import sys

from street_asset_geotagger import dependencies


def main(argv=None):
    dependencies.add_vendor_paths()
    from distributed.cli.dask_worker import main as dask_worker
    sys.argv = ["dask worker", *(sys.argv[1:] if argv is None else argv)]
    dask_worker()


if __name__ == "__main__":
    main()
