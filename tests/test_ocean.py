"""qvision in the Ocean world: samplers both ways, the penalty composite, models in and out,
the QPU branch of the dwave plugin."""

import json
import subprocess
import sys
import unittest
import warnings

import dimod
import dimod.testing
import numpy as np
import pytest

import qvision
from qvision.bench import load_spec, run_bench
from qvision.program.formats import (
    from_bqm,
    from_cqm,
    read_program,
    valid_names,
    write_program,
)

# Parameters that keep each sampler quick and seeded; the solvers qvision.sampler must take.
SAMPLER_PARAMS = {
    "exhaustive": {}, "scip": {}, "gurobi": {"seed": 0}, "neal": {"num_reads": 20, "seed": 0},
    "sqa": {"num_reads": 20, "seed": 0}, "tabu": {"num_reads": 3, "timeout": 5, "seed": 0},
    "steepest-descent": {"num_reads": 10, "seed": 0}, "openjij": {"num_reads": 10, "seed": 0},
    "dwave": {"emulate": "pegasus", "topology_size": 4, "num_reads": 10, "seed": 0},
}


def available(name):
    cls = qvision.get_solver(name)
    if not cls.is_available():
        pytest.skip(cls.availability()[1])
    return cls


@pytest.fixture(autouse=True)
def embedding_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("QVISION_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("DWAVE_API_TOKEN", raising=False)
    monkeypatch.setenv("DWAVE_CONFIG_FILE", str(tmp_path / "none.conf"))


def test_every_bqm_and_program_solver_is_a_sampler_here():
    takers = {n for n in qvision.solvers() if qvision.get_solver(n).consumes in ("bqm", "program")}
    assert takers <= set(SAMPLER_PARAMS)


@pytest.mark.parametrize("name", sorted(SAMPLER_PARAMS))
def test_solver_passes_dimods_sampler_api_and_bqm_tests(name):
    available(name)
    sampler = qvision.sampler(name, **SAMPLER_PARAMS[name])
    dimod.testing.assert_sampler_api(sampler)
    assert isinstance(sampler, dimod.Sampler)

    @dimod.testing.load_sampler_bqm_tests(sampler, max_num_variables=6)
    class Case(unittest.TestCase):
        pass

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        outcome = unittest.TextTestRunner(stream=open("/dev/null", "w"), verbosity=0).run(
            unittest.defaultTestLoader.loadTestsFromTestCase(Case))
    problems = [str(test) + ": " + trace.splitlines()[-1] for test, trace in outcome.failures + outcome.errors]
    assert outcome.testsRun >= 10 and not problems, problems


def random_bqm(n, seed, vartype="SPIN"):
    rng = np.random.default_rng(seed)
    linear = {f"v{i}": rng.normal() for i in range(n)}
    quadratic = {(f"v{i}", f"v{j}"): rng.normal() for i in range(n) for j in range(i + 1, n)
                 if rng.random() < 0.5}
    return dimod.BinaryQuadraticModel(linear, quadratic, rng.normal(), vartype)


def test_spin_reversal_composite_around_scip_finds_the_ground_state():
    available("scip")
    bqm = random_bqm(8, seed=3)
    ground = dimod.ExactSolver().sample(bqm).first.energy
    from dwave.preprocessing import SpinReversalTransformComposite

    sampleset = SpinReversalTransformComposite(qvision.sampler("scip")).sample(
        bqm, num_spin_reversal_transforms=3, seed=1)
    assert sampleset.vartype is dimod.SPIN and set(sampleset.variables) == set(bqm.variables)
    assert sampleset.first.energy == pytest.approx(ground)
    np.testing.assert_allclose(sampleset.record.energy, bqm.energies(sampleset))


def test_truncate_composite_around_exhaustive_keeps_the_lowest_states():
    bqm = random_bqm(7, seed=4, vartype="BINARY")
    everything = dimod.ExactSolver().sample(bqm)
    kept = dimod.TruncateComposite(qvision.sampler("exhaustive", num_samples=50), 5).sample(bqm)
    assert len(kept) == 5
    np.testing.assert_allclose(np.sort(kept.record.energy), np.sort(everything.record.energy)[:5])


def test_sampler_refuses_a_family_baseline_and_an_unknown_parameter():
    with pytest.raises(qvision.UnsupportedProblemError, match="consume 'bqm' or 'program'"):
        qvision.sampler("viterbi")
    with pytest.raises(qvision.QvisionError, match="num_raeds"):
        qvision.sampler("neal").sample(random_bqm(3, 0), num_raeds=5)


def random_cqm(n, seed):
    """Binary CQM with an equality, a <= and a >= row (integer coefficients)."""
    rng = np.random.default_rng(seed)
    x = [dimod.Binary(f"x{i}") for i in range(n)]
    cqm = dimod.ConstrainedQuadraticModel()
    objective = dimod.quicksum(float(rng.normal()) * x[i] for i in range(n))
    objective += dimod.quicksum(float(rng.normal()) * x[i] * x[j] for i in range(n) for j in range(i + 1, n)
                                if rng.random() < 0.25)
    cqm.set_objective(objective + float(rng.normal()))
    chosen = rng.choice(n, 5, replace=False)
    cqm.add_constraint(dimod.quicksum(x[i] for i in chosen) == 2, label="pick_two")
    chosen = rng.choice(n, 6, replace=False)
    cqm.add_constraint(dimod.quicksum(int(rng.integers(1, 4)) * x[i] for i in chosen) <= 5, label="budget")
    chosen = rng.choice(n, 4, replace=False)
    cqm.add_constraint(dimod.quicksum(x[i] for i in chosen) >= 1, label="cover")
    return cqm


def exact_cqm_optimum(cqm):
    return dimod.ExactCQMSolver().sample_cqm(cqm).filter(lambda row: row.is_feasible).first.energy


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(30))
def test_cqm_in_and_through_lp_gives_the_exact_cqm_optimum(seed, tmp_path):
    available("scip")
    n = 10 + seed % 9  # 10..18 variables
    cqm = random_cqm(n, seed)
    optimum = exact_cqm_optimum(cqm)
    program = from_cqm(cqm)
    assert program.num_variables == n and len(program.eq_names) == 1 and len(program.ineq_names) == 2
    for solver in ("exhaustive", "scip"):
        assert qvision.solve(program, solver=solver).objective == pytest.approx(optimum, abs=1e-9)
    path = tmp_path / "model.lp"
    with open(path, "w") as handle:
        dimod.lp.dump(cqm, handle)
    for reader in ("dimod", "pyscipopt"):
        back = read_program(path, reader=reader)
        assert sorted(back.variables) == sorted(program.variables)
        assert qvision.solve(back, solver="exhaustive").objective == pytest.approx(optimum, abs=1e-9)


