"""Bad input searched with hypothesis: random bad values for every numeric flag of both command
lines, every hyperparameter of both methods and every MUNConfig field give one clear line (exit
2) or a ``ValueError`` naming the field, never a traceback, and nothing is written or computed."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sb3_mun.cli import evaluate as evaluate_cli
from sb3_mun.cli import train as train_cli
from sb3_mun.cli.checks import MAX_COUNT, MAX_ENV_COPIES, MAX_SEED, machine_bound
from sb3_mun.common.hp_schema import SCHEMAS, check_hyperparams
from sb3_mun.common.hyperparams import load_hyperparams
from sb3_mun.config import MUNConfig

SEARCH = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

#: numeric flags of sb3-mun-train and their ranges
TRAIN_INTS = {"--total-timesteps": (1, MAX_COUNT), "--seed": (0, MAX_SEED), "--n-envs": (1, MAX_ENV_COPIES),
              "--num-cpus": (0, machine_bound()), "--n-jobs": (1, machine_bound()), "--save-freq": (1, MAX_COUNT),
              "--eval-freq": (1, MAX_COUNT), "--n-eval-uds": (1, 75), "--threads": (1, machine_bound()),
              "--n-workers": (1, machine_bound()), "--n-trials": (1, MAX_COUNT), "--max-total-trials": (1, MAX_COUNT),
              "--n-startup-trials": (0, MAX_COUNT), "--n-evaluations": (1, MAX_COUNT), "--heartbeat-s": (1, 10**7)}
#: numeric flags of sb3-mun-evaluate and their ranges
EVALUATE_INTS = {"--n-uds": (1, 10_000), "--n-uavs": (1, None), "--seed": (0, MAX_SEED),
                 "--threads": (1, machine_bound()), "--n-jobs": (1, machine_bound()),
                 "--benchmark-n-uds": (1, 10_000), "--scale-n-uds": (1, 10_000), "--dynamic-missions": (1, 10_000),
                 "--dynamic-moves": (1, 10_000), "--city-n-uds": (1, 10_000)}


def out_of(low: int, high):
    below = st.integers(max_value=low - 1)
    return below if high is None else st.one_of(below, st.integers(min_value=high + 1))


BAD_FLOATS = st.one_of(st.just(math.nan), st.just(math.inf), st.just(-math.inf),
                       st.floats(max_value=0.0, allow_nan=False), st.floats(min_value=1e8, allow_infinity=False))


@pytest.fixture
def no_training(monkeypatch):
    """Any compute of a run fails the test."""
    from sb3_mun.experiment.manager import ExperimentManager

    def compute(*args, **kwargs):
        raise AssertionError("compute started")

    monkeypatch.setattr(ExperimentManager, "create_envs", compute)
    monkeypatch.setattr(ExperimentManager, "create_model", compute)


def train_fails_with_one_line(argv, tmp_path, capsys) -> str:
    base = tmp_path / "runs"
    with pytest.raises(SystemExit) as exc:
        train_cli.main([*argv, *([] if "--tensorboard-log" in argv else ["--tensorboard-log", str(base)])],
                       prog="train.py")
    err = capsys.readouterr().err
    assert exc.value.code == 2, err
    assert "Traceback" not in err and err.strip(), err
    assert not base.exists() or not any(base.rglob("*")), list(base.rglob("*"))
    return err.strip().splitlines()[-1]


@SEARCH
@given(data=st.data())
def test_train_numeric_flags(data, tmp_path, capsys, no_training):
    flag = data.draw(st.sampled_from(sorted(TRAIN_INTS)))
    value = data.draw(out_of(*TRAIN_INTS[flag]))
    line = train_fails_with_one_line([f"{flag}={value}"], tmp_path, capsys)
    assert line.startswith(f"train.py: error: {flag}={value}: must be"), line
    value = data.draw(BAD_FLOATS)
    line = train_fails_with_one_line([f"--max-minutes={value}"], tmp_path, capsys)
    assert "--max-minutes=" in line and str(value) in line, line


@SEARCH
@given(data=st.data())
def test_train_non_numbers(data, tmp_path, capsys, no_training):
    flag = data.draw(st.sampled_from(sorted(TRAIN_INTS) + ["--max-minutes"]))
    text = data.draw(st.text(alphabet="abcxyz-_.!", min_size=1).filter(lambda t: not t.startswith("-")))
    line = train_fails_with_one_line([f"{flag}={text}"], tmp_path, capsys)
    assert flag in line and "invalid" in line, line


def bad_value(key):
    """A value (through YAML, as --params reads it) that the schema refuses for ``key``."""
    return st.one_of(st.text(max_size=8), st.integers(min_value=-10**6, max_value=10**13),
                     st.floats(allow_nan=True), st.booleans(), st.lists(st.integers(-3, 3), max_size=3),
                     st.none()).map(lambda v: yaml.safe_load(json.dumps(v))).filter(lambda v: not key.valid(v))


@SEARCH
@given(data=st.data())
def test_train_hyperparameters(data, tmp_path, capsys, no_training):
    key = data.draw(st.sampled_from(sorted(k for k in SCHEMAS["dqn"] if k not in ("n_uavs", "eval_every_s",
                                                                                  "n_val_uds"))))
    value = data.draw(bad_value(SCHEMAS["dqn"][key]))
    line = train_fails_with_one_line(["--params", f"{key}={json.dumps(value)}"], tmp_path, capsys)
    assert f"hyperparameter {key}=" in line and "--params" in line, line


@SEARCH
@given(data=st.data())
def test_teacher_hyperparameters(data):
    key = data.draw(st.sampled_from(sorted(SCHEMAS["teacher"])))
    value = data.draw(bad_value(SCHEMAS["teacher"][key]))
    with pytest.raises(ValueError, match=rf"hyperparameter {key}=.*\(from .*teacher.yml and --params\): expected"):
        load_hyperparams(["general"], overrides={key: value}, method="teacher")


def test_hyperparameter_pairs_and_files(tmp_path, capsys, no_training):
    for params, match in [(["batch_size=0"], "batch_size=0"), (["gamma=2.0"], "gamma=2.0"),
                          (["buffer_size=0"], "buffer_size=0"), (["buffer_size=64", "batch_size=128"],
                                                                  "buffer_size=64 (from"),
                          (['batch_size="big"'], "batch_size='big'")]:
        line = train_fails_with_one_line(["--params", *params], tmp_path, capsys)
        assert match in line, line
    broken = tmp_path / "hp.yml"
    broken.write_text("default:\n  batch_size: [1, 2\n  gamma: 0.9\n")
    line = train_fails_with_one_line(["--hyperparams", str(broken)], tmp_path, capsys)
    assert f"{broken}, line" in line and "not valid YAML" in line, line
    mun = tmp_path / "mun.yml"
    mun.write_text("d_p: [1, 2\nalpha1: :\n")
    line = train_fails_with_one_line(["--mun", str(mun)], tmp_path, capsys)
    assert f"--mun {mun}, line" in line, line
    # the shipped files satisfy the schema, and the schema's architectures are the package's
    from sb3_mun.policies import ARCH_PRESETS

    assert set(SCHEMAS["dqn"]["arch"].choices) == set(ARCH_PRESETS)
    for method, presets in (("dqn", ["setting1", "setting3", "general"]), ("teacher", ["general"])):
        for preset in presets:
            check_hyperparams(load_hyperparams([preset], method=method), method)


def test_output_folders_in_the_way(tmp_path, capsys, no_training):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for flag in ("--run-dir", "--tensorboard-log"):
        line = train_fails_with_one_line([flag, str(blocker / "run")], tmp_path, capsys)
        assert f"{flag} {blocker / 'run'}: {blocker} is a file, not a folder" in line, line
    with pytest.raises(SystemExit):
        train_cli.main(["--n-eval-uds", "0"])
    assert "--n-eval-uds=0: must be >= 1" in capsys.readouterr().err


def test_study_storage_and_options(tmp_path, capsys, no_training):
    """A study's storage that cannot be (an unknown dialect, a driver not installed, no server
    there) is one line naming --storage, with its password hidden, and leaves no study folder;
    a study's option without --optimize is refused."""
    study = tmp_path / "study"
    for storage, match in [("junk://", "Can't load plugin"), ("mysql://u@h/db", "driver is not installed"),
                           ("study.db", "expected a SQLAlchemy URL")]:
        line = train_fails_with_one_line(["--optimize", "--storage", storage, "--run-dir", str(study)],
                                         tmp_path, capsys)
        assert line.startswith(f"train.py: error: --storage={storage!r}: ") and match in line, line
    line = train_fails_with_one_line(["--optimize", "--storage", "postgresql://me:secret@127.0.0.1:1/db",
                                      "--run-dir", str(study), "--n-trials", "1"], tmp_path, capsys)
    if importlib.util.find_spec("psycopg") is not None:  # the server is reached: nobody listens on port 1
        assert line.startswith("train.py: error: --storage: ") and "Connection refused" in line, line
    else:
        assert "driver is not installed" in line, line
    assert "secret" not in line and "me:***@" in line and not study.exists(), line
    for flag, value in (("--storage", "x.log"), ("--study-name", "s"), ("--search", "dqn"),
                        ("--max-total-trials", "3")):
        line = train_fails_with_one_line([flag, value], tmp_path, capsys)
        assert line.startswith(f"train.py: error: {flag}=") and "only with --optimize" in line, line


