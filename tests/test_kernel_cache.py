"""numba's cache and the kernels' modules (docs/fast-path.md, "Sigmoid windows")."""

import hashlib
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "descswarm_geo"


@pytest.mark.parametrize(
    "name, module", [("SIGMOID_KERNELS_SHA256", "_sigmoid_kernels.py"),
                     ("ROW_KERNELS_SHA256", "_row_kernels.py")]
)
def test_window_pass_file_names_the_kernels_it_inlines(name, module):
    """numba keys a cached kernel on its own file's text: _kernels.py records the hashes of
    _sigmoid_kernels.py and _row_kernels.py, so that a change of the callees changes it and
    the cache is rebuilt."""
    text = (PKG / "_kernels.py").read_text()
    digest = hashlib.sha256((PKG / module).read_bytes()).hexdigest()[:16]
    assert f'{name} = "{digest}"' in text, (
        f"update {name} in descswarm_geo/_kernels.py to " + digest
    )
