"""The command line's parsing and help: --version, a subcommand's own usage on a bad argument, the
help texts, and every `swarm ...` command line the README and docs/ show (their flags exist)."""

from __future__ import annotations

import argparse
import re
from importlib.metadata import version
from pathlib import Path

import pytest

from swarm.cli import DESCRIPTION, build_parser, main

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def commands() -> dict[str, argparse.ArgumentParser]:
    p = build_parser()
    [sub] = [a for a in p._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


def test_version_is_the_installed_distribution_s(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as ex:
        main(["--version"])
    assert ex.value.code == 0
    assert capsys.readouterr().out == f"swarm {version('swarm')}\n"


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "thesis-4.4", "--bogus"],
        ["launch", "--bogus", "1"],
        ["compare", "thesis-6.3", "--bogus"],
        ["report", "runs/x", "--bogus"],
        ["perturb", "--agent", "1", "--bogus"],
        ["agent", "--id", "1", "--bogus"],  # a process of agents/ (its own parser)
        ["supervisor", "--bogus"],
    ],
)
def test_a_subcommand_s_bad_argument_shows_that_subcommand_s_usage(
    capsys: pytest.CaptureFixture[str], argv: list[str]
) -> None:
    with pytest.raises(SystemExit) as ex:
        main(argv)
    assert ex.value.code == 2
    err = capsys.readouterr().err
    name = argv[0]
    assert err.startswith(f"usage: swarm {name} "), err
    assert f"swarm {name}: error: unrecognized arguments: --bogus" in err, err
    assert "usage: swarm [-h]" not in err


def test_a_bad_argument_before_the_command_is_swarm_s(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as ex:
        main(["--bogus", "scenarios"])
    assert ex.value.code == 2
    err = capsys.readouterr().err
    assert (
        err.startswith("usage: swarm [-h] [--version] COMMAND")
        and "swarm: error: unrecognized arguments: --bogus" in err
    )


def test_the_description_names_every_plant_and_chapter(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    for words in ("dynamic unicycles", "car-likes", "Chapters 3, 4 and 5", "Chapter 6", "Zenoh"):
        assert words in " ".join(DESCRIPTION.split()) and words in text, words
    assert "Ch. 4" not in text and "unicycle robots (thesis" not in text
    assert "runs/<scenario>-<mode>" in text  # the --out rule, in the epilog
    assert "recover" in text and "--version" in text


def test_every_command_and_every_argument_has_a_help_text() -> None:
    missing = []
    for name, sp in commands().items():
        if not (sp.description or "").strip():
            missing.append(f"{name}: no description")
        for action in sp._actions:
            if action.help == argparse.SUPPRESS or isinstance(action, argparse._HelpAction):
                continue
            if not (action.help or "").strip():
                missing.append(f"{name} {'/'.join(action.option_strings) or action.dest}")
    assert missing == []
    [sub] = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    assert all((c.help or "").strip() for c in sub._choices_actions)


def _snippets(path: Path) -> list[tuple[int, str]]:
    """(line, text) of each inline code span and each line of a fenced code block of a markdown file."""
    out, fenced = [], False
    for k, line in enumerate(path.read_text().splitlines(), 1):
        if line.lstrip().startswith("```"):
            fenced = not fenced
            continue
        if fenced:
            out += [(k, part) for part in re.split(r"&&|;|\|\|", line.split(" # ")[0])]
        else:
            out += [(k, span) for span in re.findall(r"`([^`]+)`", line)]
    return out


def documented_commands() -> list[tuple[str, str, list[str]]]:
    """Every `swarm COMMAND ...` of the README and docs/: (where, command, its tokens)."""
    found = []
    for path in DOCS:
        for k, text in _snippets(path):
            for m in re.finditer(r"(?:^|[\s/(])swarm ([a-z][a-z-]*)([^|]*)", text):
                found.append((f"{path.name}:{k}", m.group(1), m.group(2).split()))
    return found


def test_every_documented_command_and_flag_exists() -> None:
    cmds = commands()
    wrong = []
    documented = documented_commands()
    assert len(documented) > 50  # the README and docs/ are read
    for where, name, tokens in documented:
        if name not in cmds:
            wrong.append(f"{where}: swarm {name} is not a command")
            continue
        if name == "bench":  # a benchmark's options are its own parser's
            continue
        known = {s for a in cmds[name]._actions for s in a.option_strings}
        for token in tokens:
            flag = token.strip("[]()`,").split("=")[0]
            if flag.startswith("-") and not re.fullmatch(r"-[\d.e+-]+", flag) and flag not in known:
                wrong.append(f"{where}: swarm {name} has no {flag}")
    assert wrong == []
    assert any(name == "recover" for _, name, _ in documented)  # docs/runtime.md: `swarm recover OUT`


def test_launch_takes_the_dashboard_s_serve_flags_and_the_agents_graph_and_zenoh_config() -> None:
    known = {s for a in commands()["launch"]._actions for s in a.option_strings}
    assert {"--serve", "--bind", "--grpc-port", "--web-port", "--graph", "--zenoh-config"} <= known
    assert {"-n", "--format", "--dpi", "--dashboard", "--save-rrd"} <= {
        s for a in commands()["simulate"]._actions for s in a.option_strings
    }


def test_the_figure_formats_are_the_plots_ones() -> None:
    from swarm.cli.flags import FIGURE_FORMATS
    from swarm.io.plots import FIGURE_FORMATS as PLOTTED

    assert FIGURE_FORMATS == PLOTTED == ("png", "svg", "pdf")


@pytest.mark.parametrize("argv", [["--dpi", "0"], ["--dpi", "many"], ["--format", "jpg"]])
def test_a_bad_figure_option_is_the_command_s_error(capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    with pytest.raises(SystemExit) as ex:
        main(["report", "runs/x", *argv])
    assert ex.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: swarm report") and f"swarm report: error: argument {argv[0]}" in err, err
