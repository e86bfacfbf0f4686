#!/usr/bin/python3
"""The whole geotagger:triangulate algorithm (reading a GeoPackage, the core, writing nodes
and assets) on the synthetic city of bench_triangulate.py, and how fast it stops on cancel.

Usage: /usr/bin/python3 bench/bench_triangulate_algorithm.py [--size 100000] [--seed 0]
Prints a table: detections, nodes, wall time of the full run, and for a cancel issued at
several progress points, the delay between the cancel and the algorithm's return.
"""
import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_triangulate as city_bench  # noqa: E402

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")


def write_detections(det, path):
    from qgis.core import QgsFeature, QgsField, QgsGeometry, QgsPointXY, QgsVectorFileWriter, QgsVectorLayer
    from street_asset_geotagger.compat import FieldType

    layer = QgsVectorLayer("Point?crs=EPSG:4326", "detections", "memory")
    layer.dataProvider().addAttributes([QgsField("bearing", FieldType.Double), QgsField("depth", FieldType.Double),
                                        QgsField("camera_id", FieldType.LongLong)])
    layer.updateFields()
    feats = []
    for lon, lat, b, d, c in zip(det.lon.tolist(), det.lat.tolist(), det.bearing.tolist(),
                                 det.depth.tolist(), det.camera.tolist()):
        f = QgsFeature(layer.fields())
        f.setGeometry(QgsGeometry.fromPointXY(QgsPointXY(lon, lat)))
        f.setAttributes([b, d, c])
        feats.append(f)
    layer.dataProvider().addFeatures(feats)
    QgsVectorFileWriter.writeAsVectorFormat(layer, str(path), "UTF-8", layer.crs(), "GPKG")


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--size", type=int, default=100000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    city_bench.import_package()
    from street_asset_geotagger.testing.headless import start_qgis

    app, plugin = start_qgis()  # noqa: F841 (kept alive for the runs)
    import processing
    from qgis.core import QgsProcessingContext, QgsProcessingFeedback

    det, n_cam, _, _, _ = city_bench.city_of_size(args.size, args.seed)
    tmp = Path(tempfile.mkdtemp())
    src = tmp / "detections.gpkg"
    write_detections(det, src)

    def run(cancel_at=None):
        feedback = QgsProcessingFeedback()
        state = {}

        def on_progress(p):
            if cancel_at is not None and p >= cancel_at and "t" not in state:
                state["t"] = time.perf_counter()
                state["p"] = p
                feedback.cancel()

        feedback.progressChanged.connect(on_progress)
        t0 = time.perf_counter()
        res = processing.run("geotagger:triangulate", {
            "INPUT": str(src), "NODES": str(tmp / f"nodes_{cancel_at}.gpkg"),
            "ASSETS": str(tmp / f"assets_{cancel_at}.gpkg")}, context=QgsProcessingContext(), feedback=feedback)
        t1 = time.perf_counter()
        return res, t1 - t0, (t1 - state["t"]) if "t" in state else None, state.get("p")

    res, wall, _, _ = run()
    print(f"\n{len(det):,} detections from {n_cam:,} cameras, {res['NODE_COUNT']:,} nodes, "
          f"{res['ASSET_COUNT']:,} assets\n")
    print("| run | wall time (s) | cancel → return (s) |")
    print("|---|---:|---:|")
    print(f"| full run, GeoPackage in and out | {wall:.1f} | |")
    for at in (5, 20, 50, 85):
        _, wall, delay, p = run(at)
        stage = 'reading' if p < 10 else 'intersections' if p < 34 else 'ICM' if p < 80 else 'writing'
        print(f"| cancel at {p:.0f} % ({stage}) "
              f"| {wall:.1f} | {delay:.2f} |")


if __name__ == "__main__":
    main()
