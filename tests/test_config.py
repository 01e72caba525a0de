"""Configs as files: nested dataclasses from YAML/TOML/JSON, dotted overrides, save and reload, old flags."""

import json

import pytest

from ilkit.algos.bc import BCConfig, TrainConfig
from ilkit.algos.dagger.config import DaggerConfig, GateConfig, QueryConfig, from_legacy
from ilkit.cli_common import translate_legacy
from ilkit.config import apply_overrides, from_dict, load, save
from ilkit.errors import IlkitError


def test_a_yaml_file_and_overrides_build_the_nested_config(tmp_path):
    path = tmp_path / "hg.yaml"
    path.write_text("env: metaworld/reach-v3\nrounds: 16\npolicy: {head: mse, hidden: 128}\ngate: {tau: 0.2, novelty: 5.0}\n")
    cfg = load(DaggerConfig, path, ["gate.recover_steps=2", "train.lr=3e-4", "env_kwargs.obs=relative"])
    assert cfg.env == "metaworld/reach-v3" and cfg.rounds == 16
    assert cfg.policy.hidden == 128 and cfg.policy.depth == 3  # the part's other fields keep their defaults
    assert cfg.gate == GateConfig(tau=0.2, novelty=5.0, recover_steps=2)
    assert cfg.train.lr == 3e-4 and cfg.train.steps == 2000  # DAgger's own train default survives a partial mapping
    assert cfg.env_kwargs == {"obs": "relative"} and cfg.query is None


def test_toml_and_json_read_the_same_as_yaml(tmp_path):
    (tmp_path / "a.toml").write_text('env = "track"\n[gate]\ntau = 0.5\n')
    (tmp_path / "a.json").write_text(json.dumps({"env": "track", "gate": {"tau": 0.5}}))
    assert load(DaggerConfig, tmp_path / "a.toml") == load(DaggerConfig, tmp_path / "a.json")
    assert load(DaggerConfig, tmp_path / "a.json").gate.tau == 0.5


def test_a_saved_config_reloads_exactly(tmp_path):
    cfg = load(DaggerConfig, None, ["env=track", "query.kind=novelty", "query.threshold=0.3", "policy.obs_dims=[0, 1]"])
    save(cfg, tmp_path / "dagger.json")
    assert load(DaggerConfig, tmp_path / "dagger.json") == cfg
    assert cfg.query == QueryConfig("novelty", 0.3) and cfg.policy.obs_dims == [0, 1]


def test_a_part_set_to_null_is_removed():
    cfg = load(DaggerConfig, None, ["gate.tau=0.1"])
    assert cfg.gate is not None
    assert load(DaggerConfig, None, ["gate.tau=0.1", "gate=null"]).gate is None


@pytest.mark.parametrize("items, message", [
    (["rounds=many"], "settings: rounds = 'many' is not an integer"),
    (["gate.taux=1"], "unknown setting gate.taux"),
    (["policy.hidden=0"], "policy.hidden must be >= 1"),
    (["gate.tau=-1"], "gate.tau must be >= 0"),
    (["train.lr=0"], "lr must be > 0"),
    (["rounds"], "--set 'rounds': expected key=value"),
    (["query.kind=novelty", "gate.tau=0.2"], "query needs plain DAgger"),
])
def test_bad_settings_are_one_line_naming_the_key(items, message):
    with pytest.raises(IlkitError, match=message.replace("[", "\\[")) as e:
        from_dict(DaggerConfig, apply_overrides({}, items), "settings")
    assert "\n" not in str(e.value)


def test_a_bad_file_is_one_line_naming_it(tmp_path):
    (tmp_path / "x.yaml").write_text("rounds: [1, 2\n")
    with pytest.raises(IlkitError, match="x.yaml: cannot be parsed"):
        load(DaggerConfig, tmp_path / "x.yaml")
    (tmp_path / "y.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(IlkitError, match="y.yaml: must hold a mapping"):
        load(DaggerConfig, tmp_path / "y.yaml")
    with pytest.raises(IlkitError, match="use a file ending in"):
        load(DaggerConfig, tmp_path / "x.ini")


def test_an_older_flat_dagger_json_reads_as_the_nested_config():
    flat = {"env": "fork", "policy": "mdn", "gate": "auto", "tau": 0.2, "gate_window": 3, "steps": 500, "hidden": 64,
            "episodes_per_round": 4, "query": "all", "execute": None, "risk": "none"}
    cfg = from_dict(DaggerConfig, from_legacy(flat))
    assert cfg.policy.head == "mdn" and cfg.policy.hidden == 64 and cfg.train.steps == 500 and cfg.per_round == 4
    assert cfg.gate == GateConfig(tau=0.2, window=3, risk="none") and cfg.query is None
    plain = from_dict(DaggerConfig, from_legacy({"env": "fork", "gate": "none", "tau": 0.3, "query": "ensemble:0.1", "train_seeds": 2}))
    assert plain.gate is None and plain.query == QueryConfig("disagreement", 0.1)


def test_old_flags_become_set_items_with_a_warning(caplog):
    argv = ["data/fork", "--out", "r", "--hidden", "64", "--head-kwargs", "components=3", "--lr=3e-4"]
    with caplog.at_level("WARNING", logger="ilkit"):
        new = translate_legacy(argv, "train", {"--out"})
    assert new == ["data/fork", "--out", "r", "--set", "policy.hidden=64", "--set", "policy.head_kwargs.components=3",
                   "--set", "train.lr=3e-4"]
    assert "--hidden is deprecated: use --set policy.hidden=64" in caplog.text
    cfg = from_dict(BCConfig, apply_overrides({}, new[4::2]))
    assert cfg.policy.hidden == 64 and cfg.policy.head_kwargs == {"components": 3} and cfg.train == TrainConfig(lr=3e-4)


def test_old_gate_flags_need_a_gate_and_old_queries_map_to_parts(caplog):
    assert translate_legacy(["fork", "--tau", "0.2"], "dagger", set()) == ["fork"]  # plain DAgger: nothing to set
    assert translate_legacy(["fork", "--gate", "auto", "--tau", "0.2"], "dagger", {"--gate"}) == ["fork", "--gate", "auto", "--set", "gate.tau=0.2"]
    assert translate_legacy(["fork", "--query", "novelty:0.5"], "dagger", set()) == [
        "fork", "--set", "query.kind=novelty", "--set", "query.threshold=0.5"]
    assert translate_legacy(["--perturb", "0,1"], "bench chunking", set()) == ["--set", "perturb=[0,1]"]


def test_a_config_with_paths_saves_and_reloads(tmp_path):
    from ilkit.bench.chunking import ChunkingConfig

    cfg = load(ChunkingConfig, None, [f"out={tmp_path / 'c'}", "chunks=[1, 4]", "envs=[fork]"])
    save(cfg, tmp_path / "new" / "bench.json")  # its folder need not exist yet
    back = load(ChunkingConfig, tmp_path / "new" / "bench.json")
    assert back == cfg and back.out == tmp_path / "c" and back.chunks == (1, 4)
