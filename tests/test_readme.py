"""The README says what the repository does: its quick start is the two commands CI runs, and
its "What ships" table gives the shipped checkpoints' training steps and the `success` study's
figures for them (the scorecard checks docs/results.md the same way)."""

import re
from pathlib import Path

import pytest

from experiments.scorecard import shipped_steps
from l2m_jax import scorecard as S

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()


def _section(title: str) -> str:
    m = re.search(rf"^## {re.escape(title)}\n(.*?)(?=^## |\Z)", README, re.S | re.M)
    assert m, f"README has no section '## {title}'"
    return m.group(1)


def _commands(section: str) -> list[str]:
    """The indented (code) lines of a section, a line ending in a backslash joined to the next."""
    commands, pending = [], ""
    for line in section.splitlines():
        if line.startswith("    "):
            pending += line.strip()
            if pending.endswith("\\"):
                pending = pending[:-1]
            else:
                commands.append(" ".join(pending.split()))
                pending = ""
    return commands


def _ships_table() -> dict[str, list[str]]:
    rows = {}
    for line in _section("What ships, and how good it is").splitlines():
        m = re.match(r"\| `checkpoints/(\w+)\.npz` \|(.*)\|(.*)\|$", line)
        if m:
            rows[m.group(1)] = [m.group(2), m.group(3)]
    return rows


def test_quick_start_is_two_commands_and_ci_runs_the_test_one():
    commands = _commands(_section("Quick start"))
    assert len(commands) == 2, commands
    synth, test = commands
    assert synth.startswith("l2m synthesize examples/"), synth
    assert (ROOT / synth.split()[2]).is_file(), f"quick start log {synth.split()[2]} is missing"
    ci = (ROOT / ".ci" / "run").read_text().strip().splitlines()
    assert ci[-1].strip() == test, (ci[-1], test)
    install = _commands(_section("Install"))
    assert install and any(line.strip() == install[0] for line in ci), install


def test_what_ships_lists_every_shipped_checkpoint_with_its_training_steps():
    rows = _ships_table()
    steps = shipped_steps(ROOT / "checkpoints")
    assert set(rows) == {name[:-4] for name in steps}, (sorted(rows), sorted(steps))
    for name, (trained, _) in rows.items():
        m = re.search(r"([\d.]+) M (?:env )?steps", trained)
        assert m, f"README: no 'N M steps' in the row of {name}"
        stated = float(m.group(1))
        actual = steps[f"{name}.npz"] / 1e6
        assert abs(stated - actual) < 0.5, f"README: {name} trained {stated} M, record {actual:.2f} M"


@pytest.mark.parametrize("name", ["tap_normal", "tap_fast", "tap_accurate",
                                  "tap_normal_handheld", "swipe"])
def test_what_ships_success_figures_are_the_success_study(name):
    results = S.load_results(ROOT / "docs" / "results")
    if name == "swipe":
        doc = results["success"]["swipes"]
    elif name.endswith("_handheld"):
        doc = results["success_handheld"]["taps"]["normal"]
    else:
        doc = results["success"]["taps"][name.removeprefix("tap_")]
    stated = re.search(r"([\d.]+) / ([\d.]+) ?%", _ships_table()[name][1])
    assert stated, f"README: no 'rest / chained %' for {name}"
    for value, cond in zip(stated.groups(), ("rest", "chained")):
        assert float(value) == pytest.approx(100 * doc[cond]["success_rate"], abs=0.05), \
            f"README: {name} {cond} {value} %, success study {100 * doc[cond]['success_rate']} %"
