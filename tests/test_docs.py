"""Every command the docs show runs: each ```console block of docs/*.md is run as one bash
script (its ``$ `` lines, in order) in a fresh folder, and must exit 0."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"```console\n(.*?)```", re.S)


def console_blocks():
    for page in sorted((ROOT / "docs").glob("*.md")):
        for i, match in enumerate(BLOCK.finditer(page.read_text())):
            commands = [line[2:] for line in match.group(1).splitlines() if line.startswith("$ ")]
            if commands:
                yield pytest.param(commands, id=f"{page.name}[{i}]")


@pytest.mark.parametrize("commands", list(console_blocks()))
def test_every_console_block_of_the_docs_runs(tmp_path, commands):
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    script = "set -euo pipefail\n" + "\n".join(commands) + "\n"
    out = subprocess.run(["bash", "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, f"{script}\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}"
    assert "Traceback" not in out.stderr


def test_the_docs_have_commands():
    assert len(list(console_blocks())) >= 1
