"""Start-up of the command: a command line imports only the sub-command it runs."""

from __future__ import annotations

import subprocess
import sys

from motionsphere.cli import COMMANDS, build_parser


def _modules_after(argv: list[str]) -> set[str]:
    """The ``motionsphere.cli`` modules a fresh interpreter has imported after ``main(argv)``."""
    script = ("import sys\nfrom motionsphere.cli import main\ntry:\n    main(sys.argv[1:])\n"
              "except SystemExit:\n    pass\n"
              "print(' '.join(m for m in sys.modules if m.startswith('motionsphere.cli.')),"
              " file=sys.stderr)")
    done = subprocess.run([sys.executable, "-c", script, *argv], capture_output=True,
                          text=True, timeout=120)
    return set(done.stderr.splitlines()[-1].split())


def test_a_command_imports_only_its_own_module():
    loaded = _modules_after(["inspect", "--help"])
    assert "motionsphere.cli.inspect_cmd" in loaded
    assert not {f"motionsphere.cli.{c}_cmd" for c in COMMANDS if c != "inspect"} & loaded
    assert not {f"motionsphere.cli.{c}_cmd" for c in COMMANDS} & _modules_after(["--version"])


def test_the_overview_still_lists_every_command(capsys):
    loaded = _modules_after(["--help"])
    assert {f"motionsphere.cli.{c}_cmd" for c in COMMANDS} <= loaded
    try:
        build_parser().parse_args(["--help"])
    except SystemExit:
        pass
    text = capsys.readouterr().out
    for name in COMMANDS:
        assert f"\n    {name} " in text or f"\n    {name}\n" in text, name


def test_one_command_parses_alike_with_or_without_the_others():
    argv = ["edit", "in.sensors", "-o", "out.npz", "--alpha", "0.5", "--keyframes", "auto"]
    full, alone = build_parser().parse_args(argv), build_parser(["edit"]).parse_args(argv)
    assert vars(full) == vars(alone)