def test_cqm_from_a_sampler_with_slack_bits_and_the_composite():
    cqm = random_cqm(10, seed=2)
    optimum = exact_cqm_optimum(cqm)
    from dwave.samplers import SimulatedAnnealingSampler

    sampleset = qvision.PenaltyComposite(SimulatedAnnealingSampler()).sample_cqm(cqm, num_reads=200, seed=5)
    feasible = sampleset.record.is_feasible
    assert feasible.any()
    assert sampleset.record.objective[feasible].min() == pytest.approx(optimum)
    # every feasible flag agrees with dimod's own check of the CQM
    for row in sampleset.data(["sample", "is_feasible"]):
        assert row.is_feasible == cqm.check_feasible(row.sample)


def test_composite_hands_a_warm_start_to_a_child_that_takes_initial_states():
    seen = {}

    class Recording(dimod.Sampler):
        parameters = {"initial_states": [], "num_reads": []}
        properties = {}

        def sample(self, bqm, initial_states=None, num_reads=1):
            seen["initial_states"] = initial_states
            return dimod.ExactSolver().sample(bqm)

    program = qvision.BinaryProgram(["a", "b"], linear=[1.0, -1.0], eq_matrix=[[1, 1]], eq_rhs=[1],
                                    warm_start=[0, 1])
    result = qvision.PenaltyComposite(Recording()).sample_program(program, multipliers=3.0)
    states, labels = seen["initial_states"]
    assert labels == ["a", "b"] and states.tolist() == [[0, 1]]
    assert result.objectives[result.best_index] == -1.0 and result.info["multipliers"] == 3.0


