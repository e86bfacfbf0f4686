"""The SfM worker process: `python -m <package>.core.sfm_worker JOB.json`.

Runs core.sfm.Pipeline on the job and prints one JSON line per progress report on stdout
({"stage", "fraction", "message"}); the result is written (atomically) to the workspace's
result.json, and a final line {"done": true} or {"error": "..."} ends the output. Running in
its own process keeps pycolmap's bundled libraries away from QGIS's, and lets the caller end
it at once on cancel.
"""
import json
import sys
import traceback


def emit(**message):
    sys.stdout.write(json.dumps(message) + "\n")
    sys.stdout.flush()


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        emit(error="usage: sfm_worker JOB.json")
        return 2
    from ..dependencies import add_vendor_paths

    add_vendor_paths()
    from .sfm import Pipeline, SfmJob

    try:
        with open(argv[0], encoding="utf-8") as f:
            job = SfmJob.from_json(f.read())
        Pipeline(job, lambda stage, fraction, message="": emit(
            stage=stage, fraction=float(fraction), message=message)).run()
    except ValueError as exc:
        emit(error=str(exc))
        return 1
    except Exception as exc:  # noqa: BLE001 (reported to the caller, with the trace)
        emit(error=f"{type(exc).__name__}: {exc}", trace=traceback.format_exc())
        return 1
    emit(done=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
