"""The tracking options are declared once (problems/mot/options.py): the Python API's
defaults, its checks and the command line's flags all come from that declaration."""

import inspect

import numpy as np
import pytest

import qvision
from qvision.cli import build_parser, main
from qvision.params import Bool
from qvision.problems.mot import MOTData, track_detections
from qvision.problems.mot.options import TRACKING
from qvision.problems.mot.tracking import track

FLAGGED = [(name, option) for name, option in TRACKING.options.items() if option.flag]


def _track_parser():
    parser, _ = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return sub.choices["track"]


def _tiny():
    frames = np.repeat(np.arange(3), 2)
    boxes = np.tile([[10.0, 10.0, 5.0, 8.0], [40.0, 10.0, 5.0, 8.0]], (3, 1))
    return MOTData(frames, np.full(6, -1), boxes, np.ones(6))


def test_the_functions_defaults_are_the_declared_ones():
    pipeline = inspect.signature(track_detections).parameters
    assert set(TRACKING.options) <= set(pipeline)  # every option is a keyword of the API
    windowed = inspect.signature(track).parameters
    shared = (set(TRACKING.options) & set(windowed)) - {"warm_start"}  # track's is labels
    assert len(shared) >= 11
    for parameters, names in ((pipeline, TRACKING.options), (windowed, shared)):
        for name in names:
            assert parameters[name].default == TRACKING.options[name].param.default, name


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
