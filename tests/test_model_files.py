"""Model files a reader cannot honour are refused by name, never solved as something else
(issue 54): LP sections a binary program cannot hold, and COO lines or weights that are not
terms. What the readers do take is checked against dimod's own energies."""

import itertools

import dimod
import numpy as np
import pytest

import qvision
from qvision.cli import main

SOS_LP = "Minimize\n obj: - x - y\nSubject To\n c1: x + y <= 2\nBinary\n x y\n{section}\n{body}\nEnd\n"
SECTIONS = {"SOS": " s1: S1:: x:1 y:2", "semi-continuous": " x", "PWL": " p: y = 1 (0, 0) (1, 1)"}


@pytest.mark.parametrize("section", list(SECTIONS))
def test_an_lp_section_a_binary_program_cannot_hold_is_refused_by_name(section, tmp_path):
    """The SOS1 model's optimum is -1; dropping the section would report -2 as optimal."""
    path = tmp_path / "model.lp"
    path.write_text(SOS_LP.format(section=section, body=SECTIONS[section]))
    with pytest.raises(qvision.ValidationError, match=f"'{section}' section"):
        qvision.read_program(path)


@pytest.mark.needs("pyscipopt")
def test_scip_refuses_a_constraint_kind_by_name(tmp_path):
    path = tmp_path / "model.lp"
    path.write_text(SOS_LP.format(section="SOS", body=SECTIONS["SOS"]))
    with pytest.raises(qvision.ValidationError, match="s1.*SOS1 constraint"):
        qvision.read_program(path, reader="pyscipopt")


@pytest.mark.parametrize("line, says", [
    ("0 0 nan", "weight 'nan'"), ("0 1 inf", "weight 'inf'"), ("1 1 -inf", "weight '-inf'"),
    ("a b c", "not 'u v weight'"), ("0 1", "not 'u v weight'"), ("0 1 2 3", "not 'u v weight'"),
    ("-1 0 1.0", "not 'u v weight'"), ("0 1 1e400", "weight '1e400'")])
def test_a_coo_line_that_is_not_a_finite_term_is_refused_with_its_number(line, says, tmp_path, capsys):
    path = tmp_path / "model.coo"
    path.write_text(f"# a comment\n0 1 -1.5\n{line}\n")
    with pytest.raises(qvision.ValidationError, match=f"line 3.*{says}"):
        qvision.read_program(path)
    assert main(["solve", str(path), "--solver", "exhaustive"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "line 3" in err


@pytest.mark.parametrize("text", ["", "\n\n", "# vartype=BINARY\n"])
def test_a_coo_file_without_a_term_is_refused_not_solved_as_an_empty_model(text, tmp_path):
    path = tmp_path / "model.coo"
    path.write_text(text)
    with pytest.raises(qvision.ValidationError, match="holds no 'u v weight' term"):
        qvision.read_program(path)


@pytest.mark.parametrize("vartype", [dimod.BINARY, dimod.SPIN])
def test_a_coo_file_reads_back_every_states_energy(vartype, tmp_path):
    """Against dimod's own model: every state's energy, the file written by dimod itself."""
    from dimod.serialization import coo

    rng = np.random.default_rng(3)
    bqm = dimod.BinaryQuadraticModel({i: rng.normal() for i in range(5)},
                                     {(i, j): rng.normal() for i, j in itertools.combinations(range(5), 2)
                                      if rng.random() < 0.6}, 0.0, vartype)
    path = tmp_path / "model.coo"
    with open(path, "w") as handle:
        coo.dump(bqm, handle, vartype_header=True)
    program = qvision.read_program(path)
    states = np.array(list(itertools.product([0, 1], repeat=5)), dtype=float)
    given = states if vartype is dimod.BINARY else 2 * states - 1  # the same states, as dimod's
    expected = bqm.energies((given.astype(np.int8), list(range(5))))
    # dimod writes six decimals: up to 15 terms each rounded by 5e-7
    np.testing.assert_allclose(program.objective(states[:, program.variables]), expected, atol=1e-5)
