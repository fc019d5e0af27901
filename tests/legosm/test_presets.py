"""Named presets: every LeGO-LOAM field is a real config key, differs from our default, cites its source."""
import pytest

from legosm.config import LegoSMConfig, load_config
from legosm.errors import ConfigError
from legosm.presets import LEGO_LOAM, LEGO_LOAM_SM, PRESETS, nested_overrides, preset_config, preset_overrides


def _get(cfg, dotted):
    for part in dotted.split("."):
        cfg = getattr(cfg, part)
    return cfg


@pytest.mark.parametrize("name", ["lego-loam", "lego-loam-sm"])
def test_every_field_is_set_differs_from_default_and_names_its_source(name):
    cfg, default = preset_config(name), LegoSMConfig()
    keys = [f.key for f in PRESETS[name]]
    assert len(keys) == len(set(keys))
    for f in PRESETS[name]:
        got = _get(cfg, f.key)
        assert (tuple(got) if isinstance(got, tuple) else got) == f.value, f.key
        if f.key != "loop.method":  # lego-loam-sm pins 'both' (our default too) against a scenario's loop_method
            assert _get(default, f.key) != got, f"{f.key}: same as the default, so not a LeGO-LOAM difference"
        assert f.source and f.ours, f.key


def test_lego_loam_sm_is_lego_loam_plus_segmatch():
    a, b = preset_config("lego-loam"), preset_config("lego-loam-sm")
    assert a.loop.method == "euclidean" and b.loop.method == "both"
    assert not b.loop.segmatch.robust
    da, db = a.model_dump(), b.model_dump()
    da["loop"]["method"] = db["loop"]["method"]
    da["loop"]["segmatch"]["robust"] = False
    assert da == db  # the front end, mapping and ICP check are identical: only the loop sources differ
    assert {f.key for f in LEGO_LOAM_SM} - {f.key for f in LEGO_LOAM} == {"loop.segmatch.robust"}


def test_default_preset_is_the_default_and_unknown_names_fail():
    assert preset_config("default") == LegoSMConfig()
    with pytest.raises(ConfigError, match="unknown preset 'lego'; valid: default, lego-loam, lego-loam-sm"):
        preset_overrides("lego")


def test_a_config_file_overrides_a_preset_with_line_numbers(tmp_path):
    p = tmp_path / "c.yaml"
    p.write_text("mapping:\n  knn: 7\n")
    cfg = load_config(p, base=preset_config("lego-loam"))
    assert cfg.mapping.knn == 7 and cfg.mapping.interval_s == 0.3
    p.write_text("mapping:\n  knn: -1\n")
    with pytest.raises(ConfigError, match=r"c.yaml:2: mapping.knn"):
        load_config(p, base=preset_config("lego-loam"))


def test_nested_overrides():
    assert nested_overrides({"a.b": 1, "a.c": (1, 2), "d": None}) == {"a": {"b": 1, "c": [1, 2]}, "d": None}


def test_readme_documents_every_lego_loam_field():
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    missing = [f.key for f in LEGO_LOAM if f"| `{f.key}` |" not in readme]
    assert not missing, f"README's preset table lacks {missing}"
