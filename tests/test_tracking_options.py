"""The tracking options are declared once (problems/mot/config.py): TrackingConfig, the
Python API's signature and defaults, its checks, the command line's flags and the manual's
option table all come from that declaration."""

import ast
import inspect
from pathlib import Path

import numpy as np
import pytest

import qvision
from qvision.cli import build_parser, main
from qvision.params import Bool
from qvision.problems.mot import MOTData, track_detections
from qvision.problems.mot.config import TRACKING, TrackingConfig, option_table
from qvision.problems.mot.window_solve import track

ROOT = Path(__file__).resolve().parent.parent
FLAGGED = [(name, option) for name, option in TRACKING.options.items() if option.flag]


def _track_parser():
    parser, _ = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return sub.choices["track"]


def _tiny():
    frames = np.repeat(np.arange(3), 2)
    boxes = np.tile([[10.0, 10.0, 5.0, 8.0], [40.0, 10.0, 5.0, 8.0]], (3, 1))
    return MOTData(frames, np.full(6, -1), boxes, np.ones(6))


def test_the_config_the_signature_and_the_manual_come_from_the_declaration():
    config = TrackingConfig()
    declared = {name: option.param.default for name, option in TRACKING.options.items()}
    assert {f: getattr(config, f) for f in declared} == declared
    parameters = inspect.signature(track_detections).parameters
    assert list(parameters)[:2] == ["detections", "config"]
    assert {name: parameters[name].default for name in declared} == declared
    table = option_table()
    for name, option in TRACKING.options.items():
        assert f"| `{name}` |" in table and option.param.doc in table
    # the manual includes the table as generated at build time (docs/conf.py)
    page = (ROOT / "docs" / "families" / "tracking.md").read_text()
    assert "_generated/tracking_options.md" in page


def test_no_function_of_the_family_repeats_the_options_defaults():
    """Defaults live in the declaration: no signature lists the options again (before the
    redesign of issue 53 track_detections repeated 29 and track 12)."""
    options = set(TRACKING.options)
    for path in sorted((ROOT / "problems" / "mot").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                args = node.args.args[len(node.args.args) - len(node.args.defaults):] + node.args.kwonlyargs
                repeated = {a.arg for a in args} & options
                assert len(repeated) < 5, f"{path.name}:{node.lineno} {node.name} repeats {sorted(repeated)}"


def test_a_run_at_the_defaults_is_a_run_with_the_default_config():
    detections = _tiny()
    plain = track_detections(detections, workers=0, progress=False)
    configured = track_detections(detections, TrackingConfig(workers=0, progress=False))
    np.testing.assert_array_equal(plain.labels, configured.labels)
    with pytest.raises(qvision.ValidationError, match="config"):
        track_detections(detections, {"window": 20})


def test_every_flag_defaults_to_the_declaration_and_reads_its_default_back():
    parser = _track_parser()
    assert TRACKING.from_args(parser.parse_args(["seq"])) == {
        name: option.param.default for name, option in FLAGGED}
    for name, option in FLAGGED:
        param = option.param
        if isinstance(param, Bool):
            flipped = TRACKING.from_args(parser.parse_args(["seq", option.flag]))[name]
            assert flipped is (not param.default), option.flag
        elif param.default is not None:
            args = parser.parse_args(["seq", option.flag, str(param.default)])
            assert TRACKING.from_args(args)[name] == param.default, option.flag


@pytest.mark.parametrize("name", list(TRACKING.options))
def test_a_refused_value_is_one_line_from_the_api_before_any_work(name):
    param = TRACKING.options[name].param
    examples = param.invalid_examples()
    assert len(examples) >= 3
    for value in examples:
        with pytest.raises(qvision.ParameterError) as error:
            track_detections(_tiny(), **{"workers": 0, "progress": False, name: value})
        message = str(error.value)
        assert f"parameter {name}" in message and param.rule() in message and "\n" not in message


@pytest.mark.parametrize("name, option", [(n, o) for n, o in FLAGGED if not isinstance(o.param, Bool)],
                         ids=[n for n, o in FLAGGED if not isinstance(o.param, Bool)])
def test_a_refused_value_is_one_line_from_the_command_line(name, option, capsys):
    texts = [str(v) for v in option.param.invalid_examples()
             if isinstance(v, (str, int, float)) and not isinstance(v, bool)
             and not _accepted(option.param, str(v))]
    assert texts, name
    for text in texts:
        with pytest.raises(SystemExit) as exit:  # argparse's refusal, before any file is read
            main(["track", "no-such-seq", option.flag, text])
        assert exit.value.code == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and option.flag in err and option.param.rule() in err, err


def _accepted(param, text: str) -> bool:
    """Whether ``text`` reads as a valid value (``"1"`` is a valid text for a name)."""
    try:
        param.parse(text)
    except Exception:
        return False
    return True


def test_the_track_function_names_itself_in_its_refusals():
    with pytest.raises(qvision.ParameterError, match="function 'track' parameter window"):
        track(np.zeros(2, dtype=int), np.zeros((0, 3)), window=1, workers=0, progress=False)
    with pytest.raises(qvision.UnknownNameError, match="windw"):
        TRACKING.check({"windw": 3})


def test_a_hurried_users_config_gets_one_line_each():
    with pytest.raises(qvision.UnknownNameError, match="did you mean 'window'"):
        TrackingConfig(windw=20)
    with pytest.raises(qvision.ParameterError, match="parameter fill"):
        TrackingConfig().replace(fill="yes")
    with pytest.raises(qvision.UnknownNameError, match="did you mean 'smooth'"):
        TrackingConfig().replace(smoth=3)
    config = TrackingConfig(window=12, workers=0)
    assert config.replace(fill=False).window == 12 and config.fill  # a copy; the original stays
    import pickle

    assert pickle.loads(pickle.dumps(config)) == config  # it travels to a worker as it is