@pytest.mark.parametrize("argv, match", [
    (["--params", "radio_maps=[nowhere]"], "hyperparameter radio_maps=['nowhere']: MUNConfig.radio_map='nowhere'"),
    (["--params", "radio_maps=[munich]", "--mun", "altitude_m=200"], "no committed table for altitude_m=200"),
    (["--params", "radio_maps=munich"], "radio_maps='munich'"),
    (["--init-model", "models/setting1_hm"], "was trained on observations of shape (3, 11, 11)")])
def test_city_training_options_before_any_file(argv, match, tmp_path, capsys, no_training):
    """A city scene without a table at the run's altitude, or a model to start from that does
    not fit, is one line before the run folder is made."""
    line = train_fails_with_one_line(["--setting", "general", "--threads", "1", *argv], tmp_path, capsys)
    assert match in line, line
    line = train_fails_with_one_line(["--setting", "setting1", "--init-model", "models/general"], tmp_path, capsys)
    assert "--init-model='models/general': a teacher-guided run's option" in line, line


def evaluate_fails_with_one_line(argv, tmp_path, capsys) -> str:
    out = tmp_path / "out"
    code = evaluate_cli.main([*argv, "--out", str(out)], prog="evaluate.py")
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert not out.exists()
    return err.strip()


@SEARCH
@given(data=st.data())
def test_evaluate_numeric_flags(data, tmp_path, capsys):
    flag = data.draw(st.sampled_from(sorted(EVALUATE_INTS)))
    value = data.draw(out_of(*EVALUATE_INTS[flag]))
    line = evaluate_fails_with_one_line([f"{flag}={value}"], tmp_path, capsys)
    assert line.startswith(f"evaluate.py: error: {flag}={value}: must be"), line
    value = data.draw(st.one_of(BAD_FLOATS, st.floats(min_value=3601, allow_infinity=False)))
    line = evaluate_fails_with_one_line([f"--budget-s={value}"], tmp_path, capsys)
    assert "--budget-s=" in line, line


