"""JAX is configured explicitly (issue 14): no import-time side effect, fall-backs recorded; no umask games in io."""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bayes_sfc import io

ROOT = Path(__file__).resolve().parents[1]


def _python(code: str, **env) -> str:
    e = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]), **env}
    e.pop("XLA_FLAGS", None)
    r = subprocess.run([sys.executable, "-c", code], env=e, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    return r.stdout


def test_importing_the_package_neither_imports_nor_configures_jax():
    out = _python(
        "import importlib, json, os, pkgutil, sys, bayes_sfc\n"
        "skip = ('bayes_sfc.__main__', 'bayes_sfc.synthetic._espeak_worker')\n"
        "for m in pkgutil.walk_packages(bayes_sfc.__path__, 'bayes_sfc.'):\n"
        "    if m.name not in skip: importlib.import_module(m.name)\n"
        "print(json.dumps(['jax' in sys.modules, 'numpyro' in sys.modules, os.environ.get('XLA_FLAGS')]))\n")
    assert json.loads(out) == [False, False, None]


def test_configure_jax_records_the_flag_and_a_cache_that_cannot_be_made(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    out = _python(
        "import json, logging, os\n"
        "logging.basicConfig(level=logging.WARNING, format='%(name)s:%(levelname)s:%(message)s')\n"
        "from bayes_sfc.jaxconfig import configure, configure_jax, settings\n"
        "configure_jax(); configure()\n"
        "print(json.dumps([settings(), os.environ['XLA_FLAGS']]))\n",
        BAYES_SFC_CACHE=str(blocker / "cache"), BAYES_SFC_JAX_CACHE="1")
    s, flags = json.loads(out)
    assert s["jax_imported_before"] is False
    assert "--xla_backend_optimization_level=1" in flags and s["xla_flags"] == flags
    assert "compilation_cache" not in s and str(blocker) in s["compilation_cache_error"]


def test_the_cache_fall_back_is_logged(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    r = subprocess.run([sys.executable, "-c", "from bayes_sfc.jaxconfig import configure_jax; configure_jax()"],
                       env={**os.environ, "PYTHONPATH": str(ROOT), "BAYES_SFC_CACHE": str(blocker / "c"),
                            "BAYES_SFC_JAX_CACHE": "1"}, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "persistent compilation cache is off" in r.stderr


@pytest.fixture()
def no_umask_calls(monkeypatch):
    def refuse(*a):
        raise AssertionError("os.umask called")
    monkeypatch.setattr(os, "umask", refuse)


def test_outputs_get_the_usual_modes_without_touching_the_umask(tmp_path, no_umask_calls):
    io.atomic_write_text(tmp_path / "a.txt", "x")
    with io.atomic_dir(tmp_path / "d") as d:
        (d / "f").write_text("y")
    with io.atomic_files(tmp_path / "e", ["one", "two"]) as st:
        (st / "one").write_text("1")
        (st / "two").write_text("2")
    probe = tmp_path / "probe"
    fd = os.open(probe, os.O_CREAT | os.O_WRONLY, 0o666)
    os.close(fd)
    os.mkdir(tmp_path / "probe_dir", 0o777)
    file_mode = stat.S_IMODE(probe.stat().st_mode)
    dir_mode = stat.S_IMODE((tmp_path / "probe_dir").stat().st_mode)
    for p in (tmp_path / "a.txt", tmp_path / "e" / "one", tmp_path / "e" / "two"):
        assert stat.S_IMODE(p.stat().st_mode) == file_mode, p
    assert stat.S_IMODE((tmp_path / "d").stat().st_mode) == dir_mode
    assert not [p.name for p in tmp_path.rglob(f"*{io.TMP_TAG}*")]


def test_a_writer_that_replaces_the_temporary_still_gets_the_usual_mode(tmp_path):
    with io.atomic_path(tmp_path / "x.bin") as tmp:
        mode = stat.S_IMODE(tmp.stat().st_mode)
        tmp.unlink()
        fd = os.open(tmp, os.O_CREAT | os.O_WRONLY, 0o600)
        os.write(fd, b"z")
        os.close(fd)
    assert stat.S_IMODE((tmp_path / "x.bin").stat().st_mode) == mode
    assert (tmp_path / "x.bin").read_bytes() == b"z"


_PARALLEL = (
    "import json, warnings\n"
    "from bayes_sfc.jaxconfig import configure_jax, settings\n"
    "configure_jax()\n"
    "import jax, numpyro, numpyro.distributions as dist\n"
    "from bayes_sfc.inference.nuts import fit_nuts\n"
    "def model():\n"
    "    numpyro.sample('x', dist.Normal(0.0, 1.0))\n"
    "with warnings.catch_warnings(record=True) as w:\n"
    "    warnings.simplefilter('always')\n"
    "    r = fit_nuts(model, {}, key=jax.random.PRNGKey(0), num_warmup=50, num_samples=40, num_chains=2,\n"
    "                 chain_method='parallel')\n"
    "print(json.dumps([jax.local_device_count(), r.settings['chain_method'], list(r.draws['x'].shape),\n"
    "                  [type(x.message).__name__ for x in w], settings().get('cpu_devices_error')]))\n")


def test_cpu_devices_let_nuts_run_its_chains_in_parallel():
    """BAYES_SFC_CPU_DEVICES=2: two CPU devices, and fit_nuts(chain_method="parallel") runs one chain on each."""
    devices, method, shape, warned, error = json.loads(_python(_PARALLEL, BAYES_SFC_CPU_DEVICES="2"))
    assert (devices, method, shape, error) == (2, "parallel", [80], None)
    assert "FallbackWarning" not in warned


def test_parallel_chains_on_one_device_fall_back_to_sequential_with_a_warning():
    """Without the devices, "parallel" runs the chains one after another, says so, and records it; a value
    of BAYES_SFC_CPU_DEVICES that is not a positive integer is ignored and recorded."""
    devices, method, shape, warned, error = json.loads(_python(_PARALLEL, BAYES_SFC_CPU_DEVICES="two"))
    assert (devices, method, shape) == (1, "sequential", [80]) and "FallbackWarning" in warned
    assert "not a positive integer" in error


def test_an_unknown_chain_method_is_refused():
    from bayes_sfc.inference.nuts import chain_method_for

    with pytest.raises(ValueError, match="chain_method must be one of"):
        chain_method_for("forks", 2, 2)


def test_threaded_chains_sample_the_posterior_reproducibly_in_the_callers_precision():
    """chain_method="threads": each chain stepped in its own thread from one compiled program: the posterior
    (a Gaussian, sds 1 and 3), the same draws for the same key, other draws for another, each chain from its
    own start, in float64 when the caller asked for it (JAX's precision setting is per thread)."""
    import jax
    import numpyro
    import numpyro.distributions as dist

    from bayes_sfc.inference.nuts import fit_nuts

    def model():
        numpyro.sample("x", dist.Normal(jax.numpy.zeros(2), jax.numpy.array([1.0, 3.0])))

    init = {"x": jax.numpy.array([[0.5, -1.0], [-2.0, 4.0]])}

    def run(seed, **kw):
        with jax.enable_x64(True):
            return fit_nuts(model, {}, key=jax.random.PRNGKey(seed), num_warmup=200, num_samples=400, num_chains=2,
                            chain_method="threads", init_params=init, **kw)

    r = run(3)
    assert r.settings["chain_method"] == "threads" and r.draws["x"].dtype == np.float64
    assert r.draws["x"].shape == (800, 2) and r.sample_stats["num_steps"].shape == (2, 400)
    np.testing.assert_allclose(r.draws["x"].std(axis=0), [1.0, 3.0], rtol=0.2)
    np.testing.assert_allclose(r.draws["x"].mean(axis=0), [0.0, 0.0], atol=0.5)
    assert r.sample_stats["diverging"].sum() == 0
    np.testing.assert_array_equal(run(3).draws["x"], r.draws["x"])
    assert not np.allclose(run(4).draws["x"], r.draws["x"])
    assert not np.allclose(r.draws["x"][:400], r.draws["x"][400:])     # two chains, not one twice
    dense = run(3, dense_mass=True, inverse_mass_matrix=np.diag([1.0, 9.0]), adapt_mass_matrix=False)
    np.testing.assert_allclose(dense.draws["x"].std(axis=0), [1.0, 3.0], rtol=0.2)


def test_parallel_chains_run_in_float64_with_progress_asked():
    """numpyro's progress bar over parallel chains fails under jax.enable_x64 (an int32 counter where int64
    is expected); fit_nuts then runs without the bar instead of failing (fit_take's NUTS runs in float64)."""
    code = ("from bayes_sfc.jaxconfig import configure_jax; configure_jax()\n"
            "import jax, numpyro, numpyro.distributions as dist\n"
            "from bayes_sfc.inference.nuts import fit_nuts\n"
            "def model(): numpyro.sample('x', dist.Normal(0.0, 1.0))\n"
            "with jax.enable_x64(True):\n"
            "    r = fit_nuts(model, {}, key=jax.random.PRNGKey(0), num_warmup=20, num_samples=20, num_chains=2,\n"
            "                 chain_method='parallel', progress=True)\n"
            "print(r.settings['chain_method'], r.draws['x'].dtype)\n")
    assert _python(code, BAYES_SFC_CPU_DEVICES="2").split() == ["parallel", "float64"]
