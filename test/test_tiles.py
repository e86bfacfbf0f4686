"""Tiles (issue 16): their geometry against brute force, and their run on a real Dask cluster —
a scheduler and two workers started here as processes on 127.0.0.1 (one killed mid-run), a
LocalCluster started from an interpreter whose sys.executable is not QGIS's."""
import json
import os
import signal
import subprocess
import time

import numpy as np
import pytest

from conftest import PLUGIN_PATH, REPO
from sfm_scenes import FRAME
from street_asset_geotagger import dependencies
from street_asset_geotagger.algorithms.layers import is_null
from street_asset_geotagger.core.progress import Cancelled
from street_asset_geotagger.core.tile_runner import run_tiles
from street_asset_geotagger.core.tiles import space_cells, trajectory_tiles
from tile_tasks import slow_square


def l_street(step=5.0, leg=400.0):
    """Cameras every `step` m along a street with a right-angle corner; their distance along it."""
    s = np.arange(0.0, 2 * leg + step / 2, step)
    x = np.where(s <= leg, s, leg)
    y = np.where(s <= leg, 0.0, s - leg)
    return x, y, s


def test_trajectory_tiles_follow_the_street_and_share_the_overlap():
    x, y, s = l_street()
    length, overlap = 200.0, 30.0
    tiles = trajectory_tiles(x, y, length, overlap)
    # farthest-point seeds with covering radius length/2: at least total/length tiles, at most 2×
    assert 800 / length <= len(tiles) <= 2 * 800 / length + 1
    assert set(np.concatenate(tiles.members).tolist()) == set(range(len(x)))
    for t, members in enumerate(tiles.members):
        home = np.flatnonzero(tiles.home == t)
        assert set(home.tolist()) <= set(members.tolist())
        # a home region is within length/2 of its seed along the street, the tile within + overlap
        seed_s = s[tiles.seeds[t]]
        assert np.abs(s[home] - seed_s).max() <= length / 2 + 1e-9
        assert np.abs(s[members] - seed_s).max() <= length / 2 + overlap + 1e-9
    # home = the nearest seed along the street (here the along-street distance is |Δs|)
    along = np.abs(s[:, None] - s[tiles.seeds][None, :])
    assert np.allclose(along[np.arange(len(s)), tiles.home], along.min(axis=1))
    # shared cameras lie in the overlap band: |d(other seed) − d(home seed)| ≤ overlap
    for i in range(len(s)):
        shared = [t for t, m in enumerate(tiles.members) if i in set(m.tolist())]
        for t in shared:
            assert along[i, t] - along[i, tiles.home[i]] <= overlap + 1e-9
    # a positive overlap makes neighbouring tiles share cameras; zero makes a partition
    assert sum(len(m) for m in tiles.members) > len(x)
    assert sum(len(m) for m in trajectory_tiles(x, y, length, 0.0).members) == len(x)


def test_trajectory_tiles_measure_along_the_street_not_across():
    # two parallel streets 60 m apart, not linked (gap ≥ max_gap): no tile takes both
    s = np.arange(0.0, 300.0, 5.0)
    x = np.concatenate([s, s])
    y = np.concatenate([np.zeros_like(s), np.full_like(s, 60.0)])
    tiles = trajectory_tiles(x, y, 1000.0, 20.0, max_gap=30.0)
    assert len(tiles) == 2
    for members in tiles.members:
        assert len(set(y[members].tolist())) == 1


def test_trajectory_tiles_of_length_zero_are_one_job_and_bad_input_is_refused():
    x, y, _ = l_street()
    one = trajectory_tiles(x, y, 0.0, 10.0)
    assert len(one) == 1 and np.array_equal(one.members[0], np.arange(len(x)))
    with pytest.raises(ValueError, match="overlap"):
        trajectory_tiles(x, y, 100.0, -1.0)
    with pytest.raises(ValueError, match="No cameras"):
        trajectory_tiles([], [], 100.0, 0.0)


