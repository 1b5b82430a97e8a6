"""TLS to a Dask scheduler (rvspec/sweep/parallel.py, ``--tls-ca-file/--tls-cert/
--tls-key`` of ``rvspec check`` and ``rvspec sweep``): a real local cluster that accepts
only TLS connections with certificates of its CA (distributed's Security.temporary(), which
needs ``cryptography``), checked through it; without the files, with some of them, or
with another CA's, a clear error and exit 2."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from rvspec.cli import main

pytest.importorskip("distributed")
pytest.importorskip("cryptography")

SPEC = "property P = forall X. close(X) -> once open(X)\n"
LOG = "open,a\nopen,b\nclose,a\nclose,c\nopen,c\nclose,b\n"


def _pems(security, directory, prefix):
    files = {}
    for name, text in (("ca", security.tls_ca_file), ("cert", security.tls_client_cert),
                       ("key", security.tls_client_key)):
        path = directory / f"{prefix}-{name}.pem"
        path.write_text(text)
        files[name] = str(path)
    return files


@pytest.fixture(scope="module")
def tls_cluster(tmp_path_factory):
    """A scheduler and two worker processes speaking TLS only, and the PEM files of its CA
    and of another CA."""
    from distributed import LocalCluster
    from distributed.security import Security

    d = tmp_path_factory.mktemp("tls")
    security = Security.temporary()
    own = _pems(security, d, "cluster")
    other = _pems(Security.temporary(), d, "other")
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, protocol="tls://",
                      security=security, dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tls://")
        yield cluster.scheduler_address, own, other


def _check(tmp_path, *args):
    spec, log = tmp_path / "s.rv", tmp_path / "t.dejavu"
    spec.write_text(SPEC)
    log.write_text(LOG)
    return CliRunner().invoke(main, ["check", str(spec), "--trace", str(log), "--format",
                                     "json", *map(str, args)])


def _tls_args(files):
    return ["--tls-ca-file", files["ca"], "--tls-cert", files["cert"], "--tls-key", files["key"]]


def test_check_on_a_tls_cluster_equals_unsliced(tls_cluster, tmp_path):
    address, own, _ = tls_cluster
    plain = _check(tmp_path)
    sliced = _check(tmp_path, "--jobs", 2, "--executor", "dask", "--scheduler", address,
                    *_tls_args(own))
    assert sliced.exit_code == plain.exit_code == 1, sliced.output
    assert json.loads(sliced.stdout) == json.loads(plain.stdout)
    (p,) = json.loads(plain.stdout)["properties"]
    assert (p["holds"], p["step"]) == (False, 3)  # close(c) before open(c)


def test_a_tls_scheduler_without_the_files_is_refused(tls_cluster, tmp_path):
    address, _, other = tls_cluster
    r = _check(tmp_path, "--jobs", 2, "--executor", "dask", "--scheduler", address)
    assert r.exit_code == 2, r.output
    assert f"--scheduler {address}: cannot connect" in r.stderr
    assert "needs --tls-ca-file, --tls-cert and --tls-key" in r.stderr
    # a certificate of another CA: the cluster does not know it, nor the client the cluster
    r = _check(tmp_path, "--jobs", 2, "--executor", "dask", "--scheduler", address,
               *_tls_args(other))
    assert r.exit_code == 2 and f"--scheduler {address}: cannot connect" in r.stderr, r.output


@pytest.mark.parametrize("args, message", [
    (["--tls-ca-file", "{ca}"], "TLS needs all three files: give --tls-cert and --tls-key too"),
    (["--tls-ca-file", "{ca}", "--tls-cert", "{cert}", "--tls-key", "{key}"],
     "TLS files are for connecting to a --scheduler with --executor dask"),
    (["--tls-ca-file", "missing.pem"], "'missing.pem' does not exist"),
])
def test_tls_option_misuse(tmp_path, args, message):
    from distributed.security import Security

    files = _pems(Security.temporary(), tmp_path, "x")
    args = [a.format(**files) for a in args]
    for command in (["check", "s.rv", "--trace", "t.jsonl", "--jobs", "2"],
                    ["sweep", "s.yaml", "--out", str(tmp_path / "out")]):
        r = CliRunner().invoke(main, [*command, *args])
        assert r.exit_code == 2 and message in r.stderr, r.output


def test_sweep_passes_the_files_through(tls_cluster, tmp_path, monkeypatch):
    """`rvspec sweep` hands the same TlsFiles to the executor as `rvspec check`."""
    from rvspec.sweep import runner

    seen = {}

    def run_all(todo, executor, workers, scheduler, advance, tls):
        seen.update(executor=executor, scheduler=scheduler, tls=tls)
        return []

    monkeypatch.setattr(runner, "run_all", run_all)
    address, own, _ = tls_cluster
    from pathlib import Path

    office = Path(__file__).resolve().parents[2] / "scenarios" / "office.yaml"
    r = CliRunner().invoke(main, ["sweep", str(office), "--seeds", "0", "--duration", "1",
                                  "--executor", "dask", "--scheduler", address,
                                  "--out", str(tmp_path / "out"), "--quiet", *_tls_args(own)])
    assert seen["scheduler"] == address, r.output
    assert (seen["tls"].ca_file, seen["tls"].cert, seen["tls"].key) == (
        own["ca"], own["cert"], own["key"])