def test_any_dimod_sampler_registers_as_a_solver_through_one_adapter(registered_solver):
    from qvision.testing import check_solver

    registered_solver(qvision.dimod_solver("dimod:ExactSolver", name="dimod-exact-for-test"))
    assert check_solver("dimod-exact-for-test")
    declared = qvision.get_solver("dimod-exact-for-test").declared_parameters()
    assert set(declared) == {"multipliers"}  # ExactSolver takes no parameters
    tabu = qvision.get_solver("tabu")
    assert {"num_reads", "timeout", "tenure", "num_restarts"} <= set(tabu.declared_parameters())
    with pytest.raises(qvision.QvisionError, match="timeout"):
        qvision.solve(qvision.BinaryProgram(["a"], linear=[1.0]), solver="tabu", timeout=0)


def test_bqm_round_trip_keeps_energies():
    bqm = random_bqm(6, seed=9)
    program = from_bqm(bqm)
    samples = dimod.ExactSolver().sample(bqm)
    binary = (samples.record.sample + 1) // 2
    np.testing.assert_allclose(program.energy(program.reorder(binary, list(samples.variables))),
                               samples.record.energy)


# A small instance of every family that generates problems compiling to a program.
SMALL = {"balanced-kmeans": {"points": 6, "clusters": 2}, "frame-assignment-mot": {"frames": 3, "detections": 2},
         "frame-assignment-mot-exclusion": {"frames": 3, "detections": 2}, "lane-assignment": {"steps": 3},
         "tracklet-assignment": {"frames": 40, "robots_per_team": 1}}


def test_every_generating_family_has_a_small_instance_here():
    generating = {k for k in qvision.problem_kinds() if qvision.plugins_api.registry.get_problem_class(k).has_generator()}
    assert generating <= set(SMALL)


@pytest.mark.parametrize("fmt", ["lp", "mps", "cqm"])
def test_every_family_exports_and_reads_back_with_the_same_optimum(fmt, tmp_path):
    available("scip")
    for kind, params in SMALL.items():
        program = qvision.plugins_api.registry.get_problem_class(kind).generate(seed=1, **params).compile()
        path, labels = write_program(program, tmp_path / f"{kind}.{fmt}")
        assert labels.exists()
        exact = "exhaustive" if program.num_variables <= 20 else "scip"
        optimum = qvision.solve(program, solver=exact).objective
        for reader in (("dimod", "pyscipopt") if fmt == "lp" else ("dimod",)):
            back = read_program(path, reader=reader)
            assert back.variables == program.variables and back.constraint_names == program.constraint_names
            if fmt != "mps":  # LP and CQM files carry every digit: the trip is exact
                np.testing.assert_array_equal(back.linear, program.linear)
                assert (back.couplings != program.couplings).nnz == 0
            assert qvision.solve(back, solver=exact).objective == pytest.approx(optimum, rel=1e-9, abs=1e-9)
            assert qvision.solve(back, solver="scip").objective == pytest.approx(optimum, rel=1e-9, abs=1e-9)


