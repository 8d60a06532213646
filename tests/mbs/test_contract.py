"""mbs reads only the flexible-body file: importing every mbs module loads neither fe nor reduction."""

import pkgutil
import subprocess
import sys

import mbs


def test_mbs_never_imports_fe_or_reduction():
    modules = [f"mbs.{m.name}" for m in pkgutil.iter_modules(mbs.__path__)]
    assert {"mbs.body", "mbs.floating_frame", "mbs.integrator", "mbs.campbell"} <= set(modules)
    code = ("import sys\n" + "".join(f"import {m}\n" for m in modules) +
            "bad = sorted(n for n in sys.modules if n.split('.')[0] in ('fe', 'reduction'))\n"
            "print(','.join(bad))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