@pytest.mark.parametrize("argv", [
    ["--benchmark-only", "--benchmark-families", "nope"], ["--benchmark-only", "--benchmark-n-uavs", "200"],
    ["--n-uavs", "1000"], ["--setting", "setting9"], ["--pool", "nope"], ["--scale", "--scale-families", "nope"],
    ["--scale", "--scale-grids", "10:2", "--scale-families", "nope"], ["--cities", "--city-scenes", "nowhere"],
    ["--dynamic", "--dynamic-mobility", "nope"], ["--channels", "moon"],
    ["--channels", "paper", "--benchmark-families", "nope"], ["--channels", "paper", "--benchmark-n-uavs", "99"],
    ["--cities", "--city-altitudes", "200"], ["--cities", "--city-altitudes", "-120"],
    ["--cities", "--city-altitudes", "nan"], ["--cities", "--city-altitudes", "350,350"]])
def test_evaluate_list_flags_name_themselves(argv, tmp_path, capsys):
    """A name or count a benchmark refuses is reported under the flag that gave it, before any
    compute (the cross-channel benchmark's cells are checked before its first channel runs)."""
    flag = [a for a in argv if a.startswith("--")][-1]
    line = evaluate_fails_with_one_line(argv, tmp_path, capsys)
    assert line.startswith(f"evaluate.py: error: {flag}="), line


#: a value of each kind, for MUNConfig fields
ANY_VALUE = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True),
                      st.text(max_size=6), st.lists(st.integers(-5, 50), max_size=3), st.tuples(st.integers(-5, 5)))


@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_mun_config_fields(data):
    """Any value of any field: a MUNConfig, or one ValueError that names the field (or, for a
    bound between fields, the fields that make it)."""
    fields = [f.name for f in dataclasses.fields(MUNConfig)]
    name = data.draw(st.sampled_from(fields))
    value = data.draw(ANY_VALUE)
    try:
        MUNConfig(**{name: value})
    except ValueError as exc:
        message = str(exc)
        assert message.startswith("MUNConfig.") and "\n" not in message, message
        assert name in message, (name, value, message)


