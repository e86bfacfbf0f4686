"""The plugin as QGIS sees it: metadata, provider, algorithms, optional dependencies."""
import configparser
import subprocess
import sys
from pathlib import Path


from conftest import PLUGIN_PATH, REPO

ALGORITHMS = {"geotagger:triangulate", "geotagger:evaluate", "geotagger:simulatedetections",
              "geotagger:mapprior", "geotagger:refineassets", "geotagger:importpanoramas",
              "geotagger:splitpanoramas", "geotagger:correctcameras", "geotagger:geotagobjects",
              "geotagger:report"}


def test_metadata_is_complete():
    meta = configparser.ConfigParser()
    meta.read(REPO / "metadata.txt")
    general = meta["general"]
    assert general["name"] == "Street Asset Geotagger"
    assert general["qgisMinimumVersion"] == "3.22"  # `make test`; 3.40 LTR: `make test-lts`
    assert general["qgisMaximumVersion"] == "3.99"
    assert general.getboolean("supportsQt6", fallback=False) is False  # not run on Qt 6 yet
    assert general["hasProcessingProvider"] == "yes"
    for key in ("description", "about", "version", "author", "email", "repository"):
        assert general[key].strip()
    icon = REPO / general["icon"]
    assert icon.suffix == ".svg" and "<svg" in icon.read_text()


def test_provider_and_algorithms_are_registered(qgis_app):
    from qgis.core import QgsApplication

    registry = QgsApplication.processingRegistry()
    provider = registry.providerById("geotagger")
    assert provider is not None and provider.name() == "Street Asset Geotagger"
    ids = {alg.id() for alg in provider.algorithms()}
    assert ALGORITHMS <= ids
    for alg_id in ids:
        alg = registry.algorithmById(alg_id)
        assert len(alg.shortHelpString()) > 200, alg_id
        assert alg.displayName() and alg.group()
        assert not alg.icon().isNull()


def test_every_help_renders_as_written(qgis_app):
    """The toolbox shows shortHelpString as HTML, a paragraph a line: what Qt's HTML engine
    displays must be the algorithm's text, `<pano_id>_v<i>.jpg` included, with no markup."""
    from html.parser import HTMLParser

    from qgis.core import QgsApplication
    from qgis.PyQt.QtGui import QTextDocument

    class Tags(HTMLParser):
        def __init__(self):
            super().__init__()
            self.tags = []

        def handle_starttag(self, tag, attrs):
            self.tags.append(tag)

    provider = QgsApplication.processingRegistry().providerById("geotagger")
    checked = 0
    for alg in provider.algorithms():
        text = alg.shortHelpString()
        parser = Tags()
        parser.feed(text)
        assert parser.tags == [], (alg.id(), parser.tags)
        for shown, written in zip(text.split("\n"), alg.HELP.split("\n")):
            doc = QTextDocument()
            doc.setHtml(f"<p>{shown}</p>")
            assert doc.toPlainText() == written.replace("\t", " ").strip() or \
                " ".join(doc.toPlainText().split()) == " ".join(written.split()), (alg.id(), written)
            checked += 1
    assert checked > 50
    split = QgsApplication.processingRegistry().algorithmById("geotagger:splitpanoramas").shortHelpString()
    assert "&lt;pano_id&gt;_v&lt;i&gt;.jpg" in split


def test_every_parameter_has_its_own_help_and_the_tuning_is_advanced(qgis_plugin):
    """setHelp on every parameter of every algorithm (the toolbox's tooltip), and the MRF's
    tuning under Advanced parameters, its inputs and outputs not."""
    from qgis.core import QgsApplication, QgsProcessingParameterDefinition

    registry = QgsApplication.processingRegistry()
    algorithms = registry.providerById("geotagger").algorithms()
    assert len(algorithms) == 14
    for alg in algorithms:
        assert [p.name() for p in alg.parameterDefinitions() if not p.help().strip()] == [], alg.id()
        for p in alg.parameterDefinitions():
            text = p.help().strip()
            # a tooltip is a sentence or two, more than the label: the longest (TILE_SIZE's) is 270 characters
            assert text.endswith(".") and text != p.description() and len(text) <= 300, (alg.id(), p.name(), text)
    advanced = {p.name() for p in registry.algorithmById("geotagger:triangulate").parameterDefinitions()
                if p.flags() & QgsProcessingParameterDefinition.FlagAdvanced}
    assert {"DEPTH_WEIGHT", "MULTIVIEW_WEIGHT", "ICM_ITERATIONS"} <= advanced
    assert not advanced & {"INPUT", "METHOD", "BEARING_SD", "CAMERA_SD", "DEPTH_SD", "NODES", "ASSETS"}