def test_exported_lp_is_valid_for_dimod_where_raw_labels_were_not(tmp_path):
    from qvision.problems.kmeans import generate_clusters

    program = generate_clusters((3, 3), seed=2).problem().compile()
    with pytest.raises(ValueError):
        dimod.lp.dumps(program.to_cqm())  # the raw labels are no LP names
    path, labels = write_program(program, tmp_path / "p.lp")
    assert dimod.lp.loads(path.read_text()).num_variables() == program.num_variables
    mapping = json.loads(labels.read_text())
    assert len(mapping["variables"]) == program.num_variables
    assert valid_names(["e5", "5e", "a b", "a_b", "a b"], "x") == ["x_e5", "x5e", "a_b", "a_b_1", "a_b_2"]


@pytest.mark.slow
def test_export_cli_writes_refuses_to_overwrite_and_solves_back(tmp_path):
    from qvision.problems.kmeans import generate_clusters

    problem = generate_clusters((3, 3), seed=2).problem()
    source = tmp_path / "p.json"
    problem.to_json(source)

    def cli(*args):
        return subprocess.run([sys.executable, "-m", "qvision.cli", *args], capture_output=True,
                              text=True, timeout=300)

    done = cli("export", str(source), "--to", "lp")
    assert done.returncode == 0, done.stderr
    before = (tmp_path / "p.lp").read_text()
    again = cli("export", str(source), "--to", "lp")
    assert again.returncode == 2 and "exists" in again.stderr and "Traceback" not in again.stderr
    assert (tmp_path / "p.lp").read_text() == before
    solved = cli("solve", str(tmp_path / "p.lp"), "--solver", "exhaustive", "--json")
    assert solved.returncode == 0, solved.stderr
    assert json.loads(solved.stdout)["objective"] == pytest.approx(
        qvision.solve(problem, solver="exhaustive").objective)
    bad = cli("export", str(source), "--to", "bqm", "--multipliers", "lots")
    assert bad.returncode == 2 and "--multipliers" in bad.stderr


