"""numba's cache and the kernels' modules (docs/fast-path.md, "Sigmoid windows")."""

import hashlib
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "descswarm_geo"


def test_window_pass_file_names_the_sigmoid_kernels_it_inlines():
    """numba keys a cached kernel on its own file's text: _kernels.py records the hash of
    _sigmoid_kernels.py, so that a change of the callees changes it and the cache is rebuilt."""
    text = (PKG / "_kernels.py").read_text()
    digest = hashlib.sha256((PKG / "_sigmoid_kernels.py").read_bytes()).hexdigest()[:16]
    assert f'SIGMOID_KERNELS_SHA256 = "{digest}"' in text, (
        "update SIGMOID_KERNELS_SHA256 in descswarm_geo/_kernels.py to " + digest
    )