def test_space_cells_hold_every_point_within_the_margin_and_own_each_asset_once():
    rng = np.random.default_rng(3)
    cx, cy = rng.uniform(-500, 500, 400), rng.uniform(-300, 300, 400)
    size, margin = 150.0, 60.0
    cells = space_cells(cx, cy, size, margin)
    for cell in cells:
        brute = np.flatnonzero((cx >= cell.x0 - margin) & (cx <= cell.x1 + margin)
                               & (cy >= cell.y0 - margin) & (cy <= cell.y1 + margin))
        assert np.array_equal(cell.members, brute)
    # assets within `margin` of some camera (as rays of that reach make them): one owner each,
    # and the owner sees every camera within `margin` of the asset
    ax = cx + rng.uniform(-40, 40, 400)
    ay = cy + rng.uniform(-40, 40, 400)
    ax[:4], ay[:4] = [0.0, 150.0, -150.0, 150.0], [0.0, 0.0, 150.0, -150.0]  # on grid lines
    owners = np.array([[c.owns(ax, ay)[i] for c in cells] for i in range(len(ax))])
    assert (owners.sum(axis=1) == 1).all()
    for i in range(len(ax)):
        cell = cells[int(np.argmax(owners[i]))]
        near = np.flatnonzero(np.hypot(cx - ax[i], cy - ay[i]) <= margin)
        assert set(near.tolist()) <= set(cell.members.tolist())
    assert len(space_cells(cx, cy, 0.0, margin)) == 1


# ----------------------------------------------------------------------------- Dask

@pytest.fixture
def dask_cluster(tmp_path):
    """A real scheduler and two single-thread workers (the plugin's dask_worker), on 127.0.0.1."""
    python = dependencies.python_executable()
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(PLUGIN_PATH), str(REPO / "test")]))
    scheduler_file = tmp_path / "scheduler.json"
    procs = [subprocess.Popen([python, "-m", "street_asset_geotagger.dask_worker", "--help"], env=env,
                              stdout=subprocess.DEVNULL)]  # the entry point answers
    assert procs.pop().wait(timeout=60) == 0
    scheduler = subprocess.Popen([python, "-c", "import sys; sys.argv[0] = 'dask scheduler'; "
                                  "from street_asset_geotagger import dependencies as d; d.add_vendor_paths(); "
                                  "from distributed.cli.dask_scheduler import main; main()",
                                  "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                  "--scheduler-file", str(scheduler_file)], env=env,
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path)
    procs = [scheduler]
    try:
        for _ in range(300):
            if scheduler_file.exists() and scheduler_file.stat().st_size:
                break
            time.sleep(0.1)
        workers = [subprocess.Popen([python, "-m", "street_asset_geotagger.dask_worker", "--scheduler-file",
                                     str(scheduler_file), "--nthreads", "1", "--no-nanny", "--no-dashboard",
                                     "--name", f"w{k}"],
                                    env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path)
                   for k in range(2)]
        procs += workers
        import json

        address = json.loads(scheduler_file.read_text())["address"]
        import distributed

        with distributed.Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=60)
        yield address, workers
    finally:
        for p in procs:
            p.kill()
            p.wait(timeout=30)


def test_tiles_run_on_a_cluster_survive_a_killed_worker_and_report_a_failing_tile(dask_cluster):
    address, workers = dask_cluster
    killed = []

    def progress(fraction):
        if fraction > 0 and not killed:  # a first tile is done: kill a worker while others run
            workers[0].send_signal(signal.SIGKILL)
            killed.append(workers[0].pid)

    messages = []
    run = run_tiles(slow_square, list(range(10)), scheduler=address, progress=progress, log=messages.append)
    assert killed, "the run ended before a worker could be killed"
    assert run.workers == 2
    assert [f.index for f in run.failures] == [3], run.failures
    assert "cannot register" in run.failures[0].error
    assert run.results[3] is None
    assert [r[1] for i, r in enumerate(run.results) if i != 3] == [i * i for i in range(10) if i != 3]
    # after the kill every remaining tile ran on the surviving worker
    assert {r[0] for r in run.results if r is not None} <= {w.pid for w in workers}
    assert any("Tile 4 of 10 failed" in m for m in messages)


def test_a_cancel_stops_the_pending_tiles(dask_cluster):
    address, _ = dask_cluster
    started = time.monotonic()
    with pytest.raises(Cancelled):
        run_tiles(slow_square, list(range(4, 40)), scheduler=address,
                  progress=lambda f: time.monotonic() - started < 0.5)
    assert time.monotonic() - started < 5  # 36 tiles × 0.4 s on 2 workers would take 7 s
    import distributed

    with distributed.Client(address, timeout=30) as client:
        deadline = time.monotonic() + 10
        while client.processing() and any(client.processing().values()) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(client.processing().values())