def test_every_short_help_is_what_and_why_and_names_the_outputs(qgis_plugin):
    """The toolbox's short help is a few sentences (what, why, the outputs, the one caveat); the
    details live in each parameter's help and in README's section of the algorithm."""
    from qgis.core import QgsApplication

    # ~700 characters is a few sentences; 900 leaves room for splitpanoramas' conventions,
    # while the long manuals these replaced were 1,200 to 8,500
    longest = 900
    for alg in QgsApplication.processingRegistry().providerById("geotagger").algorithms():
        text = alg.shortHelpString()
        assert 200 < len(text) <= longest, (alg.id(), len(text))
        outputs = [p.name() for p in alg.destinationParameterDefinitions()]
        assert outputs and [name for name in outputs if name not in text] == [], alg.id()


def test_unload_removes_the_provider_and_init_restores_it(qgis_plugin):
    from qgis.core import QgsApplication

    registry = QgsApplication.processingRegistry()
    assert registry.providerById("geotagger") is not None
    qgis_plugin.unload()
    assert registry.providerById("geotagger") is None
    assert registry.algorithmById("geotagger:triangulate") is None
    qgis_plugin.initGui()  # desktop path: initGui registers the provider too
    assert registry.algorithmById("geotagger:triangulate") is not None


def _python(code):
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env={"PYTHONPATH": str(PLUGIN_PATH), "QT_QPA_PLATFORM": "offscreen",
                               "PATH": "/usr/bin:/bin"})


def test_core_imports_without_qgis():
    proc = _python(
        "import sys, street_asset_geotagger.core.triangulation, street_asset_geotagger.core.metrics,"
        " street_asset_geotagger.core.synthetic\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('qgis', 'PyQt5')]\n"
        "assert not bad, bad\nprint('ok')")
    assert proc.returncode == 0 and "ok" in proc.stdout, proc.stderr


def test_plugin_loads_without_optional_dependencies_and_says_how_to_install():
    proc = _python(
        "import sys\n"
        "sys.modules['pycolmap'] = None; sys.modules['cv2'] = None  # make both unimportable\n"
        "sys.path.append('/usr/share/qgis/python/plugins')\n"
        "from qgis.core import QgsApplication\n"
        "app = QgsApplication([], False); app.initQgis()\n"
        "import street_asset_geotagger as sag\n"
        "p = sag.classFactory(None); p.initProcessing()\n"
        "assert QgsApplication.processingRegistry().providerById('geotagger')\n"
        "from street_asset_geotagger.dependencies import require, MissingDependency\n"
        "try:\n    require('pycolmap')\nexcept MissingDependency as e:\n    print('MSG', e)\n")
    assert proc.returncode == 0, proc.stderr
    assert "MSG The Python package 'pycolmap' is needed" in proc.stdout
    assert "pip install --no-deps" in proc.stdout and "pycolmap==4.2.1" in proc.stdout


def test_pinned_requirements_are_importable_beside_debian_numpy(qgis_app):
    """`make deps` put pycolmap and cv2 in the plugin's folder, from the pins for this Python;
    numpy, scipy and GDAL stay Debian's (1.24 on Debian 12's 3.11, 2.x on Debian 13's 3.13)."""
    import numpy
    import scipy
    from osgeo import gdal

    from street_asset_geotagger import dependencies
    from street_asset_geotagger.dependencies import require

    pycolmap = require("pycolmap")
    cv2 = require("cv2")
    pinned = dict(r.split("==") for r in dependencies.pinned_requirements())
    assert pycolmap.__version__ == pinned["pycolmap"]
    assert cv2.__version__ == pinned["opencv-python-headless"].rsplit(".", 1)[0]
    for module in (numpy, scipy, gdal):
        assert Path(module.__file__).is_relative_to("/usr/lib/python3"), module
    assert numpy.__version__.startswith("1." if sys.version_info < (3, 13) else "2.")
    # the wheels work on Debian's numpy, not only import beside it
    image = numpy.arange(48 * 64, dtype=numpy.uint8).reshape(48, 64)
    assert cv2.resize(image, (32, 24)).shape == (24, 32)
    assert pycolmap.Rotation3d(numpy.array([0.0, 0.0, 0.0, 1.0])).matrix().shape == (3, 3)


