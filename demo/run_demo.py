"""The demo: traffic lights of central Dublin geotagged from simulated detections, through
the real qgis_process, into one GeoPackage.

Real geometry (DublinTL: 1307 panorama positions, 192 lights; resources/sample/dublin_tl),
simulated detector output with GPS, bearing and depth noise, then geotagger:triangulate and
geotagger:evaluate. Prints the metrics like a row of the paper's Table 1.
"""
import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO.parent))
try:
    from street_asset_geotagger.headless import QgisProcess, gpkg_layer
except ImportError:  # the repository folder is not named like the package
    import importlib.util

    spec = importlib.util.spec_from_file_location("headless", REPO / "headless.py")
    headless = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(headless)
    QgisProcess, gpkg_layer = headless.QgisProcess, headless.gpkg_layer

SAMPLE = REPO / "resources" / "sample" / "dublin_tl"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--qgis-process", default=None, help="qgis_process executable")
    parser.add_argument("--out", default=str(REPO / "demo" / "out"), help="output folder")
    parser.add_argument("--gps-sd", type=float, default=1.0, help="camera GPS noise (m)")
    parser.add_argument("--bearing-sd", type=float, default=1.0, help="bearing noise (degrees)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    gpkg = out / "dublin_demo.gpkg"
    if gpkg.exists():
        gpkg.unlink()
    qp = QgisProcess(REPO / ".build" / "demo-qgis", args.qgis_process)
    lights = SAMPLE / "traffic_lights_2015.geojson"
    cameras = SAMPLE / "panoramas_2015.geojson"
    started = time.time()

    for name, source in (("ground_truth", lights), ("cameras", cameras)):
        qp.run("native:reprojectlayer", INPUT=source, TARGET_CRS="EPSG:4326",
               OUTPUT=gpkg_layer(gpkg, name))
    sim = qp.run("geotagger:simulatedetections", OBJECTS=lights, CAMERAS=cameras,
                 GPS_SD=args.gps_sd, BEARING_SD=args.bearing_sd, SEED=args.seed,
                 OUTPUT=gpkg_layer(gpkg, "detections"))["results"]
    tri = qp.run("geotagger:triangulate", INPUT=f"{gpkg}|layername=detections", SEED=args.seed,
                 NODES=gpkg_layer(gpkg, "nodes"), ASSETS=gpkg_layer(gpkg, "assets"))["results"]
    ev = qp.run("geotagger:evaluate", PREDICTED=f"{gpkg}|layername=assets",
                GROUND_TRUTH=f"{gpkg}|layername=ground_truth", THRESHOLD=6,
                METRICS=gpkg_layer(gpkg, "metrics"), MATCHES=gpkg_layer(gpkg, "matches"))["results"]

    print(f"\nDublinTL, simulated detections: GPS noise {args.gps_sd} m, bearing noise "
          f"{args.bearing_sd}°, seed {args.seed}")
    print(f"{sim['DETECTIONS']} detections → {tri['NODE_COUNT']} MRF nodes, "
          f"{tri['POSITIVE_NODES']} positive → {tri['ASSET_COUNT']} assets\n")
    print("| #actual | #detected | TP | precision | recall | F-measure | error (m) | median (m) |")
    print("|---|---|---|---|---|---|---|---|")
    print(f"| {ev['N_ACTUAL']} | {ev['N_DETECTED']} | {ev['TP']} | {ev['PRECISION']:.2f} | "
          f"{ev['RECALL']:.2f} | {ev['F_MEASURE']:.2f} | {ev['MEAN_ERROR_M']:.2f} | "
          f"{ev['MEDIAN_ERROR_M']:.2f} |")
    print(f"\nLayers ground_truth, cameras, detections, nodes, assets, matches, metrics in {gpkg}"
          f" ({time.time() - started:.0f} s)")


if __name__ == "__main__":
    main()
