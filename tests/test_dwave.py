"""The dwave plugin on an emulated QPU: the embedding path and its statistics."""

import json
import subprocess
import sys

import numpy as np
import pytest

import qvision
from qvision.problems.kmeans import generate_clusters

pytest.importorskip("dwave.system")
pytest.importorskip("minorminer")


@pytest.fixture(autouse=True)
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("QVISION_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("DWAVE_API_TOKEN", raising=False)
    monkeypatch.setenv("DWAVE_CONFIG_FILE", str(tmp_path / "none.conf"))
    from qvision.plugins import dwave

    dwave._memory_cache.clear()
    return tmp_path


@pytest.mark.slow
def test_cli_emulated_pegasus_reports_embedding_and_finds_the_optimum(tmp_path):
    problem = generate_clusters((5, 5), seed=42).problem()
    path = tmp_path / "p.json"
    problem.to_json(path)
    done = subprocess.run([sys.executable, "-m", "qvision.cli", "solve", str(path), "--json", "--solver",
                           "dwave", "--param", "emulate=pegasus", "--param", "seed=3"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    info = json.loads(done.stdout)["info"]
    chains = info["embedding"]
    assert info["logical_variables"] == 20
    assert info["physical_qubits"] == sum(len(c) for c in chains) >= 20
    assert info["max_chain_length"] == max(len(c) for c in chains)
    assert info["mean_chain_length"] == pytest.approx(np.mean([len(c) for c in chains]))
    assert 0 <= info["chain_break_fraction"] <= 1
    assert json.loads(done.stdout)["objective"] == pytest.approx(
        qvision.solve(problem, solver="exhaustive").objective)


def test_embedding_is_valid_and_cached_per_structure():
    import dwave.graphs

    target = dwave.graphs.pegasus_graph(16)
    # (k-means is dense enough for a clique embedding under 'auto': minorminer's path here)
    first = qvision.solve(generate_clusters((4, 4), seed=0).problem(), solver="dwave",
                          emulate="pegasus", num_reads=20, seed=0, embedding_method="minorminer")
    chains = first.info["embedding"]
    # Chains are disjoint, connected in the target, and cover every coupling of the BQM.
    flat = [q for c in chains for q in c]
    assert len(flat) == len(set(flat))
    for chain in chains:
        assert target.subgraph(chain).number_of_edges() >= len(chain) - 1
    bqm = first.program.to_bqm()
    index = {v: i for i, v in enumerate(first.program.variables)}
    for u, v in bqm.quadratic:
        assert any(target.has_edge(a, b) for a in chains[index[u]] for b in chains[index[v]])
    assert first.info["embedding_cached"] == "none"
    # Same structure, other points: the embedding is reused.
    second = qvision.solve(generate_clusters((4, 4), seed=1).problem(), solver="dwave",
                           emulate="pegasus", num_reads=20, seed=0, embedding_method="minorminer")
    assert second.info["embedding_cached"] == "memory" and second.info["embedding"] == chains


def test_zephyr_with_a_fixed_embedding_and_numeric_chain_strength():
    problem = generate_clusters((3, 3), seed=2).problem()
    first = qvision.solve(problem, solver="dwave", emulate="zephyr", num_reads=50, seed=1)
    assert first.info["target"] == "zephyr(12) emulated"
    fixed = qvision.solve(problem, solver="dwave", emulate="zephyr", num_reads=50, seed=1,
                          embedding=first.info["embedding"], chain_strength=30.0)
    assert fixed.info["embedding_cached"] == "given"
    assert fixed.info["chain_strength"] == 30.0
    np.testing.assert_allclose(fixed.result.energies,
                               fixed.program.energy(fixed.result.samples, fixed.info["multipliers"]))


@pytest.mark.slow
def test_emulated_qpu_at_defaults_is_feasible_at_thirty_points_and_polish_is_a_descent():
    problem = generate_clusters((10, 10, 10), seed=1).problem()
    baseline = qvision.solve(problem, solver="balanced-kmeans", n_init=20, seed=0).objective
    sol = qvision.solve(problem, solver="dwave", emulate="pegasus", seed=1)
    assert sol.best is not None and sol.result.feasible.any()
    assert sol.objective <= baseline * 1.05
    info = sol.info
    assert info["polished"] and info["multiplier_rounds"] >= 1
    # Descent never raises a sample's energy, and the energies are the logical BQM's.
    assert sol.result.energies.min() <= info["unembedded_lowest_energy"] + 1e-9
    np.testing.assert_allclose(sol.result.energies,
                               sol.program.energy(sol.result.samples, info["multipliers"]))
    raw = qvision.solve(problem, solver="dwave", emulate="pegasus", seed=1, polish=False,
                        multipliers=info["multipliers"])
    assert raw.result.energies.min() == pytest.approx(raw.info["unembedded_lowest_energy"])


def test_without_token_or_emulation_the_error_says_what_to_do():
    problem = generate_clusters((2, 2), seed=0).problem()
    with pytest.raises(qvision.SolverUnavailableError, match="emulate='pegasus'") as error:
        qvision.solve(problem, solver="dwave")
    assert "DWAVE_API_TOKEN" in str(error.value)


def test_a_truncated_embedding_cache_is_named_ignored_and_replaced(cache):
    from qvision.plugins import dwave

    problem = generate_clusters((3, 3), seed=0).problem()
    first = qvision.solve(problem, solver="dwave", emulate="pegasus", num_reads=10, seed=0,
                          multipliers="provable", embedding_method="minorminer")
    files = list((cache / "embeddings").glob("*.json"))
    assert len(files) == 1 and not list((cache / "embeddings").glob(".*tmp"))
    files[0].write_text(files[0].read_text()[:15])  # cut off, as a kill mid-write once did
    dwave._memory_cache.clear()
    with pytest.warns(UserWarning, match=f"{files[0].name} is damaged"):
        again = qvision.solve(problem, solver="dwave", emulate="pegasus", num_reads=10, seed=0,
                              multipliers="provable", embedding_method="minorminer")
    assert again.info["embedding_cached"] == "none" and again.feasible
    assert json.loads(files[0].read_text()) == again.info["embedding"]
    assert first.objective == pytest.approx(again.objective)


def test_the_emulator_anneals_the_embedded_bqm_on_the_logical_bqms_schedule(monkeypatch):
    """The schedule passed to the physical anneal is dwave-samplers' rule on the logical
    BQM (at the run's multipliers), not on the embedded one, which chain bonds make hotter
    at the hot end; a schedule the caller gives is used as given. Chains are in the
    annealed BQM: it has more variables than the logical one."""
    from dwave.samplers import SimulatedAnnealingSampler
    from dwave.samplers.sa.sampler import default_beta_range

    seen = []
    original = SimulatedAnnealingSampler.sample

    def spy(self, bqm, **kwargs):
        seen.append((bqm, kwargs.get("beta_range")))
        return original(self, bqm, **kwargs)

    monkeypatch.setattr(SimulatedAnnealingSampler, "sample", spy)
    problem = generate_clusters((4, 4), seed=5).problem()
    sol = qvision.solve(problem, solver="dwave", emulate="pegasus", seed=2, num_reads=20,
                        multipliers="provable")
    logical = sol.program.to_bqm(sol.info["multipliers"])
    embedded, used = seen[-1]
    assert embedded.num_variables == sol.info["physical_qubits"] > logical.num_variables
    np.testing.assert_allclose(used, default_beta_range(logical))
    assert sol.info["beta_range"] == pytest.approx(list(used))
    assert default_beta_range(embedded)[0] < used[0]  # the embedded rule would start hotter
    given = qvision.solve(problem, solver="dwave", emulate="pegasus", seed=2, num_reads=5,
                          beta_range=[0.01, 3.0])
    assert list(seen[-1][1]) == [0.01, 3.0] and given.info["beta_range"] == [0.01, 3.0]