def test_requirements_file_for_the_running_python():
    """requirements-py313.txt on 3.13 (wheels for numpy 2), requirements.txt elsewhere; every pin
    of a file with hashes has them (pip's --require-hashes)."""
    from street_asset_geotagger import dependencies

    assert Path(dependencies.requirements_file((3, 11))).name == "requirements.txt"
    assert Path(dependencies.requirements_file((3, 13))).name == "requirements-py313.txt"
    assert Path(dependencies.REQUIREMENTS) == Path(dependencies.requirements_file(sys.version_info))
    for name in ("requirements-py313.txt", "requirements-test-py313.txt"):
        text = (REPO / name).read_text().replace("\\\n", " ")
        pins = [line.split("#")[0].split() for line in text.splitlines() if line.split("#")[0].strip()]
        assert pins and all("==" in p[0] and any(w.startswith("--hash=sha256:") for w in p[1:])
                            for p in pins), name
    # the same packages for both Pythons, but importlib_metadata and zipp (in 3.12's standard library)
    py311 = {r.split("==")[0] for r in dependencies.pinned_requirements(REPO / "requirements.txt")}
    py313 = {r.split("==")[0] for r in dependencies.pinned_requirements(REPO / "requirements-py313.txt")}
    assert {"pycolmap", "opencv-python-headless", "dask", "distributed"} <= py313
    assert py311 - py313 == {"importlib_metadata", "zipp"} and py313 <= py311


def test_dependency_installer_command_and_missing_report():
    from street_asset_geotagger import dependencies

    cmd = dependencies.install_command("/some/where")
    assert Path(cmd[0]).name.startswith("python") and cmd[1:4] == ["-m", "pip", "install"]
    assert "--no-deps" in cmd and "--require-hashes" in cmd
    assert cmd[cmd.index("--target") + 1] == "/some/where"
    pins = Path(dependencies.requirements_file()).resolve()  # requirements-pyXY.txt where there is one
    assert Path(cmd[cmd.index("-r") + 1]).resolve() == pins and pins.parent == REPO
    assert dependencies.pinned_requirements()[:2] == ["pycolmap==4.2.1", "opencv-python-headless==4.10.0.84"]
    assert "distributed==2026.11.0" in dependencies.pinned_requirements()
    assert dependencies.missing() == []  # make deps installed them all
    proc = _python(
        "import sys; sys.modules['cv2'] = None\n"
        "from street_asset_geotagger import dependencies\n"
        "print([m for m, _, _ in dependencies.missing()])")
    assert proc.returncode == 0 and "['cv2']" in proc.stdout, proc.stderr


def test_every_pin_carries_its_hashes():
    """`--require-hashes` needs a hash on every pin: each pinned file names at least one."""
    for name in sorted(p.name for p in REPO.glob("requirements*.txt")):
        text = (REPO / name).read_text().replace("\\\n", " ")
        pins = [line for line in text.splitlines() if "==" in line.split("#")[0]]
        assert pins, name
        for line in pins:
            assert "--hash=sha256:" in line, (name, line)


def test_interpreter_is_qgis_own_python_even_with_another_python3_first_on_path(tmp_path):
    from street_asset_geotagger import dependencies

    fake = tmp_path / "python3"
    fake.write_text("#!/bin/sh\nexit 3\n")
    fake.chmod(0o755)
    proc = subprocess.run(
        [sys.executable, "-c", "import sys; sys.executable = sys.argv[1]; sys._base_executable = sys.argv[1]\n"
         "from street_asset_geotagger import dependencies as d\nprint(d.python_executable())", str(fake)],
        capture_output=True, text=True, env={"PYTHONPATH": str(PLUGIN_PATH), "PATH": f"{tmp_path}:/usr/bin:/bin"})
    assert proc.returncode == 0, proc.stderr
    found = proc.stdout.strip()
    assert found != str(fake)
    check = subprocess.run([found, "-c", "import os; print(os.__file__)"], capture_output=True, text=True)
    import os
    assert check.stdout.strip() == os.__file__  # the same installation, not merely a python3
    isolated = subprocess.run(dependencies.module_command(str(PLUGIN_PATH), "street_asset_geotagger.core.sfm_worker"),
                              capture_output=True, text=True, env={"PYTHONPATH": "/nonexistent", "PATH": "/usr/bin"})
    assert isolated.returncode == 2 and "usage: sfm_worker" in isolated.stdout  # ran, as a module, isolated


