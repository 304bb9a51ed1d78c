"""The FMU bootstrap imports its bundle from one stable copy per bundle name (compiled kernels cache)."""
import importlib.util
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parent.parent / "fmu_src" / "vtf_bootstrap.py"


@pytest.fixture
def bootstrap():
    spec = importlib.util.spec_from_file_location("vtf_bootstrap_under_test", SRC)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _bundle(root: Path, name: str) -> Path:
    b = root / "resources" / "vtf_bundle"
    b.mkdir(parents=True)
    (b / "BUNDLE_NAME").write_text(name + "\n")
    (b / "__init__.py").write_text("VALUE = 42\n")
    return b


def test_bundle_is_copied_once_into_the_cache(bootstrap, tmp_path, monkeypatch):
    monkeypatch.setenv("VTF_CACHE_DIR", str(tmp_path / "cache"))
    b1 = _bundle(tmp_path / "unpacked1", "_vtf_test_abc")
    dest = bootstrap._stable_copy(b1, "_vtf_test_abc")
    assert dest == tmp_path / "cache" / "_vtf_test_abc"
    assert (dest / "__init__.py").read_text() == "VALUE = 42\n"
    stamp = (dest / "__init__.py").stat().st_mtime_ns
    b2 = _bundle(tmp_path / "unpacked2", "_vtf_test_abc")        # the host unpacks the FMU again
    assert bootstrap._stable_copy(b2, "_vtf_test_abc") == dest
    assert (dest / "__init__.py").stat().st_mtime_ns == stamp    # not copied again
    assert not list((tmp_path / "cache").glob(".*.tmp"))          # no temporary left behind


def test_unwritable_cache_falls_back_to_the_unpacked_bundle(bootstrap, tmp_path, monkeypatch):
    blocker = tmp_path / "not_a_folder"
    blocker.write_text("")
    monkeypatch.setenv("VTF_CACHE_DIR", str(blocker / "cache"))
    b = _bundle(tmp_path / "unpacked", "_vtf_test_def")
    assert bootstrap._stable_copy(b, "_vtf_test_def") == b
