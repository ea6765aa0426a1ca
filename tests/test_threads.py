"""dlcc runs BLAS on one thread per process unless the environment says otherwise."""

import os

from dlcc_pin.cli import main
from dlcc_pin.threads import THREADS, limit_blas


def test_dlcc_sets_one_blas_thread_where_the_environment_sets_none(monkeypatch, tmp_path):
    for name in THREADS:
        monkeypatch.delenv(name, raising=False)
    assert main(["info", str(tmp_path / "missing.urdf")]) == 2  # any command: set first
    assert all(os.environ[name] == "1" for name in THREADS)


def test_a_given_thread_count_is_kept(monkeypatch):
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "3")
    monkeypatch.delenv("MKL_NUM_THREADS", raising=False)
    limit_blas()
    assert os.environ["OPENBLAS_NUM_THREADS"] == "3"
    assert os.environ["MKL_NUM_THREADS"] == "1"
