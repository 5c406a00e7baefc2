"""bench kinematics: its --json and -o give what its table prints (a traceback once)."""

import json

from run_cli import hqpbench


def test_json_and_file_hold_every_part_and_the_total(tmp_path):
    out = hqpbench("bench", "kinematics", "--repeats", "5", "--json", "-o", str(tmp_path / "k.json"), timeout=300)
    assert out.returncode == 0 and "Traceback" not in out.stderr, out.stderr
    printed = json.loads(out.stdout)
    written = json.loads((tmp_path / "k.json").read_text())
    assert written["result"] == printed and written["command"].startswith("hqpbench bench kinematics")
    assert printed["repeats"] == 5 and printed["pairs"] == 33
    parts = printed["parts"]
    assert set(parts) >= {"set q", "closest points"} and all(p["p95_us"] >= p["median_us"] > 0 for p in parts.values())
