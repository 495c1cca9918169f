"""`gasswarm mock-autopilot`'s flags are MockOptions' fields: the same names, defaults and bounds
as the YAML's `autopilot: {kind: mock}`, and a wrong value is named by its flag."""

import pytest

from gasswarm.cli import build_parser, main
from gasswarm.cli.mock import options_from_args
from gasswarm.autopilots.mock.options import MockOptions


def parse(*argv):
    return options_from_args(build_parser().parse_args(["mock-autopilot", *argv]))


def test_no_flag_gives_the_model_s_defaults():
    assert parse() == MockOptions()


def test_flags_the_json_and_the_fault_flags_combine():
    opts = parse("--options-json", '{"flavour": "px4", "speedup": 5, "faults": {"loss_pct": 10, "seed": 4}}',
                 "--speedup", "2.5", "--ekf-ready-s", "0.5", "--latency-ms", "200")
    assert (opts.flavour, opts.speedup, opts.ekf_ready_s) == ("px4", 2.5, 0.5)
    assert (opts.faults.loss_pct, opts.faults.seed, opts.faults.latency_ms) == (10.0, 4, 200.0)
    assert opts.vehicle_params().ekf_ready_s == 0.5


def test_what_the_runner_sends_its_child_comes_back_whole():
    from gasswarm.core.local_frame import LocalFrame
    from gasswarm.autopilots.link_faults import LinkFaults
    from gasswarm.autopilots.mock.process import MockAutopilotProcess

    sent = MockOptions(flavour="px4", speedup=3.0, gcs_failsafe="land", gcs_timeout_s=2.0, response="sitl",
                       faults=LinkFaults(loss_pct=5.0))
    argv = MockAutopilotProcess(sent, [(1.0, 2.0)], [7], LocalFrame(-35.0, 149.0, 500.0)).args
    assert parse(*argv[argv.index("mock-autopilot") + 1:]) == sent


@pytest.mark.parametrize("argv, named", [
    (["--speedup", "0"], "--speedup: Input should be greater than 0 (got '0')"),
    (["--flavour", "inav"], "--flavour: Input should be 'ardupilot' or 'px4' (got 'inav')"),
    (["--gcs-timeout-s", "-1"], "--gcs-timeout-s: Input should be greater than 0"),
    (["--loss-pct", "150"], "--loss-pct: Input should be less than or equal to 100"),
    (["--options-json", "{nope"], "--options-json: not valid JSON"),
])
def test_a_wrong_value_is_named_by_its_flag_without_a_traceback(argv, named, capsys):
    assert main(["mock-autopilot", *argv]) == 2
    err = capsys.readouterr().err
    assert named in err and "Traceback" not in err