@pytest.fixture(scope="module")
def small_city():
    """20k detections of bench_triangulate.py's city: 16 cells of 500 m."""
    import sys

    sys.path.insert(0, str(REPO / "bench"))
    import bench_triangulate as city

    return city.city_of_size(20_000)[0]


def _cells(det, **kwargs):
    from street_asset_geotagger.core.triangulation_tiles import triangulate_in_cells

    return triangulate_in_cells(det.lon, det.lat, det.bearing, det.depth, det.camera, 500.0, method="multiview",
                                **kwargs)


def _assets(parts):
    """(x, y) → the cell's detections of the asset, for every asset of every cell."""
    out = {}
    for _, members, result in parts:
        mv = result.multiview
        for k, (x, y) in enumerate(zip(mv.x.tolist(), mv.y.tolist())):
            out[x, y] = frozenset(members[np.flatnonzero(mv.ray_asset == k)].tolist())
    return out


def test_cells_survive_a_worker_killed_between_rounds_and_give_the_same_assets(dask_cluster, small_city):
    """A worker killed while the client adjusts the cameras takes the cells' state it held with it:
    Dask recomputes those cells from their lineage on the other worker, and the assets are those of
    the run in this process, exactly."""
    address, workers = dask_cluster
    killed = []

    def progress(fraction):  # the first round (the greedy pass) ends at about half way
        if fraction > 0.55 and not killed:
            workers[0].send_signal(signal.SIGKILL)
            killed.append(fraction)

    here = _assets(_cells(small_city, scheduler=None))
    there = _assets(_cells(small_city, scheduler=address, progress=progress))
    assert killed, "the run ended before a worker could be killed"
    assert len(here) > 2000 and there == here