@pytest.mark.parametrize("text, message", [
    ("", "no objective section"),
    ("Minimize\n obj: x\nSubject To\n c: x >= 0\nGeneral\n x\nEnd\n", "INTEGER, not binary"),
    ("Minimize\n obj: x + y\nSubject To\n c: [ x * y ] <= 3\nBinary\n x y\nEnd\n", "is quadratic"),
])
def test_a_model_qvision_cannot_hold_is_refused_in_one_line(text, message, tmp_path):
    path = tmp_path / "m.lp"
    path.write_text(text)
    with pytest.raises(qvision.ValidationError, match=message):
        read_program(path)
    done = subprocess.run([sys.executable, "-m", "qvision.cli", "solve", str(path), "--solver", "neal"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "Traceback" not in done.stderr and len(done.stderr.splitlines()) == 1


def test_soft_constraint_and_spin_variable_are_refused():
    cqm = dimod.ConstrainedQuadraticModel()
    x, y = dimod.Binaries("xy")
    cqm.set_objective(x + y)
    cqm.add_constraint(x + y <= 1, label="soft", weight=2.0)
    with pytest.raises(qvision.ValidationError, match="soft"):
        from_cqm(cqm)
    cqm = dimod.ConstrainedQuadraticModel()
    cqm.set_objective(dimod.Spin("s"))
    with pytest.raises(qvision.ValidationError, match="SPIN"):
        from_cqm(cqm)


def test_bench_over_a_folder_of_lp_files_writes_a_row_per_file_and_solver_and_resumes(tmp_path):
    models = tmp_path / "models"
    models.mkdir()
    for seed in range(3):
        with open(models / f"m{seed}.lp", "w") as handle:
            dimod.lp.dump(random_cqm(10, seed), handle)
    spec = tmp_path / "spec.toml"
    spec.write_text('output = "rows.jsonl"\n[[problems]]\nfiles = "models/*.lp"\n'
                    '[[solvers]]\nname = "exhaustive"\n[[solvers]]\nname = "neal"\nparams = { seed = 0 }\n')
    rows = run_bench(load_spec(spec), workers=0, progress=False)
    assert len(rows) == 6 and {(r["instance_params"]["file"].rsplit("/", 1)[-1], r["solver"]) for r in rows} == {
        (f"m{s}.lp", solver) for s in range(3) for solver in ("exhaustive", "neal")}
    for row in rows:
        if row["solver"] == "exhaustive":
            seed = int(row["instance_params"]["file"].rsplit("/m", 1)[-1][0])
            assert row["objective"] == pytest.approx(exact_cqm_optimum(random_cqm(10, seed)))
    written = (tmp_path / "rows.jsonl").read_text()
    assert len(written.splitlines()) == 6
    again = run_bench(load_spec(spec), workers=0, progress=False)  # resumes: nothing reruns
    assert len(again) == 6 and (tmp_path / "rows.jsonl").read_text() == written
    with open(models / "m0.lp", "w") as handle:  # a changed model is a new instance
        dimod.lp.dump(random_cqm(11, 7), handle)
    run_bench(load_spec(spec), workers=0, progress=False)
    assert len((tmp_path / "rows.jsonl").read_text().splitlines()) == 8
    spec.write_text('[[problems]]\nfiles = "nothing/*.lp"\n[[solvers]]\nname = "neal"\n')
    with pytest.raises(qvision.ValidationError, match="matches no file"):
        load_spec(spec)


# ---------------------------------------------------------------------- the dwave plugin

def test_emulated_dwave_embeds_couplings_and_uncoupled_variables():
    available("dwave")
    bqm = dimod.BinaryQuadraticModel({"a": 1.0, "b": -1.0, "lonely": 0.5, "alone": -2.0},
                                     {("a", "b"): -3.0}, 0.0, "BINARY")
    sampleset = qvision.sampler("dwave", **SAMPLER_PARAMS["dwave"]).sample(bqm)
    assert sampleset.first.energy == pytest.approx(dimod.ExactSolver().sample(bqm).first.energy)
    chains = sampleset.info["embedding"]
    qubits = [q for chain in chains for q in chain]
    assert len(chains) == 4 and len(set(qubits)) == len(qubits)


@pytest.mark.parametrize("method", ["majority_vote", "discard", "weighted_random", "minimize_energy"])
def test_chain_break_methods_unembed_and_report_the_break_fraction(method):
    available("dwave")
    bqm = random_bqm(9, seed=5, vartype="BINARY")
    for u in bqm.variables:  # a dense problem, so that chains are long
        for v in bqm.variables:
            if u < v:
                bqm.add_quadratic(u, v, 0.1)
    params = {**SAMPLER_PARAMS["dwave"], "num_reads": 40, "chain_strength": 0.05, "polish": False,
              "chain_break_method": method}
    try:
        sampleset = qvision.sampler("dwave", **params).sample(bqm)
    except qvision.QvisionError as error:  # discard may keep nothing at such a weak chain
        assert method == "discard" and "broke a chain" in str(error)
        return
    info = sampleset.info
    assert info["chain_break_method"] == method and info["max_chain_length"] > 1
    assert 0 <= info["chain_break_fraction"] <= 1
    if method == "discard":
        assert info["chain_break_fraction"] == 0 and info["reads_kept"] <= 40
    np.testing.assert_allclose(sampleset.record.energy, bqm.energies(sampleset))


def test_qpu_branch_runs_against_mock_dwave_sampler(monkeypatch):
    available("dwave")
    from dwave.system.testing import MockDWaveSampler

    from qvision.plugins import dwave

    monkeypatch.setenv("DWAVE_API_TOKEN", "token-for-test")
    monkeypatch.setattr(dwave, "qpu_sampler", MockDWaveSampler)
    problem = qvision.problems.kmeans.generate_clusters((3, 3), seed=1).problem()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the mock warns that it does not model annealing_time
        solution = qvision.solve(problem, solver="dwave", num_reads=50, annealing_time=20.0, seed=0)
    info = solution.info
    assert info["emulated"] is False and info["target"] == "MockDWaveSampler"
    assert info["annealing_time"] == 20.0 and "qpu_access_time" in info["qpu_timing"]
    assert info["beta_range"] is None  # a QPU runs its own schedule; only the emulator takes one
    with pytest.raises(qvision.ValidationError, match="beta_range"):
        qvision.solve(problem, solver="dwave", num_reads=5, beta_range=[0.1, 1.0])
    assert info["logical_variables"] == problem.compile().num_variables
    assert info["physical_qubits"] >= info["logical_variables"] and 0 <= info["chain_break_fraction"] <= 1
    assert solution.feasible
    assert solution.objective == pytest.approx(qvision.solve(problem, solver="exhaustive").objective)


def test_a_dense_problem_gets_a_clique_embedding_and_one_too_large_is_refused_at_once():
    available("dwave")
    import time

    from qvision.plugins import dwave

    problem = qvision.problems.kmeans.generate_clusters((5, 5, 5), seed=2).problem()
    program = problem.compile()
    bqm = program.to_bqm()
    assert dwave.coupling_density(bqm.num_variables, bqm.num_interactions) >= dwave.CLIQUE_DENSITY
    solution = qvision.solve(problem, solver="dwave", emulate="pegasus", topology_size=8, seed=0, num_reads=50)
    info = solution.info
    assert info["embedding_method"] == "clique" and info["logical_variables"] == program.num_variables
    qubits = [q for chain in info["embedding"] for q in chain]
    assert len(set(qubits)) == len(qubits) and solution.feasible
    fits = dwave.largest_clique(dwave._topology_graph("pegasus", 4))
    assert fits < program.num_variables
    start = time.perf_counter()
    with pytest.raises(qvision.BudgetError, match=f"largest clique of pegasus\\(4\\), {fits} variables"):
        qvision.solve(problem, solver="dwave", emulate="pegasus", topology_size=4, seed=0)
    assert time.perf_counter() - start < 5  # refused before any embedding is tried (needs ~0.1 s)
    sparse = dimod.BinaryQuadraticModel({i: 0.1 * i for i in range(12)}, {(i, i + 1): -1.0 for i in range(11)},
                                        0.0, "BINARY")
    chain = qvision.sampler("dwave", **SAMPLER_PARAMS["dwave"]).sample(sparse)
    assert chain.info["embedding_method"] == "minorminer"
    assert chain.first.energy == pytest.approx(dimod.ExactSolver().sample(sparse).first.energy)


def test_the_composites_cqm_samples_flag_feasibility_as_dimod_checks_it():
    """A CQM's energy is its objective, so a read that breaks a constraint can be lowest:
    every read's ``is_feasible`` agrees with dimod's own check, and the best feasible read
    is dimod's exact optimum (issue 54: the guide's example printed an infeasible .first)."""
    from dwave.samplers import SimulatedAnnealingSampler

    cqm = dimod.ConstrainedQuadraticModel()
    x = list(dimod.Binaries(["x0", "x1", "x2"]))
    cqm.set_objective(-x[0] - 2 * x[1] - 3 * x[2])
    cqm.add_constraint(x[0] + x[1] + x[2] == 1, label="one")
    cqm.add_constraint(2 * x[1] + 3 * x[2] <= 2, label="budget")
    sampleset = qvision.PenaltyComposite(SimulatedAnnealingSampler()).sample_cqm(cqm, num_reads=50, seed=0)
    for row in sampleset.data(fields=["sample", "is_feasible"]):
        assert bool(row.is_feasible) == cqm.check_feasible(row.sample)
    exact = dimod.ExactCQMSolver().sample_cqm(cqm).filter(lambda row: row.is_feasible).first
    best = sampleset.filter(lambda row: row.is_feasible).first
    assert best.energy == pytest.approx(exact.energy) and dict(best.sample) == dict(exact.sample)