@pytest.mark.parametrize("mode,held", [([], "results.json"), ([], "heatmap_teS1.png"),
                                       (["--benchmark-only"], "benchmark/results.json"),
                                       (["--scale"], "scale/results.csv"), (["--channels"], "channels/results.json"),
                                       (["--dynamic"], "dynamic/results.json"), (["--cities"], "cities/munich.png"),
                                       (["--dynamic", "--gif"], "dynamic/mission.gif")])
def test_evaluate_overwrites_nothing_without_overwrite(tmp_path, capsys, mode, held):
    """Every file an evaluation writes is refused without --overwrite, before any compute; a
    results folder of another mode is no obstacle."""
    out = tmp_path / "out"
    (out / held).parent.mkdir(parents=True)
    (out / held).write_text("earlier")
    code = evaluate_cli.main([*mode, "--out", str(out)], prog="evaluate.py")
    err = capsys.readouterr().err
    assert code == 2 and f"--out {out} already holds {held}: pass --overwrite" in err, err
    assert len(err.strip().splitlines()) == 1 and (out / held).read_text() == "earlier"
    from sb3_mun.cli.evaluate import build_parser
    from sb3_mun.cli.evaluate_checks import held_results

    other = ["--scale"] if mode != ["--scale"] else ["--dynamic"]
    assert held_results(build_parser().parse_args([*other, "--out", str(out)]), out) == []


# --------------------------------------------------------------------------- the API
@settings(max_examples=60, deadline=None)
@given(value=st.one_of(st.floats(allow_nan=True), st.integers(-10**6, 10**6).filter(lambda v: not 0 <= v <= 4),
                       st.booleans(), st.text(max_size=3), st.none(), st.lists(st.integers(0, 4), max_size=2)))
def test_env_step_refuses_what_is_no_action(value):
    import numpy as np

    from sb3_mun.envs.mun_env import MUNParallelEnv

    env = MUNParallelEnv(MUNConfig.preset("setting1"))
    env.reset(seed=0)
    actions = {a: 1 for a in env.agents}
    actions["uav_1"] = value
    with pytest.raises(ValueError, match=r"actions \{'uav_1': "):
        env.step(actions)
    with pytest.raises(ValueError, match=r"actions for \['uav_7'\]: not agents of this env"):
        env.step({**{a: 1 for a in env.agents}, "uav_7": 1})
    env.step({a: np.int32(k) for k, a in enumerate(env.agents)})  # NumPy integers are actions


@settings(max_examples=60, deadline=None)
@given(x=st.one_of(st.integers(-50, 50), st.floats(allow_nan=True)), y=st.integers(-50, 50))
def test_positions_and_users_are_checked(x, y):
    import numpy as np

    from sb3_mun.core.model import MUNModel
    from sb3_mun.placements.baselines import placement_served

    cfg = MUNConfig.preset("setting1")
    users = np.full((4, 2), 200.0)
    pos = np.array([[x, y]])
    on_grid = isinstance(x, int) and 0 <= x <= cfg.grid_cells and 0 <= y <= cfg.grid_cells
    for call in (lambda: MUNModel(cfg).evaluate(users, pos), lambda: placement_served(users, pos, cfg)):
        if on_grid:
            call()
        else:
            with pytest.raises(ValueError, match="positions"):
                call()
    user = np.array([[float(x), float(y)]])
    inside = np.all(np.isfinite(user)) and np.all((user >= 0) & (user <= cfg.side_m))
    for call in (lambda: MUNModel(cfg).evaluate(user, [[1, 1]]), lambda: placement_served(user, [[1, 1]], cfg)):
        if inside:
            call()
        else:
            with pytest.raises(ValueError, match=r"users_xy\[0\]="):
                call()


def test_rollout_says_how_to_pass_users_and_the_model():
    import numpy as np

    from sb3_mun.evaluation.loading import load_model
    from sb3_mun.evaluation.rollout import rollout, rollout_many

    pair = load_model("models/setting1_hm")
    model, cfg = pair
    users = np.array([[10.0, 20.0], [30.0, 40.0]])
    with pytest.raises(ValueError, match=r"pass one UD as an array, np.asarray\(users_xy\)"):
        rollout(model, cfg, users.tolist())
    with pytest.raises(ValueError, match=r"^model: a tuple of 2 item\(s\); load_model returns \(model, cfg\)"):
        rollout(pair, cfg, users)
    with pytest.raises(ValueError, match=r"^model: a NoneType, expected an SB3 model"):
        rollout_many(None, cfg, [users])
    with pytest.raises(ValueError, match=r"^cfg='setting1': expected a MUNConfig"):
        rollout(model, "setting1", users)