def test_cells_with_drives_equal_the_one_job(small_city):
    """The drives reach the cells' ellipses as the one job's: the same assets, the same covariances."""
    from street_asset_geotagger.core.triangulation import triangulate

    drive = (small_city.camera // 40) % 3  # stretches of 40 cameras, three drives taking turns
    one = triangulate(small_city.lon, small_city.lat, small_city.bearing, small_city.depth, small_city.camera,
                      method="multiview", drive=drive)
    plain = triangulate(small_city.lon, small_city.lat, small_city.bearing, small_city.depth, small_city.camera,
                        method="multiview")
    parts = _cells(small_city, scheduler=None, drive=drive)
    cov = {(x, y): c.tolist() for _, _, r in parts for x, y, c in zip(r.multiview.x.tolist(), r.multiview.y.tolist(),
                                                                     r.uncertainty.cov)}
    assert cov == {(x, y): c.tolist() for x, y, c in zip(one.multiview.x.tolist(), one.multiview.y.tolist(),
                                                         one.uncertainty.cov)}
    assert not np.array_equal(one.uncertainty.cov, plain.uncertainty.cov)  # the drives did change the ellipses


def test_cells_cancel_between_and_within_rounds(small_city):
    calls = []

    def progress(fraction):
        calls.append(fraction)
        return fraction < 0.3

    with pytest.raises(Cancelled):
        _cells(small_city, scheduler=None, progress=progress)
    assert 0.3 <= calls[-1] < 0.6  # stopped in the first round, not at the end


def test_an_unreachable_scheduler_is_a_clear_error():
    with pytest.raises(ValueError, match="No Dask scheduler answers at tcp://127.0.0.1:9"):
        run_tiles(slow_square, [1], scheduler="tcp://127.0.0.1:9", connect_timeout=2)


def test_a_local_cluster_runs_on_the_interpreter_it_is_given():
    """Inside qgis_process sys.executable is the PATH's python3, which has no numpy here: the
    LocalCluster's workers must start on the interpreter named, not on sys.executable."""
    script = (
        "import sys; sys.path.insert(0, sys.argv[1]); import street_asset_geotagger.dependencies as d; "
        "d.add_vendor_paths(); python = d.python_executable(); sys.executable = '/nonexistent/python3'; "
        "import numpy; from street_asset_geotagger.core.tile_runner import run_tiles; "
        "run = run_tiles(numpy.sum, [[1, 2], [3, 4, 5]], n_workers=2, python=python); "
        "print(*run.results, run.workers, len(run.failures))"
    )
    out = subprocess.run([dependencies.python_executable(), "-c", script, str(PLUGIN_PATH)],
                         capture_output=True, text=True, timeout=180, cwd=REPO)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["3", "12", "2", "0"]


# ----------------------------------------------------------------------------- SfM tiles


def street_job(tmp_path, n=40, step=5.0):
    from street_asset_geotagger.core.sfm_job import SfmCamera, SfmJob

    cams = [SfmCamera(pano_id=f"p{i:02d}", image=f"/nowhere/p{i:02d}.jpg", x=i * step, y=0.0, z=2.5, heading=90.0,
                      width=1024, height=512) for i in range(n)]
    return SfmJob(workspace=str(tmp_path / "ws"), cameras=cams)


def test_sfm_tiles_have_workspaces_named_by_their_cameras(tmp_path):
    from street_asset_geotagger.core.sfm_tiles import tile_jobs

    job = street_job(tmp_path)
    tiles, jobs = tile_jobs(job, 80.0, 20.0, threads_per_tile=1)
    assert len(jobs) >= 3
    assert all(j.options.num_threads == 1 for j in jobs) and job.options.num_threads != 1  # the job keeps its own
    assert len({j.workspace for j in jobs}) == len(jobs)
    assert all(j.workspace.startswith(str(tmp_path / "ws" / "tiles")) for j in jobs)
    # the same cameras give the same tiles and folders (a rerun reuses them); one camera moved
    # changes only the tiles that hold it
    _, again = tile_jobs(street_job(tmp_path), 80.0, 20.0)
    assert [j.workspace for j in again] == [j.workspace for j in jobs]
    moved = street_job(tmp_path)
    moved.cameras = moved.cameras[:-1]
    _, fewer = tile_jobs(moved, 80.0, 20.0)
    assert len(set(j.workspace for j in fewer) & set(j.workspace for j in jobs)) >= len(jobs) - 2


def test_sfm_tiles_combine_takes_the_home_tile_and_measures_the_disagreement(tmp_path):
    from street_asset_geotagger.core.sfm_job import CameraResult
    from street_asset_geotagger.core.sfm_tiles import combine, tile_jobs

    job = street_job(tmp_path)
    tiles, jobs = tile_jobs(job, 80.0, 20.0)
    # each tile "registers" its cameras shifted north by its index (metres): a known disagreement
    results = [[CameraResult(c.pano_id, True, c.x, c.y + t, c.z, 90.0) for c in j.cameras]
               for t, j in enumerate(jobs)]
    failed = 1
    results[failed] = None
    out = combine(job, tiles, results, ["tile 2 failed"])
    for i, c in enumerate(job.cameras):
        tiles_with = [t for t, m in enumerate(tiles.members) if i in set(m.tolist()) and t != failed]
        if not tiles_with:
            assert not out.results[c.pano_id].registered and out.tile_of[c.pano_id] == -1
            continue
        home = int(tiles.home[i])
        expected = home if home in tiles_with else min(
            tiles_with, key=lambda t: abs(c.x - job.cameras[tiles.seeds[t]].x))
        assert out.tile_of[c.pano_id] == expected
        assert out.results[c.pano_id].y == pytest.approx(float(expected))
        if len(tiles_with) > 1:
            assert out.disagreement_m[c.pano_id] == pytest.approx(max(tiles_with) - min(tiles_with))
        else:
            assert c.pano_id not in out.disagreement_m
    assert out.failures == ["tile 2 failed"]
    assert any(len([t for t, m in enumerate(tiles.members) if i in set(m.tolist())]) > 1 for i in range(40))


def test_correctcameras_in_tiles_on_a_cluster_through_qgis_process(dask_cluster, tmp_path, qgis_plugin):
    """40 rendered panoramas in ≥ 3 tiles on the two workers, through the real qgis_process; the
    worker running a tile is killed once a first tile is done: its tile is rerun on the other."""
    import distributed

    from sfm_scenes import render_survey, similarity_lsq
    from street_asset_geotagger.core.sfm_job import SfmCamera, SfmJob
    from street_asset_geotagger.core.sfm_tiles import tile_jobs
    from street_asset_geotagger.testing.headless import QgisProcess, gpkg_layer

    address, workers = dask_cluster
    n, length, overlap = 40, 60.0, 20.0
    survey = render_survey(tmp_path / "panoramas", n=n, width=1024, seed=7)
    qp = QgisProcess(tmp_path / "qgis_process")
    gpkg = tmp_path / "run.gpkg"
    cams = qp.run("geotagger:importpanoramas", FOLDER=survey.folder, CAMERAS=gpkg_layer(gpkg, "cameras"))
    workspace = tmp_path / "ws"
    args = {"INPUT": cams["results"]["CAMERAS"], "GPS_SIGMA": 2.0, "MAX_FEATURES": 2000, "WORKSPACE": workspace,
            "TILE_LENGTH": length, "TILE_OVERLAP": overlap, "SCHEDULER": address,
            "CAMERAS": gpkg_layer(gpkg, "corrected"), "CORRECTIONS": gpkg_layer(gpkg, "corrections")}
    proc = subprocess.Popen([qp.executable, "--json", "run", "geotagger:correctcameras", "--",
                             *[f"{k}={v}" for k, v in args.items()]], env=qp.env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL)
    killed = None
    with distributed.Client(address, timeout=30) as client:
        while proc.poll() is None and killed is None:
            finished = list(workspace.glob("tiles/*/result.json"))
            busy = [a for a, keys in client.processing().items() if keys]
            if finished and busy:
                name = client.scheduler_info()["workers"][busy[0]]["name"]
                killed = workers[int(name[1:])]
                killed.send_signal(signal.SIGKILL)
            time.sleep(0.2)
    stdout, stderr = proc.communicate(timeout=900)
    assert proc.returncode == 0, stdout[-3000:] + stderr[-3000:]
    assert killed is not None, "the run ended before a busy worker could be killed"
    out = json.loads(stdout[stdout.index("{"):])
    assert out["results"]["REGISTERED"] == out["results"]["CAMERA_COUNT"] == n

    from helpers import layer_points_wgs84
    from qgis.core import QgsVectorLayer

    lon, lat, attrs = layer_points_wgs84(QgsVectorLayer(out["results"]["CAMERAS"], "corrected", "ogr"))
    order = np.argsort([a["pano_id"] for a in attrs])
    attrs = [attrs[i] for i in order]
    x, y = FRAME.to_local(np.asarray(lon)[order], np.asarray(lat)[order])
    # the tiles as the algorithm made them (from the GPS positions, camera order = the survey's)
    job = SfmJob("unused", [SfmCamera(a["pano_id"], "", float(gx), float(gy), 0.0, None)
                            for a, (gx, gy) in zip(attrs, survey.gps_xy)])
    tiles, jobs = tile_jobs(job, length, overlap)
    assert len(jobs) >= 3
    assert [a["tile"] for a in attrs] == (tiles.home + 1).tolist()
    # the floor of a tiled registration: each tile's true layout placed by its best similarity onto
    # its GPS positions, measured at the cameras that take their pose from it (computed here)
    floor_sq = np.zeros(n)
    for t, members in enumerate(tiles.members):
        placed = similarity_lsq(survey.true_xy[members], survey.gps_xy[members])
        home = tiles.home[members] == t
        floor_sq[members[home]] = np.sum((placed[home] - survey.true_xy[members[home]]) ** 2, axis=1)
    floor = float(np.sqrt(floor_sq.mean()))
    rmse = float(np.sqrt(np.mean((x - survey.true_xy[:, 0]) ** 2 + (y - survey.true_xy[:, 1]) ** 2)))
    assert rmse <= 1.25 * floor + 0.1, (rmse, floor)  # the one-job test's bound, at the tiles' floor
    shared = [a["tile_disagreement_m"] for a in attrs if not is_null(a["tile_disagreement_m"])]
    assert shared and all(d >= 0 for d in shared)
    # tiles register to the GPS apart, so their poses of a shared camera differ by about the floor
    assert np.median(shared) <= 4 * floor


# ----------------------------------------------------------------------------- triangulate in cells

def test_triangulate_in_cells_through_qgis_process_equals_one_job(city_detections, tmp_path):
    """The 100k city in cells of 1 km on a LocalCluster (qgis_process, whose sys.executable is not
    QGIS's python) gives the one job's assets exactly: the same assets, each of the same rays, at
    the same coordinates, with the same attributes."""
    from qgis.core import QgsVectorLayer

    from helpers import layer_points_wgs84
    from street_asset_geotagger.testing.headless import QgisProcess, gpkg_layer

    qp = QgisProcess(tmp_path / "qgis_process")
    out = {}
    for name, extra in (("one", {}), ("cells", {"TILE_SIZE": 1000})):
        gpkg = tmp_path / f"{name}.gpkg"
        res = qp.run("geotagger:triangulate", INPUT=city_detections, NODES=gpkg_layer(gpkg, "nodes"),
                     ASSETS=gpkg_layer(gpkg, "assets"), SITES=gpkg_layer(gpkg, "sites"), **extra)
        lon, lat, attrs = layer_points_wgs84(QgsVectorLayer(res["results"]["ASSETS"], name, "ogr"))
        sites = QgsVectorLayer(res["results"]["SITES"], name, "ogr")
        rays_of = {}
        for f in sites.getFeatures():
            rays_of.setdefault(f["cluster_id"], set()).add(f["ray"])
        out[name] = (res, lon, lat, attrs, rays_of)
        if name == "cells":
            assert "cell(s) of 1000 m" in json.dumps(res["log"]), json.dumps(res["log"])[-2000:]
    one, cells = out["one"], out["cells"]
    assert cells[0]["results"]["ASSET_COUNT"] == one[0]["results"]["ASSET_COUNT"] > 10_000
    for key in ("BEARING_SD_ESTIMATED", "DEPTH_SD_ESTIMATED"):  # one noise model for the survey
        assert cells[0]["results"][key] == one[0]["results"][key]
    # every asset of the one job is an asset of the cells: the same rays (detections), the same place
    # to the last bit, the same attributes but its ids (the cells number theirs cell by cell)
    def by_position(run):
        _, lon, lat, attrs, rays_of = run
        ids = ("asset_id", "fid")
        return {(x, y): (frozenset(rays_of[a["asset_id"]]), {k: v for k, v in a.items() if k not in ids})
                for x, y, a in zip(lon.tolist(), lat.tolist(), attrs)}

    a, b = by_position(one), by_position(cells)
    assert len(a) == len(one[1]) and set(a) == set(b)
    differ = [p for p in a if a[p] != b[p]]
    assert not differ, f"{len(differ)} asset(s) differ, e.g. {a[differ[0]]} against {b[differ[0]]}"
    # refineassets in cells: the one job's sites and a road prior at the cameras (they drive on the roads)
    from qgis.core import QgsFeature, QgsGeometry, QgsPointXY, QgsVectorFileWriter

    cameras = {(round(f.geometry().asPoint().x(), 7), round(f.geometry().asPoint().y(), 7))
               for f in QgsVectorLayer(str(city_detections), "detections", "ogr").getFeatures()}
    prior = QgsVectorLayer("Point?crs=EPSG:4326&field=kind:string&field=sigma_m:double", "prior", "memory")
    features = []
    for x, y in sorted(cameras):
        feature = QgsFeature(prior.fields())
        feature.setGeometry(QgsGeometry.fromPointXY(QgsPointXY(x, y)))
        feature.setAttributes(["road", 2.0])
        features.append(feature)
    prior.dataProvider().addFeatures(features)
    prior_path = tmp_path / "prior.gpkg"
    QgsVectorFileWriter.writeAsVectorFormat(prior, str(prior_path), "UTF-8", prior.crs(), "GPKG")
    refined = {}
    for name, extra in (("one", {}), ("cells", {"TILE_SIZE": 1000})):
        gpkg = tmp_path / f"refined_{name}.gpkg"
        res = qp.run("geotagger:refineassets", SITES=one[0]["results"]["SITES"], PRIOR=prior_path,
                     ASSETS=gpkg_layer(gpkg, "assets"), **extra)
        lon, lat, attrs = layer_points_wgs84(QgsVectorLayer(res["results"]["ASSETS"], name, "ogr"))
        refined[name] = {(x, y): {k: v for k, v in a.items() if k != "fid"}
                         for x, y, a in zip(lon.tolist(), lat.tolist(), attrs)}
        if name == "cells":
            assert "cell(s) of 1000 m" in json.dumps(res["log"]), json.dumps(res["log"])[-2000:]
    assert len(refined["one"]) == one[0]["results"]["ASSET_COUNT"]
    assert refined["one"] == refined["cells"]
    moved = [a["prior_shift_m"] for a in refined["one"].values()]
    assert np.nanmax(moved) > 1e-3  # the prior acted (assets near the roads moved)
