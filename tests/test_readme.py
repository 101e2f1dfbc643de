"""README documents every scenario key and keeps exactly two Quick-start commands."""

from pathlib import Path

from etpc.scenario import schema_rows

README = (Path(__file__).parent.parent / "README.md").read_text()


def test_every_scenario_key_is_documented():
    missing = [key for key, *_ in schema_rows() if f"`{key}`" not in README]
    assert not missing, f"README lacks {missing}"


def test_quick_start_has_two_commands():
    section = README.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    block = section.split("```", 2)[1]
    commands = [line for line in block.splitlines() if line.strip()]
    assert len(commands) == 2