def test_installer_task_puts_the_pins_into_the_profile_and_they_survive_a_plugin_reinstall(qgis_app, tmp_path):
    """Plugins ▸ Street Asset Geotagger ▸ Install Python dependencies…, for real (QGIS's task
    manager, pip hash-checked; pip takes the wheels from its cache after `make deps`), into a
    fresh profile; then the plugin folder is replaced as QGIS's plugin manager does on an
    upgrade, and the packages still import in a new QGIS process."""
    import os
    import shutil
    import time
    import zipfile

    from qgis.core import QgsApplication

    from street_asset_geotagger import dependencies
    from street_asset_geotagger.plugin import InstallTask

    profile = tmp_path / "profile"
    target = dependencies.use_profile(str(profile))
    try:
        assert target == str(profile / "python" / "dependencies" / f"python{sys.version_info[0]}.{sys.version_info[1]}")
        assert dependencies.install_target() == target
        done = []
        task = InstallTask(target, on_finished=done.append)
        QgsApplication.taskManager().addTask(task)
        deadline = time.monotonic() + 300
        while not done and time.monotonic() < deadline:
            QgsApplication.processEvents()
            time.sleep(0.05)
        assert done and task.result.returncode == 0 and not task.result.cancelled, task.result.output[-2000:]
        assert (Path(target) / "pycolmap" / "__init__.py").exists() and (Path(target) / "cv2").is_dir()
        assert not (Path(target) / "numpy").exists()  # QGIS's numpy is left alone
    finally:
        dependencies._profile_dir = None

    def install_plugin():
        plugins = tmp_path / "plugins"
        shutil.rmtree(plugins, ignore_errors=True)
        subprocess.run([sys.executable, str(REPO / "tools" / "package.py"), str(tmp_path / "p.zip")], check=True,
                       capture_output=True)
        with zipfile.ZipFile(tmp_path / "p.zip") as zf:
            zf.extractall(plugins)
        return plugins

    install_plugin()
    plugins = install_plugin()  # the upgrade: the plugin's folder deleted and unpacked again
    # QGIS 3.22 gives a standalone application the profile folder it is started with; 3.40 ignores
    # it there (the desktop and qgis_process still pass theirs), so the plugin is then told it directly
    code = ("import os, sys\nfrom qgis.core import QgsApplication\n"
            "app = QgsApplication([], False, sys.argv[1]); app.initQgis()\n"
            "import street_asset_geotagger as sag\nsag.classFactory(None)\n"
            "from street_asset_geotagger import dependencies\n"
            "if os.path.normpath(QgsApplication.qgisSettingsDirPath()) != os.path.normpath(sys.argv[1]):\n"
            "    dependencies.use_profile(sys.argv[1])\n"
            "import pycolmap, cv2\nprint(pycolmap.__file__)\nprint(cv2.__file__)")
    env = {k: v for k, v in os.environ.items() if k not in ("GEOTAGGER_DEPS", "PYTHONPATH")}
    env["PYTHONPATH"] = str(plugins)
    proc = subprocess.run([sys.executable, "-c", code, str(profile)], capture_output=True, text=True, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert all(line.startswith(target) for line in proc.stdout.split()), proc.stdout


def test_installer_refuses_a_substituted_wheel(tmp_path):
    """A pin whose hash does not match the file pip gets is refused and nothing is installed."""
    from street_asset_geotagger import dependencies

    bad = tmp_path / "requirements.txt"
    bad.write_text("pycolmap==4.2.1 --hash=sha256:" + "0" * 64 + "\n")
    result = dependencies.install(str(tmp_path / "deps"), str(bad))
    assert result.returncode != 0 and "DO NOT MATCH THE HASHES" in result.output.upper(), result.output[-1000:]
    assert not (tmp_path / "deps" / "pycolmap").exists()
