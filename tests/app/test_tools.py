"""The project's own tools (``tools/``) where they meet a user's environment."""
import importlib.util
from pathlib import Path

import pytest

TOOLS = Path(__file__).resolve().parents[2] / "tools"


def load(name: str):
    spec = importlib.util.spec_from_file_location(f"project_tool_{name}", TOOLS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_mutation_tool_without_mutmut_says_how_to_install_it_and_runs_nothing(monkeypatch, capsys):
    mutation = load("mutation")
    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "mutmut" else find_spec(name, *a))
    monkeypatch.setattr(mutation, "run_group", lambda *a, **k: pytest.fail("ran without mutmut"))
    with pytest.raises(SystemExit) as stopped:
        mutation.main(["sweep"])
    assert stopped.value.code == 2
    assert capsys.readouterr().err.splitlines()[-1].endswith(   # after the program's name
        ": error: mutmut is not installed in this environment (the extra 'mutation': ./dev python -m pip "
        "install -c constraints.txt -e '.[mutation]')")
