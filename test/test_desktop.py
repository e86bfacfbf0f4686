"""Real QGIS desktop under Xvfb with the plugin enabled: the provider and its algorithms are in
the Processing toolbox (the GUI path, not only the headless one). The screenshot is kept in
.build/artefacts/qgis_desktop_toolbox.png."""
import json
import os
import shutil
import subprocess

import pytest

from conftest import PLUGIN_PATH, REPO

ARTEFACTS = REPO / ".build" / "artefacts"


def needs_desktop_reason():
    return None if shutil.which("xvfb-run") and shutil.which("qgis") else \
        "needs a virtual display and QGIS desktop: apt-get install xvfb qgis (make test does)"


needs_desktop = pytest.mark.skipif(bool(needs_desktop_reason()), reason=str(needs_desktop_reason()))


def run_desktop(tmp_path, script, env_extra=None):
    """Start real QGIS desktop under Xvfb with the plugin enabled in a fresh profile, run
    `script` (qgis --code; it writes $GEOTAGGER_DESKTOP_OUT/result.json and quits); returns
    (the output folder, the finished process)."""
    plugins = tmp_path / "profiles" / "default" / "python" / "plugins"
    plugins.parent.mkdir(parents=True)
    plugins.symlink_to(PLUGIN_PATH, target_is_directory=True)  # holds street_asset_geotagger → REPO
    ini = tmp_path / "profiles" / "default" / "QGIS" / "QGIS3.ini"
    ini.parent.mkdir(parents=True)
    ini.write_text("[PythonPlugins]\nstreet_asset_geotagger=true\n")
    out = tmp_path / "out"
    out.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("QT_QPA_PLATFORM", "QGIS_PLUGINPATH")}
    env["GEOTAGGER_DESKTOP_OUT"] = str(out)
    env.update(env_extra or {})
    proc = subprocess.run(
        ["xvfb-run", "-a", "-s", "-screen 0 1280x800x24", "qgis", "--profiles-path", str(tmp_path),
         "--nologo", "--noversioncheck", "--code", str(script)],
        env=env, capture_output=True, text=True, timeout=180, stdin=subprocess.DEVNULL)
    return out, proc


@needs_desktop
def test_provider_in_the_desktop_processing_toolbox(tmp_path):
    out, proc = run_desktop(tmp_path, REPO / "test" / "desktop" / "toolbox_check.py")
    result_file = out / "result.json"
    assert result_file.exists(), proc.stdout[-2000:] + proc.stderr[-2000:]
    result = json.loads(result_file.read_text())
    assert result["active"] and result["provider"], result
    from street_asset_geotagger.provider import GeotaggerProvider

    for cls in GeotaggerProvider.ALGORITHMS:  # every algorithm the provider has
        assert f"geotagger:{cls.NAME}" in result.get("toolbox", []), result
    assert "Install Python dependencies…" in result["install_items"], result
    assert result["screenshot"]
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(out / "qgis_desktop_toolbox.png", ARTEFACTS / "qgis_desktop_toolbox.png")
