"""``docs/CONFIG.md`` is generated from the config dataclass and kept in sync with it."""

import dataclasses
from pathlib import Path

from fearfield_skrl.agents.cfg_doc import field_docstrings, render_config_doc
from fearfield_skrl.agents.shield_cfg import ShieldCfg

CONFIG_DOC = Path(__file__).resolve().parents[1] / "docs" / "CONFIG.md"


def test_config_md_is_the_generated_one():
    assert CONFIG_DOC.read_text() == render_config_doc(), "regenerate: python -m fearfield_skrl.agents.cfg_doc"


def test_every_field_has_a_description_and_a_row():
    docs = field_docstrings()
    for field in dataclasses.fields(ShieldCfg):
        assert docs.get(field.name), field.name
        assert f"| `{field.name}` |" in render_config_doc()
    assert "| `n_steps` | `800` | a positive int | Table 1 |" in render_config_doc()


def test_the_cfg_docstring_gives_each_fields_range_from_its_rule():
    from fearfield_skrl.agents.shield_cfg import ShieldCfg, rules_of

    for name, rule in rules_of(ShieldCfg).items():
        assert f"- ``{name}``: {rule.description}" in ShieldCfg.__doc__
    assert "- ``learning_rate``: in (0, 1]" in ShieldCfg.__doc__
