"""Config values are data: zoo-style literal strings are parsed, never evaluated; the shipped ones read as before."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
import yaml

from agents import config as cfg
from agents.literals import ALLOWED_NAMES, parse_literal

REPO = Path(__file__).resolve().parents[2]
SHIPPED = sorted((REPO / "agents" / "hyperparams").glob("*.yml")) + \
    sorted((REPO / "agents" / "models").glob("*/config.yml"))


def _old_eval(text: str):
    """What agents.config did before (eval with no builtins but these names), here only on the shipped files."""
    namespace = {"__builtins__": {}, "dict": dict, "list": list, "tuple": tuple, "True": True, "False": False,
                 "None": None, "nn": torch.nn, "th": torch, "torch": torch}
    return eval(text, namespace)  # noqa: S307 - the reference behaviour, on the repository's own files


def _shipped_literals():
    for path in SHIPPED:
        for env_id, entry in (yaml.safe_load(path.read_text()) or {}).items():
            for key in ("policy_kwargs", "normalize"):
                if isinstance(entry, dict) and isinstance(entry.get(key), str):
                    yield pytest.param(path, key, entry[key], id=f"{path.parent.name}/{path.name}:{env_id}:{key}")


@pytest.mark.parametrize("path,key,text", list(_shipped_literals()))
def test_shipped_literals_read_as_the_evaluated_objects(path, key, text):
    new, old = parse_literal(text, key), _old_eval(text)
    assert new == old and type(new) is type(old)
    assert repr(new) == repr(old)  # same types all the way down (tuples stay tuples, floats floats)


def test_shipped_literals_are_there():
    keys = {(p[0][1], p[0][2]) for p in _shipped_literals()}
    assert ("policy_kwargs", "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), log_std_init=-2.0)") in keys
    assert ("normalize", "{'norm_obs': True, 'norm_reward': True}") in keys


@pytest.mark.parametrize("model", sorted(p.parent.name for p in (REPO / "agents" / "models").glob("*/config.yml")))
def test_shipped_models_load_to_the_same_constructor_arguments(model):
    path = REPO / "agents" / "models" / model / "config.yml"
    data = yaml.safe_load(path.read_text())
    (entry,) = data.values()
    algo = "ppo" if model.startswith("ppo") else "sac"
    hp = cfg.validate_hyperparams(algo, entry, str(path))
    assert cfg.parse_policy_kwargs(hp["policy_kwargs"]) == _old_eval(entry["policy_kwargs"])
    assert cfg.normalize_kwargs(hp) == {**_old_eval(entry["normalize"]), "gamma": hp.get("gamma", 0.99)}


def test_names_of_the_allow_list_are_torch_classes():
    assert parse_literal("dict(activation_fn=nn.ReLU)", "policy_kwargs") == {"activation_fn": torch.nn.ReLU}
    assert parse_literal("th.nn.Tanh", "k") is torch.nn.Tanh
    assert parse_literal("dict(optimizer_class=torch.optim.AdamW)", "k") == {"optimizer_class": torch.optim.AdamW}
    assert parse_literal("[1, -2.5, +3, 'a', None, (1, 2)]", "k") == [1, -2.5, 3, "a", None, (1, 2)]
    for name in ALLOWED_NAMES:
        assert isinstance(parse_literal(name, "k"), type), name


HOSTILE = [
    "dict(x=torch.os.system('touch {mark}'))",
    "__import__('os').system('touch {mark}')",
    "open('{mark}', 'w').write('x')",
    "dict(x=(lambda: open('{mark}', 'w'))())",
    "dict(x=[open('{mark}', 'w') for _ in [1]])",
    "nn.Module.__subclasses__()[0]('{mark}')",
    "dict(**{{'x': open('{mark}', 'w')}})",
    "torch.save(1, '{mark}')",
    "dict(x=1 if open('{mark}', 'w') else 2)",
]


@pytest.mark.parametrize("key", ["policy_kwargs", "normalize"])
@pytest.mark.parametrize("template", HOSTILE)
def test_code_in_a_config_is_refused_naming_the_key_and_never_runs(template, key, tmp_path, capsys):
    from agents.train import main

    mark = tmp_path / "ran"
    user = tmp_path / "user.yml"
    user.write_text(yaml.safe_dump({key: template.format(mark=mark)}))
    out = tmp_path / "runs"
    with pytest.raises(SystemExit) as e:
        main(["--algo", "sac", "--config", str(user), "--out", str(out), "--no-progress"])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert f"train.py: error: {user}: {key}: refused" in err, err
    assert "never run" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert not mark.exists(), "the config's code ran"
    assert not out.exists()


def test_a_literal_that_is_no_literal_names_the_key():
    with pytest.raises(ValueError, match=r"^policy_kwargs: expected a literal .*'dict\(net_arch=\[64'"):
        parse_literal("dict(net_arch=[64", "policy_kwargs")
    with pytest.raises(ValueError, match=r"^normalize: refused .*BinOp: not a literal"):
        parse_literal("[0] * 10**9", "normalize")
    with pytest.raises(ValueError, match=r"^policy_kwargs: expected a literal of at most 10000 characters"):
        parse_literal("[" + "1, " * 5000 + "]", "policy_kwargs")
    with pytest.raises(ValueError, match=r"^k: refused .*nested too deeply|^k: expected a literal"):
        parse_literal("[" * 5000 + "]" * 5000, "k")
