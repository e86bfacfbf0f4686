"""The city-wide study: traffic lights of central Dublin geotagged from simulated detections
(no images, no camera correction), through the real qgis_process, into one GeoPackage.

Real geometry (DublinTL: 1307 panorama positions, 192 lights; testing/sample/dublin_tl) and
real OpenStreetMap roads and buildings (testing/sample/osm), simulated detector output with
GPS, bearing and depth noise, then geotagger:mapprior, triangulate, refineassets and evaluate.
Prints the metrics with and without the OSM prior, like the paper's Table 1.
"""
import argparse
import json
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tools"))
import bootstrap  # noqa: E402

bootstrap.import_package()
from street_asset_geotagger.testing.headless import QgisProcess, gpkg_layer  # noqa: E402

SAMPLE = REPO / "testing" / "sample" / "dublin_tl"
OSM = REPO / "testing" / "sample" / "osm" / "dublin_tl_osm.gpkg"
#: (GPS noise m, bearing noise °) of the rows printed; the first one's layers go to the GeoPackage.
NOISE_LEVELS = ((1.0, 1.0), (2.0, 2.0))


def study_extent(margin_deg=0.0005):
    """The DublinTL boundary's bounding box (+ ~50 m), as a Processing extent string."""
    ring = json.loads((SAMPLE / "boundary.geojson").read_text())["features"][0]["geometry"]["coordinates"][0]
    lon = [p[0] for p in ring]
    lat = [p[1] for p in ring]
    return (f"{min(lon) - margin_deg},{max(lon) + margin_deg},{min(lat) - margin_deg},"
            f"{max(lat) + margin_deg} [EPSG:4326]")


def add_raster_to_geopackage(raster, gpkg, table):
    """The float heat map as a tiled gridded coverage of the GeoPackage, beside the layers."""
    from osgeo import gdal

    gdal.UseExceptions()
    gdal.Translate(str(gpkg), str(raster), format="GPKG",
                   creationOptions=["APPEND_SUBDATASET=YES", f"RASTER_TABLE={table}", "TILE_FORMAT=TIFF"])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--qgis-process", default=None, help="qgis_process executable")
    parser.add_argument("--out", default=str(REPO / "demo" / "out"), help="output folder")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    gpkg = out / "dublin_demo.gpkg"
    scratch = out / "scratch.gpkg"
    for old in (gpkg, scratch):
        if old.exists():
            old.unlink()
    qp = QgisProcess(REPO / ".build" / "demo-qgis", args.qgis_process)
    lights = SAMPLE / "traffic_lights_2015.geojson"
    cameras = SAMPLE / "panoramas_2015.geojson"
    started = time.time()

    for name, source in (("ground_truth", lights), ("cameras", cameras)):
        qp.run("native:reprojectlayer", INPUT=source, TARGET_CRS="EPSG:4326",
               OUTPUT=gpkg_layer(gpkg, name))
    prior = qp.run("geotagger:mapprior", ROADS=f"{OSM}|layername=lines",
                   BUILDINGS=f"{OSM}|layername=multipolygons", EXTENT=study_extent(),
                   PRIOR=gpkg_layer(gpkg, "osm_prior"), HEATMAP=out / "osm_prior_heatmap.tif")["results"]

    rows = []
    for i, (gps_sd, bearing_sd) in enumerate(NOISE_LEVELS):
        db = gpkg if i == 0 else scratch
        suffix = "" if i == 0 else f"_{i}"
        layer = lambda name: gpkg_layer(db, name + suffix)  # noqa: E731
        sim = qp.run("geotagger:simulatedetections", OBJECTS=lights, CAMERAS=cameras,
                     GPS_SD=gps_sd, BEARING_SD=bearing_sd, SEED=args.seed,
                     OUTPUT=layer("detections"))["results"]
        tri = qp.run("geotagger:triangulate", INPUT=sim["OUTPUT"], SEED=args.seed,
                     NODES=layer("nodes"), SITES=layer("sites"), ASSETS=layer("assets"))["results"]
        ref = qp.run("geotagger:refineassets", SITES=tri["SITES"], PRIOR=prior["PRIOR"],
                     ASSETS=layer("assets_osm"))["results"]
        ev = qp.run("geotagger:evaluate", PREDICTED=tri["ASSETS"], GROUND_TRUTH=lights, THRESHOLD=6,
                    METRICS=layer("metrics"), MATCHES=layer("matches"))["results"]
        ev_osm = qp.run("geotagger:evaluate", PREDICTED=ref["ASSETS"], GROUND_TRUTH=lights, THRESHOLD=6,
                        METRICS=layer("metrics_osm"))["results"]
        rows.append((gps_sd, bearing_sd, sim, tri, ev, ev_osm, ref))
    if scratch.exists():
        scratch.unlink()
    heatmap = out / "osm_prior_heatmap.tif"
    add_raster_to_geopackage(heatmap, gpkg, "osm_prior_heatmap")

    print(f"\nDublinTL: 192 real traffic lights, 1307 real panorama positions, simulated detections "
          f"(seed {args.seed});\nOSM prior: {prior['ROAD_NODES']} road and {prior['BUILDING_NODES']} "
          "building nodes every 5 m\n")
    print("| GPS noise | bearing noise | #actual | #detected | TP | precision | recall | F-measure "
          "| error (m) | error with OSM (m) | OSM shift (m) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for gps_sd, bearing_sd, sim, tri, ev, ev_osm, ref in rows:
        print(f"| {gps_sd:g} m | {bearing_sd:g}° | {ev['N_ACTUAL']} | {ev['N_DETECTED']} | {ev['TP']} "
              f"| {ev['PRECISION']:.2f} | {ev['RECALL']:.2f} | {ev['F_MEASURE']:.2f} "
              f"| {ev['MEAN_ERROR_M']:.2f} | {ev_osm['MEAN_ERROR_M']:.2f} | {ref['MEAN_SHIFT_M']:.3f} |")
    print(f"\n{gpkg}: ground_truth, cameras, osm_prior, osm_prior_heatmap (raster) and, for the first "
          f"row, detections, nodes, sites, assets, assets_osm, matches, metrics, metrics_osm\n"
          f"{heatmap}: the prior's heat map W(x), styled ({time.time() - started:.0f} s)")


if __name__ == "__main__":
    main()
