import subprocess
import sys


def test_import_is_quiet_and_light():
    code = (
        "import sys, time; t = time.perf_counter(); import ompl_tactical; dt = time.perf_counter() - t;"
        "heavy = [m for m in ('open3d', 'ompl', 'fcl', 'matplotlib', 'laspy', 'scipy') if m in sys.modules];"
        "print(repr(heavy), dt < 1.0)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stderr == ""
    assert out.stdout.strip() == "[] True"
